"""Imports every command module so that each registers its commands on `rmm.cli.app`."""

from rmm import (
    cli_assess,  # noqa: F401
    cli_batch,  # noqa: F401
    cli_cdm,  # noqa: F401
    cli_maneuver,  # noqa: F401
)
