"""Where a CDM meets the maths: parsed CDMs in, `Assessment` results out.

`assess_file(s)`, `assess_cdm` and `assess_many` run the 2-D steps (`steps2d`) on the inputs
that `inputs` reads and checks, with the HBR that `hbr` resolves, and, where CARA's decision
needs them, the 3-D ones (`steps3d`). The results and their JSON: `result`. `conjunction` turns
a CDM into the maneuver planner's input.
"""

from rmm.assess.hbr import resolve_hbr
from rmm.assess.result import (
    Assessment,
    Encounter2D,
    McSummary,
    Nc3dSummary,
    ObjectSummary,
    PcResult,
)
from rmm.assess.steps2d import assess_cdm, assess_file, assess_files, assess_many

__all__ = ["Assessment", "Encounter2D", "McSummary", "Nc3dSummary", "ObjectSummary", "PcResult",
           "assess_cdm", "assess_file", "assess_files", "assess_many", "resolve_hbr"]
