"""The functions of other rmm modules that the maneuver code calls, in one place.

Until the pc2d branch is merged, a Gauss–Legendre stand-in with the contract of
rmm.risk.pc2d.foster is used.
"""

from __future__ import annotations

import numpy as np

from rmm.encounter import encounter_basis
from rmm.frames import rtn_basis
from rmm.kepler import propagate

try:  # pc2d branch
    from rmm.risk.pc2d import foster
except ImportError:  # pragma: no cover - before the merge
    from scipy.special import erf

    _NODES, _WEIGHTS = np.polynomial.legendre.leggauss(24)

    def foster(miss_xy, cov_xy, hbr):
        """Aida eq. 1 by Gauss–Legendre in principal axes (stand-in for rmm.risk.pc2d.foster)."""
        miss_xy = np.asarray(miss_xy, float)
        cov_xy = np.asarray(cov_xy, float)
        hbr = np.asarray(hbr, float)
        w, vec = np.linalg.eigh(cov_xy)
        m = np.einsum("...ji,...j->...i", vec, miss_xy)
        sx, sy = np.sqrt(w[..., 0]), np.sqrt(w[..., 1])
        th = 0.5 * np.pi * _NODES
        x = hbr[..., None] * np.sin(th)
        half = hbr[..., None] * np.cos(th)
        mx, my = m[..., 0:1], m[..., 1:2]
        sxn, syn = sx[..., None], sy[..., None]
        gx = np.exp(-0.5 * ((x - mx) / sxn) ** 2) / (np.sqrt(2 * np.pi) * sxn)
        s2 = np.sqrt(2.0) * syn
        inner = 0.5 * (erf((half - my) / s2) - erf((-half - my) / s2))
        return np.sum(_WEIGHTS * gx * inner * half, axis=-1) * 0.5 * np.pi

__all__ = ["encounter_basis", "foster", "propagate", "rtn_basis"]
