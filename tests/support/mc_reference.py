"""References for the Monte Carlo tests that do not call rmm.risk.montecarlo or rmm.risk.mc:

* CARA CDM cases built as CARA builds them (EME2000 states, RTN covariance rotated with the CDM's
  own states);
* a debris-like encounter whose secondary is a Gaussian in equinoctial elements with a long
  in-track (mean-longitude) spread, and its Pc by a deterministic quadrature: the mean longitude
  on a dense grid, and for each value the exact two-body closest approach (rmm.geometry.kepler) of the
  conditional mean with a linear 2-D Pc of the conditional Gaussian (rmm.risk.foster). Within a
  slice the uncertainty is ~1 km and the encounter lasts ~0.1 s, so the linear short-encounter
  Pc is exact there; the curvature of the in-track spread is carried by the exact motion of the
  slices.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from rmm.cdm import read_cdm
from rmm.constants import MU_EARTH
from rmm.geometry import equinoctial as eq
from rmm.geometry.frames import cov_rtn_to_inertial
from rmm.geometry.kepler import propagate, propagate_stm
from rmm.risk import foster

CARA = Path(__file__).parents[1] / "data" / "cara"


def cara_case(name: str):
    """(r1, v1, C1, r2, v2, C2) inertial [m, m/s, m², ...] from a CARA sample CDM."""
    cdm = read_cdm(CARA / name, lenient=True).cdm
    out = []
    for seg in (cdm.object1, cdm.object2):
        assert seg.metadata.ref_frame == "EME2000"
        s = np.asarray(seg.data.state, float)
        r, v = s[:3], s[3:]
        out += [r, v, cov_rtn_to_inertial(seg.data.covariance_rtn, r, v)]
    return out


def debris_case(theta_deg=170.0, sig_s=100e3, sig_r=500.0, sig_n=500.0, k_w=2.0, hbr=50.0,
                radius=7000e3):
    """A fast LEO crossing (angle theta, ~15 km/s at 170 deg): primary without covariance,
    secondary a Gaussian in equinoctial elements, diagonal Q with in-track σ sig_s (mean
    longitude), radial σ ~ sig_r (a and the eccentricity vector), cross-track σ ~ sig_n (node
    vector). The mean miss lies along the encounter-plane axis the secondary's in-track and
    cross-track directions project on (ŵ, "mostly cross-track"), k_w of its σ away: the hits need
    in-track offsets of ~k_w sig_s, where the tangent line is s²/2r off the orbit.

    Returns dict(r1, v1, c1, r2, v2, c2, hbr, el2, q2)."""
    v = np.sqrt(MU_EARTH / radius)
    th = np.radians(theta_deg)
    r1 = np.array([radius, 0.0, 0.0])
    v1 = np.array([0.0, v, 0.0])
    w_hat = np.array([0.0, np.cos(th / 2), np.sin(th / 2)])     # ⊥ v2 - v1, ⊥ radial
    sig_w = np.hypot(sig_s * np.cos(th / 2), sig_n * np.sin(th / 2))
    r2 = r1 + k_w * sig_w * w_hat
    v2 = np.sqrt(MU_EARTH / np.linalg.norm(r2)) * np.array([0.0, np.cos(th), np.sin(th)])
    el2 = eq.from_cartesian(r2, v2)
    a = radius
    n = el2[0]
    q2 = np.diag([(1.5 * n * 0.5 * sig_r / a) ** 2, (sig_r / a) ** 2 / 2, (sig_r / a) ** 2 / 2,
                  (sig_n / (2 * a)) ** 2, (sig_n / (2 * a)) ** 2, (sig_s / a) ** 2])
    jac = eq.jacobian(el2)
    c2 = jac @ q2 @ jac.T
    return dict(r1=r1, v1=v1, c1=np.zeros((6, 6)), r2=r2, v2=v2, c2=0.5 * (c2 + c2.T), hbr=hbr,
                el2=el2, q2=q2)


def _closest(r1, v1, r2, v2, t):
    """Closest-approach times (vectorised Newton on dr·dv with exact two-body states)."""
    for _ in range(8):
        a, va = propagate(r1, v1, t)
        b, vb = propagate(r2, v2, t)
        dr, dv = b - a, vb - va
        acc = -MU_EARTH * (b / np.linalg.norm(b, axis=-1, keepdims=True) ** 3
                           - a / np.linalg.norm(a, axis=-1, keepdims=True) ** 3)
        g = np.einsum("...i,...i", dr, dv)
        gp = np.einsum("...i,...i", dv, dv) + np.einsum("...i,...i", dr, acc)
        t = t - g / gp
    return t


def debris_pc_quadrature(case, n_nodes: int = 1601, span: float = 8.0) -> float:
    """Pc of a debris_case by the mean-longitude quadrature of the module docstring (primary
    without covariance; Q diagonal, so the other elements are independent of λ)."""
    el, q = case["el2"], case["q2"]
    sig_l = np.sqrt(q[5, 5])
    x = np.linspace(-span, span, n_nodes)
    els = np.repeat(el[None, :], n_nodes, axis=0)
    els[:, 5] = el[5] + x * sig_l
    r2, v2 = eq.to_cartesian(els)
    jac = eq.jacobian(els)[:, :, :5]                            # the 5 conditional elements
    pc_tca = jac @ q[:5, :5] @ np.swapaxes(jac, -1, -2)
    r1 = np.broadcast_to(case["r1"], r2.shape)
    v1 = np.broadcast_to(case["v1"], v2.shape)
    t = _closest(r1, v1, r2, v2, np.zeros(n_nodes))
    a, va = propagate(r1, v1, t)
    b, vb, phi = propagate_stm(r2, v2, t)
    cov = (phi @ pc_tca @ np.swapaxes(phi, -1, -2))[:, :3, :3]
    z = vb - va
    z /= np.linalg.norm(z, axis=-1, keepdims=True)
    ex = np.cross(z, [0.0, 0.0, 1.0])
    ex /= np.linalg.norm(ex, axis=-1, keepdims=True)
    ey = np.cross(z, ex)
    basis = np.stack([ex, ey], axis=-2)                         # (n, 2, 3)
    miss = np.einsum("nij,nj->ni", basis, b - a)
    cov2 = basis @ cov @ np.swapaxes(basis, -1, -2)
    pc = foster(miss, cov2, case["hbr"])
    dens = np.exp(-0.5 * x * x) / np.sqrt(2 * np.pi)
    return float(np.trapezoid(pc * dens, x))
