"""Collision risk: 2-D probability of collision and maximum Pc (pure functions of arrays)."""

from rmm.risk.maxpc import MaxPc, alfano_max, frisbee_max, repair_cov2
from rmm.risk.pc2d import chan, foster

__all__ = ["foster", "chan", "alfano_max", "frisbee_max", "repair_cov2", "MaxPc"]
