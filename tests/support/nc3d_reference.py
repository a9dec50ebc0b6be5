"""Independent references for the nc3d tests: numerically integrated two-body motion (scipy
solve_ivp, DOP853, with the variational equations for the state-transition matrix), encounter
builders, and a plain 2-D Pc by scipy quadrature. Nothing here calls rmm.risk.nc3d."""

from __future__ import annotations

import types

import numpy as np

from rmm.constants import MU_EARTH


def _rhs(_t, y, mu):
    r = y[:3]
    v = y[3:6]
    rn = np.linalg.norm(r)
    a = -mu * r / rn**3
    g = mu / rn**3 * (3 * np.outer(r, r) / rn**2 - np.eye(3))   # ∂a/∂r
    phi = y[6:].reshape(6, 6)
    jac = np.zeros((6, 6))
    jac[:3, 3:] = np.eye(3)
    jac[3:, :3] = g
    return np.concatenate([v, a, (jac @ phi).ravel()])


def twobody(r0, v0, t, mu=MU_EARTH):
    """(r (N,3), v (N,3), Φ (N,6,6)) at times t (N,) by numerical integration (rtol 1e-12)."""
    from scipy.integrate import solve_ivp

    t = np.atleast_1d(np.asarray(t, float))
    y0 = np.concatenate([r0, v0, np.eye(6).ravel()])
    out = np.empty((t.size, 42))
    for sign in (1.0, -1.0):
        sel = (t * sign) > 0
        if not sel.any():
            continue
        tt = t[sel]
        sol = solve_ivp(_rhs, (0.0, sign * np.max(np.abs(tt))), y0, method="DOP853",
                        rtol=1e-12, atol=1e-12, dense_output=True, args=(mu,))
        out[sel] = sol.sol(tt).T
    out[t == 0] = y0
    return out[:, :3], out[:, 3:6], out[:, 6:].reshape(-1, 6, 6)


def _rows(r0, v0, dt):
    r0, v0, dt = np.asarray(r0, float), np.asarray(v0, float), np.asarray(dt, float)
    shape = np.broadcast_shapes(r0.shape[:-1], v0.shape[:-1], dt.shape)
    r0 = np.broadcast_to(r0, shape + (3,)).reshape(-1, 3)
    v0 = np.broadcast_to(v0, shape + (3,)).reshape(-1, 3)
    return shape, r0, v0, np.broadcast_to(dt, shape).ravel()


def _by_state(r0, v0, dt, mu):
    shape, r0, v0, dt = _rows(r0, v0, dt)
    key = np.concatenate([r0, v0], axis=1)
    uniq, inv = np.unique(key, axis=0, return_inverse=True)
    r = np.empty((dt.size, 3))
    v = np.empty((dt.size, 3))
    phi = np.empty((dt.size, 6, 6))
    for j, row in enumerate(uniq):
        sel = inv.ravel() == j
        r[sel], v[sel], phi[sel] = twobody(row[:3], row[3:], dt[sel], mu)
    return shape, r, v, phi


def reference_kepler_module():
    """A stand-in for rmm.geometry.kepler (same contract) built on the numerical integrator above."""

    def propagate(r0, v0, dt, mu=MU_EARTH):
        shape, r, v, _ = _by_state(r0, v0, dt, mu)
        return r.reshape(shape + (3,)), v.reshape(shape + (3,))

    def stm(r0, v0, dt, mu=MU_EARTH):
        shape, _, _, phi = _by_state(r0, v0, dt, mu)
        return phi.reshape(shape + (6, 6))

    mod = types.ModuleType("rmm.geometry.kepler")
    mod.propagate, mod.stm = propagate, stm
    return mod


# ------------------------------------------------------------------------------------------
# Encounters
# ------------------------------------------------------------------------------------------

def circular(radius, inc, raan=0.0, u=0.0, mu=MU_EARTH):
    """Inertial state on a circular orbit (argument of latitude u)."""
    speed = np.sqrt(mu / radius)
    p = np.array([np.cos(u), np.sin(u), 0.0])
    q = np.array([-np.sin(u), np.cos(u), 0.0])
    ci, si, co, so = np.cos(inc), np.sin(inc), np.cos(raan), np.sin(raan)
    rot = np.array([[co, -so * ci, so * si], [so, co * ci, -co * si], [0, si, ci]])
    return radius * rot @ p, speed * rot @ q


def rtn_cov(r, v, sig_pos, sig_vel, corr=None):
    """Inertial 6×6 from RTN sigmas (optionally an RTN position correlation matrix)."""
    rh = r / np.linalg.norm(r)
    nh = np.cross(r, v)
    nh /= np.linalg.norm(nh)
    th = np.cross(nh, rh)
    m = np.array([rh, th, nh])
    cp = np.diag(np.square(sig_pos))
    if corr is not None:
        s = np.asarray(sig_pos)
        cp = np.asarray(corr) * np.outer(s, s)
    cv = np.diag(np.square(sig_vel))
    c = np.zeros((6, 6))
    c[:3, :3] = m.T @ cp @ m
    c[3:, 3:] = m.T @ cv @ m
    return c


def pc2d_reference(r1, v1, cov1, r2, v2, cov2, hbr):
    """Straight-line 2-D Pc: the combined position Gaussian projected on the plane normal to the
    relative velocity, integrated over the disk with scipy dblquad (polar coordinates)."""
    from scipy.integrate import dblquad

    u = v2 - v1
    z = u / np.linalg.norm(u)
    x = np.cross(z, [1.0, 0.0, 0.0])
    if np.linalg.norm(x) < 1e-3:
        x = np.cross(z, [0.0, 1.0, 0.0])
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    p = np.array([x, y])
    d = r2 - r1
    d = d - (d @ z) * z
    m = p @ d
    c = p @ (cov1[:3, :3] + cov2[:3, :3]) @ p.T
    ci = np.linalg.inv(c)
    norm = 1.0 / (2 * np.pi * np.sqrt(np.linalg.det(c)))

    def f(rr, th):
        e = np.array([rr * np.cos(th), rr * np.sin(th)]) - m
        return rr * norm * np.exp(-0.5 * e @ ci @ e)

    val, _ = dblquad(f, 0.0, 2 * np.pi, 0.0, hbr, epsabs=1e-14, epsrel=1e-10)
    return val


def elements_state(a, e, inc, raan=0.0, argp=0.0, nu=0.0, mu=MU_EARTH):
    """Inertial state from classical elements (perifocal → inertial rotation)."""
    p = a * (1 - e * e)
    rp = p / (1 + e * np.cos(nu)) * np.array([np.cos(nu), np.sin(nu), 0.0])
    vp = np.sqrt(mu / p) * np.array([-np.sin(nu), e + np.cos(nu), 0.0])
    co, so, ci, si, cw, sw = (np.cos(raan), np.sin(raan), np.cos(inc), np.sin(inc),
                              np.cos(argp), np.sin(argp))
    rot = np.array([
        [co * cw - so * sw * ci, -co * sw - so * cw * ci, so * si],
        [so * cw + co * sw * ci, -so * sw + co * cw * ci, -co * si],
        [sw * si, cw * si, ci]])
    return rot @ rp, rot @ vp


def case(name):
    """Encounters at TCA (t = 0), states + inertial 6×6 covariances, with an MC time grid (s)
    chosen by hand from the physics (wider than the encounter; steps short enough that the chord
    between grid points is within centimetres of the curved relative path)."""
    if name == "fast_head_on":          # LEO, 14.8 km/s, compact covariances
        r1, v1 = circular(7000e3, np.radians(10))
        r2, v2 = circular(7000e3 + 30, np.radians(170))
        c1 = rtn_cov(r1, v1, [20, 200, 20], [0.2, 0.02, 0.02])
        c2 = rtn_cov(r2, v2, [30, 300, 30], [0.3, 0.03, 0.03])
        return dict(r1=r1, v1=v1, c1=c1, r2=r2, v2=v2, c2=c2, hbr=20.0,
                    grid=np.linspace(-0.4, 0.4, 9))
    if name == "fast_crossing":         # LEO, ~10 km/s, 90 deg crossing, small HBR vs sigma
        r1, v1 = circular(6900e3, np.radians(98))
        r2, v2 = circular(6900e3 - 60, np.radians(8))
        c1 = rtn_cov(r1, v1, [40, 400, 30], [0.4, 0.04, 0.03],
                     corr=[[1, 0.3, 0], [0.3, 1, 0.1], [0, 0.1, 1]])
        c2 = rtn_cov(r2, v2, [60, 900, 50], [0.9, 0.06, 0.05])
        return dict(r1=r1, v1=v1, c1=c1, r2=r2, v2=v2, c2=c2, hbr=15.0,
                    grid=np.linspace(-1.0, 1.0, 11))
    if name == "slow_shallow":          # LEO, 0.05 deg crossing angle: 6.6 m/s
        r1, v1 = circular(7000e3, np.radians(50))
        r2, v2 = circular(7000e3 + 50, np.radians(50.05))
        c1 = rtn_cov(r1, v1, [30, 500, 50], [0.5, 0.03, 0.05])
        c2 = rtn_cov(r2, v2, [30, 500, 50], [0.5, 0.03, 0.05])
        return dict(r1=r1, v1=v1, c1=c1, r2=r2, v2=v2, c2=c2, hbr=20.0,
                    grid=np.linspace(-120.0, 120.0, 13))
    if name == "formation":             # helix-like pair: 20 m radial, 0.3 m/s cross-track
        a = 7000e3
        r1, v1 = circular(a, np.radians(97))
        dinc = 0.3 / np.sqrt(MU_EARTH / a)
        r2, v2 = elements_state(a, 20.0 / a, np.radians(97) + dinc)
        c1 = rtn_cov(r1, v1, [5, 10, 5], [0.01, 0.005, 0.005])
        c2 = rtn_cov(r2, v2, [5, 10, 5], [0.01, 0.005, 0.005])
        return dict(r1=r1, v1=v1, c1=c1, r2=r2, v2=v2, c2=c2, hbr=10.0,
                    grid=np.linspace(-400.0, 400.0, 21))
    if name == "geo":                   # GEO: 50 m radial, 2 cm/s cross-track
        a = 42164e3
        r1, v1 = circular(a, np.radians(0.05))
        dinc = 0.02 / np.sqrt(MU_EARTH / a)
        r2, v2 = elements_state(a, 50.0 / a, np.radians(0.05) + dinc)
        c1 = rtn_cov(r1, v1, [100, 500, 20], [0.003, 0.002, 0.002])
        c2 = rtn_cov(r2, v2, [100, 500, 20], [0.003, 0.002, 0.002])
        return dict(r1=r1, v1=v1, c1=c1, r2=r2, v2=v2, c2=c2, hbr=20.0,
                    grid=np.linspace(-12000.0, 12000.0, 25))
    if name == "formation_slow":        # 5 cm/s: the encounter lasts the whole orbit
        a = 7000e3
        r1, v1 = circular(a, np.radians(97))
        dinc = 0.05 / np.sqrt(MU_EARTH / a)
        r2, v2 = elements_state(a, 20.0 / a, np.radians(97) + dinc)
        c1 = rtn_cov(r1, v1, [10, 20, 10], [0.01, 0.005, 0.005])
        c2 = rtn_cov(r2, v2, [10, 20, 10], [0.01, 0.005, 0.005])
        return dict(r1=r1, v1=v1, c1=c1, r2=r2, v2=v2, c2=c2, hbr=10.0,
                    grid=np.linspace(-2914.0, 2914.0, 118))
    raise KeyError(name)


CASES = ["fast_head_on", "fast_crossing", "slow_shallow", "formation", "geo"]


def _sampled_segments(c, m, rng, t):
    """m sample pairs from both 6-D Gaussians at TCA, propagated with rmm.geometry.kepler on the times t:
    the relative positions p at the start of each piecewise-linear path segment (m, k, 3) and each
    segment's closest distance to the origin (m, k)."""
    from rmm.geometry.kepler import propagate

    shape = (m, t.size)
    rel = 0.0
    for sign, r, v, cov in ((-1, c["r1"], c["v1"], c["c1"]), (1, c["r2"], c["v2"], c["c2"])):
        x = np.concatenate([r, v]) + rng.standard_normal((m, 6)) @ np.linalg.cholesky(cov).T
        rt, _ = propagate(np.broadcast_to(x[:, None, :3], shape + (3,)),
                          np.broadcast_to(x[:, None, 3:], shape + (3,)), np.broadcast_to(t, shape))
        rel = rel + sign * rt
    p, q = rel[:, :-1], np.diff(rel, axis=1)
    s = np.clip(-np.einsum("mki,mki->mk", p, q) / np.einsum("mki,mki->mk", q, q), 0.0, 1.0)
    return p, np.linalg.norm(p + s[..., None] * q, axis=-1)


def montecarlo_hits(c, n, seed, batch=50_000):
    """Plain two-body Monte Carlo: sample both 6-D Gaussians at TCA, propagate every sample with
    rmm.geometry.kepler on c["grid"], count pairs whose piecewise-linear relative path comes within HBR."""
    rng = np.random.default_rng(seed)
    t = np.asarray(c["grid"], float)
    hits = 0
    for start in range(0, n, batch):
        _, dist = _sampled_segments(c, min(batch, n - start), rng, t)
        hits += int(np.count_nonzero(dist.min(axis=1) < c["hbr"]))
    return hits


def montecarlo_entries(c, n, seed, batch=20_000, window=None):
    """Monte Carlo of the expected number of sphere entries over the grid (what Nc counts): per
    sample, the number of piecewise-linear path segments that start outside the sphere and reach
    inside it. Returns (mean entries, standard error)."""
    rng = np.random.default_rng(seed)
    t = np.asarray(c["grid"] if window is None else window, float)
    counts = []
    for start in range(0, n, batch):
        p, dist = _sampled_segments(c, min(batch, n - start), rng, t)
        reach = dist < c["hbr"]
        outside = np.linalg.norm(p, axis=-1) >= c["hbr"]
        counts.append(np.count_nonzero(reach & outside, axis=1))
    counts = np.concatenate(counts)
    return counts.mean(), counts.std(ddof=1) / np.sqrt(n)


def clopper_pearson(hits, n, level):
    from scipy.stats import beta

    a = 1 - level
    lo = 0.0 if hits == 0 else beta.ppf(a / 2, hits, n - hits + 1)
    hi = 1.0 if hits == n else beta.ppf(1 - a / 2, hits + 1, n - hits)
    return lo, hi


def fixture_case(path, hbr=None):
    """States (refined to the closest approach) and inertial 6×6 covariances of a fixture CDM,
    read through rmm.cdm and rmm.geometry.frames (not through rmm.assess)."""
    from rmm.cdm import read_cdm
    from rmm.geometry.encounter import refine_tca
    from rmm.geometry.frames import cov_rtn_to_inertial, pair_in_inertial

    cdm = read_cdm(path).cdm
    r1, v1, r2, v2 = pair_in_inertial(cdm.object1.data.state, cdm.object1.metadata.ref_frame,
                                      cdm.object2.data.state, cdm.object2.metadata.ref_frame)
    _, r1, v1, r2, v2 = refine_tca(r1, v1, r2, v2)
    r1, v1, r2, v2 = (np.asarray(x, float) for x in (r1, v1, r2, v2))
    c1 = np.asarray(cov_rtn_to_inertial(cdm.object1.data.covariance_rtn, r1, v1))
    c2 = np.asarray(cov_rtn_to_inertial(cdm.object2.data.covariance_rtn, r2, v2))
    if hbr is None:
        hbr = cdm.comment_hbr if cdm.comment_hbr is not None else 10.0
    return dict(r1=r1, v1=v1, c1=c1, r2=r2, v2=v2, c2=c2, hbr=float(hbr))
