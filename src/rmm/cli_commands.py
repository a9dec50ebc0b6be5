"""Imports every command module so that each registers its commands on `rmm.cli.app`."""

import rmm.cli_assess  # noqa: F401
import rmm.cli_cdm  # noqa: F401
import rmm.cli_maneuver  # noqa: F401
