"""The `rmm` command: `app` (typer) and `main`, from `rmm.cli.app`; one module per command group
(`assess`, `batch`, `regress`, `cdm`, `maneuver`), each registering its commands on `app` when
imported here (in this order, the order of `rmm --help`). The command modules import `app` from
`rmm.cli.app` and never this package's names, so there is no import cycle."""

from rmm.cli import assess, batch, regress, cdm, maneuver  # noqa: F401,I001  (registers the commands)
from rmm.cli.app import app, main

__all__ = ["app", "main"]
