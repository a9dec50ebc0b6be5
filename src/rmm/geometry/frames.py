"""Reference frames at TCA: the RTN frame of an object, covariance rotations, ITRF → inertial.

Frames and units
- All vectors are SI (m, m/s) and arrays broadcast over any leading batch axes: `r` and `v` are
  (..., 3), covariances (..., 6, 6) (or (..., 3, 3) for position only), bases (..., 3, 3).
- RTN (a.k.a. RSW / RIC): R̂ = r/|r|, N̂ = (r × v)/|r × v|, T̂ = N̂ × R̂. `rtn_basis` returns the
  matrix M whose ROWS are R̂, T̂, N̂ in the inertial frame, so x_rtn = M @ x_inertial.
- The 6×6 covariance is rotated with the block-diagonal matrix diag(M, M), as NASA CARA and Orekit
  do for CDM covariances. This neglects the term of the RTN frame's rotation rate (ω_rtn × δr) in
  the velocity rows; it is the convention CDM senders use, so it is the right one to read them with.
- ITRF: a CDM's ITRF state is converted to a pseudo-inertial frame that coincides with ITRF at TCA
  (same axes, not rotating): r_in = r, v_in = v + ω⊕ × r, ω⊕ = OMEGA_EARTH about z. Precession,
  nutation and polar motion rates are neglected (< 1e-9 rad/s); everything the risk layer
  computes (relative geometry, RTN quantities, Pc) is invariant under the constant rotation that
  separates this frame from GCRF.
"""

from __future__ import annotations

import numpy as np

from rmm.constants import OMEGA_EARTH
from rmm.errors import GeometryError

INERTIAL_FRAMES = ("EME2000", "GCRF", "ICRF")
# every ITRF realisation is Earth-fixed; at this level they are one frame
ITRF_FRAMES = ("ITRF", "ITRF93", "ITRF-93", "ITRF97", "ITRF-97", "ITRF2000", "ITRF2005",
               "ITRF2008", "ITRF2014", "ITRF2020")


def real_array(x) -> np.ndarray:
    """x as a float array, keeping np.longdouble when given (the 2-D path of rmm.assess rotates
    thin covariances in extended precision)."""
    x = np.asarray(x)
    return x if x.dtype == np.longdouble else x.astype(float, copy=False)


def _unit(x: np.ndarray, what: str) -> np.ndarray:
    norm = np.linalg.norm(x, axis=-1, keepdims=True)
    if np.any(~(norm > 0.0)):
        raise GeometryError(f"cannot build a unit vector: {what} is zero or not finite")
    return x / norm


def rtn_basis(r, v) -> np.ndarray:
    """(..., 3, 3) matrix whose rows are R̂, T̂, N̂ in the inertial frame (x_rtn = M @ x_in);
    in np.longdouble when r and v are."""
    r = real_array(r)
    v = real_array(v)
    r_hat = _unit(r, "position")
    n_hat = _unit(np.cross(r, v), "angular momentum r × v (radial or zero velocity)")
    t_hat = np.cross(n_hat, r_hat)
    return np.stack(np.broadcast_arrays(r_hat, t_hat, n_hat), axis=-2)


def _block_rotation(cov: np.ndarray, m: np.ndarray) -> np.ndarray:
    """diag(M, M) for a 6×6 covariance, M for a 3×3 one."""
    size = cov.shape[-1]
    if cov.shape[-2:] not in ((3, 3), (6, 6)):
        raise GeometryError(f"covariance must be 3x3 or 6x6, got shape {cov.shape[-2:]}")
    if size == 3:
        return m
    shape = m.shape[:-2] + (6, 6)
    big = np.zeros(shape, dtype=m.dtype)
    big[..., :3, :3] = m
    big[..., 3:, 3:] = m
    return big


def cov_rtn_to_inertial(cov_rtn, r, v) -> np.ndarray:
    """Covariance given in the object's RTN frame, expressed in the inertial frame of r, v.

    C_in = Bᵀ C_rtn B with B = diag(M, M), M = rtn_basis(r, v) (block-diagonal rotation; the
    RTN rotation-rate term is neglected, as CARA and Orekit do). In np.longdouble when the
    inputs are.
    """
    cov = real_array(cov_rtn)
    b = _block_rotation(cov, rtn_basis(r, v))
    return np.swapaxes(b, -1, -2) @ cov @ b


def cov_inertial_to_rtn(cov, r, v) -> np.ndarray:
    """Inverse of cov_rtn_to_inertial: C_rtn = B C_in Bᵀ."""
    cov = np.asarray(cov, dtype=float)
    b = _block_rotation(cov, rtn_basis(r, v))
    return b @ cov @ np.swapaxes(b, -1, -2)


def _omega_cross(r: np.ndarray) -> np.ndarray:
    """ω⊕ × r for ω⊕ = (0, 0, OMEGA_EARTH)."""
    wx = -OMEGA_EARTH * r[..., 1]
    wy = OMEGA_EARTH * r[..., 0]
    return np.stack([wx, wy, np.zeros_like(wx)], axis=-1)


def itrf_to_inertial(r, v) -> tuple[np.ndarray, np.ndarray]:
    """ITRF state → pseudo-inertial frame aligned with ITRF at TCA: (r, v + ω⊕ × r)."""
    r = np.asarray(r, dtype=float)
    v = np.asarray(v, dtype=float)
    return r.copy(), v + _omega_cross(r)


def inertial_to_itrf(r, v) -> tuple[np.ndarray, np.ndarray]:
    """Pseudo-inertial state (frame aligned with ITRF at TCA) → ITRF: (r, v − ω⊕ × r)."""
    r = np.asarray(r, dtype=float)
    v = np.asarray(v, dtype=float)
    return r.copy(), v - _omega_cross(r)


def normalise_frame(ref_frame: str) -> str:
    """Upper-case, stripped frame name; GeometryError if rmm cannot use it."""
    name = str(ref_frame).strip().upper()
    if name not in INERTIAL_FRAMES + ITRF_FRAMES:
        known = ", ".join(INERTIAL_FRAMES + ITRF_FRAMES)
        raise GeometryError(f"unsupported REF_FRAME {ref_frame!r} (supported: {known})")
    return name


def state_in_inertial(state6, ref_frame: str) -> tuple[np.ndarray, np.ndarray]:
    """(r, v) inertial [m, m/s] from a (..., 6) state [m, m/s] given in `ref_frame`.

    EME2000/GCRF/ICRF are returned as given (they differ by a constant frame bias of ~23 mas,
    irrelevant to relative geometry when both objects use the same frame, ~0.8 m in LEO when they
    are mixed); ITRF variants are converted with itrf_to_inertial. TEME/TOD/MOD and anything else
    are a GeometryError.
    """
    state = np.asarray(state6, dtype=float)
    if state.shape[-1] != 6:
        raise GeometryError(f"state vector must have 6 components, got shape {state.shape}")
    r, v = state[..., :3].copy(), state[..., 3:].copy()
    if normalise_frame(ref_frame) in ITRF_FRAMES:
        return itrf_to_inertial(r, v)
    return r, v


def pair_in_inertial(state1, frame1: str, state2, frame2: str):
    """(r1, v1, r2, v2) in one inertial frame, for the two objects of a CDM.

    Both objects must be in inertial frames, or both in ITRF: an ITRF state and an EME2000 state
    differ by the Earth's rotation angle at TCA, which needs Earth-orientation data rmm does not
    carry, so that mix is a GeometryError.
    """
    f1, f2 = normalise_frame(frame1), normalise_frame(frame2)
    if (f1 in ITRF_FRAMES) != (f2 in ITRF_FRAMES):
        raise GeometryError(
            f"objects are in different kinds of frame ({f1} and {f2}): one rotating, one inertial; "
            "rmm cannot relate them without Earth-orientation data"
        )
    r1, v1 = state_in_inertial(state1, f1)
    r2, v2 = state_in_inertial(state2, f2)
    return r1, v1, r2, v2
