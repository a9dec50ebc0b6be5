"""Independent routes to the 2-D Pc of a CDM, for tests of rmm.assess.

Both follow CARA's order (research note §5.2): each RTN covariance belongs to the CDM's own state of
its object at the CDM's TCA, so it is rotated with that state; only then are the states moved
linearly to the refined TCA (covariances unchanged).

`reference_geometry` / `reference_pc_for_cdm`: everything in object 1's RTN frame at the CDM's TCA
(built here, not with rmm.geometry.frames): object 2's covariance is rotated from its own RTN frame into
object 1's (M1 M2ᵀ), the refined relative position and velocity are expressed in RTN1, the
encounter plane is any orthonormal pair perpendicular to Δv (the Pc does not depend on the in-plane
axes), and the Pc is `scipy.integrate.dblquad` of the bivariate Gaussian over the hard-body disk
(Aida eq. 1).

`cara_order_pc` / `cara_pc_for_cdm`: CARA's Pc2D_Foster route, from the CDM numbers directly: the
covariances to inertial (block rotation with each object's own R̂, T̂, N̂), summed, the linear TCA
correction dT = −(r·v)/|v|², CARA's conjunction plane (x̂ along the corrected miss vector r,
ŷ = v/|v|, ẑ = x̂ × ŷ, Cp the x–z block), eigenvalues clipped at (1e-4 HBR)², and the Pc as a 1-D
adaptive `scipy.integrate.quad` over the disk centred at (|r|, 0) with the exact inner integral
across each chord (normal CDFs). `old_order_pc_for_cdm` is the same with the former order (states
moved first, covariances rotated with the moved states): tests show the difference it makes.
"""

from __future__ import annotations

from decimal import Decimal, localcontext
from types import SimpleNamespace

import numpy as np

OMEGA = 7.2921158553e-5  # rad/s, typed here on purpose (not imported from rmm)


def rtn(r, v):
    r_hat = r / np.linalg.norm(r)
    h = np.cross(r, v)
    n_hat = h / np.linalg.norm(h)
    return np.array([r_hat, np.cross(n_hat, r_hat), n_hat])


def inertial(state, frame):
    r, v = np.array(state[:3], float), np.array(state[3:], float)
    if frame.upper().startswith("ITRF"):
        v = v + np.array([-OMEGA * r[1], OMEGA * r[0], 0.0])
    return r, v


def reference_geometry(state1, frame1, cov1, state2, frame2, cov2):
    """(miss vector in the plane, 2×2 covariance, |Δr| at closest approach, |Δv|)."""
    r1, v1 = inertial(state1, frame1)
    r2, v2 = inertial(state2, frame2)
    m1, m2 = rtn(r1, v1), rtn(r2, v2)  # the CDM's RTN frames: of its own states, at its TCA
    dr, dv = r2 - r1, v2 - v1
    dt = -dr @ dv / (dv @ dv)  # closest approach of the straight-line relative motion
    r1, r2 = r1 + v1 * dt, r2 + v2 * dt
    d_r = m1 @ (r2 - r1)
    d_v = m1 @ (v2 - v1)
    c1 = np.zeros((3, 3)) if cov1 is None else np.asarray(cov1, float)[:3, :3]
    c2 = np.zeros((3, 3)) if cov2 is None else np.asarray(cov2, float)[:3, :3]
    rot = m1 @ m2.T  # object 2's RTN -> object 1's RTN
    c = c1 + rot @ c2 @ rot.T
    z = d_v / np.linalg.norm(d_v)
    _, _, vt = np.linalg.svd(z[None, :])
    plane = vt[1:]  # two unit vectors perpendicular to z
    return plane @ d_r, plane @ c @ plane.T, float(np.linalg.norm(r2 - r1)), float(
        np.linalg.norm(dv))


def dblquad_pc(miss, cov, hbr):
    """Aida eq. 1 by scipy.integrate.dblquad over the disk of radius hbr centred on the origin."""
    from scipy.integrate import dblquad

    cov = np.asarray(cov, float)
    w, vec = np.linalg.eigh(cov)  # by eigenvalues: a clipped, very thin covariance is not singular
    inv = (vec / w) @ vec.T
    norm = 1.0 / (2 * np.pi * np.sqrt(np.prod(w)))
    mx, my = miss

    def f(y, x):
        d = np.array([x - mx, y - my])
        return norm * np.exp(-0.5 * d @ inv @ d)

    # integrate over the disk centred on the primary; the miss is where the Gaussian is centred
    val, _ = dblquad(f, -hbr, hbr, lambda x: -np.sqrt(max(hbr**2 - x**2, 0.0)),
                     lambda x: np.sqrt(max(hbr**2 - x**2, 0.0)), epsabs=0.0, epsrel=1e-10)
    return val


def clip_cov2(cov, hbr):
    """Eigenvalue clipping at (1e-4·HBR)² (the contract of rmm.risk.maxpc.repair_cov2)."""
    w, v = np.linalg.eigh(np.asarray(cov, float))
    floor = (1e-4 * hbr) ** 2
    if w[0] >= floor:
        return np.asarray(cov, float)
    w = np.maximum(w, floor)
    return (v * w) @ v.T


def reference_pc_for_cdm(cdm, hbr):
    o1, o2 = cdm.object1, cdm.object2
    cov1 = _cov_or_none(o1.data.covariance_rtn)
    cov2 = _cov_or_none(o2.data.covariance_rtn)
    miss, cov, dist, speed = reference_geometry(
        o1.data.state, str(o1.metadata.ref_frame), cov1,
        o2.data.state, str(o2.metadata.ref_frame), cov2)
    cov = clip_cov2(cov, hbr)
    return dblquad_pc(miss, cov, hbr), miss, cov, dist, speed


# -- CARA's order in 40-digit decimal arithmetic (the CDM's floats taken as exact) -------------
#
# A thin covariance (sigma ratio ~800) written in rotated axes fixes its small eigenvalue only to
# ~eps·λ_max in double precision, and a deep-tail Pc (1e-90) amplifies that by l²/2 ~ 200: a
# double-precision route is only good to ~1e-7 there. The geometry is therefore done here in
# Python's decimal module (standard library, independent of numpy and of rmm), down to the
# principal axes of the conjunction-plane covariance; only the final 1-D integral is in doubles,
# from numbers that are each exact to an ulp.

_DIGITS = 40


def _dvec(x):
    return [Decimal(float(c)) for c in x]


def _ddot(a, b):
    return sum((p * q for p, q in zip(a, b, strict=True)), Decimal(0))


def _dcross(a, b):
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


def _dunit(a):
    n = _ddot(a, a).sqrt()
    return [c / n for c in a]


def _dinertial(state, frame):
    r, v = _dvec(state[:3]), _dvec(state[3:])
    if frame.upper().startswith("ITRF"):
        w = Decimal(OMEGA)
        v = [v[0] - w * r[1], v[1] + w * r[0], v[2]]
    return r, v


def _dcov_inertial(cov_rtn, r, v):
    """Mᵀ C M of the 3×3 RTN position block, M rows R̂, T̂, N̂ of the object's own r, v."""
    if cov_rtn is None:
        return [[Decimal(0)] * 3 for _ in range(3)]
    c = [[Decimal(float(cov_rtn[i][j])) for j in range(3)] for i in range(3)]
    rh = _dunit(r)
    nh = _dunit(_dcross(r, v))
    m = [rh, _dcross(nh, rh), nh]
    return [[sum((m[k][i] * c[k][q] * m[q][j] for k in range(3) for q in range(3)), Decimal(0))
             for j in range(3)] for i in range(3)]


def cara_principal(state1, frame1, cov1, state2, frame2, cov2, hbr):
    """CARA's order, in decimal: (miss (mx, my) in the principal axes of the conjunction-plane
    covariance, its eigenvalues (λ1, λ2) clipped at (1e-4 HBR)², |r| and |v| at the corrected TCA),
    all rounded to floats at the end."""
    with localcontext() as ctx:
        ctx.prec = _DIGITS
        r1, v1 = _dinertial(state1, frame1)
        r2, v2 = _dinertial(state2, frame2)
        c1, c2 = _dcov_inertial(cov1, r1, v1), _dcov_inertial(cov2, r2, v2)
        a = [[c1[i][j] + c2[i][j] for j in range(3)] for i in range(3)]
        r = [q - p for p, q in zip(r1, r2, strict=True)]
        v = [q - p for p, q in zip(v1, v2, strict=True)]
        dt = -_ddot(r, v) / _ddot(v, v)  # CARA's linear TCA correction, r_i += v_i dT
        r = [(q + vq * dt) - (p + vp * dt) for p, q, vp, vq in zip(r1, r2, v1, v2, strict=True)]
        x, y = _dunit(r), _dunit(v)  # CARA's conjunction plane: x̂ along r, ŷ = v/|v|, ẑ = x̂ × ŷ
        z = _dunit(_dcross(x, y))

        def form(p, q):
            return sum((p[i] * a[i][j] * q[j] for i in range(3) for j in range(3)), Decimal(0))

        cxx, cxz, czz = form(x, x), form(x, z), form(z, z)
        mean = (cxx + czz) / 2
        half = (((cxx - czz) / 2) ** 2 + cxz * cxz).sqrt()
        lam1 = mean + half
        lam2 = (cxx * czz - cxz * cxz) / lam1 if lam1 > 0 else Decimal(0)
        floor = (Decimal("1e-4") * Decimal(float(hbr))) ** 2  # Pc2D_Foster's clipping
        # unit eigenvector of lam1, the cancellation-free one of (λ1 - czz, cxz), (cxz, λ1 - cxx)
        e1 = (lam1 - czz, cxz) if cxx >= czz else (cxz, lam1 - cxx)
        n = (e1[0] ** 2 + e1[1] ** 2).sqrt()
        ux, uz = (e1[0] / n, e1[1] / n) if n > 0 else (Decimal(1), Decimal(0))
        miss = _ddot(r, r).sqrt()  # the miss is (|r|, 0) in CARA's plane
        out = (float(miss * ux), float(-miss * uz), float(max(lam1, floor)),
               float(max(lam2, floor)), float(miss), float(_ddot(v, v).sqrt()))
    return out


def quad_pc(miss, cp, hbr):
    """∫∫ over the disk of radius hbr centred on the origin of N(miss, cp), as CARA writes it: the
    Gaussian over the disk centred at the miss point. Outer variable u along the first axis,
    u = mx + R sin θ (no square-root end points); inner: the exact conditional probability of the
    chord along the second axis, from normal CDFs taken on the side that does not cancel, in log
    space (Pc down to ~1e-300). `scipy.integrate.quad`, relative tolerance 1e-13."""
    from scipy.integrate import quad
    from scipy.special import log_ndtr

    cp = 0.5 * (np.asarray(cp, float) + np.asarray(cp, float).T)
    sxx, sxz, szz = cp[0, 0], cp[0, 1], cp[1, 1]
    mx, mz = float(miss[0]), float(miss[1])
    sc = np.sqrt(szz - sxz * sxz / sxx)  # conditional sigma of the second axis
    log_norm = -0.5 * np.log(2 * np.pi * sxx)

    def log_chord(lo, hi):  # log P(lo < Z < hi), Z ~ N(0, 1), lo < hi
        if lo > 0:
            lo, hi = -hi, -lo
        a, b = log_ndtr(lo), log_ndtr(hi)
        return b + np.log(-np.expm1(a - b))

    def f(theta):
        half = hbr * np.cos(theta)
        if half <= 0:
            return 0.0
        u = hbr * np.sin(theta) - mx  # disk point minus the mean, first axis
        mu = sxz / sxx * u  # conditional mean of the second axis (of disk point minus mean)
        lo, hi = (-half - mz - mu) / sc, (half - mz - mu) / sc
        return np.exp(log_norm - 0.5 * u * u / sxx + log_chord(lo, hi)) * half

    val, _ = quad(f, -np.pi / 2, np.pi / 2, epsabs=0.0, epsrel=1e-13, limit=2000)
    return val


def cara_order_pc(state1, frame1, cov1, state2, frame2, cov2, hbr):
    """Foster Pc in CARA's order (module docstring): Pc of the principal-axes form."""
    mx, my, lam1, lam2, _, _ = cara_principal(state1, frame1, cov1, state2, frame2, cov2, hbr)
    return quad_pc((mx, my), np.diag([lam1, lam2]), hbr)


def old_order_pc(state1, frame1, cov1, state2, frame2, cov2, hbr):
    """The former order (what rmm did before issue 14): the states moved to the refined TCA
    first, then the covariances rotated with the moved states; otherwise as `cara_order_pc`."""
    r1, v1 = inertial(state1, frame1)
    r2, v2 = inertial(state2, frame2)
    dr, dv = r2 - r1, v2 - v1
    dt = -(dr @ dv) / (dv @ dv)
    s1 = np.r_[r1 + v1 * dt, v1]
    s2 = np.r_[r2 + v2 * dt, v2]
    return cara_order_pc(s1, "EME2000", cov1, s2, "EME2000", cov2, hbr)


def _cdm_inputs(cdm):
    o1, o2 = cdm.object1, cdm.object2
    return (o1.data.state, str(o1.metadata.ref_frame), _cov_or_none(o1.data.covariance_rtn),
            o2.data.state, str(o2.metadata.ref_frame), _cov_or_none(o2.data.covariance_rtn))


def cara_pc_for_cdm(cdm, hbr):
    """`cara_order_pc` of a parsed CDM (its states, frames and RTN covariances as read)."""
    return cara_order_pc(*_cdm_inputs(cdm), hbr)


def old_order_pc_for_cdm(cdm, hbr):
    return old_order_pc(*_cdm_inputs(cdm), hbr)


def _cov_or_none(c):
    if c is None:
        return None
    c = np.asarray(c, float)
    return None if not np.any(c[:3, :3]) else c


# ----------------------------------------------------------------------------- synthetic CDMs


def rtn_cov(sr, st, sn, corr_rt=0.0, vel=1e-4):
    c = np.diag([sr**2, st**2, sn**2, vel, vel, vel]).astype(float)
    c[0, 1] = c[1, 0] = corr_rt * sr * st
    return c


def fake_cdm(state1, state2, cov1, cov2, *, frame="EME2000", hbr1=None, hbr2=None,
             comment_hbr=None, method1="CALCULATED", method2="CALCULATED", pc=None,
             message_id="SYNTH-1"):
    """A stand-in with the attributes of rmm.cdm's Cdm that rmm.assess reads (contract names)."""
    from datetime import UTC, datetime

    def obj(label, state, cov, hbr, method):
        return SimpleNamespace(
            metadata=SimpleNamespace(object_designator=label[-1] * 5, object_name=f"SAT-{label}",
                                     international_designator=None, object_type="PAYLOAD",
                                     ref_frame=frame, covariance_method=method,
                                     maneuverable="YES"),
            data=SimpleNamespace(state=np.asarray(state, float),
                                 covariance_rtn=None if cov is None else np.asarray(cov, float),
                                 hbr=hbr, comment_hbr=None))

    tca = datetime(2026, 12, 15, 3, 0, 0, tzinfo=UTC)
    return SimpleNamespace(
        header=SimpleNamespace(version="1.0", creation_date=tca, originator="TEST",
                               message_id=message_id, comment=[]),
        relative=SimpleNamespace(tca=tca, miss_distance=None, relative_speed=None,
                                 collision_probability=pc, collision_probability_method=None,
                                 conjunction_id=None, comment=[]),
        object1=obj("OBJECT1", state1, cov1, hbr1, method1),
        object2=obj("OBJECT2", state2, cov2, hbr2, method2),
        comment_hbr=comment_hbr)


def crossing_states(miss_r=30.0, miss_n=60.0, angle_deg=150.0, alt=7.0e6, dt_off=0.0):
    """Two circular-speed LEO states crossing near TCA, separated by (miss_r, ·, miss_n) in RTN1."""
    mu = 3.986004418e14
    speed = np.sqrt(mu / alt)
    r1 = np.array([alt, 0.0, 0.0])
    v1 = np.array([0.0, speed, 0.0])
    a = np.radians(angle_deg)
    v2 = speed * np.array([0.0, np.cos(a), np.sin(a)])
    r2 = r1 + np.array([miss_r, 0.0, miss_n]) - (v2 - v1) * dt_off
    return np.r_[r1, v1], np.r_[r2, v2]
