"""Independent references for the 2-D Pc: nested adaptive quadrature of the plain 2-D Gaussian density
over the disk (no erf, no series), and a high-precision principal-axes transform done in Decimal
arithmetic from the float covariance (the input matrix is taken as exact)."""

from __future__ import annotations

import math
import warnings
from decimal import Decimal, getcontext

import numpy as np
from scipy import integrate

getcontext().prec = 60



def rotated_encounter(s1, s2, angle, mahalanobis, phase):
    """(miss (n, 2), cov (n, 2, 2)) of encounter-plane test cases: principal sigmas s1, s2 rotated
    by `angle`, the miss at Mahalanobis distance `mahalanobis` and polar angle `phase` in the
    principal frame (all arrays (n,))."""
    c, s = np.cos(angle), np.sin(angle)
    cov = np.empty(np.shape(angle) + (2, 2))
    cov[..., 0, 0] = c * c * s1**2 + s * s * s2**2
    cov[..., 1, 1] = s * s * s1**2 + c * c * s2**2
    cov[..., 0, 1] = cov[..., 1, 0] = c * s * (s1**2 - s2**2)
    xp, yp = mahalanobis * s1 * np.cos(phase), mahalanobis * s2 * np.sin(phase)
    return np.stack([c * xp - s * yp, s * xp + c * yp], -1), cov


K_BOX = 40.0  # box half-width in sigmas: the density outside is < e^-800 of its peak


def principal_decimal(miss, cov):
    """(s1, s2, mx, my) of float miss (2,) / cov (2,2), computed in 60-digit Decimal."""
    c11, c22 = Decimal(float(cov[0][0])), Decimal(float(cov[1][1]))
    c12 = (Decimal(float(cov[0][1])) + Decimal(float(cov[1][0]))) / 2
    tr = c11 + c22
    rad = ((c11 - c22) ** 2 + 4 * c12 * c12).sqrt()
    lam1 = (tr + rad) / 2
    lam2 = (c11 * c22 - c12 * c12) / lam1
    # eigenvector of lam1: the better conditioned of two formulas
    va = (c12, lam1 - c11)
    vb = (lam1 - c22, c12)
    na = va[0] ** 2 + va[1] ** 2
    nb = vb[0] ** 2 + vb[1] ** 2
    v, nv = (va, na) if na >= nb else (vb, nb)
    if nv == 0:
        v, nv = (Decimal(1), Decimal(0)), Decimal(1)
    nv = nv.sqrt()
    ux, uy = v[0] / nv, v[1] / nv
    m0, m1 = Decimal(float(miss[0])), Decimal(float(miss[1]))
    mx = ux * m0 + uy * m1
    my = -uy * m0 + ux * m1
    return float(lam1.sqrt()), float(lam2.sqrt()), float(mx), float(my)


def _nested(s1, s2, mx, my, r, swap, epsrel):
    """Integral of the density over disk ∩ box; outer variable x (or y when swap).

    The outer variable is written as the distance t to the disk edge it is closest to
    (x = R - t or x = -R + t), so chords near the edge, c = sqrt(t (2R - t)), keep full precision
    even when R is huge against the sigmas."""
    if swap:
        s1, s2, mx, my = s2, s1, my, mx
    norm = 1.0 / (2.0 * math.pi * s1 * s2)

    def inner(x, c):
        lo = max(-c, my - K_BOX * s2)
        hi = min(c, my + K_BOX * s2)
        if hi <= lo:
            return 0.0
        ex = -0.5 * ((x - mx) / s1) ** 2

        def f(y):
            return norm * math.exp(ex - 0.5 * ((y - my) / s2) ** 2)

        pts = [p for p in (my,) if lo < p < hi]
        v, _ = integrate.quad(f, lo, hi, points=pts or None, epsabs=0.0, epsrel=epsrel, limit=400)
        return v

    lo = max(-r, mx - K_BOX * s1)
    hi = min(r, mx + K_BOX * s1)
    if hi <= lo:
        return 0.0
    # break points (as distances to the edge): the Gaussian peak, the disk point closest to the
    # miss, and every x where a chord end crosses the inner Gaussian's centre or the edges of its
    # support (the inner integral changes shape there)
    dist = math.hypot(mx, my)
    t_pts = [r - abs(mx), r - (r * abs(mx) / dist if dist > 0 else 0.0)]
    for yy in (my, my - K_BOX * s2, my + K_BOX * s2, my - 8 * s2, my + 8 * s2, my - s2, my + s2):
        if abs(yy) < r:
            t_pts.append(yy * yy / (r + math.sqrt((r - abs(yy)) * (r + abs(yy)))))
    total = 0.0
    for side in (1.0, -1.0):  # right half (x = R - t) and left half (x = -R + t)
        xa, xb = (max(lo, 0.0), hi) if side > 0 else (lo, min(hi, 0.0))
        if xb <= xa:
            continue
        ta = r - xb if side > 0 else xa + r
        tb = r - xa if side > 0 else xb + r
        ta = max(ta, 0.0)

        def g(t, side=side):
            return inner(side * (r - t), math.sqrt(max(t * (2.0 * r - t), 0.0)))

        pts = sorted({p for p in t_pts if ta < p < tb})
        v, _ = integrate.quad(g, ta, tb, points=pts or None, epsabs=0.0, epsrel=epsrel,
                              limit=1000)
        total += v
    return total


def reference_pc(miss, cov, r, epsrel=1e-13):
    """(pc_x_outer, pc_y_outer): the reference in two integration orders."""
    s1, s2, mx, my = principal_decimal(miss, cov)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", integrate.IntegrationWarning)
        a = _nested(s1, s2, mx, my, r, False, epsrel)
        b = _nested(s1, s2, mx, my, r, True, epsrel)
    return a, b
