"""Benchmark: vectorised Kepler propagation (rmm.geometry.kepler.propagate) in state-propagations per second.

Baselines measured in the same run: a plain per-state Python loop (scalar universal-variable
Newton iteration with the math module) on a subset, and scipy solve_ivp (DOP853, rtol 1e-12) per
state on a few states. The machine is shared: timings are noisy.

    python bench/kepler.py [N]
"""

from __future__ import annotations

import math
import sys
import time

import numpy as np

from rmm.constants import MU_EARTH as MU
from rmm.geometry.kepler import propagate


def random_states(rng, n, emax=0.7):
    a = rng.uniform(6.7e6, 4.3e7, n)
    e = rng.uniform(0.0, emax, n)
    e = np.where(a * (1 - e) < 6.5e6, 1 - 6.5e6 / a, e)
    nu = rng.uniform(-np.pi, np.pi, n)
    p = a * (1 - e * e)
    rmag = p / (1 + e * np.cos(nu))
    rhat = rng.normal(size=(n, 3))
    rhat /= np.linalg.norm(rhat, axis=1)[:, None]
    h = rng.normal(size=(n, 3))
    h -= np.sum(h * rhat, axis=1)[:, None] * rhat
    that = h / np.linalg.norm(h, axis=1)[:, None]
    vr = np.sqrt(MU / p) * e * np.sin(nu)
    vt = np.sqrt(MU / p) * (1 + e * np.cos(nu))
    return rhat * rmag[:, None], rhat * vr[:, None] + that * vt[:, None]


def scalar_propagate(r0, v0, dt):
    """Straightforward per-state universal-variable propagation (Curtis Alg. 3.3/3.4)."""
    sqmu = math.sqrt(MU)
    rn = math.sqrt(r0[0] ** 2 + r0[1] ** 2 + r0[2] ** 2)
    vr = (r0[0] * v0[0] + r0[1] * v0[1] + r0[2] * v0[2]) / rn
    alpha = 2 / rn - (v0[0] ** 2 + v0[1] ** 2 + v0[2] ** 2) / MU
    chi = sqmu * abs(alpha) * dt
    for _ in range(100):
        z = alpha * chi * chi
        if z > 1e-8:
            s = math.sqrt(z)
            c, ss = (1 - math.cos(s)) / z, (s - math.sin(s)) / s**3
        else:
            c, ss = 0.5 - z / 24, 1 / 6 - z / 120
        f = rn * vr / sqmu * chi * chi * c + (1 - alpha * rn) * chi**3 * ss + rn * chi - sqmu * dt
        fp = rn * vr / sqmu * chi * (1 - z * ss) + (1 - alpha * rn) * chi * chi * c + rn
        d = f / fp
        chi -= d
        if abs(d) < 1e-9 * max(abs(chi), 1e-30):
            break
    z = alpha * chi * chi
    s = math.sqrt(z)
    c, ss = ((1 - math.cos(s)) / z, (s - math.sin(s)) / s**3) if z > 1e-8 else (0.5, 1 / 6)
    f = 1 - chi * chi / rn * c
    g = dt - chi**3 * ss / sqmu
    r = [f * r0[i] + g * v0[i] for i in range(3)]
    r1 = math.sqrt(sum(x * x for x in r))
    fd = sqmu / (r1 * rn) * (alpha * chi**3 * ss - chi)
    gd = 1 - chi * chi / r1 * c
    v = [fd * r0[i] + gd * v0[i] for i in range(3)]
    return r, v


def ivp_propagate(r0, v0, dt):
    from scipy.integrate import solve_ivp

    def rhs(t, y):
        r = y[:3]
        return np.concatenate([y[3:], -MU * r / np.linalg.norm(r) ** 3])

    sol = solve_ivp(rhs, (0, dt), np.concatenate([r0, v0]), method="DOP853", rtol=1e-12,
                    atol=1e-6)
    return sol.y[:3, -1], sol.y[3:, -1]


def timed(fn, *args, repeat=3):
    best = math.inf
    out = None
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn(*args)
        best = min(best, time.perf_counter() - t0)
    return best, out


def main(n=1_000_000):
    rng = np.random.default_rng(42)
    r0, v0 = random_states(rng, n)
    dt = rng.uniform(-86400.0, 86400.0, n)
    rows = []
    t_vec, (r, _) = timed(propagate, r0, v0, dt)
    rows.append(("vectorised, random e<0.7, |dt|<1 d", n, t_vec))
    leo_r, leo_v = random_states(rng, n, emax=0.01)
    leo_r *= 6.9e6 / np.linalg.norm(leo_r, axis=1)[:, None]
    leo_v *= np.sqrt(MU / 6.9e6) / np.linalg.norm(leo_v, axis=1)[:, None]
    t_leo, _ = timed(propagate, leo_r, leo_v, dt)
    rows.append(("vectorised, LEO near-circular, |dt|<1 d", n, t_leo))
    t_short, (_, _, chi) = timed(lambda: propagate(leo_r, leo_v, 2.0, return_chi=True))
    rows.append(("vectorised, LEO, dt = 2 s", n, t_short))
    t_guess, _ = timed(lambda: propagate(leo_r * (1 + 1e-6), leo_v, 2.0, chi0=chi))
    rows.append(("vectorised, LEO, dt = 2 s, chi0 guess", n, t_guess))

    m = 20_000
    t0 = time.perf_counter()
    worst = 0.0
    for i in range(m):
        rs, _ = scalar_propagate(r0[i], v0[i], dt[i])
        worst = max(worst, float(np.linalg.norm(np.array(rs) - r[i])))
    t_loop = time.perf_counter() - t0
    rows.append(("per-state Python loop (baseline)", m, t_loop))

    k = 20
    t0 = time.perf_counter()
    worst_ivp = 0.0
    for i in range(k):
        ri, _ = ivp_propagate(r0[i], v0[i], dt[i])
        worst_ivp = max(worst_ivp, float(np.linalg.norm(ri - r[i])))
    t_ivp = time.perf_counter() - t0
    rows.append(("solve_ivp DOP853 per state (baseline)", k, t_ivp))

    print(f"{'case':44s} {'states':>9s} {'time [s]':>10s} {'states/s':>12s}")
    for name, cnt, t in rows:
        print(f"{name:44s} {cnt:9d} {t:10.4f} {cnt / t:12.4g}")
    rate = n / t_vec
    print(f"speed-up vs Python loop: {rate / (m / t_loop):.0f}x; vs solve_ivp: "
          f"{rate / (k / t_ivp):.0f}x  (max |dr| vs loop {worst:.2e} m, vs solve_ivp "
          f"{worst_ivp:.2e} m)")
    print("(shared machine: timings are noisy; best of 3 for the vectorised rows)")
    print(f"RESULT kepler_propagations_per_s {rate:.4g} 1/s")


if __name__ == "__main__":
    main(int(float(sys.argv[1])) if len(sys.argv) > 1 else 1_000_000)
