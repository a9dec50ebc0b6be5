"""Reports: the PNG figures an operator looks at, the e-mail-ready summary, result.json.

Importing this package is cheap; matplotlib is imported only when figures are rendered.
`write_report(assessment, maneuver_result, out_dir, settings, history=None)` is the entry point for
the CLI; `write_report_input(ReportInput, out_dir, settings)` takes already-built plain inputs.
"""

from rmm.report.model import (
    BplaneInput,
    EventLabel,
    HistoryInput,
    ManeuverInput,
    ReportInput,
    TradeSpaceInput,
)
from rmm.report.write import report_name, write_report, write_report_input

__all__ = ["BplaneInput", "EventLabel", "HistoryInput", "ManeuverInput", "ReportInput",
           "TradeSpaceInput", "report_name", "write_report", "write_report_input"]
