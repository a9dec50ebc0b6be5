"""An independent route to the 2-D Pc of a CDM, for tests of rmm.assess.

Everything is done in object 1's RTN frame (built here, not with rmm.frames): object 2's covariance
is rotated from its own RTN frame into object 1's (M1 M2ᵀ), the relative position and velocity are
expressed in RTN1, the encounter plane is any orthonormal pair perpendicular to Δv (the Pc does not
depend on the in-plane axes), and the Pc is `scipy.integrate.dblquad` of the bivariate Gaussian
over the hard-body disk (Aida eq. 1).
"""

from __future__ import annotations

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
    dr, dv = r2 - r1, v2 - v1
    dt = -dr @ dv / (dv @ dv)  # closest approach of the straight-line relative motion
    r1, r2 = r1 + v1 * dt, r2 + v2 * dt
    m1, m2 = rtn(r1, v1), rtn(r2, v2)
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
