"""The encounter (B-plane) frame at TCA: miss vector, combined 2×2 covariance, principal axes.

Inputs are inertial states (m, m/s) of object 1 (primary) and object 2 (secondary) at the same
epoch, and their inertial 3×3 position covariances (a 6×6 is accepted; its position block is used),
all broadcasting over leading batch axes. Use rmm.geometry.frames to get there from a CDM (ITRF → inertial,
RTN covariance → inertial).

Conventions (Aida §2.4, short-term encounter):
- relative vectors are object 2 minus object 1: Δr = r2 − r1, Δv = v2 − v1 (as CDM
  RELATIVE_POSITION/VELOCITY);
- ẑ = Δv/|Δv|; x̂ = the component of object 1's radial direction R̂1 perpendicular to ẑ, normalised
  (so the plane's x axis is "as radial as possible"; if R̂1 ∥ ẑ, object 1's along-track T̂1 is used
  instead); ŷ = ẑ × x̂. `basis` rows are x̂, ŷ, ẑ: p_enc = basis @ p_inertial;
- miss_xy = the first two rows of basis @ Δr: where object 2 passes, seen from object 1;
- cov_xy = P (C1 + C2) Pᵀ with P the first two rows of basis (objects uncorrelated);
- `angle` is the major axis's angle from x̂ towards ŷ, radians in (−π/2, π/2].
The states are NOT moved to the closest approach here: call refine_tca first (at the true TCA
Δr ⟂ Δv, so miss_xy carries the whole miss distance).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rmm.errors import GeometryError
from rmm.geometry.frames import real_array, rtn_basis

MIN_RELATIVE_SPEED = 1e-9  # m/s; below this there is no closest approach to speak of


def _relative_speed_checked(dv: np.ndarray) -> np.ndarray:
    speed = np.linalg.norm(dv, axis=-1)
    bad = ~(speed > MIN_RELATIVE_SPEED)
    if np.any(bad):
        n = int(np.count_nonzero(bad))
        raise GeometryError(
            f"relative velocity is zero (|v2 - v1| <= {MIN_RELATIVE_SPEED:g} m/s) in {n} case(s): "
            "no time of closest approach and no encounter plane"
        )
    return speed


def refine_tca(r1, v1, r2, v2):
    """Shift both states linearly to the closest approach: dt = −Δr·Δv/|Δv|².

    Returns (dt [s], r1', v1', r2', v2') with r' = r + v·dt and v' = v (straight-line relative
    motion, valid for the sub-second shifts of a TCA rounded to the millisecond).
    """
    r1, v1, r2, v2 = (np.asarray(x, dtype=float) for x in (r1, v1, r2, v2))
    dr, dv = r2 - r1, v2 - v1
    speed = _relative_speed_checked(dv)
    dt = -np.sum(dr * dv, axis=-1) / speed**2
    k = dt[..., None]
    return dt, r1 + v1 * k, v1.copy(), r2 + v2 * k, v2.copy()


def encounter_basis(r1, v1, r2, v2) -> np.ndarray:
    """(..., 3, 3) rows x̂, ŷ, ẑ of the encounter frame (see the module docstring); in
    np.longdouble when the inputs are."""
    r1, v1, r2, v2 = (real_array(x) for x in (r1, v1, r2, v2))
    dv = v2 - v1
    z = dv / _relative_speed_checked(dv)[..., None]
    rtn = rtn_basis(r1, v1)
    x = _perpendicular(rtn[..., 0, :], z)
    x_alt = _perpendicular(rtn[..., 1, :], z)
    nx = np.linalg.norm(x, axis=-1, keepdims=True)
    use_alt = nx < 1e-9  # radial ∥ relative velocity: fall back to along-track
    x = np.where(use_alt, x_alt, x)
    x = x / np.linalg.norm(x, axis=-1, keepdims=True)
    y = np.cross(z, x)
    x, y, z = np.broadcast_arrays(x, y, z)
    return np.stack([x, y, z], axis=-2)


def _perpendicular(a: np.ndarray, z: np.ndarray) -> np.ndarray:
    """Component of a perpendicular to the unit vector z."""
    return a - np.sum(a * z, axis=-1, keepdims=True) * z


@dataclass(frozen=True)
class Encounter:
    """The encounter geometry; every field is an array over the leading batch axes."""

    miss_xy: np.ndarray  # (..., 2) m, object 2 relative to object 1 in the encounter plane
    cov_xy: np.ndarray  # (..., 2, 2) m², combined position covariance projected on the plane
    miss_distance: np.ndarray  # (...) m, |r2 − r1| (3-D)
    relative_speed: np.ndarray  # (...) m/s, |v2 − v1|
    basis: np.ndarray  # (..., 3, 3) rows x̂, ŷ, ẑ
    sigma_major: np.ndarray  # (...) m, sqrt of the larger eigenvalue of cov_xy
    sigma_minor: np.ndarray  # (...) m, sqrt of the smaller eigenvalue (0 if it is negative)
    angle: np.ndarray  # (...) rad, major axis from x̂ towards ŷ, in (−π/2, π/2]
    mahalanobis: np.ndarray  # (...) sqrt(mᵀ C⁻¹ m) in the plane; nan if cov_xy is not PD
    relative_position_rtn: np.ndarray  # (..., 3) m, Δr in object 1's RTN (CDM RELATIVE_POSITION)
    relative_velocity_rtn: np.ndarray  # (..., 3) m/s, Δv in object 1's (non-rotating) RTN


def _position_block(cov) -> np.ndarray:
    cov = np.asarray(cov, dtype=float)
    if cov.shape[-2:] == (6, 6):
        return cov[..., :3, :3]
    if cov.shape[-2:] != (3, 3):
        raise GeometryError(f"position covariance must be 3x3 or 6x6, got {cov.shape[-2:]}")
    return cov


def principal_axes(cov_xy) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(sigma_major, sigma_minor, angle) of a (..., 2, 2) covariance, in closed form."""
    cov_xy = np.asarray(cov_xy, dtype=float)
    a, b, c = cov_xy[..., 0, 0], 0.5 * (cov_xy[..., 0, 1] + cov_xy[..., 1, 0]), cov_xy[..., 1, 1]
    mean = 0.5 * (a + c)
    half = np.hypot(0.5 * (a - c), b)
    angle = 0.5 * np.arctan2(2.0 * b, a - c)
    angle = np.where(angle <= -0.5 * np.pi, angle + np.pi, angle)
    major = np.sqrt(np.maximum(mean + half, 0.0))
    minor = np.sqrt(np.maximum(mean - half, 0.0))
    return major, minor, angle


def mahalanobis_2d(miss_xy, cov_xy) -> np.ndarray:
    """sqrt(mᵀ C⁻¹ m) with the closed-form 2×2 inverse; nan where C is not positive definite."""
    m = np.asarray(miss_xy, dtype=float)
    cov = np.asarray(cov_xy, dtype=float)
    a, b, c = cov[..., 0, 0], 0.5 * (cov[..., 0, 1] + cov[..., 1, 0]), cov[..., 1, 1]
    det = a * c - b * b
    ok = (det > 0.0) & (a > 0.0)
    safe = np.where(ok, det, 1.0)
    x, y = m[..., 0], m[..., 1]
    q = (c * x * x - 2.0 * b * x * y + a * y * y) / safe
    return np.where(ok, np.sqrt(np.maximum(q, 0.0)), np.nan)


def encounter_geometry(r1, v1, cov1_pos, r2, v2, cov2_pos) -> Encounter:
    """The Encounter of two objects (inertial states and inertial position covariances)."""
    r1, v1, r2, v2 = (np.asarray(x, dtype=float) for x in (r1, v1, r2, v2))
    dr, dv = r2 - r1, v2 - v1
    basis = encounter_basis(r1, v1, r2, v2)
    plane = basis[..., :2, :]  # (..., 2, 3)
    miss_xy = np.einsum("...ij,...j->...i", plane, dr)
    cov = _position_block(cov1_pos) + _position_block(cov2_pos)
    cov_xy = plane @ cov @ np.swapaxes(plane, -1, -2)
    cov_xy = 0.5 * (cov_xy + np.swapaxes(cov_xy, -1, -2))
    major, minor, angle = principal_axes(cov_xy)
    rtn = rtn_basis(r1, v1)
    return Encounter(
        miss_xy=miss_xy,
        cov_xy=cov_xy,
        miss_distance=np.linalg.norm(dr, axis=-1),
        relative_speed=np.linalg.norm(dv, axis=-1),
        basis=basis,
        sigma_major=major,
        sigma_minor=minor,
        angle=angle,
        mahalanobis=mahalanobis_2d(miss_xy, cov_xy),
        relative_position_rtn=np.einsum("...ij,...j->...i", rtn, dr),
        relative_velocity_rtn=np.einsum("...ij,...j->...i", rtn, dv),
    )


@dataclass(frozen=True)
class PrecisePlane:
    """The encounter plane at the refined TCA from `precise_plane`, rounded to floats at the end."""

    miss_xy: np.ndarray  # (n, 2) m, as Encounter.miss_xy
    cov_xy: np.ndarray  # (n, 2, 2) m², as Encounter.cov_xy
    miss_principal: np.ndarray  # (n, 2) m, the miss in the principal axes of cov_xy
    var_principal: np.ndarray  # (n, 2) m², the eigenvalues of cov_xy, larger first


def precise_plane(r1, v1, r2, v2, dt, cov_pos) -> PrecisePlane:
    """Encounter plane of the states r, v moved linearly by dt (refine_tca) and of the combined
    inertial position covariance cov_pos (n, 3, 3), all in extended precision (np.longdouble).

    Why: a thin covariance (sigma ratio ~800) written in rotated axes fixes its small eigenvalue
    only to ~eps·λ_max in doubles, and a far miss (Pc ~1e-90) multiplies that error by l²/2 ~ 200:
    done in doubles, Pc was good to ~6e-8 there. Here the relative vector comes from the given
    states' differences (Δr + Δv·dt, no rounding at |r| ~ 7000 km), the plane, the projection and
    the principal axes in long double; the Pc is then computed from the principal-axes form
    (miss_principal, diag(var_principal)), each number exact to an ulp. Pc, Chan, the maximum Pc
    and the HBR shapes are invariant under that rotation of the plane."""
    ld = np.longdouble
    r1, v1, r2, v2 = (np.asarray(x, dtype=ld) for x in (r1, v1, r2, v2))
    k = np.asarray(dt, dtype=ld)[..., None]
    dr = (r2 - r1) + (v2 - v1) * k
    r1t = r1 + v1 * k
    basis = encounter_basis(r1t, v1, r1t + dr, v2)
    plane = basis[..., :2, :]
    miss = np.einsum("...ij,...j->...i", plane, dr)
    cov = plane @ np.asarray(cov_pos, dtype=ld) @ np.swapaxes(plane, -1, -2)
    cov = 0.5 * (cov + np.swapaxes(cov, -1, -2))
    c11, c22, c12 = cov[..., 0, 0], cov[..., 1, 1], cov[..., 0, 1]
    hd = 0.5 * (c11 - c22)
    rad = np.sqrt(hd * hd + c12 * c12)
    lam1 = 0.5 * (c11 + c22) + rad
    with np.errstate(divide="ignore", invalid="ignore"):
        lam2 = np.where(lam1 > 0, (c11 * c22 - c12 * c12) / lam1, 0.0)
        t = np.maximum(rad + np.abs(hd), ld(1e-300))
        inv = 1.0 / np.sqrt(t * t + c12 * c12)
    ux = np.where(hd >= 0, t, c12) * inv  # unit eigenvector of lam1, cancellation-free
    uy = np.where(hd >= 0, c12, t) * inv
    m0, m1 = miss[..., 0], miss[..., 1]
    principal = np.stack([ux * m0 + uy * m1, ux * m1 - uy * m0], axis=-1)
    return PrecisePlane(miss.astype(float), cov.astype(float), principal.astype(float),
                        np.stack([lam1, lam2], axis=-1).astype(float))
