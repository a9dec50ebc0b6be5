"""Synthetic encounters of the Monte Carlo tests and bench/montecarlo.py (states [m, m/s] at TCA,
6×6 covariances [m², m²/s, m²/s²]): a fast LEO crossing, a slow GEO co-located pair and a LEO
formation. Each returns (r1, v1, c1, r2, v2, c2)."""

from __future__ import annotations

import numpy as np

from rmm.constants import MU_EARTH as MU
from rmm.risk.montecarlo import sampling_factor


def leo_crossing(miss=(30.0, 10.0), sig=(50.0, 200.0, 40.0), angle_deg=60.0, sig_v=0.01):
    """Two circular LEO orbits crossing at angle_deg, miss vector in the encounter plane."""
    r = 7000e3
    v = np.sqrt(MU / r)
    r1 = np.array([r, 0.0, 0.0])
    v1 = np.array([0.0, v, 0.0])
    a = np.radians(angle_deg)
    v2 = np.array([0.0, v * np.cos(a), v * np.sin(a)])
    z = (v2 - v1) / np.linalg.norm(v2 - v1)
    x = np.array([1.0, 0.0, 0.0])
    r2 = r1 + miss[0] * x + miss[1] * np.cross(z, x)
    c = np.zeros((6, 6))
    c[:3, :3] = np.diag(np.square(sig))
    c[3:, 3:] = np.eye(3) * sig_v**2
    return r1, v1, c, r2, v2, c.copy()


def geo_slow():
    """GEO co-located pair drifting at cm/s: hours-long encounter, several local minima."""
    r = 42164e3
    v = np.sqrt(MU / r)
    r1, v1 = np.array([r, 0.0, 0.0]), np.array([0.0, v, 0.0])
    r2 = r1 + np.array([0.0, 30.0, 20.0])
    v2 = v1 + np.array([0.01, -0.02, 0.005])
    c = np.zeros((6, 6))
    c[:3, :3] = np.diag([40.0, 150.0, 40.0]) ** 2
    c[3:, 3:] = np.diag([0.005, 0.003, 0.005]) ** 2
    return r1, v1, c, r2, v2, c.copy()


def formation_leo():
    """LEO formation: a closed relative ellipse (Clohessy-Wiltshire, 100 m radial, 200 m
    along-track, 80 m cross-track amplitudes) with a slow drift: two local minima per orbit."""
    r = 7000e3
    n = np.sqrt(MU / r**3)
    r1, v1 = np.array([r, 0.0, 0.0]), np.array([0.0, n * r, 0.0])
    r2 = r1 + np.array([100.0, 0.0, 0.0])
    v2 = v1 + np.array([0.0, -2.0 * n * 100.0 + 0.01, 80.0 * n])
    c = np.zeros((6, 6))
    c[:3, :3] = np.diag([20.0, 60.0, 20.0]) ** 2
    c[3:, 3:] = np.diag([0.02, 0.02, 0.02]) ** 2
    return r1, v1, c, r2, v2, c.copy()


def cartesian_samples(case, n, seed):
    """n Cartesian Gaussian samples of each object of `case` at TCA: (r1, v1, r2, v2), (n, 3)."""
    r1, v1, c1, r2, v2, c2 = case
    rng = np.random.default_rng(seed)
    f1, _, _ = sampling_factor(c1, "1")
    f2, _, _ = sampling_factor(c2, "2")
    x1 = np.concatenate([r1, v1]) + rng.standard_normal((n, 6)) @ f1.T
    x2 = np.concatenate([r2, v2]) + rng.standard_normal((n, 6)) @ f2.T
    return x1[:, :3], x1[:, 3:], x2[:, :3], x2[:, 3:]
