r"""NASA CARA's usage-violation indicators of the 2-D Pc (UsageViolationPc2D; CARA note
/work/shared/research/curvilinear-nc.md §5.1, sections cited as §; Hall, Baars & Casali 2023,
AAS 23-398).

    usage_violations(r1, v1, cov1, r2, v2, cov2, hbr, *, cutoffs=UsageCutoffs()) -> UsageViolations
    usage_violations_many(r1, v1, cov1, r2, v2, cov2, hbr, *, cutoffs=...) -> list[... | RmmError]

Inputs as CARA passes them: both inertial states at the CDM's TCA, NOT moved to a refined TCA
(m, m/s), 6×6 inertial covariances (m², m²/s, m²/s²), the combined HBR (m). Times are s from
the given TCA. CARA's defaults (UsageParams): Fclip 1e-4, ConjDurationGamma 1e-16,
TimeSigmaSpacing 1, AcceptableInitOffsetFactor 10, TimeSigmaDiffLimit 2.5, QfunctionDiffLimit 1.0,
MaxRefinements 20, FullPc2DViolationAnalysis true, no element-space remediation.

For a small HBR the 2-D Pc is a collision rate integrated over time. Both curves below are the
"Q function" Q(t) = MD²(t) + ln det A(t), whose minimum and curvature give that integral
(e^(−Q/2) carries the density's normalisation), with CARA's units: km, so ln det A in km⁶.
Inaccurate therefore compares small-HBR Pcs: it can fire where the finite-HBR 2-D and 3-D Pcs
agree (AlfanoTestCase05/06: HBR 10 m hides a 4 mm curvature shift / a time-varying covariance
that changes the small-HBR Pc by 4 % / 3 %; tests/test_usage_violations.py).

Rectilinear (§5.1), r = r2 − r1, v = v2 − v1, A = C1pos + C2pos with eigenvalues floored at
(Fclip·HBR)² for A⁻¹ and det A:
    MD²_RL(t) = (r + v t)ᵀ A⁻¹ (r + v t),  T_RL = −rᵀA⁻¹v / vᵀA⁻¹v (0 if the numerator is 0),
    σ_RL = (vᵀA⁻¹v)^(−1/2),  V_RL = |v|,  Q_RL(t) = MD²_RL(t) + ln det A.
NPD flags: a raw (unfloored) eigenvalue <= 0 of C1pos, C2pos, A.
Preliminary indicators: δ = √2 erfcinv(γ) σ_RL = 8.3048 σ_RL, T_a,b = T_RL ∓ δ,
    Extended = min(1, (T_b − T_a)/P_min),  Offset = min(1, max(|T_a|, |T_b|)/P_min),
P_min the shorter vis-viva period; Inaccurate NaN. They are the answer when σ_RL = ∞ (no relative
motion) or the curvilinear part does not converge.

Curvilinear (§5.1 with §2): Q_CL(t) = MD²_POP(t) + ln det A_s(t), the relative Gaussian about the
peak-overlap position of the two objects' equinoctial PDFs (rmm.risk.nc3d.pop.relative_gaussian,
Pc3D_Hall's own machinery), at T_RL − σ_RL, T_RL, T_RL + σ_RL. A parabola through them (any NaN
or Q̈ = (Q3 − 2Q2 + Q1)/σ_RL² <= 0: not converged) gives T_CL (vertex, clamped to
[t1 − 10(t3 − t1), t3 + 10(t3 − t1)]), Q_CL* (vertex value) and σ_CL = √(2/Q̈). It is refined
while (first test) |T_CL − T_RL| >= 2.5 min(σ_RL, σ_CL) or |Q_CL* − Q_RL(T_RL)| >= 1.0, later
while |T_CL − t_best| >= 2.5 σ_CL or |Q_CL* − Q_best| >= 1.0 (t_best, Q_best: the lowest
evaluated point), or while the vertex is clamped: Q_CL is evaluated at the vertex, and the
point is accepted only if its Q is below the 3rd-smallest so far; if the POP fails there or Q
does not improve, the time is bisected toward the best point (each evaluation is one of the 20
refinements). The parabola is refitted to the 3 lowest points (more if their times are
rank-deficient). Then Q_CL* is recomputed exactly at T_CL, with V_CL = |v_u(T_CL)|, and
    L = ln(σ_CL/σ_RL) + ln(V_CL/V_RL) + (Q_RL(T_RL) − Q_CL*)/2      (CARA LogPcCorrectionFactor)
is the log of the curvilinear over the rectilinear small-HBR Pc. With H the HBR (km) and
coef = H² V_CL σ_CL / 2, at T_CL (A_s floored at (Fclip·H)²):
    Nc2DSmallHBR = min(1, coef e^(−Q*/2)),
    QTmax = H²/λmin(A_s) + 2H|A_s⁻¹r_u| + Q*,          Nc2DLoLimit = min(1, coef e^(−QTmax/2)),
    MD2min = max(0, H²/λmax(A_s) − 2H|A_s⁻¹r_u| + Q* − ln det A_s),
    Nc2DHiLimit = min(1, coef e^(−(MD2min + ln det A_s)/2)).
Final indicators: δ = 8.3048 σ_CL, T_a,b = T_CL ∓ δ, Extended and Offset as above,
Inaccurate = 1 − exp(−|L|).

Where the note is not explicit this module reads it as follows (say so when comparing digits):
the refinement's non-improving or failed point is bisected toward the best point; V_CL of the
final L and Nc2D values is taken at T_CL (the note says "at the middle time" for the fits);
exhausting the 20 refinements without passing the tests is "not converged" (Inaccurate NaN,
Extended/Offset the preliminary values). CARA's out-of-range re-bisection that evaluates the
parabola with reversed coefficients (§9.5) is not reproduced. No DCP correction (§3.8).

A value fires when it is above its cut-off (PcMultiStep's Pc2D defaults, §5.2); NaN never fires
but makes `converged` False (CARA's AllIndicatorsConverged; PcMultiStep counts that as a
problem). CARA's PcMultiStep does not call UsageViolationPc2D when an object's velocity
covariance is all zero (§4); this function still answers (the flag zero_velocity_covariance says
so), the caller decides.

Cost: the rectilinear part and the NPD tests are vectorised over events; the curvilinear part
runs in three phases: the first three Q_CL points of all events in one POP call
(rmm.risk.nc3d.pop over a stack of pairs), the refinement loop per event (it branches on each
event's values; one point per call), and the final T_CL of all events in one call.
bench/usage.py measures it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from rmm.errors import CovarianceError, GeometryError, RmmError
from rmm.risk._ndtr import erfcinv  # scalar, without importing scipy (0.2-0.3 s per run)
from rmm.risk.nc3d import one_blas_thread
from rmm.risk.nc3d.params import DEFAULTS, Params
from rmm.risk.nc3d.pdf import PairPdf, UndefinedElements, pair_pdf, stack_pairs
from rmm.risk.nc3d.pop import clipped_inverse, relative_gaussian
from rmm.risk.nc3d.window import period

__all__ = ["UsageCutoffs", "UsageParams", "UsageViolations", "usage_violations",
           "usage_violations_many", "rectilinear", "Rectilinear", "fit_q_function",
           "refine_q_fit", "initial_times", "CurvilinearFit", "INDICATORS", "USAGE_DEFAULTS"]

INDICATORS = ("npd_primary", "npd_secondary", "npd_combined", "extended", "offset", "inaccurate")
M_PER_KM = 1e3
LN_M6_PER_KM6 = 6.0 * math.log(M_PER_KM)   # ln det in m⁶ − this = ln det in km⁶ (CARA's units)


@dataclass(frozen=True)
class UsageCutoffs:
    """PcMultiStep's cut-offs for the 2-D Pc's indicators (CARA note §5.2): a value above fires."""

    extended: float = 0.02
    offset: float = 0.01
    inaccurate: float = 0.02


@dataclass(frozen=True)
class UsageParams:
    """UsageViolationPc2D's settings, CARA's defaults (CARA note §5.1); `pop` are the POP
    settings (Pc3D_Hall's defaults, §3.6)."""

    fclip: float = 1e-4
    gamma: float = 1e-16                   # ConjDurationGamma
    time_sigma_spacing: float = 1.0        # the first points at T_RL ∓ this·σ_RL
    init_offset_factor: float = 10.0       # AcceptableInitOffsetFactor: the vertex clamp
    time_sigma_diff_limit: float = 2.5
    q_diff_limit: float = 1.0              # QfunctionDiffLimit
    max_refinements: int = 20
    full_analysis: bool = True             # FullPc2DViolationAnalysis
    pop: Params = DEFAULTS

    @property
    def duration_factor(self) -> float:
        """√2 erfcinv(γ): 8.3048 for γ = 1e-16."""
        return math.sqrt(2.0) * float(erfcinv(self.gamma))


USAGE_DEFAULTS = UsageParams()


@dataclass
class UsageViolations:
    """One event's UsageViolationPc2D result (module doc). Times in s from the given TCA.

    npd_*: a raw eigenvalue <= 0 of C1pos, C2pos, C1pos + C2pos; extended, offset, inaccurate:
    the indicator values (NaN when not computed); converged: all six values computed; fired: the
    indicators that fired; cutoffs: the cut-offs used;
    t_rl, sigma_rl: rectilinear time and time-sigma of the Mahalanobis minimum [s];
    t_cl, sigma_cl: the curvilinear ones (NaN when not computed) [s];
    log_pc_correction: L = ln(curvilinear / rectilinear small-HBR Pc);
    nc2d_small_hbr, nc2d_lo, nc2d_hi: CARA's Nc2DSmallHBR, Nc2DLoLimit, Nc2DHiLimit;
    period_min_s: the shorter vis-viva period; refinements: Q_CL evaluations after the first
    three; reason: why something is NaN or not converged (None when converged);
    q_rl, q_cl: Q_RL(T_RL) and Q_CL* (km units); v_rl, v_cl: relative speeds [m/s];
    t_a, t_b: the window Extended and Offset come from [s]; pop_evaluations: POP time points;
    preliminary: Extended/Offset are the rectilinear ones; zero_velocity_covariance: an object's
    velocity covariance (diagonal or position-velocity block) is all zero, where CARA's
    PcMultiStep does not call UsageViolationPc2D."""

    npd_primary: bool
    npd_secondary: bool
    npd_combined: bool
    extended: float
    offset: float
    inaccurate: float
    converged: bool
    fired: list[str]
    cutoffs: UsageCutoffs
    t_rl: float
    sigma_rl: float
    t_cl: float
    sigma_cl: float
    log_pc_correction: float
    nc2d_small_hbr: float
    nc2d_lo: float
    nc2d_hi: float
    period_min_s: float
    refinements: int
    reason: str | None
    q_rl: float = math.nan
    q_cl: float = math.nan
    v_rl: float = math.nan
    v_cl: float = math.nan
    t_a: float = math.nan
    t_b: float = math.nan
    pop_evaluations: int = 0
    preliminary: bool = True
    zero_velocity_covariance: bool = False


# ---------------------------------------------------------------------------------------------
# rectilinear part (vectorised over events)

@dataclass
class Rectilinear:
    """The rectilinear Q function of events (N,): t_rl, sigma_rl [s], v_rl [m/s], q (N, 3) at
    T_RL − σ_RL, T_RL, T_RL + σ_RL (km units), logdet_km (N,), npd (N, 3) bool."""

    t_rl: np.ndarray
    sigma_rl: np.ndarray
    v_rl: np.ndarray
    q: np.ndarray
    logdet_km: np.ndarray
    npd: np.ndarray


def _sym(m):
    return 0.5 * (m + np.swapaxes(m, -1, -2))


def _npd(c):
    return np.linalg.eigvalsh(_sym(c))[..., 0] <= 0.0


def rectilinear(r1, v1, cov1, r2, v2, cov2, hbr, params: UsageParams = USAGE_DEFAULTS) -> Rectilinear:
    """CARA note §5.1's rectilinear part for events along a leading axis: states (N, 3), covariances
    (N, 6, 6) or (N, 3, 3), hbr (N,) [m]."""
    r = np.asarray(r2, float) - np.asarray(r1, float)
    v = np.asarray(v2, float) - np.asarray(v1, float)
    c1, c2 = np.asarray(cov1, float)[..., :3, :3], np.asarray(cov2, float)[..., :3, :3]
    a = c1 + c2
    npd = np.stack([_npd(c1), _npd(c2), _npd(a)], axis=-1)
    floor = (params.fclip * np.asarray(hbr, float)) ** 2
    a_inv, logdet = clipped_inverse(_sym(a), floor[..., None])
    a_inv_v = np.einsum("...ij,...j->...i", a_inv, v)
    vav = np.einsum("...i,...i->...", v, a_inv_v)
    rav = np.einsum("...i,...i->...", r, a_inv_v)
    with np.errstate(divide="ignore", invalid="ignore"):
        t_rl = np.where(rav == 0.0, 0.0, -rav / vav)
        sigma = 1.0 / np.sqrt(vav)
    logdet_km = logdet - LN_M6_PER_KM6
    offsets = params.time_sigma_spacing * np.array([-1.0, 0.0, 1.0])
    with np.errstate(invalid="ignore"):
        dt = np.where(offsets == 0.0, 0.0, sigma[..., None] * offsets)      # σ = ∞: only T_RL
        x = r[..., None, :] + v[..., None, :] * (t_rl[..., None] + dt)[..., None]
        md2 = np.einsum("...ki,...ij,...kj->...k", x, a_inv, x)
    return Rectilinear(t_rl, sigma, np.linalg.norm(v, axis=-1), md2 + logdet_km[..., None],
                       logdet_km, npd)


# ---------------------------------------------------------------------------------------------
# curvilinear part (one event)

@dataclass
class _Parabola:
    t: float          # vertex time [s] (clamped)
    q: float          # Q at the vertex
    sigma: float      # √(2/Q̈) [s]
    clamped: bool


class _NotConverged(Exception):
    pass


def _fit(t: np.ndarray, q: np.ndarray, factor: float) -> _Parabola:
    """The parabola through the 3 lowest points (more while their times are rank-deficient)."""
    order = np.argsort(q, kind="stable")
    for m in range(3, t.size + 1):
        tt, qq = t[order[:m]], q[order[:m]]
        centre, scale = tt[0], float(np.ptp(tt))
        if scale > 0.0:
            s = (tt - centre) / scale
            vander = np.stack([s * s, s, np.ones_like(s)], axis=-1)
            if np.linalg.matrix_rank(vander) == 3:
                break
    else:
        raise _NotConverged("Q_CL points coincide in time: no parabola")
    (ca, cb, cc), *_ = np.linalg.lstsq(vander, qq, rcond=None)
    a, b = ca / scale**2, cb / scale                       # Q = a (t − c)² + b (t − c) + cc
    if not a > 0.0:
        raise _NotConverged(f"Q_CL not convex (Q̈ = {2 * a:.3g} s⁻²)")
    tv = centre - b / (2.0 * a)
    lo, hi = tt.min() - factor * scale, tt.max() + factor * scale
    clamped = not lo <= tv <= hi
    tv = min(max(tv, lo), hi)
    qv = a * (tv - centre) ** 2 + b * (tv - centre) + cc
    return _Parabola(float(tv), float(qv), float(1.0 / math.sqrt(a)), clamped)


class _Curve:
    """Q_CL(t) of one event through the POP (km units): call with times, get (Q, RelativeGaussian);
    NaN where the POP did not converge."""

    def __init__(self, pdf: PairPdf, hbr: float, params: UsageParams):
        self.pdf, self.hbr, self.params = pdf, hbr, params
        self.evaluations = 0

    def __call__(self, times):
        rel = relative_gaussian(self.pdf, np.asarray(times, float), self.hbr, self.params.pop)
        self.evaluations += rel.t.size
        return rel.md2 + rel.logdet_a - LN_M6_PER_KM6, rel


@dataclass
class CurvilinearFit:
    """The outcome of the Q_CL parabola fit: fit (the last parabola, None if none), q_star (Q_CL
    evaluated at its vertex), rel (what the evaluator returned there), refinements, t and q (the
    evaluated points), reason (None when converged)."""

    fit: _Parabola | None = None
    q_star: float = math.nan
    rel: object = None
    refinements: int = 0
    t: np.ndarray = field(default_factory=lambda: np.empty(0))
    q: np.ndarray = field(default_factory=lambda: np.empty(0))
    reason: str | None = None


def _needs_refinement(fit: _Parabola, t_ref: float, q_ref: float, sigma_ref: float,
                      p: UsageParams) -> bool:
    return (fit.clamped or abs(fit.t - t_ref) >= p.time_sigma_diff_limit * sigma_ref
            or abs(fit.q - q_ref) >= p.q_diff_limit)


def initial_times(t_rl: float, sigma_rl: float, p: UsageParams = USAGE_DEFAULTS) -> np.ndarray:
    """The first three Q_CL times: T_RL − σ_RL, T_RL, T_RL + σ_RL (TimeSigmaSpacing 1)."""
    return t_rl + p.time_sigma_spacing * sigma_rl * np.array([-1.0, 0.0, 1.0])


def refine_q_fit(evaluate, t0, q0, t_rl: float, sigma_rl: float, q_rl: float,
                 p: UsageParams = USAGE_DEFAULTS) -> CurvilinearFit:
    """The parabola through Q_CL at the initial times t0 (values q0) and its refinement loop
    (module doc), up to the final vertex out.fit.t = T_CL (not evaluated there: see
    fit_q_function). evaluate(times) -> (Q (m,), aux) gives Q_CL at further times (NaN where it
    cannot be computed); t_rl, sigma_rl, q_rl: the rectilinear vertex, time-sigma, Q_RL(T_RL)."""
    out = CurvilinearFit(t=np.asarray(t0, float).copy(), q=np.asarray(q0, float).copy())
    try:
        if not np.all(np.isfinite(out.q)):
            raise _NotConverged("POP did not converge at T_RL ∓ σ_RL, T_RL")
        fit = out.fit = _fit(out.t, out.q, p.init_offset_factor)
        need = _needs_refinement(fit, t_rl, q_rl, min(sigma_rl, fit.sigma), p)   # first test
        while need:
            t_best = float(out.t[np.argmin(out.q)])
            third = float(np.sort(out.q)[2])
            t_new, accepted = fit.t, False
            while out.refinements < p.max_refinements:
                out.refinements += 1
                q_new = float(evaluate([t_new])[0][0])
                if math.isfinite(q_new) and q_new < third:    # accept only an improvement
                    accepted = True
                    break
                t_new = 0.5 * (t_new + t_best)                 # else bisect toward the best point
            if not accepted:
                raise _NotConverged(f"curvilinear fit did not settle in {p.max_refinements} "
                                    "refinements")
            out.t, out.q = np.append(out.t, t_new), np.append(out.q, q_new)
            fit = out.fit = _fit(out.t, out.q, p.init_offset_factor)
            j = int(np.argmin(out.q))
            need = _needs_refinement(fit, out.t[j], out.q[j], fit.sigma, p)    # later tests
    except _NotConverged as exc:
        out.reason = str(exc)
    return out


def _finish(out: CurvilinearFit, q_star: float, rel) -> CurvilinearFit:
    """Q_CL* recomputed exactly at T_CL."""
    if out.reason is None:
        if math.isfinite(q_star):
            out.q_star, out.rel = float(q_star), rel
        else:
            out.reason = "POP did not converge at T_CL"
    return out


def fit_q_function(evaluate, t_rl: float, sigma_rl: float, q_rl: float,
                   p: UsageParams = USAGE_DEFAULTS) -> CurvilinearFit:
    """CARA note §5.1's whole curvilinear fit of one event: Q_CL at the initial times, the
    refinement loop (refine_q_fit), then Q_CL* evaluated at T_CL (out.q_star, out.rel)."""
    t0 = initial_times(t_rl, sigma_rl, p)
    out = refine_q_fit(evaluate, t0, evaluate(t0)[0], t_rl, sigma_rl, q_rl, p)
    if out.reason is None:
        q_star, rel = evaluate([out.fit.t])
        _finish(out, float(q_star[0]), rel)
    return out


def _nc2d(a_s_m2, r_u_m, q_star: float, sigma_cl: float, v_cl_kms: float, hbr_m: float,
          fclip: float):
    """Nc2DSmallHBR, Nc2DLoLimit, Nc2DHiLimit (CARA note §5.1) from A_s (3, 3) [m²] and r_u (3,)
    [m] at T_CL, in CARA's km units."""
    h = hbr_m / M_PER_KM
    a_s = _sym(np.asarray(a_s_m2, float) / M_PER_KM**2)
    w = np.maximum(np.linalg.eigvalsh(a_s), (fclip * h) ** 2)
    a_inv, logdet = clipped_inverse(a_s, (fclip * h) ** 2)
    g = float(np.linalg.norm(a_inv @ (np.asarray(r_u_m, float) / M_PER_KM)))
    coef = h * h * v_cl_kms * sigma_cl / 2.0
    small = min(1.0, coef * math.exp(-q_star / 2.0))
    q_tmax = h * h / w[0] + 2.0 * h * g + q_star
    lo = min(1.0, coef * math.exp(-q_tmax / 2.0))
    md2_min = max(0.0, h * h / w[-1] - 2.0 * h * g + q_star - float(logdet))
    hi = min(1.0, coef * math.exp(-(md2_min + float(logdet)) / 2.0))
    return small, lo, hi


# ---------------------------------------------------------------------------------------------
# the indicators

def _window(t_c, sigma, p_min, k):
    delta = k * sigma
    t_a, t_b = t_c - delta, t_c + delta
    with np.errstate(invalid="ignore"):
        extended = min(1.0, (t_b - t_a) / p_min) if math.isfinite(p_min) else math.nan
        offset = min(1.0, max(abs(t_a), abs(t_b)) / p_min) if math.isfinite(p_min) else math.nan
    return extended, offset, t_a, t_b


def _fired(npd, extended, offset, inaccurate, cutoffs: UsageCutoffs) -> list[str]:
    out = [name for name, f in zip(INDICATORS[:3], npd, strict=True) if f]
    for name, value in (("extended", extended), ("offset", offset), ("inaccurate", inaccurate)):
        if value > getattr(cutoffs, name):                # NaN > x is False: NaN never fires
            out.append(name)
    return out


def _zero_velocity_cov(cov) -> bool:
    cov = np.asarray(cov, float)
    return bool(np.all(np.diag(cov)[3:] == 0.0) or np.all(cov[3:, :3] == 0.0))


@dataclass
class _Event:
    """One event on its way through the phases of usage_violations_many."""

    states: tuple
    hbr: float
    t_rl: float
    sigma_rl: float
    q_rl: float
    v_rl: float
    npd: tuple
    p_min: float
    pdf: PairPdf | None = None
    reason: str | None = None
    fit: CurvilinearFit | None = None
    evaluations: int = 0


def _start(states, hbr, rl: Rectilinear, m: int, p: UsageParams) -> _Event:
    r1, v1, cov1, r2, v2, cov2 = states
    ev = _Event(states, hbr, float(rl.t_rl[m]), float(rl.sigma_rl[m]), float(rl.q[m, 1]),
                float(rl.v_rl[m]), tuple(bool(x) for x in rl.npd[m]),
                min(period(r1, v1), period(r2, v2)))
    if not math.isfinite(ev.sigma_rl):
        ev.reason = "no relative motion: σ_RL infinite (preliminary indicators only)"
    elif not p.full_analysis:
        ev.reason = "full analysis off (preliminary indicators only)"
    else:
        try:
            ev.pdf = pair_pdf(*states)
        except UndefinedElements as exc:
            ev.reason = f"curvilinear part not computed: {exc}"
    return ev


def _evaluate_stacked(evs: list[_Event], times: list[np.ndarray], p: UsageParams):
    """Q_CL at times[j] of event evs[j], all in one vectorised POP call."""
    counts = [t.size for t in times]
    index = np.repeat(np.arange(len(evs)), counts)
    rel = relative_gaussian(stack_pairs([e.pdf for e in evs], index), np.concatenate(times),
                            np.array([evs[j].hbr for j in index]), p.pop)
    for e, c in zip(evs, counts, strict=True):
        e.evaluations += c
    return rel.md2 + rel.logdet_a - LN_M6_PER_KM6, rel, np.cumsum([0] + counts)


def _result(ev: _Event, cutoffs: UsageCutoffs, p: UsageParams, rel=None, k_rel: int = 0):
    k = p.duration_factor
    r1, v1, cov1, r2, v2, cov2 = ev.states
    ext, off, t_a, t_b = _window(ev.t_rl, ev.sigma_rl, ev.p_min, k)
    res = dict(npd_primary=ev.npd[0], npd_secondary=ev.npd[1], npd_combined=ev.npd[2],
               cutoffs=cutoffs, t_rl=ev.t_rl, sigma_rl=ev.sigma_rl, t_cl=math.nan,
               sigma_cl=math.nan, log_pc_correction=math.nan, nc2d_small_hbr=math.nan,
               nc2d_lo=math.nan, nc2d_hi=math.nan, period_min_s=ev.p_min, refinements=0,
               q_rl=ev.q_rl, v_rl=ev.v_rl, pop_evaluations=ev.evaluations,
               zero_velocity_covariance=_zero_velocity_cov(cov1) or _zero_velocity_cov(cov2))
    inacc, reason, cl = math.nan, ev.reason, ev.fit
    if cl is not None:
        res["refinements"] = cl.refinements
        if cl.fit is not None:
            res["t_cl"], res["sigma_cl"] = cl.fit.t, cl.fit.sigma
        reason = cl.reason
        if reason is None:
            v_cl = float(np.linalg.norm(rel.v_u[k_rel]))
            sig = cl.fit.sigma
            big_l = (math.log(sig / ev.sigma_rl) + math.log(v_cl / ev.v_rl)
                     + (ev.q_rl - cl.q_star) / 2.0)                # CARA LogPcCorrectionFactor
            small, lo, hi = _nc2d(rel.a_s[k_rel], rel.r_u[k_rel], cl.q_star, sig,
                                  v_cl / M_PER_KM, ev.hbr, p.fclip)
            res.update(q_cl=cl.q_star, v_cl=v_cl, log_pc_correction=float(big_l),
                       nc2d_small_hbr=small, nc2d_lo=lo, nc2d_hi=hi)
            if math.isfinite(big_l):
                ext, off, t_a, t_b = _window(cl.fit.t, sig, ev.p_min, k)
                inacc = float(-math.expm1(-abs(big_l)))
                res["preliminary"] = False
            else:
                reason = "log Pc correction not finite"
    converged = all(math.isfinite(x) for x in (ext, off, inacc))    # AllIndicatorsConverged
    if not converged and reason is None:
        reason = "orbital period undefined"
    return UsageViolations(extended=ext, offset=off, inaccurate=inacc, converged=converged,
                           fired=_fired(ev.npd, ext, off, inacc, cutoffs), reason=reason,
                           t_a=t_a, t_b=t_b, **res)


def _run(evs: list[_Event], cutoffs: UsageCutoffs, p: UsageParams) -> list[UsageViolations]:
    """The curvilinear phases: the first three points of every event in one POP call, the
    refinement loop per event (1 point per call), the final T_CL of every event in one call."""
    todo = [e for e in evs if e.pdf is not None]
    if todo:
        t0 = [initial_times(e.t_rl, e.sigma_rl, p) for e in todo]
        q0, _, at = _evaluate_stacked(todo, t0, p)
        for j, e in enumerate(todo):
            curve = _Curve(e.pdf, e.hbr, p)
            e.fit = refine_q_fit(curve, t0[j], q0[at[j]:at[j + 1]], e.t_rl, e.sigma_rl, e.q_rl, p)
            e.evaluations += curve.evaluations
    final = [e for e in todo if e.fit.reason is None]
    rels = {}
    if final:
        q_star, rel, _ = _evaluate_stacked(final, [np.array([e.fit.fit.t]) for e in final], p)
        for j, e in enumerate(final):
            _finish(e.fit, float(q_star[j]), rel)
            rels[id(e)] = (rel, j)
    return [_result(e, cutoffs, p, *rels.get(id(e), (None, 0))) for e in evs]


# ---------------------------------------------------------------------------------------------
# entry points

def _checked_event(r1, v1, cov1, r2, v2, cov2, hbr):
    vecs = [np.asarray(x, dtype=float) for x in (r1, v1, r2, v2)]
    covs = [np.asarray(c, dtype=float) for c in (cov1, cov2)]
    if any(x.shape != (3,) for x in vecs):
        raise GeometryError("usage violations: states must be 3-vectors r1, v1, r2, v2 [m, m/s]")
    if any(c.shape != (6, 6) for c in covs):
        raise CovarianceError("usage violations: covariances must be 6x6 inertial [m², m²/s, m²/s²]")
    if not all(np.all(np.isfinite(x)) for x in vecs):
        raise GeometryError("usage violations: state not finite")
    if not all(np.all(np.isfinite(c)) for c in covs):
        raise CovarianceError("usage violations: covariance not finite")
    h = float(np.sum(np.asarray(hbr, dtype=float)))
    if not (h > 0.0 and math.isfinite(h)):
        raise GeometryError(f"usage violations: combined HBR must be positive and finite, got {h}")
    return vecs, covs, h


def usage_violations(r1, v1, cov1, r2, v2, cov2, hbr, *, cutoffs: UsageCutoffs = UsageCutoffs(),
                     params: UsageParams = USAGE_DEFAULTS) -> UsageViolations:
    """CARA's UsageViolationPc2D indicators of one event (module doc). r, v (3,) inertial at the
    CDM's TCA [m, m/s]; cov (6, 6) inertial [m², m²/s, m²/s²]; hbr [m] combined (two radii are
    summed). Raises GeometryError / CovarianceError for unusable input (shapes, non-finite values,
    HBR <= 0 or infinite)."""
    out = usage_violations_many([r1], [v1], [cov1], [r2], [v2], [cov2], [hbr], cutoffs=cutoffs,
                                params=params)[0]
    if isinstance(out, RmmError):
        raise out
    return out


def usage_violations_many(r1, v1, cov1, r2, v2, cov2, hbr, *,
                          cutoffs: UsageCutoffs = UsageCutoffs(),
                          params: UsageParams = USAGE_DEFAULTS) -> list[UsageViolations | RmmError]:
    """usage_violations of N events given along a leading axis: r, v (N, 3), cov (N, 6, 6), hbr
    (N,) or a scalar. Element i is event i's UsageViolations, or the RmmError its input raised (a
    bad event never fails the others). The rectilinear part is one vectorised pass over the
    events, the curvilinear part two vectorised POP calls plus a loop over the events that need
    refinement (module doc)."""
    n = len(r1)
    hbrs = np.asarray(hbr, dtype=float)
    if hbrs.ndim == 0:
        hbrs = np.full(n, float(hbrs))
    if not all(len(x) == n for x in (v1, cov1, r2, v2, cov2)) or len(hbrs) != n:
        raise GeometryError("usage violations: the event arrays differ in length")
    good, out = [], [None] * n
    for i in range(n):
        try:
            good.append((i, *_checked_event(r1[i], v1[i], cov1[i], r2[i], v2[i], cov2[i],
                                            hbrs[i])))
        except RmmError as exc:
            out[i] = exc
    if not good:
        return out
    (s1, w1, s2, w2), (k1, k2) = ([np.stack([g[1][j] for g in good]) for j in range(4)],
                                  [np.stack([g[2][j] for g in good]) for j in range(2)])
    h = np.array([g[3] for g in good])
    rl = rectilinear(s1, w1, k1, s2, w2, k2, h, params)
    with one_blas_thread():
        evs = [_start((s1[m], w1[m], k1[m], s2[m], w2[m], k2[m]), float(h[m]), rl, m, params)
               for m in range(len(good))]
        for (i, *_rest), res in zip(good, _run(evs, cutoffs, params), strict=True):
            out[i] = res
    return out
