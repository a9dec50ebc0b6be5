"""The GSOC in-track maneuver sweep (Aida §3.2–3.4), vectorised over Δv × maneuver epoch.

For each epoch t = TCA − Δt: the primary is propagated back from TCA to t (one batch for all
epochs), the Δv is added along the chosen direction, the m×n post-burn states are propagated
forward to the original TCA (one batch, rmm.geometry.kepler.propagate started from the anomaly change of the
unperturbed arc, so the Laguerre iteration has converged after its two fixed steps), the new
closest approach with the unchanged secondary is found by linear relative motion
(dt = −Δr·Δv/|Δv|², McKinley eq. 11), refined by one Kepler step of both objects by dt and a last
linear correction for the remaining milliseconds (agrees with three Kepler steps to ~1e-9 m), and
Pc is computed with the static combined covariance (Aida §3.2: "the covariance near the TCA is
assumed static") projected on the new encounter plane (Aida eq. 1, rmm.risk.pc2d.foster; points
whose rigorous upper bound is below `pc_floor` are certified and not integrated, see static_pc).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from rmm.constants import MU_EARTH
from rmm.errors import GeometryError
from rmm.geometry.encounter import encounter_basis
from rmm.geometry.frames import rtn_basis
from rmm.geometry.kepler import delta_sma, orbit_terms, propagate
from rmm.risk.pc2d import foster

DIRECTIONS = ("intrack", "radial", "crosstrack")


def _dot(a, b):
    return np.einsum("...i,...i->...", a, b)


@dataclass(frozen=True)
class Conjunction:
    """Inertial states at TCA [m, m/s], combined position covariance (3,3) [m²], HBR [m]."""

    r1: np.ndarray
    v1: np.ndarray
    r2: np.ndarray
    v2: np.ndarray
    cov_pos: np.ndarray
    hbr: float
    mu: float = MU_EARTH

    @classmethod
    def make(cls, r1, v1, r2, v2, cov_pos, hbr, mu=MU_EARTH):
        arrs = [np.asarray(x, float) for x in (r1, v1, r2, v2)]
        if any(a.shape != (3,) for a in arrs):
            raise GeometryError("states must be 3-vectors (one conjunction)")
        cov = np.asarray(cov_pos, float)
        if cov.shape != (3, 3) or not np.all(np.isfinite(cov)):
            raise GeometryError("combined position covariance must be a finite 3x3 matrix")
        if not np.isfinite(hbr) or hbr <= 0:
            raise GeometryError(f"hard-body radius must be > 0, got {hbr}")
        if np.linalg.norm(arrs[3] - arrs[1]) == 0.0:
            raise GeometryError("zero relative velocity at TCA: no encounter plane")
        return cls(*arrs, cov_pos=0.5 * (cov + cov.T), hbr=float(hbr), mu=mu)


@dataclass(frozen=True)
class Burns:
    """The primary at each maneuver epoch (m,) and the warm-start anomaly to TCA."""

    offsets: np.ndarray  # (m,) s before TCA
    r: np.ndarray  # (m,3)
    v: np.ndarray  # (m,3)
    rtn: np.ndarray  # (m,3,3) rows R̂, T̂, N̂ at the burn
    esin_tca: float  # e·sin E of the primary at TCA (for the warm start)


def burn_states(c: Conjunction, offsets) -> Burns:
    """Propagate the primary back from TCA to every epoch TCA − Δt in one batch (Aida §3.2)."""
    offsets = np.asarray(offsets, float)
    if offsets.ndim != 1 or np.any(offsets < 0) or not np.all(np.isfinite(offsets)):
        raise GeometryError("epoch offsets must be finite seconds before TCA (>= 0)")
    r, v = propagate(np.broadcast_to(c.r1, (offsets.size, 3)),
                     np.broadcast_to(c.v1, (offsets.size, 3)), -offsets, c.mu)
    esin_tca = float(orbit_terms(c.r1, c.v1, c.mu)[3])
    return Burns(offsets, np.asarray(r), np.asarray(v), rtn_basis(r, v), esin_tca)


def direction_vectors(b: Burns, direction: str) -> np.ndarray:
    """(m,3) unit vectors of the burn: in-track = along the velocity (GSOC convention, Aida §3.2);
    radial and cross-track from the RTN basis at the burn."""
    if direction == "intrack":
        return b.v / np.linalg.norm(b.v, axis=-1, keepdims=True)
    if direction == "radial":
        return b.rtn[:, 0, :]
    if direction == "crosstrack":
        return b.rtn[:, 2, :]
    raise GeometryError(f"direction must be one of {', '.join(DIRECTIONS)}, got {direction!r}")


def forward_to_tca(c: Conjunction, b: Burns, dv_vec: np.ndarray):
    """Post-burn primary (m,k,3) propagated forward to the original TCA.

    The Newton start is the exact anomaly change of the post-burn orbit if it ended where the
    unperturbed one does: ΔE = n'Δt + e sinE_TCA − e' sinE'_0 (Kepler's equation, differenced).
    """
    rb = b.r[:, None, :]
    vn = b.v[:, None, :] + dv_vec
    _, inv_a, n, esin0, _ = orbit_terms(rb, vn, c.mu)
    dt = np.broadcast_to(b.offsets[:, None], n.shape)
    chi0 = (n * dt + b.esin_tca - esin0) / np.sqrt(inv_a)  # χ = √a·ΔE
    return propagate(np.broadcast_to(rb, vn.shape), vn, dt, c.mu, chi0=chi0)


def closest_approach(r1, v1, r2, v2, steps: int = 1, mu: float = MU_EARTH):
    """New TCA: linear shift dt = −Δr·Δv/|Δv|² (McKinley eq. 11), then both objects are moved by dt
    with Kepler; repeated `steps` times.  Returns (total shift, r1, v1, r2, v2) after the Kepler
    steps and the residual linear shift (McKinley eq. 11 evaluated once more at the new states),
    which callers apply by linear relative motion (McKinley eqs. 10, 12).

    r2, v2 may be one state (3,): the secondary's orbit terms are then computed once.
    """
    total = np.zeros(np.broadcast_shapes(r1.shape, np.shape(r2))[:-1])
    for _ in range(steps):
        dt = _linear_shift(r1, v1, r2, v2)
        r1, v1 = propagate(r1, v1, dt, mu)
        r2, v2 = propagate(r2, v2, dt, mu)
        total = total + dt
    return total, r1, v1, r2, v2, _linear_shift(r1, v1, r2, v2)


def _linear_shift(r1, v1, r2, v2):
    dr = r2 - r1
    dvel = v2 - v1
    vv = _dot(dvel, dvel)
    if np.any(vv == 0.0):
        raise GeometryError("zero relative velocity: no closest approach")
    return -_dot(dr, dvel) / vv


def plane_axes(r1, v1, r2, v2):
    """x̂, ŷ (…,3) of the encounter plane, the convention of rmm.geometry.encounter.encounter_basis
    (ẑ ∥ v2 − v1, x̂ = object 1's R̂ made ⟂ ẑ, ŷ = ẑ × x̂; test_maneuver checks they are equal).

    Inlined for the sweep's hot path (the general one costs 1/4 of a 3e5-case sweep); the
    degenerate R̂ ∥ ẑ case is handed to rmm.geometry.encounter.encounter_basis.
    """
    dvel = v2 - v1
    z = dvel / np.sqrt(_dot(dvel, dvel))[..., None]
    rh = r1 / np.sqrt(_dot(r1, r1))[..., None]
    x = rh - _dot(rh, z)[..., None] * z
    nx = np.sqrt(_dot(x, x))
    if np.any(nx < 1e-9):  # pragma: no cover - radial relative velocity
        basis = encounter_basis(r1, v1, r2, v2)
        return basis[..., 0, :], basis[..., 1, :]
    x = x / nx[..., None]
    return x, np.cross(z, x)


def project(basis, rho, cov):
    """Miss (…,2) and covariance (…,2,2) in the plane of the axes basis = (x̂, ŷ)."""
    x, y = basis
    miss = np.stack([_dot(x, rho), _dot(y, rho)], axis=-1)
    cx, cy = x @ cov, y @ cov  # cov symmetric
    cxx, cxy, cyy = _dot(cx, x), _dot(cx, y), _dot(cy, y)
    cov_xy = np.stack([np.stack([cxx, cxy], -1), np.stack([cxy, cyy], -1)], -2)
    return miss, cov_xy


@dataclass
class Outcome:
    """Everything computed for a batch of (epoch, Δv-vector) cases, arrays of shape (m,k)."""

    pc: np.ndarray
    miss_distance: np.ndarray
    miss_xy: np.ndarray  # (m,k,2) in the case's own encounter plane
    miss_rtn: np.ndarray  # (m,k,3) secondary − primary at the new TCA, primary RTN at orig. TCA
    tca_shift: np.ndarray
    delta_sma: np.ndarray
    bplane_error: np.ndarray  # |own-plane coords − original-plane coords| [m] (Aida §3.4)
    mahalanobis: np.ndarray
    pc_below_floor: np.ndarray  # bool: Pc < pc_floor certified by pc_upper_bound, reported as 0


def pc_upper_bound(cov_xy, hbr, maha):
    """A rigorous upper bound on Aida eq. 1: disc area × the largest density on the disc,

        Pc ≤ πR²/(2π√det C) · exp(−½·max(d − R/σ_min, 0)²),

    since on the disc the whitened distance from the mean is at least d − R/σ_min (d: Mahalanobis
    distance of the miss, σ_min: the minor principal sigma).  nan where C is not positive definite."""
    a, b, c = cov_xy[..., 0, 0], cov_xy[..., 0, 1], cov_xy[..., 1, 1]
    det = a * c - b * b
    smin2 = 0.5 * (a + c) - np.hypot(0.5 * (a - c), b)
    with np.errstate(divide="ignore", invalid="ignore"):
        gap = np.maximum(maha - hbr / np.sqrt(smin2), 0.0)
        out = hbr * hbr / (2.0 * np.sqrt(det)) * np.exp(-0.5 * gap * gap)
    return np.where((det > 0) & (smin2 > 0), out, np.nan)


def static_pc(miss_xy, cov_xy, hbr: float, maha, pc_floor: float = 0.0):
    """Pc (Aida eq. 1, rmm.risk.pc2d.foster) of every case, and where it was below the floor.

    Exact where it matters: with pc_floor > 0, cases whose upper bound (pc_upper_bound) is below
    pc_floor are not integrated — their Pc is certified < pc_floor and reported as 0 (foster's
    cost is in these far-tail cases, ~10× the rest).  pc_floor = 0 integrates every case."""
    shape = np.shape(maha)
    if pc_floor <= 0.0:
        return np.asarray(foster(miss_xy, cov_xy, np.full(shape, hbr))), np.zeros(shape, bool)
    below = pc_upper_bound(cov_xy, hbr, maha) < pc_floor  # nan (bad covariance) -> integrate
    pc = np.zeros(shape)
    need = ~below
    if np.any(need):
        pc[need] = foster(miss_xy[need], cov_xy[need], np.full(int(need.sum()), hbr))
    return pc, below


def evaluate(c: Conjunction, b: Burns, dv_vec, *, steps: int = 1, with_pc: bool = True,
             pc_floor: float = 0.0) -> Outcome:
    """Outcome of burns dv_vec (m,k,3) [m/s, inertial] at the epochs of `b`."""
    dv_vec = np.asarray(dv_vec, float)
    r1, v1 = forward_to_tca(c, b, dv_vec)
    shift, r1, v1, r2, v2, resid = closest_approach(r1, v1, c.r2, c.v2, steps=steps, mu=c.mu)
    rho = r2 - r1 + resid[..., None] * (v2 - v1)  # McKinley eq. 12 for the last few ms
    shift = shift + resid
    miss_xy, cov_xy = project(plane_axes(r1, v1, r2, v2), rho, c.cov_pos)
    basis0 = encounter_basis(c.r1, c.v1, c.r2, c.v2)
    miss0_xy, _ = project((basis0[0], basis0[1]), rho, c.cov_pos)
    rtn0 = rtn_basis(c.r1, c.v1)
    det = cov_xy[..., 0, 0] * cov_xy[..., 1, 1] - cov_xy[..., 0, 1] ** 2
    maha2 = (cov_xy[..., 1, 1] * miss_xy[..., 0] ** 2 - 2 * cov_xy[..., 0, 1] * miss_xy[..., 0]
             * miss_xy[..., 1] + cov_xy[..., 0, 0] * miss_xy[..., 1] ** 2) / det
    maha = np.sqrt(np.maximum(maha2, 0.0))
    if with_pc:
        pc, below = static_pc(miss_xy, cov_xy, c.hbr, maha, pc_floor)
    else:
        pc, below = np.full(shift.shape, np.nan), np.zeros(shift.shape, bool)
    return Outcome(
        pc=np.asarray(pc),
        miss_distance=np.linalg.norm(rho, axis=-1),
        miss_xy=miss_xy,
        miss_rtn=rho @ rtn0.T,
        tca_shift=shift,
        delta_sma=delta_sma(np.broadcast_to(b.v[:, None, :], dv_vec.shape), dv_vec,
                            b.r[:, None, :], c.mu),
        bplane_error=np.linalg.norm(miss_xy - miss0_xy, axis=-1),
        mahalanobis=maha,
        pc_below_floor=below,
    )


@dataclass
class SweepResult:
    """The Δv × epoch grid.  Arrays (m,n): row = epoch (offset before TCA), column = Δv."""

    dv_mps: np.ndarray  # (n,)
    epoch_offsets_s: np.ndarray  # (m,)
    direction: str
    hbr_m: float
    pc: np.ndarray
    miss_distance_m: np.ndarray
    miss_rtn_m: np.ndarray  # (m,n,3)
    radial_separation_m: np.ndarray
    tca_shift_s: np.ndarray
    delta_sma_m: np.ndarray
    bplane_error_m: np.ndarray
    bplane_flag: np.ndarray  # bool (m,n): bplane_error_m > tolerance
    bplane_tolerance_m: float
    pc0: float  # Δv = 0
    miss0_m: float
    pc_floor: float = 0.0
    pc_below_floor: np.ndarray | None = None  # bool (m,n): Pc < pc_floor (certified), reported as 0
    extra: dict = field(default_factory=dict)


def sweep(r1, v1, r2, v2, cov_pos_combined, hbr, dv_grid, epoch_offsets, direction="intrack", *,
          bplane_tol: float = 1.0, pc_floor: float = 1e-30, steps: int = 1,
          mu: float = MU_EARTH) -> SweepResult:
    """The GSOC sweep (Aida §3.2–3.4) over dv_grid (n,) [m/s, signed, + along the direction] ×
    epoch_offsets (m,) [s before TCA].  States inertial at TCA; covariance (3,3) inertial, combined.
    Pc is foster's at every point whose rigorous upper bound reaches pc_floor; below it Pc is
    certified < pc_floor and reported as 0 (`pc_below_floor`); pc_floor = 0 integrates every point.
    """
    c = Conjunction.make(r1, v1, r2, v2, cov_pos_combined, hbr, mu)
    dv = np.asarray(dv_grid, float).ravel()
    if dv.size == 0 or not np.all(np.isfinite(dv)):
        raise GeometryError("Δv grid must be non-empty and finite")
    b = burn_states(c, epoch_offsets)
    u = direction_vectors(b, direction)
    out = evaluate(c, b, dv[None, :, None] * u[:, None, :], steps=steps, pc_floor=pc_floor)
    base = evaluate(c, burn_states(c, [0.0]), np.zeros((1, 1, 3)), steps=steps)
    return SweepResult(
        dv_mps=dv, epoch_offsets_s=b.offsets, direction=direction, hbr_m=c.hbr, pc=out.pc,
        miss_distance_m=out.miss_distance, miss_rtn_m=out.miss_rtn,
        radial_separation_m=out.miss_rtn[..., 0], tca_shift_s=out.tca_shift,
        delta_sma_m=out.delta_sma, bplane_error_m=out.bplane_error,
        bplane_flag=out.bplane_error > bplane_tol, bplane_tolerance_m=float(bplane_tol),
        pc0=float(base.pc[0, 0]), miss0_m=float(base.miss_distance[0, 0]),
        pc_floor=float(pc_floor), pc_below_floor=out.pc_below_floor,
    )
