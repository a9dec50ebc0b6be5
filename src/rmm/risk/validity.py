r"""Usage-violation indicators: may the 2-D (short-term encounter) Pc be trusted for this event?

The 2-D Pc (Foster, Aida eq. 1) assumes a short encounter: straight-line relative motion, static
covariances, positions only, and an encounter centred on TCA. Following NASA CARA practice (Hall
2021, "Expected collision rates for tracked satellites", §usage violations) every event gets these
indicators, each with a value and a cutoff (``[validity]`` in the config); the 2-D Pc is
``short_term_valid`` only when none fires. All inputs are arrays (a leading batch axis works);
SI units, inertial states and 6×6 covariances at TCA.

Indicators
----------
``npd_primary``, ``npd_secondary``, ``npd_combined``
    value: λ_min/λ_max of the 3×3 position covariance (object 1, object 2, C₁ + C₂). Fires when
    value <= ``npd_min_eig_ratio`` (default 0: not positive definite). An NPD covariance is not a
    Gaussian at all: any Pc from it (2-D after eigen-clipping, or 3-D) is a repair, not a result.
    An object without covariance (all zeros) fires its own indicator (the combined one can still
    be positive definite: the Frisbee case).
``extended``
    value: encounter duration / orbital period. Duration Δt = 2 k σ_z/|u|: the time the ±k σ extent
    of the combined position covariance along the relative velocity u takes to pass (σ_z² = ẑᵀC ẑ,
    ẑ = u/|u|, k = ``sigma_k`` = 5, the nc3d window uses the same k). Period: the shorter of the
    two osculating two-body periods. Fires when > ``extended_cutoff`` (default 1e-3).
    Why 1e-3: over Δt the orbital frame turns by 2π·Δt/P; at 1e-3 that is 0.36°, which moves an
    along-track sigma σ_T by 6e-3·σ_T across the encounter plane — for the along/radial sigma ratios
    of real LEO covariances (10…300) that is already 6 %…190 % of the radial sigma, i.e. the
    "static covariance" assumption starts to matter. Typical fast LEO events (σ_T ≲ 1 km, 10–15 km/s)
    sit at 1e-5…3e-4 and do not fire; GEO drifts, formation pairs, shallow crossings and very long
    along-track covariances (tens of km) do. It is deliberately conservative: when it fires the
    recommendation moves to nc3d, which is equally correct for short encounters.
``offset``
    value: |t_peak| / (Δt/2), where t_peak is the time of the peak nc3d collision rate relative to
    TCA. Fires when > ``offset_cutoff`` (default 1.0: the rate peaks outside the ±kσ encounter
    interval) and Nc >= ``pc_floor``: the conjunction is not centred on the TCA the 2-D method
    linearises about. Why 1.0 and not less: even for straight-line motion (where the 2-D Pc is
    exact) the rate peaks off TCA when the covariance is tilted with respect to the relative
    velocity — at t* = −ẑᵀC⁻¹ρ̄/(|u| ẑᵀC⁻¹ẑ), i.e. |t*|·|u| <= M·σ_z|cond (M the Mahalanobis miss)
    — so for k = 5 a cutoff of 0.5 fires on ordinary fast events with M ≈ 3…4 (Pc ~ 1e-5; seen on
    the leo_eme2000 fixture, 0.52), while a peak outside the whole interval is not explained by
    straight-line motion.
``inaccurate``
    value: |log10(Nc / Pc₂D)| with both floored at ``pc_floor`` (1e-10, below any operational
    threshold, so two negligible numbers never "disagree"). Fires when > ``inaccurate_log10_cutoff``
    (default 0.05: the curvilinear answer differs from the 2-D one by more than a factor 1.12,
    ≈ 12 %, i.e. more than the spread between competent 2-D implementations and covariance
    realism allow; CARA's tool uses the same kind of ratio test). Nc (not 1 − exp(−Nc)) is
    compared: for a single encounter Nc is the probability itself.

An indicator that cannot be computed (no nc3d: a non-elliptic orbit, say) is NaN and does not fire;
``recommend`` then never falls back silently to the 2-D value (see there).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from rmm.constants import MU_EARTH

INDICATORS = ("npd_primary", "npd_secondary", "npd_combined", "extended", "offset", "inaccurate")


@dataclass(frozen=True)
class ValidityCutoffs:
    """The cutoffs (defaults as documented above); rmm.config.ValiditySettings carries the same."""

    sigma_k: float = 5.0
    npd_min_eig_ratio: float = 0.0
    extended_cutoff: float = 1e-3
    offset_cutoff: float = 1.0
    inaccurate_log10_cutoff: float = 0.05
    pc_floor: float = 1e-10
    mc_max_rel_halfwidth: float = 0.2

    @classmethod
    def from_settings(cls, s) -> ValidityCutoffs:
        return cls(**{k: getattr(s, k) for k in cls.__dataclass_fields__ if hasattr(s, k)})


@dataclass
class Validity:
    """short_term_valid: bool (array for batch input); violations: names that fired (a list per
    event for batch input); indicators: {name: value}; cutoffs: {name: cutoff};
    duration_s: encounter duration Δt; period_s: the shorter orbital period."""

    short_term_valid: np.ndarray | bool
    violations: list
    indicators: dict[str, np.ndarray | float]
    cutoffs: dict[str, float] = field(default_factory=dict)
    duration_s: np.ndarray | float = np.nan
    period_s: np.ndarray | float = np.nan


def _eig_ratio(c: np.ndarray) -> np.ndarray:
    lam = np.linalg.eigvalsh(0.5 * (c + np.swapaxes(c, -1, -2)))
    top = lam[..., -1]
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(top > 0, lam[..., 0] / np.where(top > 0, top, 1.0), -np.inf)


def _period(r, v, mu):
    rn = np.linalg.norm(r, axis=-1)
    alpha = 2.0 / rn - np.einsum("...i,...i->...", v, v) / mu
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(alpha > 0, 2 * np.pi / (np.sqrt(mu) * np.abs(alpha) ** 1.5), np.inf)


def encounter_duration(v1, cov1, v2, cov2, k: float = 5.0) -> np.ndarray:
    """Δt = 2 k σ_z / |u| [s] (inf for zero relative speed)."""
    u = np.asarray(v2, float) - np.asarray(v1, float)
    speed = np.linalg.norm(u, axis=-1)
    c = np.asarray(cov1, float)[..., :3, :3] + np.asarray(cov2, float)[..., :3, :3]
    with np.errstate(divide="ignore", invalid="ignore"):
        z = u / speed[..., None]
        sig_z = np.sqrt(np.maximum(np.einsum("...i,...ij,...j->...", z, c, z), 0.0))
        return np.where(speed > 0, 2 * k * sig_z / np.where(speed > 0, speed, 1.0), np.inf)


def check(r1, v1, cov1, r2, v2, cov2, *, pc2d=None, nc3d=None, rate_peak_time=None,
          cutoffs: ValidityCutoffs | None = None, mu: float = MU_EARTH) -> Validity:
    """Indicators of one or many events (module doc). pc2d: the 2-D (Foster) Pc; nc3d: the expected
    collision count Nc; rate_peak_time: s from TCA of the nc3d rate peak (None → NaN indicators)."""
    cut = cutoffs or ValidityCutoffs()
    r1, v1, r2, v2 = (np.asarray(x, float) for x in (r1, v1, r2, v2))
    c1, c2 = np.asarray(cov1, float)[..., :3, :3], np.asarray(cov2, float)[..., :3, :3]
    batch = np.broadcast_shapes(r1.shape[:-1], r2.shape[:-1], c1.shape[:-2], c2.shape[:-2])
    nan = np.full(batch, np.nan)

    duration = encounter_duration(v1, cov1, v2, cov2, cut.sigma_k)
    period = np.minimum(_period(r1, v1, mu), _period(r2, v2, mu))
    values = {
        "npd_primary": _eig_ratio(c1),
        "npd_secondary": _eig_ratio(c2),
        "npd_combined": _eig_ratio(c1 + c2),
        "extended": duration / period,
    }
    if rate_peak_time is None:
        values["offset"] = nan
    else:
        with np.errstate(divide="ignore", invalid="ignore"):
            values["offset"] = np.abs(np.asarray(rate_peak_time, float)) / (0.5 * duration)
    if pc2d is None or nc3d is None:
        values["inaccurate"] = nan
    else:
        a = np.maximum(np.asarray(nc3d, float), cut.pc_floor)
        b = np.maximum(np.asarray(pc2d, float), cut.pc_floor)
        values["inaccurate"] = np.abs(np.log10(a / b))
    cutoffs = {
        "npd_primary": cut.npd_min_eig_ratio, "npd_secondary": cut.npd_min_eig_ratio,
        "npd_combined": cut.npd_min_eig_ratio, "extended": cut.extended_cutoff,
        "offset": cut.offset_cutoff, "inaccurate": cut.inaccurate_log10_cutoff,
    }
    fired = {}
    for name in INDICATORS:
        v = np.broadcast_to(values[name], batch)
        fired[name] = (v <= cutoffs[name]) if name.startswith("npd") else (v > cutoffs[name])
    if nc3d is not None:   # a negligible Nc has no meaningful rate peak
        fired["offset"] = fired["offset"] & (np.asarray(nc3d, float) >= cut.pc_floor)
    valid = ~np.any(np.stack([fired[n] for n in INDICATORS]), axis=0)
    if batch == ():
        violations = [n for n in INDICATORS if bool(fired[n])]
        values = {k: float(v) for k, v in values.items()}
        return Validity(bool(valid), violations, values, cutoffs, float(duration), float(period))
    flat = {n: np.broadcast_to(fired[n], batch).ravel() for n in INDICATORS}
    violations = [[n for n in INDICATORS if flat[n][i]] for i in range(int(np.prod(batch)))]
    return Validity(valid, violations, {k: np.broadcast_to(v, batch) for k, v in values.items()},
                    cutoffs, duration, period)


def nc_probability(nc):
    """The probability the recommendation uses from an expected count: min(Nc, 1).

    For one encounter a path enters the sphere at most once, so P(collision) = Nc exactly; with
    possible repeated entries P(at least one) <= Nc (Markov), so min(Nc, 1) is exact or
    conservative. The Poisson value 1 − exp(−Nc) (Hall's note) is reported beside it by nc3d; it
    assumes independent entries and underestimates a single high-Pc encounter (Nc = 0.5 → 0.39).
    """
    return np.minimum(np.asarray(nc, float), 1.0)


def recommend(pc2d, nc3d, mc=None, *, short_term_valid, mc_ci95=None,
              cutoffs: ValidityCutoffs | None = None):
    """(recommended Pc, method name) for one event.

    pc2d: the 2-D Foster Pc (None if unavailable); nc3d: the expected count Nc (None if it failed);
    mc, mc_ci95: the Monte Carlo estimate and its 95 % interval (None when not run).
    - short-term valid and a 2-D value: ("foster").
    - otherwise the Monte Carlo estimate when it was run and is tight (95 % half-width at most
      ``mc_max_rel_halfwidth`` of the estimate, with at least one hit), else min(Nc, 1) ("nc3d"),
      else a loose Monte Carlo estimate ("montecarlo").
    - nothing but the 2-D value left: it is returned as "foster_unvalidated", never as "foster".
    """
    cut = cutoffs or ValidityCutoffs()

    def ok(x):
        return x is not None and np.isfinite(x)

    if short_term_valid and ok(pc2d):
        return float(pc2d), "foster"
    tight = False
    if ok(mc) and mc_ci95 is not None and mc > 0:
        lo, hi = mc_ci95
        tight = (hi - lo) / 2 <= cut.mc_max_rel_halfwidth * mc
    if tight:
        return float(mc), "montecarlo"
    if ok(nc3d):
        return float(nc_probability(nc3d)), "nc3d"
    if ok(mc):
        return float(mc), "montecarlo"
    if ok(pc2d):
        return float(pc2d), "foster_unvalidated"
    return None, None
