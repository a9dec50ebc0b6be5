"""Collision risk: 2-D probability of collision and maximum Pc (pure functions of arrays)."""

from rmm.risk.maxpc import (
    MaxPc,
    alfano_max,
    frisbee_max,
    l2,
    pc_max_small_hbr,
    pc_small_hbr,
    repair_cov2,
)
from rmm.risk.pc2d import chan, foster, invalid_reason, negative_variance

__all__ = [
    "foster", "chan", "alfano_max", "frisbee_max", "repair_cov2", "MaxPc", "negative_variance",
    "invalid_reason", "pc_small_hbr", "pc_max_small_hbr", "l2",
]
