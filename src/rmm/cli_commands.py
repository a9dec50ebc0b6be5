"""Imports every command module so that each registers its commands on `rmm.cli.app`."""
