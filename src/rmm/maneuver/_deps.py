"""The functions of other rmm modules that the maneuver code calls, in one place (CONTRACTS.md
signatures)."""

from __future__ import annotations

from rmm.encounter import encounter_basis
from rmm.frames import rtn_basis
from rmm.kepler import propagate
from rmm.risk.pc2d import foster

__all__ = ["encounter_basis", "foster", "propagate", "rtn_basis"]
