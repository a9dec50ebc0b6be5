"""Constructed conjunctions for tests and benchmarks (no CDM needed)."""

from __future__ import annotations

import numpy as np

from rmm.constants import MU_EARTH


def _rot(axis, ang):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    k = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return np.eye(3) + np.sin(ang) * k + (1 - np.cos(ang)) * k @ k


def leo_crossing(alt_m=500e3, ecc=0.0, crossing_deg=60.0, miss_rtn=(30.0, 150.0, 0.0),
                 sigma_rtn=(40.0, 300.0, 30.0), hbr=10.0, incl_deg=97.4, alt2_m=None):
    """A primary in LEO at perigee-relative argument 40°, a secondary crossing it at `crossing_deg`
    (angle between the velocities, rotation about the primary's radial direction).  The secondary
    sits at the primary's position + miss_rtn (primary RTN) with its component along the relative
    velocity removed, so that TCA is exact (relative velocity ⟂ relative position).
    Returns r1, v1, r2, v2, cov (3,3), hbr."""
    a = (6378137.0 + alt_m) / (1.0 - ecc)  # perigee altitude alt_m
    nu = np.radians(40.0)
    p = a * (1 - ecc**2)
    r = p / (1 + ecc * np.cos(nu))
    rp = np.array([r * np.cos(nu), r * np.sin(nu), 0.0])
    vp = np.sqrt(MU_EARTH / p) * np.array([-np.sin(nu), ecc + np.cos(nu), 0.0])
    q = _rot([1, 0, 0], np.radians(incl_deg)) @ _rot([0, 0, 1], np.radians(25.0))
    r1, v1 = q @ rp, q @ vp
    rh = r1 / np.linalg.norm(r1)
    nh = np.cross(r1, v1)
    nh /= np.linalg.norm(nh)
    th = np.cross(nh, rh)
    m = np.stack([rh, th, nh])
    rh1 = r1 / np.linalg.norm(r1)
    sp2 = np.linalg.norm(v1) if alt2_m is None else np.sqrt(
        MU_EARTH * (2 / np.linalg.norm(r1) - 1 / (6378137.0 + alt2_m)))
    # secondary velocity: horizontal, the primary's in-track rotated about R̂ by the crossing angle
    v2 = sp2 * (_rot(rh1, np.radians(crossing_deg)) @ th)
    # the miss is put in the plane ⟂ v2 − v1, so that TCA is exact (relative velocity ⟂ position)
    z = (v2 - v1) / np.linalg.norm(v2 - v1)
    d = m.T @ np.asarray(miss_rtn, float)
    r2 = r1 + d - (d @ z) * z
    cov = m.T @ np.diag(np.asarray(sigma_rtn, float) ** 2) @ m
    return r1, v1, r2, v2, cov, float(hbr)
