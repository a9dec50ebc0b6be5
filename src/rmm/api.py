"""rmm as a library: the public names, from the layers that define them.

One CDM, start to end (the CLI's `rmm assess` is this plus printing):

>>> from rmm.api import Settings, assess_file, fmt
>>> a = assess_file("fixtures/cdm/leo_head_on.kvn", Settings())
>>> a.error is None, a.risk, a.pc.recommended_method, fmt.pc(a.pc.recommended)
(True, 'RED', 'foster', '4.004e-04')
>>> fmt.length(a.miss_distance_m), a.hbr_m, a.hbr_source
('140.800 m', 10.0, 'config')

The maths on plain arrays (SI units; every function broadcasts over leading batch axes):

>>> import numpy as np
>>> from rmm.api import alfano_max, foster
>>> miss, cov = np.array([10.0, 20.0]), np.diag([100.0**2, 50.0**2])  # encounter plane [m, m²]
>>> fmt.pc(foster(miss, cov, 10.0))
'9.135e-03'
>>> m = alfano_max(miss, cov, 10.0)
>>> fmt.pc(m.pc), bool(m.dilution_side)
('4.526e-02', True)

Reading (`read_cdm`, `parse_cdm`: KVN or XML, CDM 1.0/2.0, into pydantic models in SI), assessing
(`assess_file(s)`, `assess_cdm`, `assess_many`: an `Assessment` per CDM, never raising for a bad
one), the Pc methods (`foster`, `chan`, `alfano_max`, `frisbee_max`, the curvilinear 3-D `nc3d`,
`nc3d_many`, the Monte Carlo `montecarlo_pc`, CARA's `usage_violations`), the geometry
(`encounter_geometry`, `propagate`, `orbit_period`) and the maneuver planning (`sweep`,
`conjunction_from_cdm`, `plan`). Importing this module imports all of them (numpy, pydantic,
scipy for nc3d's quadrature rule on first use); the CLI imports only what a command needs.
"""

from rmm import fmt
from rmm.assess import Assessment, assess_cdm, assess_file, assess_files, assess_many
from rmm.assess.conjunction import CdmConjunction, conjunction_from_cdm
from rmm.cdm import Cdm, ReadResult, parse_cdm, read_cdm, to_kvn, to_xml
from rmm.config import Settings, load_config
from rmm.errors import CdmError, ConfigError, CovarianceError, GeometryError, RmmError
from rmm.geometry.encounter import Encounter, encounter_geometry
from rmm.geometry.kepler import orbit_period, propagate
from rmm.maneuver import Conjunction, SweepResult, sweep
from rmm.maneuver.plan import plan
from rmm.risk import MaxPc, alfano_max, chan, foster, frisbee_max
from rmm.risk.montecarlo import montecarlo_pc
from rmm.risk.nc3d import Nc3dResult, nc3d, nc3d_many
from rmm.risk.usage import usage_violations

__all__ = [
    "Assessment", "Cdm", "CdmConjunction", "CdmError", "ConfigError", "Conjunction",
    "CovarianceError", "Encounter", "GeometryError", "MaxPc", "Nc3dResult", "ReadResult",
    "RmmError", "Settings", "SweepResult", "alfano_max", "assess_cdm", "assess_file",
    "assess_files", "assess_many", "chan", "conjunction_from_cdm", "encounter_geometry", "fmt",
    "foster", "frisbee_max", "load_config", "montecarlo_pc", "nc3d", "nc3d_many", "orbit_period",
    "parse_cdm", "plan", "propagate", "read_cdm", "sweep", "to_kvn", "to_xml", "usage_violations",
]
