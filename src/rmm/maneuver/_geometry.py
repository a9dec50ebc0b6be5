"""Geometry used by the sweep.  Stand-ins with the rmm.frames / rmm.encounter contracts, replaced
by imports of those modules once the geometry branch is merged."""

from __future__ import annotations

import numpy as np


def _unit(x):
    return x / np.linalg.norm(x, axis=-1, keepdims=True)


def rtn_basis(r, v):
    """(...,3,3) rows R̂, T̂, N̂ in the inertial frame (x_rtn = M @ x_in)."""
    rh = _unit(np.asarray(r, float))
    nh = _unit(np.cross(r, v))
    th = np.cross(nh, rh)
    return np.stack([rh, th, nh], axis=-2)


def encounter_basis(r1, v1, r2, v2):
    """(...,3,3) rows x̂, ŷ, ẑ: ẑ along v2 − v1, x̂ closest to object 1's radial (Aida §2.4)."""
    z = _unit(np.asarray(v2, float) - np.asarray(v1, float))
    rh = _unit(np.broadcast_to(r1, z.shape))
    x = _unit(rh - np.einsum("...i,...i->...", rh, z)[..., None] * z)
    y = np.cross(z, x)
    return np.stack([x, y, z], axis=-2)
