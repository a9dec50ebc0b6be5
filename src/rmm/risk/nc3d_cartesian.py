r"""Cartesian 3-D collision probability: the expected number of collisions ``Nc`` over a window.

The Cartesian alternative (``pc.nc3d_cartesian``): the CDM covariance taken as a Gaussian in
Cartesian position/velocity, linearised about the mean. It is wrong for long in-track
uncertainties (see Limits); rmm.risk.nc3d is the curvilinear (equinoctial) method.

Method: Hall (2021), "Expected collision rates for tracked satellites" (J. Spacecraft Rockets 58),
after Coppola (2012), "Including velocity uncertainty in the probability of collision between space
objects" (AAS 12-247). Everything is inertial, SI, with both states and 6×6 covariances at TCA.

Model
-----
1. Mean motion. Both mean states are propagated with two-body motion (``rmm.geometry.kepler.propagate``):
   x̄_i(t) = K(x̄_i(0), t). Relative mean state: ρ̄(t) = r̄₂(t) − r̄₁(t),  ū(t) = v̄₂(t) − v̄₁(t).
2. Covariance. Each 6×6 covariance is propagated linearly with the two-body state-transition matrix
   (``rmm.geometry.kepler.stm``):  C_i(t) = Φ_i(t) C_i(0) Φ_i(t)ᵀ.  The objects are uncorrelated, so the
   relative state x = (ρ, u) is Gaussian with covariance  C(t) = C₁(t) + C₂(t), blocks
   C_ρρ, C_ρu, C_uρ = C_ρuᵀ, C_uu.
3. Rate. A collision starts when the relative position enters the hard-body sphere |ρ| = R. The
   expected number of entries per unit time is the inward probability flux through the sphere
   (Hall eq. for Ṅc; Coppola):

       Ṅc(t) = ∮_{|ρ|=R} p(ρ) E[ max(0, −n̂·u) | ρ ] dA ,       n̂ = ρ/R (outward normal),

   with p the N(ρ̄, C_ρρ) density. Conditional on ρ the velocity is Gaussian (joint Gaussian
   conditioning):  u | ρ ~ N( ū + K (ρ − ρ̄),  Σ ),   K = C_uρ C_ρρ⁻¹,   Σ = C_uu − K C_ρu.
   So X = −n̂·u | ρ ~ N(m, s²) with m = −n̂·(ū + K(ρ−ρ̄)), s² = n̂ᵀ Σ n̂, and for a scalar Gaussian

       E[max(0, X)] = m Φ(m/s) + s φ(m/s)          (→ max(m, 0) as s → 0)

   (integrate x·φ((x−m)/s)/s over x > 0). Φ, φ: standard normal CDF and density.
4. Count. Nc = ∫_{t_a}^{t_b} Ṅc(t) dt is the expected number of collisions over the window. When
   entries are rare and separate (one short encounter) it equals the collision probability. Over a
   long window (repeating or very slow encounters) Nc counts entries and can exceed 1; as Hall notes
   it is then not a probability. Treating entries as a Poisson count, P(at least one) = 1 − exp(−Nc);
   the result reports both ``nc`` and ``pc = 1 − exp(−nc)`` (equal to Nc to first order).

Sphere quadrature (accurate for R ≪ σ and R ≫ σ)
------------------------------------------------
Two things make the sphere integrand hard: the density can be concentrated on the sphere (R large
compared with one or more sigmas), and the flux max(0, −n̂·u) has a kink on the great circle
n̂ ⟂ u (for a nearly deterministic velocity). Per time point, in the eigenframe of
C_ρρ = Q diag(λ₀ ≤ λ₁ ≤ λ₂) Qᵀ (a rotation keeps n̂·u), one of three node sets is used; all have
N_y × N_ϕ nodes with N_y = 6(⌈q/1.5⌉ + 2) ≤ 24, N_ϕ = 2(⌈1.5πq⌉ + 8) ≤ 48, q = R/√λ₁:

* wide cloud (√λ₀ > 3R): pole along ũ = E[u | ρ = 0] = ū − Kρ̄, so the kink is the equator;
  Gauss–Legendre in w = cos θ on [−1, 0] and [0, 1], trapezoid in ϕ (density smooth on the sphere).
* one thin direction (√λ₀ ≤ 3R ≤ 9√λ₁): pole along the thin axis, signed so that ρ̄₀ ≥ 0. With
  n̂ = (w, s cos ϕ, s sin ϕ), s = √(1−w²), dA = R² dw dϕ and the density factorises,
  p = N(Rw − ρ̄₀; λ₀) · N(Rs cos ϕ − ρ̄₁; λ₁) · N(Rs sin ϕ − ρ̄₂; λ₂). The first factor
  h(w) = φ((w − a)/b)/(R b), a = ρ̄₀/R, b = √λ₀/R, is integrated exactly by importance mapping:
  Z = ∫₋₁¹ h dw = [Φ(β) − Φ(α)]/R, α = (−1−a)/b, β = (1−a)/b, and ∫ h F dw = Z ∫₀¹ F(w(y)) dy with
  w(y) = a + b Φ⁻¹(Φ(α) + y(Φ(β) − Φ(α))), in log space (``log_ndtr``, ``ndtri_exp``). y is then
  substituted y = (1 − cos πξ)/2 (the kink through the poles makes the latitude integral behave
  like √(1−w²) at the ends) and split at the two latitudes where the kink circle is tangent to a
  latitude circle; on each latitude circle ϕ is split at the two kink roots
  cos(ϕ − ϕᵤ) = −w ũ₀/(s|ũ⊥|) and integrated by Gauss–Legendre on each arc.
* a patch (√λ₁ < R/3: two or three sigmas small compared with R): the density on the sphere lives
  around n* = argmax p(Rn̂), found exactly from the trust-region secular equation
  (R²C⁻¹ − x) n* = R C⁻¹ρ̄. With the tangent Hessian H of (Rn̂ − ρ̄)ᵀC⁻¹(Rn̂ − ρ̄) at n*, whitened
  polar coordinates ξ = H^{-1/2} r (cos ψ, sin ψ) about n* (exponential map, dA = R² sin θ/θ dξ,
  θ = |ξ| ≤ π), r mapped by the Rayleigh CDF with u = v², Gauss–Legendre in v, trapezoid in ψ. The
  mirror image of n* through the plane normal to the major axis (the second maximum when the cloud
  sits inside a large sphere: its tails cross the sphere on both sides) gets the same treatment,
  and each patch is weighted by its share q_k/(q₁+q₂) of the two patch Gaussians (a partition of
  unity, so the sum is exact).

Measured against the straight-line 2-D Pc on fast encounters (where the two must agree; tests
test_nc3d_against_montecarlo.py), R/σ_min from 0.005 to 12: |Nc/Pc − 1| ≤ 1e-6 (the remaining
difference is the physics of curved motion); R ≈ 17σ_min: 2e-4; the patch branch converges only
algebraically when the flux kink runs through the patch (3e-3 at R ≈ 40σ_min). On the fixture
scenarios' perturbed events, against the same rate with 96 × 192 sphere nodes: ≤ 2e-7 for the
wide clouds, but up to 4e-6–1.2e-5 for the LEO events on the thin-axis rule (R/σ₀ ≈ 0.3–0.5,
the y integral converging only algebraically past the kink tangencies) and 3e-5 for the slow GEO
one; its rate also jumps by up to 5e-5 where a three-panel layout becomes one panel (a middle
panel narrower than 0.1). Known, left: more nodes there would cost proportionally.

Time window and integration
---------------------------
The window is where the sphere and the relative position cloud overlap: with the sphere-inflated
Mahalanobis distance M²(t) = ρ̄ᵀ (C_ρρ + R² I)⁻¹ ρ̄, the contiguous interval around the local minimum
nearest TCA where M²(t) ≤ M²_min + k² (k = ``sigma_window`` = 5 by default: the rate at the edges is
≤ exp(−k²/2) ≈ 4e-6 of its peak for a Gaussian-shaped rate, the neglected tail ≈ 6e-7 relative).
It is found by a 161-point scan that starts at ±4·(k σ_z + R)/|ū| (linear-motion estimate,
σ_z = √(ẑᵀC_ρρẑ) along the relative velocity), widens when the interval touches the scan edge, and
zooms until the interval holds ≥ 30 scan points; it never exceeds ± half the shorter orbital period
(a later pass is another conjunction, with its own TCA). The rate is then integrated by adaptive
Gauss–Kronrod (G7/K15) panels, starting with at least 8 panels of at most two rate-peak widths τ
(τ ≈ σ_z|ρ / |ū|, milliseconds for fast LEO, hours for GEO; 15 nodes per 2τ resolve a Gaussian
pulse to ~1e-12) and bisecting the panels with the largest error estimate |K15 − G7| until the
total error is below ``rtol``·Nc (or ``atol``).

Compact encounters first try fixed rules. A-priori classification (``_compact``): the window is
shorter than 1 % of the orbital period (the relative motion is nearly straight and the rate a
near-Gaussian pulse), or the cloud is wide compared with the sphere (σ_min > 3.05 R at all
sampled times: every rate evaluation uses the velocity-pole rule, so the rate is smooth in time),
and the window is at most 16 rate-peak widths long. Each rule gives a pair Q_low, Q_high with
|Q_high − Q_low| as the error estimate of Q_low; Nc = Q_high is accepted when that estimate is below
0.1·rtol·Nc, else the next rule runs:

1. wide clouds only, Gaussian-pulse rule (``_gauss_pulse_many``): with t = t₀ + σx from the
   parabola of M²(t) at the scan minimum, Nc = σ ∫ h(x) e^{−x²/2} dx over the window with
   h = Ṅc e^{x²/2} nearly constant, by the 8- and 12-node Gauss rules of the truncated normal
   weight on the window (Stieltjes procedure on a 64-point discretisation, Golub–Welsch);
   20 rate evaluations. A shape check (h within a factor 10 over the nodes) keeps it from
   accepting a pulse it does not sample (e.g. a narrow entry pulse off the window centre).
2. Gauss–Legendre rules of 20 and 30 nodes on the window (``_pulse_many``; 50 evaluations;
   measured ~1e-10·Nc on the fast fixtures, within 3e-11 of an adaptive reference at rtol 1e-11).
3. the adaptive panels above (e.g. when the sphere rule's node layout changes between time points
   and the rate is not smooth at the 1e-7 level, or over long curved windows).

How tight the time rules need to be: the sphere rule at the node counts above is itself accurate
to about 1e-5 of Nc, not better. Measured against the same integral with a 96 × 192-node sphere
rule at 200 Gauss–Legendre times: up to 3e-5 on the slow GEO scenario, 1.2e-5 on the LEO event
sequence, 8e-6 on leo_high_pc, ≤ 1e-7 on the fast and wide-cloud ones. The acceptance limits
above (0.1·rtol for the fixed rules, rtol for the panels) keep the time-integration error, ≤ 5e-6
on the bench/batch.py mix against an rtol = 1e-10 integration of the same rate, below that. They
were 0.01·rtol and panels of one τ; those bought digits of the time integral that the rate does not
have, at 1.35× the rate evaluations.

All are the same curvilinear integral over the same window. On the bench/batch.py mix every
result is within 2e-9 of the per-event loop implementation of the rules before nc3d_many.

Many events (``nc3d_many``; ``nc3d`` with the automatic window uses the same code): every step is
vectorised across events in chunks of 256 — checks and covariance repair, periods, the window scans
(all events still scanning in one round), sphere-node counts, the pulse rules (all events with the
same node counts in one rate evaluation) and the adaptive panels (each round evaluates the new
panels of every unfinished event at once, and bisects per event by segment sums). Errors are per
event. The moments (ρ̄, ū, C at time t) are interpolated from exact two-body state + STM
propagation at 16, 32 or 64 Chebyshev points of the interval (``_smooth_spans``: the fewest points
whose Bernstein-ellipse bound reaches ~1e-15 given the eccentricity and the interval in mean
anomaly; exact propagation otherwise), so a scan of 161 points costs 16 Kepler solves; the fit of
an event's first scan round (or of its last widening) also serves its zoom rounds and the final
window (``_FitBook``), 30 instead of 57 moment evaluations per event on the mix. The sphere
rate is written as three quadratic forms in the node directions; for the velocity-pole rule the
node pattern is fixed and all forms of all time points are one BLAS product.

Cost (bench/nc3d.py, CPU, the 2-core development machine, noisy): on the 1400-event
bench/batch.py mix about 1.4 ms per event in numpy. The thin-axis rule's rate is not smooth in
time at the 1e-8 level (its nodes follow the moving kink), so those events need the 50-point rule
or adaptive panels; a cheaper sphere rule would move Nc by its own error (~1e-5 there), beyond
the regression tolerance.

Limits (known, not handled): the covariance is Cartesian and linearly propagated, so the curved
"banana" of a very long along-track uncertainty (tens of km) is represented by its tangent line —
equinoctial-element propagation would be needed for that; Nc counts entries within ± half the
shorter orbital period only (a later pass is another conjunction).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import numpy as np

from rmm.constants import MU_EARTH
from rmm.errors import CovarianceError, GeometryError, RmmError
from rmm.geometry import kepler
from rmm.geometry.kepler import orbit_period

# Gauss–Kronrod 7/15 nodes on [-1, 1] (Kronrod nodes; the Gauss nodes are the odd-indexed ones).
_XK = np.array([
    -0.991455371120812639206854697526329, -0.949107912342758524526189684047851,
    -0.864864423359769072789712788640926, -0.741531185599394439863864773280788,
    -0.586087235467691130294144845693013, -0.405845151377397166906606412076961,
    -0.207784955007898467600689403773245, 0.0,
    0.207784955007898467600689403773245, 0.405845151377397166906606412076961,
    0.586087235467691130294144845693013, 0.741531185599394439863864773280788,
    0.864864423359769072789712788640926, 0.949107912342758524526189684047851,
    0.991455371120812639206854697526329])
_WK = np.array([
    0.022935322010529224963732008058970, 0.063092092629978553290700663189204,
    0.104790010322250183839876322541518, 0.140653259715525918745189590510238,
    0.169004726639267902826583426598550, 0.190350578064785409913256402421014,
    0.204432940075298892414161999234649, 0.209482141084727828012999174891714,
    0.204432940075298892414161999234649, 0.190350578064785409913256402421014,
    0.169004726639267902826583426598550, 0.140653259715525918745189590510238,
    0.104790010322250183839876322541518, 0.063092092629978553290700663189204,
    0.022935322010529224963732008058970])
_WG = np.array([
    0.129484966168869693270611432679082, 0.279705391489276667901467771423780,
    0.381830050505118944950369775488975, 0.417959183673469387755102040816327,
    0.381830050505118944950369775488975, 0.279705391489276667901467771423780,
    0.129484966168869693270611432679082])

_SCAN_POINTS = 161
_CHUNK_NODES = 2_000_000  # time points × sphere nodes per vectorised rate evaluation


@dataclass
class Nc3dResult:
    """Expected collision count of one event (arrays of per-event values for batch input).

    nc: expected number of collisions over the window; pc: 1 − exp(−nc) (Poisson, see module doc);
    window: (t_start, t_stop) [s from TCA]; rate_peak_time [s from TCA]; rate_peak [1/s];
    t, rate: the integration nodes (sorted) and Ṅc there [1/s] (for plots; a list per event for batch
    input); error: the integration error estimate (upper bound of |K15 − G7| summed over panels);
    n_rate_evals: time points evaluated; sphere_nodes: nodes per time point; cov_repaired:
    (object 1, object 2) covariance not positive semidefinite, eigen-clipped (see _check_cov).
    """

    nc: np.ndarray | float
    pc: np.ndarray | float
    window: tuple
    rate_peak_time: np.ndarray | float
    rate_peak: np.ndarray | float
    t: np.ndarray | list = field(repr=False)
    rate: np.ndarray | list = field(repr=False)
    error: np.ndarray | float = 0.0
    n_rate_evals: np.ndarray | int = 0
    sphere_nodes: np.ndarray | int = 0
    cov_repaired: tuple = (False, False)


def nc3d(r1, v1, cov1, r2, v2, cov2, hbr, *, window=None, sigma_window: float = 5.0,
         rtol: float = 1e-5, atol: float = 1e-15, max_panels: int = 4000,
         mu: float = MU_EARTH) -> Nc3dResult:
    """Expected number of collisions of two objects over the encounter window (see module doc).

    r, v: (...,3) inertial states at TCA [m, m/s]; cov: (...,6,6) inertial covariances [m², m²/s,
    m²/s²]; hbr: (...) hard-body radius [m]; window: optional (t_start, t_stop) [s from TCA],
    chosen automatically when None. A leading batch axis gives per-event arrays.
    Raises GeometryError (non-elliptic orbit; zero HBR is allowed and gives 0) and CovarianceError
    (non-finite covariance, negative variance); a covariance that is not positive semidefinite is
    repaired and reported in ``cov_repaired``.
    """
    r1, v1, r2, v2 = (np.asarray(x, dtype=float) for x in (r1, v1, r2, v2))
    cov1, cov2 = np.asarray(cov1, dtype=float), np.asarray(cov2, dtype=float)
    hbr = np.asarray(hbr, dtype=float)
    batch = np.broadcast_shapes(r1.shape[:-1], v1.shape[:-1], r2.shape[:-1], v2.shape[:-1],
                                cov1.shape[:-2], cov2.shape[:-2], hbr.shape)
    if window is None:          # the vectorised machinery of nc3d_many
        res = nc3d_many(r1, v1, cov1, r2, v2, cov2, hbr, sigma_window=sigma_window, rtol=rtol,
                        atol=atol, max_panels=max_panels, mu=mu)
        for x in res:
            if isinstance(x, RmmError):
                raise x
        if batch == ():
            return res[0]
    elif batch == ():
        return _nc3d_one(r1, v1, cov1, r2, v2, cov2, float(hbr), window, sigma_window, rtol,
                         atol, max_panels, mu)
    else:
        args = [np.broadcast_to(x, batch + x.shape[x.ndim - k:]).reshape((-1,) + x.shape[x.ndim - k:])
                for x, k in ((r1, 1), (v1, 1), (cov1, 2), (r2, 1), (v2, 1), (cov2, 2))]
        h = np.broadcast_to(hbr, batch).ravel()
        res = [_nc3d_one(*(a[i] for a in args), float(h[i]), window, sigma_window, rtol, atol,
                         max_panels, mu) for i in range(h.size)]

    def stack(name):
        return np.array([getattr(x, name) for x in res]).reshape(batch + (-1,) * (name == "window"))

    return Nc3dResult(
        nc=stack("nc"), pc=stack("pc"),
        window=(stack("window")[..., 0], stack("window")[..., 1]),
        rate_peak_time=stack("rate_peak_time"), rate_peak=stack("rate_peak"),
        t=[x.t for x in res], rate=[x.rate for x in res], error=stack("error"),
        n_rate_evals=stack("n_rate_evals"), sphere_nodes=stack("sphere_nodes"),
        cov_repaired=[x.cov_repaired for x in res])


# --------------------------------------------------------------------------------------------
# Many events at once (nc3d_many; nc3d with the automatic window uses the same code)
# --------------------------------------------------------------------------------------------

_EVENT_CHUNK = 256           # events per pass (bounds the events × scan points × 6 × 6 arrays)
_RATE_CHUNK_NODES = 32768   # time points × sphere nodes per sphere_rate call (cache-sized)
_SCIPY_NDTR_EVENTS = 8       # from this many events on, Φ comes from scipy (import ~0.2 s once)


def nc3d_many(r1, v1, cov1, r2, v2, cov2, hbr, *, sigma_window: float = 5.0, rtol: float = 1e-5,
              atol: float = 1e-15, max_panels: int = 4000,
              mu: float = MU_EARTH) -> list[Nc3dResult | RmmError]:
    """nc3d of N events at once (automatic windows): element i is nc3d(event i)'s result, or the
    GeometryError / CovarianceError that nc3d(event i) raises (a bad event never fails the others).

    r, v: (N,3) inertial states at TCA [m, m/s]; cov: (N,6,6) [m², m²/s, m²/s²]; hbr: (N,) [m].
    Every step (checks, window scans, sphere-node counts, pulse rule, adaptive panels) runs on
    arrays of events; the rates of all events with the same sphere-node counts are evaluated in
    one vectorised call per round."""
    r1, v1, r2, v2 = (np.asarray(x, dtype=float) for x in (r1, v1, r2, v2))
    cov1, cov2 = np.asarray(cov1, dtype=float), np.asarray(cov2, dtype=float)
    hbr = np.asarray(hbr, dtype=float)
    batch = np.broadcast_shapes(r1.shape[:-1], v1.shape[:-1], r2.shape[:-1], v2.shape[:-1],
                                cov1.shape[:-2], cov2.shape[:-2], hbr.shape)
    r1, v1, r2, v2 = (np.broadcast_to(x, batch + x.shape[-1:]).reshape(-1, x.shape[-1])
                      for x in (r1, v1, r2, v2))
    cov1, cov2 = (np.broadcast_to(c, batch + c.shape[-2:]).reshape((-1,) + c.shape[-2:])
                  for c in (cov1, cov2))
    hbr = np.broadcast_to(hbr, batch).ravel()
    fast_ndtr = hbr.size >= _SCIPY_NDTR_EVENTS
    out: list = []
    for s in range(0, hbr.size, _EVENT_CHUNK):
        sl = slice(s, s + _EVENT_CHUNK)
        out += _many_chunk(r1[sl], v1[sl], cov1[sl], r2[sl], v2[sl], cov2[sl], hbr[sl],
                           sigma_window, rtol, atol, max_panels, mu, fast_ndtr)
    return out


@dataclass
class _Events:
    """Valid events (M of them), arrays with a leading event axis."""

    r1: np.ndarray
    v1: np.ndarray
    c1: np.ndarray
    r2: np.ndarray
    v2: np.ndarray
    c2: np.ndarray
    hbr: np.ndarray
    mu: float
    fast_ndtr: bool = False
    smooth_span: np.ndarray | None = None   # (M,) longest interval interpolated (_smooth_spans)
    lo: np.ndarray | None = None            # (M,) interval of the rate evaluations (set once the
    hi: np.ndarray | None = None            # windows are known: the window and TCA)
    fit: tuple | None = None                # chebyshev_fit of the moments on [lo, hi]

    def __post_init__(self):
        self.smooth_span = np.minimum(_smooth_spans(self.r1, self.v1, self.mu),
                                      _smooth_spans(self.r2, self.v2, self.mu))

    def moments_on(self, ev: np.ndarray, t: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                   position_only: bool = False):
        """`moments` at t (m, K) inside [lo, hi] (m,): exact at 16, 32 or 64 Chebyshev points of
        the interval (the fewest that reach ~1e-15 there, _smooth_spans) and interpolated from
        them; exact at every point where even 64 would not do."""
        fit = self.chebyshev_fit(ev, lo, hi, position_only)
        return self.interpolate(fit, np.arange(ev.size), t)

    def chebyshev_fit(self, ev: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                      position_only: bool = False):
        """Chebyshev coefficients of the moments of events `ev` on [lo, hi] (see moments_on):
        (ev, lo, hi, points per row (0: exact), {points: (rows, coefficient arrays)})."""
        span = (hi - lo) / self.smooth_span[ev]          # in units of the 16-point limit
        points = np.zeros(ev.size, int)
        for n in sorted(_CHEB_RULES, reverse=True):
            points[span <= _CHEB_RULES[16][2] / _CHEB_RULES[n][2]] = n
        groups = {}
        for n in np.unique(points[points > 0]):
            rows = np.flatnonzero(points == n)
            x, op, _ = _CHEB_RULES[n]
            mid, half = 0.5 * (lo[rows] + hi[rows]), 0.5 * (hi[rows] - lo[rows])
            values = self.moments(ev[rows], mid[:, None] + half[:, None] * x, position_only)
            coef = [op @ v.reshape(rows.size, n, -1) for v in values]
            if not position_only:      # the position block alone, for `interpolate(positions=)`
                coef.append(np.ascontiguousarray(coef[2][:, :, _POSITION_BLOCK]))
            groups[int(n)] = (rows, coef)
        return ev, lo, hi, points, groups, position_only

    def interpolate(self, fit, rows: np.ndarray, t: np.ndarray, positions: bool = False):
        """Moments at t (m, K) of the rows `rows` (m,) of a chebyshev_fit; with `positions` only
        ρ̄ and the 3×3 C_ρρ (u is then None)."""
        ev, lo, hi, points, groups, position_only = fit
        positions = positions or position_only
        d = 3 if positions else 6
        rho, u = np.empty(t.shape + (3,)), None if positions else np.empty(t.shape + (3,))
        cov = np.empty(t.shape + (d, d))
        where = np.full(ev.size, -1)
        for n in np.unique(points[rows]):
            mine = np.flatnonzero(points[rows] == n)
            sub = rows[mine]
            if n == 0:
                r, v, c = self.moments(ev[sub], t[mine], positions)
                rho[mine], cov[mine] = r, c
                if u is not None:
                    u[mine] = v
                continue
            grows, coef = groups[int(n)]
            where[grows] = np.arange(grows.size)
            k = where[sub]
            mid, half = 0.5 * (lo[sub] + hi[sub]), 0.5 * (hi[sub] - lo[sub])
            x = (t[mine] - mid[:, None]) / np.where(half > 0, half, 1.0)[:, None]
            basis = _chebyshev_basis(np.clip(x, -1.0, 1.0), n)
            rho[mine] = (basis @ coef[0][k]).reshape(x.shape + (3,))
            if positions:
                cov[mine] = (basis @ coef[-1][k]).reshape(x.shape + (3, 3))
                continue
            u[mine] = (basis @ coef[1][k]).reshape(x.shape + (3,))
            cov[mine] = (basis @ coef[2][k]).reshape(x.shape + (6, 6))
        return rho, u, cov

    def moments(self, ev: np.ndarray, t: np.ndarray, position_only: bool = False):
        """Relative mean position, velocity, covariance of events `ev` (m,) at times t (m, K):
        (m, K, 3), (m, K, 3), (m, K, 6, 6) (or (m, K, 3, 3) with `position_only`)."""

        r0 = np.stack([self.r1[ev], self.r2[ev]])[:, :, None, :]     # (2, m, 1, 3)
        v0 = np.stack([self.v1[ev], self.v2[ev]])[:, :, None, :]
        rt, vt, phi = kepler.propagate_stm(r0, v0, t[None], mu=self.mu)
        c = np.stack([self.c1[ev], self.c2[ev]])[:, :, None]           # (2, m, 1, 6, 6)
        if position_only:
            phi = phi[..., :3, :]
        cov_i = phi @ c @ np.swapaxes(phi, -1, -2)
        cov = cov_i[0] + cov_i[1]
        return rt[1] - rt[0], vt[1] - vt[0], 0.5 * (cov + np.swapaxes(cov, -1, -2))

    def rates(self, ev: np.ndarray, t: np.ndarray, nq: tuple[int, int]) -> np.ndarray:
        """Ṅc (m, K) [1/s] of events `ev` (m,) that share the sphere-node counts nq, at t (m, K)."""
        rho, u, cov = (x.reshape((t.size,) + x.shape[2:]) for x in self.interpolate(self.fit, ev, t))
        hbr = np.repeat(self.hbr[ev], t.shape[1])
        out = np.empty(t.size)
        step = max(1, _RATE_CHUNK_NODES // (nq[0] * nq[1]))          # time points per call
        for s in range(0, t.size, step):
            sl = slice(s, s + step)
            out[sl] = sphere_rate(rho[sl], u[sl], cov[sl], hbr[sl], nq, fast_ndtr=self.fast_ndtr)
        return out.reshape(t.shape)


_POSITION_BLOCK = np.array([0, 1, 2, 6, 7, 8, 12, 13, 14])   # C_ρρ in a flattened 6×6


# Chebyshev points of the first kind on [−1, 1] and the matrix from values there to Chebyshev
# coefficients (discrete orthogonality: c_k = (2 − δ_k0)/K Σ_j f_j cos kθ_j, θ_j = π(j + ½)/K)
def _chebyshev_rule(n: int):
    """(points (n,), values → coefficients matrix (n, n), Bernstein margin) of n-point Chebyshev
    interpolation: points of the first kind x_j = cos θ_j, θ_j = π(j + ½)/n; coefficients
    c_k = (2 − δ_k0)/n Σ_j f_j cos kθ_j (discrete orthogonality); the margin y is the distance
    d/θ of the nearest singularity (in half-widths of the interval) for which the error bound
    ρ^−n, ρ = y + √(y² + 1), is 1e-15."""
    theta = np.pi * (np.arange(n) + 0.5) / n
    op = (2.0 / n) * np.cos(np.arange(n)[:, None] * theta[None, :])
    op[0] *= 0.5
    rho = 10.0 ** (15.0 / n)
    return np.cos(theta), op, 0.5 * (rho - 1.0 / rho)


_CHEB_RULES = {n: _chebyshev_rule(n) for n in (16, 32, 64)}   # margins 4.27, 1.30, 0.57
_CHEB_MARGIN = _CHEB_RULES[16][2]


def _chebyshev_basis(x: np.ndarray, n: int) -> np.ndarray:
    """T_0..T_{n−1} at x (...,) → (..., n) by T_{k+1} = 2x T_k − T_{k−1}."""
    out = np.empty((n,) + x.shape)                   # contiguous per k for the recurrence
    out[0] = 1.0
    out[1] = x
    two_x = 2 * x
    for k in range(2, n):
        np.multiply(two_x, out[k - 1], out=out[k])
        out[k] -= out[k - 2]
    return np.moveaxis(out, 0, -1).copy()


def _smooth_spans(r: np.ndarray, v: np.ndarray, mu: float) -> np.ndarray:
    """Longest time interval [s] on which 16-point Chebyshev interpolation of two-body motion (and
    of anything analytic in it: the STM, the propagated covariance) is accurate to ~1e-15 (32 and
    64 points reach 4.27/1.30 and 4.27/0.57 times further, _chebyshev_rule).

    The state is an analytic function of the mean anomaly M whose nearest complex singularity
    (where dM/dE = 1 − e cos E = 0, at perigee) lies d = arccosh(1/e) − √(1 − e²) off the real
    axis. On an interval of half-width θ = n Δt/2 the interpolation error decays like ρ^−16 with
    ρ = d/θ + √((d/θ)² + 1) (Bernstein ellipse); d/θ >= 4.3 gives ρ >= 8.7, ρ^−16 <= 1e-15."""
    rn = np.linalg.norm(r, axis=1)
    v2 = np.einsum("ni,ni->n", v, v)
    ecc = ((v2 - mu / rn)[:, None] * r - np.einsum("ni,ni->n", r, v)[:, None] * v) / mu
    e = np.clip(np.linalg.norm(ecc, axis=1), 1e-12, 1 - 1e-12)
    d = np.arccosh(1 / e) - np.sqrt(1 - e * e)
    alpha = 2 / rn - v2 / mu
    n = np.sqrt(mu * np.maximum(alpha, 1e-300) ** 3)
    return np.where(alpha > 0, 2 * d / (_CHEB_MARGIN * n), 0.0)


def _rates_by_nodes(events: _Events, ev: np.ndarray, t: np.ndarray, nq: np.ndarray) -> np.ndarray:
    """Ṅc (m, K) at t (m, K) for events `ev` with per-event node counts nq (m, 2): one
    vectorised call per distinct (N_y, N_ϕ)."""
    out = np.empty(t.shape)
    key = nq[:, 0] * 1000 + nq[:, 1]
    for k in np.unique(key):
        rows = np.flatnonzero(key == k)
        out[rows] = events.rates(ev[rows], t[rows], (int(k // 1000), int(k % 1000)))
    return out


def _many_chunk(r1, v1, cov1, r2, v2, cov2, hbr, k, rtol, atol, max_panels, mu, fast_ndtr):
    errors, (c1, rep1), (c2, rep2), half_period = _check_many(r1, v1, cov1, r2, v2, cov2, hbr, mu)
    ok = np.array([e is None for e in errors], dtype=bool)
    idx = np.flatnonzero(ok)
    out: list = list(errors)
    if idx.size == 0:
        return out
    events = _Events(r1[idx], v1[idx], c1[idx], r2[idx], v2[idx], c2[idx], hbr[idx], mu,
                     fast_ndtr)
    half = half_period[idx]
    lo, hi, tau, shape, book = _choose_windows(events, k, -half, half)
    events.lo, events.hi = np.minimum(lo, 0.0), np.maximum(hi, 0.0)
    events.fit = book.final_fit(events, events.lo, events.hi)
    nq, wide = _sphere_counts_many(events, lo, hi)
    results = _integrate_many(events, lo, hi, tau, shape, wide, half, nq, rtol, atol,
                              max_panels)
    for j, i in enumerate(idx):
        results[j].cov_repaired = (bool(rep1[i]), bool(rep2[i]))
        out[i] = results[j]
    return out


# checks -------------------------------------------------------------------------------------

def _check_many(r1, v1, cov1, r2, v2, cov2, hbr, mu):
    """(per-event error or None, (cov1, repaired1), (cov2, repaired2), half period) with the
    checks and messages of _nc3d_one, in its order (the first failing check names the event)."""
    n = hbr.size
    failures = []                                    # (mask, error factory), first check first
    failures.append((~np.all(np.isfinite(np.concatenate([r1, v1, r2, v2], axis=1)), axis=1),
                     lambda i: GeometryError("nc3d: states must be finite")))
    failures.append((~(np.isfinite(hbr) & (hbr >= 0)), lambda i: GeometryError(
        f"nc3d: hard-body radius must be finite and >= 0, got {float(hbr[i])}")))
    covs = []
    for c, which in ((cov1, "primary"), (cov2, "secondary")):
        fixed, repaired, bad_shape, negative = _check_cov_many(c)
        covs.append((fixed, repaired))
        failures.append((bad_shape, lambda i, w=which: CovarianceError(
            f"nc3d: {w} covariance must be a finite 6x6 matrix")))
        failures.append((negative, lambda i, w=which: CovarianceError(
            f"nc3d: {w} covariance has a negative variance")))
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        periods = [_periods(r, v, mu) for r, v in ((r1, v1), (r2, v2))]
    for p in periods:
        failures.append((~np.isfinite(p), lambda i: GeometryError(
            "nc3d: orbit is not elliptic (energy >= 0); two-body Nc needs closed orbits")))
    errors: list = [None] * n
    for mask, make in reversed(failures):            # the first check wins
        for i in np.flatnonzero(mask):
            errors[i] = make(i)
    return errors, covs[0], covs[1], 0.5 * np.minimum(periods[0], periods[1])


def _check_cov_many(c: np.ndarray):
    """Vectorised _check_cov: (symmetric, repaired covariances (N,6,6); repaired, bad shape or
    non-finite, negative variance (N,) bool)."""
    n = c.shape[0]
    if c.shape[1:] != (6, 6):
        return np.zeros((n, 6, 6)), np.zeros(n, bool), np.ones(n, bool), np.zeros(n, bool)
    bad = ~np.all(np.isfinite(c), axis=(1, 2))
    c = np.where(bad[:, None, None], np.eye(6), c)
    c = 0.5 * (c + np.swapaxes(c, 1, 2))
    d = np.diagonal(c, axis1=1, axis2=2)
    negative = np.any(d < 0, axis=1) & ~bad
    s = np.sqrt(np.maximum(d, 0.0))
    inv = np.where(s > 0, 1 / np.where(s > 0, s, 1.0), 0.0)
    corr = c * inv[:, :, None] * inv[:, None, :]
    lam, vec = np.linalg.eigh(corr)
    repaired = (lam[:, 0] < -1e-12) & ~bad & ~negative
    fixed = (vec * np.maximum(lam, 0.0)[:, None, :]) @ np.swapaxes(vec, 1, 2)
    fixed = fixed * s[:, :, None] * s[:, None, :]
    return np.where(repaired[:, None, None], fixed, c), repaired, bad, negative


def _periods(r: np.ndarray, v: np.ndarray, mu: float) -> np.ndarray:
    """Orbital periods (N,) [s]; NaN where the orbit is not elliptic (energy >= 0)."""
    return orbit_period(r, v, mu, open_orbits="nan")


# window ---------------------------------------------------------------------------------------

def _choose_windows(events: _Events, k: float, lo_limit: np.ndarray, hi_limit: np.ndarray):
    """Vectorised _choose_window (automatic windows): (t_start, t_stop, rate-width estimate),
    each (M,). Every scan round evaluates all events still scanning at once."""
    m = events.hbr.size
    u = events.v2 - events.v1
    speed = np.linalg.norm(u, axis=1)
    cpp = (events.c1 + events.c2)[:, :3, :3]
    z = u / np.where(speed > 0, speed, 1.0)[:, None]
    sig_z = np.sqrt(np.einsum("ni,nij,nj->n", z, cpp, z))
    trace = np.trace(cpp, axis1=1, axis2=2)
    a = cpp + (1e-12 * trace + 1e-300)[:, None, None] * np.eye(3)
    with np.errstate(divide="ignore"):
        sig_z_cond = 1.0 / np.sqrt(np.einsum("ni,ni->n", z, np.linalg.solve(a, z[..., None])[..., 0]))
        t_lin = np.where(speed > 0, (k * sig_z + events.hbr) / speed, np.inf)
        tau = np.where(speed > 0, sig_z_cond / speed, np.inf)
    lo, hi = np.maximum(-4 * t_lin, lo_limit), np.minimum(4 * t_lin, hi_limit)
    t_all = np.empty((m, _SCAN_POINTS))
    m2_all = np.empty((m, _SCAN_POINTS))
    i_lo, i_hi, i_min = (np.zeros(m, int) for _ in range(3))
    scanning = np.arange(m)
    book = _FitBook(m)
    refit = np.ones(m, bool)
    for _ in range(12):
        if scanning.size == 0:
            break
        t = np.linspace(lo[scanning], hi[scanning], _SCAN_POINTS, axis=-1)
        new = scanning[refit[scanning]]
        if new.size:                   # the first round, and events whose interval grew
            book.add(events, new, lo[new], hi[new])
            refit[new] = False
        m2 = _mahalanobis2_fitted(events, book, scanning, t)
        a_lo, a_hi, a_min = _overlap_intervals(t, m2, k)
        t_all[scanning], m2_all[scanning] = t, m2
        i_lo[scanning], i_hi[scanning], i_min[scanning] = a_lo, a_hi, a_min
        s_lo, s_hi = lo[scanning], hi[scanning]
        grow_lo = (a_lo == 0) & (s_lo > lo_limit[scanning])
        grow_hi = (a_hi == _SCAN_POINTS - 1) & (s_hi < hi_limit[scanning])
        grow = grow_lo | grow_hi
        span = s_hi - s_lo
        done = ~grow & (a_hi - a_lo >= 30)
        zoom = ~grow & ~done
        rows = np.arange(scanning.size)
        new_lo = np.where(grow_lo, np.maximum(s_lo - span, lo_limit[scanning]), s_lo)
        new_hi = np.where(grow_hi, np.minimum(s_hi + span, hi_limit[scanning]), s_hi)
        new_lo = np.where(zoom, t[rows, np.maximum(a_lo - 1, 0)], new_lo)
        new_hi = np.where(zoom, t[rows, np.minimum(a_hi + 1, _SCAN_POINTS - 1)], new_hi)
        lo[scanning], hi[scanning] = new_lo, new_hi
        # a zoomed interval lies inside the one already fitted; an exact "fit" (an interval too
        # long for 64 points) is redone on the zoomed interval, which may be short enough
        refit[scanning[grow]] = True
        refit[scanning[book.spans()[2][scanning] == 0]] = True
        scanning = scanning[~done]
    rows = np.arange(m)
    lo = t_all[rows, np.maximum(i_lo - 1, 0)]
    hi = t_all[rows, np.minimum(i_hi + 1, _SCAN_POINTS - 1)]
    # width of the rate peak: where M² is within 1 of its minimum (≈ 2 σ_t for a Gaussian rate)
    j = np.arange(_SCAN_POINTS)
    inside = ((j >= i_lo[:, None]) & (j <= i_hi[:, None])
              & (m2_all <= m2_all[rows, i_min][:, None] + 1.0))
    first = np.argmax(inside, axis=1)
    last = _SCAN_POINTS - 1 - np.argmax(inside[:, ::-1], axis=1)
    w1 = (last - first + 1) * (t_all[:, 1] - t_all[:, 0])
    return lo, hi, np.minimum(0.5 * w1, tau), _pulse_shape(t_all, m2_all, i_min), book


def _pulse_shape(t: np.ndarray, m2: np.ndarray, i_min: np.ndarray):
    """(t₀, σ) (M,) of the Gaussian pulse exp(−M²(t)/2) ∝ exp(−(t − t₀)²/(2σ²)) that the rate
    resembles near its peak: the parabola through M² at the scan minimum and its neighbours,
    M² ≈ M²min + (t − t₀)²/σ². NaN where the minimum is at the scan edge or not a parabola."""
    rows = np.arange(m2.shape[0])
    i = np.clip(i_min, 1, m2.shape[1] - 2)
    y0, y1, y2 = m2[rows, i - 1], m2[rows, i], m2[rows, i + 1]
    h = t[:, 1] - t[:, 0]
    second = y0 - 2 * y1 + y2                                    # h² d²M²/dt²
    with np.errstate(divide="ignore", invalid="ignore"):
        shift = 0.5 * h * (y0 - y2) / second
        sigma = h * np.sqrt(2.0 / second)
    ok = (i == i_min) & (second > 0) & (np.abs(shift) <= h) & (h > 0)
    return np.where(ok, t[rows, i] + shift, np.nan), np.where(ok, sigma, np.nan)


def _mahalanobis2_fitted(events: _Events, book: _FitBook, ev: np.ndarray,
                         t: np.ndarray) -> np.ndarray:
    """Sphere-inflated squared Mahalanobis distance (m, K) of events `ev` at times t (m, K), from
    the moments fitted in `book`."""
    rho, cov = book.positions(events, ev, t)
    c = cov + (events.hbr[ev] ** 2)[:, None, None, None] * np.eye(3)
    return _inverse_form_3x3(c, rho)


class _FitBook:
    """The Chebyshev fits of the full moments (_Events.chebyshev_fit) made by the window scan:
    one per event at a time, on the scan interval of its first round or of its last widening.
    A zoomed interval lies inside it, and so does the final window with TCA (both are inside the
    union of the scanned intervals, which the last widening covers), so neither needs new Kepler
    solves."""

    def __init__(self, m: int):
        self.fits: list = []
        self.which = np.full(m, -1)       # index into fits, per event
        self.row = np.zeros(m, int)       # row within that fit

    def add(self, events: _Events, ev: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> None:
        self.which[ev] = len(self.fits)
        self.row[ev] = np.arange(ev.size)
        self.fits.append(events.chebyshev_fit(ev, lo, hi))

    def spans(self):
        """(lo, hi, points) (M,) of each event's current fit (points 0: exact propagation)."""
        m = self.which.size
        lo, hi, points = np.empty(m), np.empty(m), np.zeros(m, int)
        for f, fit in enumerate(self.fits):
            mine = np.flatnonzero(self.which == f)
            rows = self.row[mine]
            lo[mine], hi[mine], points[mine] = fit[1][rows], fit[2][rows], fit[3][rows]
        return lo, hi, points

    def positions(self, events: _Events, ev: np.ndarray, t: np.ndarray):
        """ρ̄ (m, K, 3) and C_ρρ (m, K, 3, 3) of events `ev` at t (m, K)."""
        rho, cov = np.empty(t.shape + (3,)), np.empty(t.shape + (3, 3))
        for f in np.unique(self.which[ev]):
            mine = np.flatnonzero(self.which[ev] == f)
            rho[mine], _, cov[mine] = events.interpolate(self.fits[f], self.row[ev[mine]],
                                                         t[mine], positions=True)
        return rho, cov

    def final_fit(self, events: _Events, lo: np.ndarray, hi: np.ndarray):
        """One chebyshev_fit of all M events covering [lo, hi] (M,): each event's scan fit when it
        interpolates (16–64 points) and covers the interval, a new fit otherwise."""
        f_lo, f_hi, points = self.spans()
        again = np.flatnonzero(~((points > 0) & (f_lo <= lo) & (f_hi >= hi)))
        if again.size:
            self.add(events, again, lo[again], hi[again])
            f_lo, f_hi, points = self.spans()
        parts: dict[int, list] = {}                  # points: [(events, coefficient arrays)]
        for f, fit in enumerate(self.fits):
            owner = np.full(fit[0].size, -1)         # event of each row still using this fit
            mine = np.flatnonzero(self.which == f)
            owner[self.row[mine]] = mine
            for n, (rows, coef) in fit[4].items():
                keep = owner[rows] >= 0
                if keep.any():
                    parts.setdefault(n, []).append((owner[rows[keep]], [c[keep] for c in coef]))
        groups = {n: (np.concatenate([ev for ev, _ in got]),
                      [np.concatenate(cs) for cs in zip(*(c for _, c in got), strict=True)])
                  for n, got in parts.items()}
        return np.arange(lo.size), f_lo, f_hi, points, groups, False


def _inverse_form_3x3(a: np.ndarray, x: np.ndarray) -> np.ndarray:
    """xᵀ A⁻¹ x for symmetric positive definite 3×3 A (..., 3, 3), x (..., 3): the adjugate over
    the determinant (cofactors), ~30 multiplications instead of a LAPACK solve per matrix."""
    a00, a01, a02 = a[..., 0, 0], a[..., 0, 1], a[..., 0, 2]
    a11, a12, a22 = a[..., 1, 1], a[..., 1, 2], a[..., 2, 2]
    c00, c11, c22 = a11 * a22 - a12 * a12, a00 * a22 - a02 * a02, a00 * a11 - a01 * a01
    c01, c02, c12 = a02 * a12 - a01 * a22, a01 * a12 - a02 * a11, a01 * a02 - a00 * a12
    det = a00 * c00 + a01 * c01 + a02 * c02
    x0, x1, x2 = x[..., 0], x[..., 1], x[..., 2]
    form = (c00 * x0 * x0 + c11 * x1 * x1 + c22 * x2 * x2
            + 2 * (c01 * x0 * x1 + c02 * x0 * x2 + c12 * x1 * x2))
    return form / det


def _overlap_intervals(t: np.ndarray, m2: np.ndarray, k: float):
    """Vectorised _overlap_interval over rows: (i_lo, i_hi, i_min), each (m,).

    The downhill walk from the scan point nearest TCA only ever continues in its first direction
    (the point it came from is higher), so the local minimum is the first point, in that
    direction, whose next neighbour is not lower."""
    m, p = m2.shape
    rows = np.arange(m)
    j = np.arange(p)
    i0 = np.argmin(np.abs(t), axis=1)
    here = m2[rows, i0]
    left = m2[rows, np.maximum(i0 - 1, 0)]
    right = m2[rows, np.minimum(i0 + 1, p - 1)]
    go_left = (i0 > 0) & (left < here)
    go_right = (i0 < p - 1) & (right < np.where(go_left, left, here))
    stop_right = np.ones((m, p), bool)                   # m2[j+1] >= m2[j] (or the last point)
    stop_right[:, :-1] = ~(m2[:, 1:] < m2[:, :-1])
    stop_left = np.ones((m, p), bool)                    # m2[j-1] >= m2[j] (or the first point)
    stop_left[:, 1:] = ~(m2[:, :-1] < m2[:, 1:])
    i_right = np.argmax(stop_right & (j >= i0[:, None]), axis=1)
    i_left = p - 1 - np.argmax((stop_left & (j <= i0[:, None]))[:, ::-1], axis=1)
    i = np.where(go_right, i_right, np.where(go_left, i_left, i0))
    above = m2 > (m2[rows, i] + k * k)[:, None]
    lmask = above & (j < i[:, None])
    rmask = above & (j > i[:, None])
    i_lo = np.where(lmask.any(axis=1), p - np.argmax(lmask[:, ::-1], axis=1), 0)
    i_hi = np.where(rmask.any(axis=1), np.argmax(rmask, axis=1) - 1, p - 1)
    return i_lo, i_hi, i


_WIDE_CLOUD = 3.05  # σ_min / R above which the whole window uses the velocity-pole sphere rule


def _sphere_counts_many(events: _Events, lo: np.ndarray, hi: np.ndarray):
    """Vectorised _sphere_counts: (M, 2) integer (N_y, N_ϕ), and (M,) bool: the position cloud is
    wide compared with the sphere (σ_min > 3.05 R) at all the sampled times, so every rate
    evaluation uses the velocity-pole rule (smooth in time) and the rate is the Gaussian pulse
    p(0; ρ̄(t), C_ρρ(t)) πR² E|u| to within O(R²/σ²)."""
    t = np.linspace(lo, hi, 9, axis=-1)
    t = np.concatenate([t, np.zeros((lo.size, 1))], axis=1)
    _, _, cov = events.interpolate(events.fit, np.arange(lo.size), t, positions=True)
    lam = np.linalg.eigvalsh(cov[..., :3, :3])
    q = events.hbr / np.sqrt(np.maximum(np.min(lam[:, :, 1], axis=1), 1e-300))
    n_y = 6 * np.clip(np.ceil(q / 1.5) + 2, 2, 4).astype(int)
    n_phi = 2 * np.clip(np.ceil(1.5 * np.pi * q) + 8, 8, 24).astype(int)
    wide = np.sqrt(np.min(lam[:, :, 0], axis=1)) > _WIDE_CLOUD * events.hbr
    return np.stack([n_y, n_phi], axis=1), wide


# time integration -------------------------------------------------------------------------------

def _integrate_many(events, lo, hi, tau, shape, wide, half_period, nq, rtol, atol,
                    max_panels) -> list:
    """Nc3dResult per event: zero for HBR = 0; for compact encounters the Gaussian-pulse rule
    (_gauss_pulse_many), else the Gauss–Legendre pulse rule where accepted; adaptive G7/K15
    panels for the others (all vectorised across events)."""
    m = lo.size
    results: list = [None] * m
    zero = events.hbr == 0
    for i in np.flatnonzero(zero):
        t = np.array([lo[i], hi[i]])
        results[i] = Nc3dResult(0.0, 0.0, (float(lo[i]), float(hi[i])), 0.0, 0.0, t,
                                np.zeros(2), 0.0, 0, int(nq[i, 0] * nq[i, 1]))
    compact = np.broadcast_to(_compact(lo, hi, tau, half_period, wide), (m,)) & ~zero
    accepted = np.zeros(m, bool)
    spent = np.zeros(m, int)                     # rate evaluations of rules tried and rejected
    tried = np.flatnonzero(compact & wide & np.isfinite(shape[0]))
    if tried.size:
        _accept(results, accepted, spent, tried, sum(_GAUSS_PULSE_NODES), _gauss_pulse_many(
            events, tried, lo[tried], hi[tried], shape[0][tried], shape[1][tried], nq[tried],
            rtol, atol))
    tried = np.flatnonzero(compact & ~accepted)
    if tried.size:
        _accept(results, accepted, spent, tried, sum(_PULSE_NODES),
                _pulse_many(events, tried, lo[tried], hi[tried], nq[tried], rtol, atol))
    rest = np.flatnonzero(~zero & ~accepted)
    if rest.size:
        got = _adaptive_many(events, rest, lo[rest], hi[rest], tau[rest], nq[rest], rtol, atol,
                             max_panels)
        _accept(results, accepted, spent, rest, 0, got)
    return results


def _accept(results, accepted, spent, tried, cost, got) -> None:
    """Store the results `got` (None: rejected) of events `tried`; a rejected rule's `cost` rate
    evaluations are added to the evaluations of the result that is finally accepted."""
    for j, i in enumerate(tried):
        if got[j] is None:
            spent[i] += cost
        else:
            got[j].n_rate_evals += int(spent[i])
            results[i], accepted[i] = got[j], True


# Gaussian-pulse rule: Gauss rules for the weight exp(−x²/2) on the window (see _gauss_pulse_many)
_GAUSS_PULSE_NODES = (8, 12)
_GAUSS_PULSE_SPREAD = 10.0
_STIELTJES_POINTS = 64


def _gauss_pulse_many(events, ev, lo, hi, t0, sigma, nq, rtol, atol):
    """Nc over [lo, hi] for pulse-shaped rates, a list (Nc3dResult or None when rejected).

    With t = t₀ + σx (the Gaussian exp(−M²/2) of the window scan, _pulse_shape) the count is
    Nc = σ ∫_{xa}^{xb} h(x) e^{−x²/2} dx,  h(x) = Ṅc(t₀ + σx) e^{x²/2},
    and h is nearly constant (exactly so for a Gaussian pulse of the estimated width). The Gauss
    rules of 8 and 12 nodes for the weight e^{−x²/2} on [xa, xb] (a truncated normal,
    _truncated_normal_gauss) give Q8 and Q12 = Nc; like the Gauss–Legendre pulse rule it is
    accepted when |Q12 − Q8| <= 0.1·rtol·Nc (or atol). A width off by 10 % leaves
    h = exp(≈0.09 x²), which the 8-node rule integrates to ~1e-8, the 12-node rule to ~1e-12.
    20 rate evaluations instead of the 50 of _pulse_many."""
    xa, xb = (lo - t0) / sigma, (hi - t0) / sigma
    rules = _truncated_normal_gauss(xa, xb, _GAUSS_PULSE_NODES)
    x = np.concatenate([r[0] for r in rules], axis=1)
    t = t0[:, None] + sigma[:, None] * x
    rate = _rates_by_nodes(events, ev, t, nq)
    with np.errstate(over="ignore", invalid="ignore"):
        h = rate * np.exp(0.5 * x * x)
    n8 = _GAUSS_PULSE_NODES[0]
    q8 = sigma * np.sum(rules[0][1] * h[:, :n8], axis=1)
    q12 = sigma * np.sum(rules[1][1] * h[:, n8:], axis=1)
    # the pulse must be the estimated one: h within a factor _GAUSS_PULSE_SPREAD over the nodes
    # (a width off by 15 % gives ~10 at the outermost node); else Q8 and Q12 could agree on a
    # rate they both miss (e.g. a narrow entry pulse off the window centre when R >> σ)
    with np.errstate(divide="ignore", invalid="ignore"):
        spread = np.max(h, axis=1) / np.min(h, axis=1)
    q12 = np.where(spread <= _GAUSS_PULSE_SPREAD, q12, np.nan)
    return _pulse_results(t, rate, q8, q12, lo, hi, nq, rtol, atol)


def _truncated_normal_gauss(xa, xb, counts):
    """Gauss rules (nodes (m, n), weights (m, n)) for the weight e^{−x²/2} on [xa, xb] (m,), for
    each n in `counts`: the weight is discretised by 64-point Gauss–Legendre on the interval
    (exact for it to double precision over ±6), the Stieltjes procedure gives the three-term
    recurrence of its orthonormal polynomials, and the eigen-decomposition of the n×n Jacobi
    matrix gives nodes (eigenvalues) and weights (μ₀ × first eigenvector components²)."""
    xg, wg = _leggauss(_STIELTJES_POINTS)
    mid, half = 0.5 * (xa + xb), 0.5 * (xb - xa)
    x = mid[:, None] + half[:, None] * xg
    w = half[:, None] * wg * np.exp(-0.5 * x * x)
    mu0 = w.sum(axis=1)
    n = max(counts)
    alpha, beta = np.zeros((x.shape[0], n)), np.zeros((x.shape[0], n))
    q_prev, q = np.zeros_like(x), np.ones_like(x) / np.sqrt(mu0)[:, None]
    for k in range(n):
        alpha[:, k] = np.sum(w * x * q * q, axis=1)
        r = (x - alpha[:, k:k + 1]) * q - (beta[:, k:k + 1] * q_prev if k else 0.0)
        if k + 1 < n:
            beta[:, k + 1] = np.sqrt(np.sum(w * r * r, axis=1))
            q_prev, q = q, r / beta[:, k + 1:k + 2]
    out = []
    for c in counts:
        jac = np.zeros((x.shape[0], c, c))
        i = np.arange(c)
        jac[:, i, i] = alpha[:, :c]
        jac[:, i[:-1], i[1:]] = jac[:, i[1:], i[:-1]] = beta[:, 1:c]
        nodes, vec = np.linalg.eigh(jac)
        out.append((nodes, mu0[:, None] * vec[:, 0, :] ** 2))
    return out


def _pulse_many(events, ev, lo, hi, nq, rtol, atol):
    """Vectorised _integrate_pulse: a list (Nc3dResult or None when rejected) per event."""
    mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    x = np.concatenate([xg for xg, _ in _XG_PULSE])
    t = mid[:, None] + half[:, None] * x
    rate = _rates_by_nodes(events, ev, t, nq)
    n20 = _XG_PULSE[0][0].size
    q20 = half * (rate[:, :n20] @ _XG_PULSE[0][1])
    q30 = half * (rate[:, n20:] @ _XG_PULSE[1][1])
    return _pulse_results(t, rate, q20, q30, lo, hi, nq, rtol, atol)


def _pulse_results(t, rate, q_low, q_high, lo, hi, nq, rtol, atol):
    """Results of a pair of fixed rules (Q_high is the answer, |Q_high − Q_low| its error
    estimate), None where that estimate exceeds _PULSE_ACCEPT·rtol·Nc (and atol)."""
    err = np.abs(q_high - q_low)
    limit = np.maximum(_PULSE_ACCEPT * rtol * np.abs(q_high), atol)
    ok = np.all(np.isfinite(rate), axis=1) & np.isfinite(q_high) & (err <= limit)
    order = np.argsort(t, axis=1, kind="stable")
    t = np.take_along_axis(t, order, axis=1)
    rate = np.take_along_axis(rate, order, axis=1)
    t_peak, rate_peak = _pulse_peaks(t, rate)
    nc = np.maximum(q_high, 0.0)
    pc = -np.expm1(-nc)
    out = [None] * lo.size
    for j in np.flatnonzero(ok):
        out[j] = Nc3dResult(nc=float(nc[j]), pc=float(pc[j]), window=(float(lo[j]), float(hi[j])),
                            rate_peak_time=float(t_peak[j]), rate_peak=float(rate_peak[j]),
                            t=t[j], rate=rate[j], error=float(err[j]), n_rate_evals=t.shape[1],
                            sphere_nodes=int(nq[j, 0] * nq[j, 1]))
    return out


def _pulse_peaks(t: np.ndarray, rate: np.ndarray):
    """Vectorised _pulse_peak over rows (sorted t): the log-parabola vertex, else the top node."""
    m, p = t.shape
    rows = np.arange(m)
    i = np.argmax(rate, axis=1)
    c = np.clip(i, 1, p - 2)
    x = np.stack([t[rows, c - 1], t[rows, c], t[rows, c + 1]], axis=1)
    r3 = np.stack([rate[rows, c - 1], rate[rows, c], rate[rows, c + 1]], axis=1)
    with np.errstate(divide="ignore", invalid="ignore"):
        y = np.log(r3)
        d1 = (y[:, 1] - y[:, 0]) / (x[:, 1] - x[:, 0])
        d2 = (y[:, 2] - y[:, 1]) / (x[:, 2] - x[:, 1])
        curv = (d2 - d1) / (x[:, 2] - x[:, 0])
        tv = 0.5 * (x[:, 0] + x[:, 1]) - 0.5 * d1 / curv
        yv = y[:, 1] + (tv - x[:, 1]) * (d1 + curv * (tv - x[:, 0]))
        use = ((i > 0) & (i < p - 1) & np.all(r3 > 0, axis=1) & (curv < 0)
               & (x[:, 0] <= tv) & (tv <= x[:, 2]))
        peak = np.exp(np.maximum(yv, y[:, 1]))
    return (np.where(use, tv, t[rows, i]), np.where(use, peak, rate[rows, i]))


_PANEL_TAUS = 2.0   # initial adaptive panel width in rate-width estimates τ
_MIN_PANELS = 8     # initial adaptive panels at least


def _adaptive_many(events, ev, lo, hi, tau, nq, rtol, atol, max_panels) -> list:
    """Vectorised _integrate (automatic window): adaptive G7/K15 panels for all events at once.
    Each round evaluates the new panels of every unfinished event in one call per node-count
    group, then bisects, per event, the panels carrying the largest errors (as _integrate)."""
    m = ev.size
    n0 = np.clip(np.ceil((hi - lo) / np.maximum(_PANEL_TAUS * tau, 1e-300)), _MIN_PANELS,
                 400).astype(int)
    owner = np.repeat(np.arange(m), n0)                 # initial panels, as np.linspace edges
    j = np.arange(owner.size) - np.repeat(np.cumsum(n0) - n0, n0)
    step = ((hi - lo) / n0)[owner]
    a = lo[owner] + j * step
    b = np.where(j + 1 == n0[owner], hi[owner], lo[owner] + (j + 1) * step)
    p_own, p_a, p_b, p_k, p_e = (np.empty(0, int), np.empty(0), np.empty(0), np.empty(0),
                                 np.empty(0))
    all_own, all_t, all_r = [], [], []
    evals = np.zeros(m, int)
    total = np.zeros(m)
    err = np.zeros(m)
    while owner.size:
        mid, half = 0.5 * (a + b), 0.5 * (b - a)
        t = mid[:, None] + half[:, None] * _XK
        rate = _rates_by_panels(events, ev, owner, t, nq)
        evals += 15 * np.bincount(owner, minlength=m)
        all_own.append(np.repeat(owner, 15))
        all_t.append(t.ravel())
        all_r.append(rate.ravel())
        k15 = half * (rate @ _WK)
        g7 = half * (rate[:, 1::2] @ _WG)
        p_own, p_a, p_b = (np.concatenate([p_own, owner]), np.concatenate([p_a, a]),
                           np.concatenate([p_b, b]))
        p_k, p_e = np.concatenate([p_k, k15]), np.concatenate([p_e, np.abs(k15 - g7)])
        active = np.zeros(m, bool)
        active[owner] = True
        total = np.where(active, np.bincount(p_own, p_k, minlength=m), total)
        err = np.where(active, np.bincount(p_own, p_e, minlength=m), err)
        count = np.bincount(p_own, minlength=m)
        target = np.maximum(rtol * np.abs(total), atol)
        active &= ~((err <= target) | (count >= max_panels))
        split = _panels_to_split(p_own, p_e, active, err - 0.5 * target,
                                 np.minimum(max_panels - count, count))
        sa, sb, owner = p_a[split], p_b[split], p_own[split]
        sm = 0.5 * (sa + sb)
        a, b, owner = np.concatenate([sa, sm]), np.concatenate([sm, sb]), np.concatenate([owner,
                                                                                          owner])
        keep = ~split
        p_own, p_a, p_b, p_k, p_e = p_own[keep], p_a[keep], p_b[keep], p_k[keep], p_e[keep]
    own, t, rate = np.concatenate(all_own), np.concatenate(all_t), np.concatenate(all_r)
    order = np.lexsort((t, own))
    own, t, rate = own[order], t[order], rate[order]
    bounds = np.searchsorted(own, np.arange(m + 1))
    out = []
    nc = np.maximum(total, 0.0)
    for i in range(m):
        ti, ri = t[bounds[i]:bounds[i + 1]], rate[bounds[i]:bounds[i + 1]]
        top = int(np.argmax(ri))
        out.append(Nc3dResult(nc=float(nc[i]), pc=float(-np.expm1(-nc[i])),
                              window=(float(lo[i]), float(hi[i])), rate_peak_time=float(ti[top]),
                              rate_peak=float(ri[top]), t=ti, rate=ri, error=float(err[i]),
                              n_rate_evals=int(evals[i]), sphere_nodes=int(nq[i, 0] * nq[i, 1])))
    return out


def _rates_by_panels(events, ev, owner, t, nq):
    """Ṅc (P, 15) at the nodes t (P, 15) of panels owned by local events `owner` (P,)."""
    return _rates_by_nodes(events, ev[owner], t, nq[owner])


def _panels_to_split(owner, err, active, excess, cap):
    """Mask of the panels to bisect: per active event, its panels by decreasing error, as many as
    needed for the rest to carry less than `excess` (err − target/2), at least one, at most `cap`
    (the bisection rule of _integrate, for all events at once)."""
    sel = np.flatnonzero(active[owner])
    split = np.zeros(owner.size, bool)
    if sel.size == 0:
        return split
    order = sel[np.lexsort((-err[sel], owner[sel]))]   # by event, then error descending
    own, e = owner[order], err[order]
    start = np.searchsorted(own, own)                  # first position of each event's run
    rank = np.arange(own.size) - start
    cum = np.cumsum(e)
    before = cum - e - (cum[start] - e[start])         # error of the higher-ranked panels
    wanted = 1 + np.bincount(own, (rank >= 1) & (before < excess[own]), minlength=active.size)
    n_split = np.maximum(np.minimum(wanted, cap), 1)
    split[order[rank < n_split[own]]] = True
    return split


# --------------------------------------------------------------------------------------------
# One event
# --------------------------------------------------------------------------------------------

@dataclass
class _Event:
    r1: np.ndarray
    v1: np.ndarray
    c1: np.ndarray
    r2: np.ndarray
    v2: np.ndarray
    c2: np.ndarray
    hbr: float
    mu: float

    def moments(self, t: np.ndarray, position_only: bool = False):
        """Relative mean position, velocity and 6×6 covariance at times t (N,); with
        `position_only` the covariance is the 3×3 position block only (what the window scan and
        the sphere-node counts use: a quarter of the matrix products)."""

        # both objects in one Kepler solve, batch shape (2, N): object 1, object 2
        r0 = np.stack([self.r1, self.r2])[:, None, :]
        v0 = np.stack([self.v1, self.v2])[:, None, :]
        rt, vt, phi = kepler.propagate_stm(r0, v0, t[None, :], mu=self.mu)
        c = np.stack([self.c1, self.c2])[:, None]
        if position_only:
            phi = phi[..., :3, :]
        cov_i = phi @ c @ np.swapaxes(phi, -1, -2)          # (2, n, 6, 6) or (2, n, 3, 3)
        cov = cov_i[0] + cov_i[1]
        return rt[1] - rt[0], vt[1] - vt[0], 0.5 * (cov + np.swapaxes(cov, -1, -2))


def _check_cov(c: np.ndarray, which: str) -> tuple[np.ndarray, bool]:
    """(symmetric covariance, repaired). A covariance that is not positive semidefinite is repaired
    by clipping the negative eigenvalues of its correlation matrix to zero (scale-free between m²
    and m²/s², the remediation CARA applies); negative variances are refused."""
    if c.shape != (6, 6) or not np.all(np.isfinite(c)):
        raise CovarianceError(f"nc3d: {which} covariance must be a finite 6x6 matrix")
    c = 0.5 * (c + c.T)
    d = np.diag(c)
    if np.any(d < 0):
        raise CovarianceError(f"nc3d: {which} covariance has a negative variance")
    s = np.sqrt(d)
    inv = np.where(s > 0, 1 / np.where(s > 0, s, 1.0), 0.0)
    corr = c * np.outer(inv, inv)
    lam, vec = np.linalg.eigh(corr)
    if lam[0] >= -1e-12:
        return c, False
    corr = (vec * np.maximum(lam, 0.0)) @ vec.T
    return corr * np.outer(s, s), True


def _period(r: np.ndarray, v: np.ndarray, mu: float) -> float:
    period = float(orbit_period(r, v, mu, open_orbits="nan"))
    if not period > 0:
        raise GeometryError("nc3d: orbit is not elliptic (energy >= 0); two-body Nc needs closed orbits")
    return period


def _nc3d_one(r1, v1, cov1, r2, v2, cov2, hbr, window, k, rtol, atol, max_panels, mu):
    if not np.all(np.isfinite(np.concatenate([r1, v1, r2, v2]))):
        raise GeometryError("nc3d: states must be finite")
    if not (np.isfinite(hbr) and hbr >= 0):
        raise GeometryError(f"nc3d: hard-body radius must be finite and >= 0, got {hbr}")
    (c1, rep1), (c2, rep2) = _check_cov(cov1, "primary"), _check_cov(cov2, "secondary")
    ev = _Event(r1, v1, c1, r2, v2, c2, hbr, mu)
    half_period = 0.5 * min(_period(r1, v1, mu), _period(r2, v2, mu))
    if window is None:
        lo, hi, tau = _choose_window(ev, k, -half_period, half_period)
        outer = (lo, hi)
    else:
        outer = tuple(float(x) for x in window)
        if not (np.all(np.isfinite(outer)) and outer[1] > outer[0]):
            raise GeometryError(f"nc3d: window must have finite t_start < t_stop, got {window}")
        # a given window still gets fine panels where the overlap (and the rate peak) is
        lo, hi, tau = _choose_window(ev, k, outer[0], outer[1], fixed=True)
    nq = _sphere_counts(ev, lo, hi)
    if hbr == 0:
        t = np.array(outer)
        z = np.zeros_like(t)
        res = Nc3dResult(0.0, 0.0, outer, 0.0, 0.0, t, z, 0.0, 0, nq[0] * nq[1])
    else:
        res, tried = None, 0
        if window is None and _compact(lo, hi, tau, half_period):
            res = _integrate_pulse(ev, lo, hi, nq, rtol, atol)
            tried = sum(_PULSE_NODES)
        if res is None:
            res = _integrate(ev, outer, lo, hi, tau, nq, rtol, atol, max_panels)
            res.n_rate_evals += tried             # a rejected pulse rule still cost its evals
    res.cov_repaired = (rep1, rep2)
    return res


def _mahalanobis2(ev: _Event, t: np.ndarray) -> np.ndarray:
    """Sphere-inflated squared Mahalanobis distance of the relative mean from the origin."""
    rho, _, cov = ev.moments(t, position_only=True)
    c = cov + ev.hbr**2 * np.eye(3)
    return np.einsum("ni,ni->n", rho, np.linalg.solve(c, rho[..., None])[..., 0])


def _choose_window(ev: _Event, k: float, lo_limit: float, hi_limit: float, fixed: bool = False):
    """(t_start, t_stop, rate-width estimate) from the Mahalanobis overlap scan (module doc),
    inside [lo_limit, hi_limit]; `fixed`: scan that whole range from the start (a given window)."""
    u = ev.v2 - ev.v1
    speed = np.linalg.norm(u)
    cpp = (ev.c1 + ev.c2)[:3, :3]
    if speed > 0:
        z = u / speed
        sig_z = np.sqrt(z @ cpp @ z)
        a = cpp + (1e-12 * np.trace(cpp) + 1e-300) * np.eye(3)
        sig_z_cond = 1.0 / np.sqrt(z @ np.linalg.solve(a, z))
        t_lin = (k * sig_z + ev.hbr) / speed
        tau = sig_z_cond / speed
    else:
        t_lin = tau = np.inf
    if fixed:
        lo, hi = lo_limit, hi_limit
    else:
        lo, hi = max(-4 * t_lin, lo_limit), min(4 * t_lin, hi_limit)
    for _ in range(12):
        t = np.linspace(lo, hi, _SCAN_POINTS)
        m2 = _mahalanobis2(ev, t)
        i_lo, i_hi, i_min = _overlap_interval(t, m2, k)
        grow_lo = i_lo == 0 and lo > lo_limit
        grow_hi = i_hi == t.size - 1 and hi < hi_limit
        if grow_lo or grow_hi:
            span = hi - lo
            lo = max(lo - span, lo_limit) if grow_lo else lo
            hi = min(hi + span, hi_limit) if grow_hi else hi
            continue
        if i_hi - i_lo >= 30:
            break
        lo, hi = t[max(i_lo - 1, 0)], t[min(i_hi + 1, t.size - 1)]
    lo, hi = t[max(i_lo - 1, 0)], t[min(i_hi + 1, t.size - 1)]
    # width of the rate peak: where M² is within 1 of its minimum (≈ 2 σ_t for a Gaussian rate)
    inside = np.nonzero(m2[i_lo:i_hi + 1] <= m2[i_min] + 1.0)[0]
    w1 = (inside[-1] - inside[0] + 1) * (t[1] - t[0])
    return float(lo), float(hi), float(min(0.5 * w1, tau))


def _overlap_interval(t: np.ndarray, m2: np.ndarray, k: float):
    """Index range of the contiguous M² <= min + k² interval around the local minimum nearest t=0."""
    i = int(np.argmin(np.abs(t)))
    # walk downhill from TCA to the nearest local minimum
    while True:
        nxt = i
        if i > 0 and m2[i - 1] < m2[nxt]:
            nxt = i - 1
        if i < m2.size - 1 and m2[i + 1] < m2[nxt]:
            nxt = i + 1
        if nxt == i:
            break
        i = nxt
    above = m2 > m2[i] + k * k
    left = np.nonzero(above[:i])[0]
    right = np.nonzero(above[i + 1:])[0]
    i_lo = left[-1] + 1 if left.size else 0
    i_hi = i + right[0] if right.size else m2.size - 1
    return i_lo, i_hi, i


def _sphere_counts(ev: _Event, lo: float, hi: float) -> tuple[int, int]:
    """(N_y, N_ϕ) from q = R/√λ₁ (worst over a few times in the window)."""
    t = np.linspace(lo, hi, 9)
    _, _, cov = ev.moments(np.append(t, 0.0), position_only=True)
    lam = np.linalg.eigvalsh(cov)
    q = ev.hbr / np.sqrt(max(np.min(lam[:, 1]), 1e-300))
    n_y = 6 * int(np.clip(np.ceil(q / 1.5) + 2, 2, 4))
    n_phi = 2 * int(np.clip(np.ceil(1.5 * np.pi * q) + 8, 8, 24))
    return n_y, n_phi


# --------------------------------------------------------------------------------------------
# Time integration
# --------------------------------------------------------------------------------------------

# compact encounters: Gauss–Legendre pair on the whole window (see _integrate_pulse)
_PULSE_NODES = (20, 30)
_PULSE_MAX_DURATION = 0.01   # window length / orbital period below which the pulse rule is tried
_PULSE_MAX_PANELS = 16       # window length / rate-width estimate below which it is tried
_PULSE_ACCEPT = 0.1          # accept when |Q30 − Q20| <= 0.1 rtol Nc (see _integrate_pulse)
_XG_PULSE = [np.polynomial.legendre.leggauss(n) for n in _PULSE_NODES]


def _compact(lo, hi, tau, half_period, wide=False):
    """A-priori classification: the window is a tiny fraction of the orbit (the relative motion is
    nearly straight, the rate a near-Gaussian pulse) or the cloud is `wide` compared with the
    sphere throughout (_sphere_counts_many: the rate is then smooth in time, whatever its
    shape), and the rate peak is not narrow compared with the window (so a fixed rule on the
    whole window resolves it). The pulse rules' own error checks decide after that."""
    span = hi - lo
    return (((span < _PULSE_MAX_DURATION * 2 * half_period) | wide)
            & (span <= _PULSE_MAX_PANELS * tau))


def _integrate_pulse(ev, lo, hi, nq, rtol, atol) -> Nc3dResult | None:
    """Nc over [lo, hi] by two Gauss–Legendre rules (20 and 30 nodes, no shared nodes), all 50 rate
    evaluations in one vectorised call (time nodes × sphere nodes). The 20-node rule integrates a
    Gaussian pulse over ±5.5σ to ~3e-9 and the 30-node rule to ~1e-15 (Bernstein-ellipse bound),
    so |Q30 − Q20| is a (pessimistic) error estimate of Q30. Accepted when it is below
    0.1·rtol·Nc (or atol); None otherwise (the caller then integrates adaptively). On smooth
    pulses the estimate is ~1e-10·Nc (measured on every fast fixture); a rate that is not smooth
    in time (the thin-axis sphere rule's rings crossing the flux-kink tangency between time points)
    gives ~5e-7·Nc, accepted now with Q30 within ~5e-7 of an rtol = 1e-10 integration — well
    inside the sphere rule's own ~1e-5 (module doc); larger estimates go to the adaptive panels,
    which isolate the jump. This is the same curvilinear integral over the same window, only with a rule
    that needs ~3x fewer rate evaluations than the 8-11 G7/K15 panels of the adaptive start."""
    mid, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    ts = [mid + half * x for x, _ in _XG_PULSE]
    rate = rate_at(ev, np.concatenate(ts), nq)
    r20, r30 = rate[:ts[0].size], rate[ts[0].size:]
    q20 = half * float(r20 @ _XG_PULSE[0][1])
    q30 = half * float(r30 @ _XG_PULSE[1][1])
    err = abs(q30 - q20)
    if not (np.all(np.isfinite(rate)) and err <= max(_PULSE_ACCEPT * rtol * abs(q30), atol)):
        return None
    t = np.concatenate(ts)
    order = np.argsort(t)
    t, rate = t[order], rate[order]
    t_peak, rate_peak = _pulse_peak(t, rate)
    nc = float(max(q30, 0.0))
    return Nc3dResult(nc=nc, pc=float(-np.expm1(-nc)), window=(lo, hi),
                      rate_peak_time=t_peak, rate_peak=rate_peak, t=t, rate=rate,
                      error=float(err), n_rate_evals=t.size, sphere_nodes=nq[0] * nq[1])


def _pulse_peak(t: np.ndarray, rate: np.ndarray) -> tuple[float, float]:
    """(time, value) of the rate maximum: the vertex of the parabola through log Ṅc at the
    largest node and its two neighbours (exact for a Gaussian pulse; the 50 nodes alone are ~0.1σ
    apart near the peak), else the largest node."""
    i = int(np.argmax(rate))
    if 0 < i < t.size - 1 and np.all(rate[i - 1:i + 2] > 0):
        x, y = t[i - 1:i + 2], np.log(rate[i - 1:i + 2])
        d1, d2 = (y[1] - y[0]) / (x[1] - x[0]), (y[2] - y[1]) / (x[2] - x[1])
        curv = (d2 - d1) / (x[2] - x[0])            # half the second derivative
        if curv < 0:
            tv = 0.5 * (x[0] + x[1]) - 0.5 * d1 / curv
            if x[0] <= tv <= x[2]:
                yv = y[1] + (tv - x[1]) * (d1 + curv * (tv - x[0]))
                return float(tv), float(np.exp(max(yv, y[1])))
    return float(t[i]), float(rate[i])


def _integrate(ev, outer, lo, hi, tau, nq, rtol, atol, max_panels) -> Nc3dResult:
    """Adaptive G7/K15 over `outer`: panels of width <= 2 tau on the overlap [lo, hi], 8 panels on
    each remaining side of a given window."""
    n0 = int(np.clip(np.ceil((hi - lo) / max(_PANEL_TAUS * tau, 1e-300)), _MIN_PANELS, 400))
    edges = np.linspace(lo, hi, n0 + 1)
    if outer[0] < lo:
        edges = np.concatenate([np.linspace(outer[0], lo, 9)[:-1], edges])
    if outer[1] > hi:
        edges = np.concatenate([edges, np.linspace(hi, outer[1], 9)[1:]])
    lo, hi = outer
    a, b = edges[:-1], edges[1:]
    ts, rs = [], []
    kv, ev_err = np.empty(0), np.empty(0)
    pa, pb = np.empty(0), np.empty(0)
    evals = 0
    while True:
        mid, half = 0.5 * (a + b), 0.5 * (b - a)
        t = (mid[:, None] + half[:, None] * _XK).ravel()
        rate = rate_at(ev, t, nq).reshape(a.size, 15)
        evals += t.size
        ts.append(t)
        rs.append(rate.ravel())
        k15 = half * (rate @ _WK)
        g7 = half * (rate[:, 1::2] @ _WG)
        pa, pb = np.concatenate([pa, a]), np.concatenate([pb, b])
        kv, ev_err = np.concatenate([kv, k15]), np.concatenate([ev_err, np.abs(k15 - g7)])
        total, err = kv.sum(), ev_err.sum()
        if err <= max(rtol * abs(total), atol) or pa.size >= max_panels:
            break
        # bisect the panels carrying the largest errors (at least the worst one)
        target = max(rtol * abs(total), atol)
        order = np.argsort(ev_err)[::-1]
        cum = np.cumsum(ev_err[order])
        n_split = int(np.searchsorted(cum, err - 0.5 * target) + 1)
        n_split = min(n_split, max_panels - pa.size, order.size)
        split = order[:max(n_split, 1)]
        keep = np.ones(pa.size, bool)
        keep[split] = False
        sa, sb = pa[split], pb[split]
        sm = 0.5 * (sa + sb)
        a, b = np.concatenate([sa, sm]), np.concatenate([sm, sb])
        pa, pb, kv, ev_err = pa[keep], pb[keep], kv[keep], ev_err[keep]
    t = np.concatenate(ts)
    rate = np.concatenate(rs)
    order = np.argsort(t)
    t, rate = t[order], rate[order]
    i = int(np.argmax(rate))
    nc = float(max(total, 0.0))
    return Nc3dResult(nc=nc, pc=float(-np.expm1(-nc)), window=(lo, hi),
                      rate_peak_time=float(t[i]), rate_peak=float(rate[i]), t=t, rate=rate,
                      error=float(err), n_rate_evals=evals, sphere_nodes=nq[0] * nq[1])


# --------------------------------------------------------------------------------------------
# Collision rate through the sphere
# --------------------------------------------------------------------------------------------

def rate_at(ev: _Event, t: np.ndarray, nq: tuple[int, int]) -> np.ndarray:
    """Ṅc at times t (N,) [1/s], memory-bounded chunks of the vectorised sphere integral."""
    rho, u, cov = ev.moments(t)
    step = max(1, _CHUNK_NODES // (nq[0] * nq[1]))
    out = np.empty(t.size)
    for s in range(0, t.size, step):
        sl = slice(s, s + step)
        out[sl] = sphere_rate(rho[sl], u[sl], cov[sl], ev.hbr, nq)
    return out


def sphere_rate(rho, u, cov, hbr, nq: tuple[int, int], *, fast_ndtr: bool = False) -> np.ndarray:
    """Inward probability flux through |ρ| = hbr for N Gaussian relative states (module doc, step 3).

    rho, u: (N,3) relative mean position and velocity; cov: (N,6,6) relative covariance; hbr: a
    radius or (N,) radii [m]. fast_ndtr: use scipy's vectorised Φ (batches; its import costs ~0.2 s,
    so a single CLI event uses math.erfc instead).

    Per node three quadratic forms in n̂ are needed (eigenframe of C_ρρ):
      log p(Rn̂) = −½ Σᵢ (R nᵢ − ρ̄ᵢ)²/λᵢ − ½ Σᵢ log 2πλᵢ,
      m = −n̂·ũ − R n̂ᵀKn̂  (E[u | Rn̂] = ū + K(Rn̂ − ρ̄) = ũ + R K n̂),    s² = n̂ᵀ Σ n̂,
    then Ṅc = R² Σ_nodes w p (m Φ(m/s) + s φ(m/s)).
    """
    if fast_ndtr:
        from scipy.special import ndtr
    else:
        from rmm.risk._ndtr import ndtr  # math.erfc for small arrays: no scipy on the CLI path

    R = np.broadcast_to(np.asarray(hbr, dtype=float), rho.shape[:1])
    lam, q = np.linalg.eigh(cov[:, :3, :3])
    lam, mp, u_tilde, gs, sig = _eigenframe(q, lam, rho, u, cov, R)
    return R**2 * _rates_by_rule(R, lam, mp, u_tilde, gs, sig, nq, ndtr)


def _eigenframe(q, lam, rho, u, cov, R):
    """λ clamped, mp, ũ, gs, Σ of sphere_rate (its docstring) from eigh's λ, q."""
    lam = np.maximum(lam, 1e-14 * lam[:, -1:] + 1e-300)
    mp = np.einsum("nji,nj->ni", q, rho)                       # mean in the eigenframe
    sign = np.where(mp[:, 0] < 0, -1.0, 1.0)                   # pole signed so that ρ̄₀ >= 0
    q = q * np.stack([sign, np.ones_like(sign), np.ones_like(sign)], axis=-1)[:, None, :]
    mp[:, 0] *= sign
    mv = np.einsum("nji,nj->ni", q, u)
    qt = np.swapaxes(q, 1, 2)
    cup = qt @ cov[:, 3:, :3] @ q                               # C_uρ in the eigenframe
    cuu = qt @ cov[:, 3:, 3:] @ q
    gain = cup / lam[:, None, :]                                # K = C_uρ C_ρρ⁻¹
    sig = cuu - gain @ np.swapaxes(cup, 1, 2)                   # Σ = C_uu − K C_ρu
    u_tilde = mv - np.einsum("nij,nj->ni", gain, mp)            # E[u | ρ = 0]
    gs = -R[:, None, None] * 0.5 * (gain + np.swapaxes(gain, 1, 2))   # symmetric part of −R K
    return lam, mp, u_tilde, gs, sig


def _rates_by_rule(R, lam, mp, u_tilde, gs, sig, nq, ndtr):
    """Σ w p flux per row by the sphere rule its cloud calls for (module doc)."""
    if R.size == 0:
        return np.empty(0)
    n_y, n_phi = nq
    smooth = np.sqrt(lam[:, 0]) > 3 * R
    patch = ~smooth & (np.sqrt(lam[:, 1]) < R / 3)
    thin = ~smooth & ~patch
    parts = (R, lam, mp, u_tilde, gs, sig)
    rules = ((smooth, _rate_velocity_pole), (thin, _rate_thin_axis), (patch, _rate_patch))
    for rows, rule in rules:
        if rows.all():         # one rule for every row (the usual call): no row selection
            return rule(*parts, n_y, n_phi, ndtr)
    out = np.empty(R.shape)
    for rows, rule in rules:
        if rows.any():
            out[rows] = rule(*(x[rows] for x in parts), n_y, n_phi, ndtr)
    return out


def _flux_sum(log_w, m, s2, ndtr, scratch: bool = False) -> np.ndarray:
    """Σ_nodes exp(log_w) E[max(0, X)], X ~ N(m, s²): m Φ(m/s) + s φ(m/s) (→ max(m, 0) as s → 0);
    sums over every axis but the first. `scratch`: the inputs are temporaries and may be
    overwritten (fewer passes over memory)."""
    sd = np.maximum(s2, 0.0, out=s2 if scratch else None)
    np.sqrt(sd, out=sd)
    spread = bool(np.all(sd > 0))                # the usual case: no deterministic velocity
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        x = m / sd if spread else m / np.where(sd > 0, sd, 1.0)
        flux = ndtr(x)
        flux *= m
        np.square(x, out=x)
        x *= -0.5
        np.exp(x, out=x)
        x *= sd
        x *= _INV_SQRT_2PI
        flux += x
        if not spread:
            flux = np.where(sd > 0, flux, np.maximum(m, 0.0))
    flux *= np.exp(log_w, out=log_w if scratch else None)
    return np.sum(flux, axis=tuple(range(1, flux.ndim)))


_INV_SQRT_2PI = 1.0 / np.sqrt(2 * np.pi)


def _quadratic(a, b, c):
    """Σᵢⱼ aᵢⱼ cᵢ cⱼ + Σᵢ bᵢ cᵢ for per-row a (N,3,3) symmetric, b (N,3) or None, and node
    components c = (c₀, c₁, c₂), each broadcastable to (N, ...)."""
    shape = (a.shape[0],) + (1,) * (np.ndim(c[1]) - 1)
    out = 0.0
    for i in range(3):
        for j in range(i, 3):
            f = 1.0 if i == j else 2.0
            out = out + (f * a[:, i, j]).reshape(shape) * (c[i] * c[j])
        if b is not None:
            out = out + b[:, i].reshape(shape) * c[i]
    return out


def _rate_velocity_pole(R, lam, mp, u_tilde, gs, sig, n_y, n_phi, ndtr):
    """Σ w p flux for a cloud wide compared with R (σ_min > 3R), pole along ũ (_velocity_pole_nodes).

    The node directions are a fixed pattern P = (w, s cos ϕ, s sin ϕ) turned by the per-row frame
    E = [ê₃ ê₁ ê₂] (n̂ = E P), so each quadratic form cᵀAc + bᵀc becomes Pᵀ(EᵀAE)P + (Eᵀb)ᵀP:
    all three forms for all rows are one matrix product of the 9 fixed monomials of P with the
    per-row coefficients (9 multiply-adds per node and form, done by BLAS)."""
    frame = _pole_frame(u_tilde)                                # (N, 3, 3), columns ê₃ ê₁ ê₂
    monomials, log_w = _velocity_pole_pattern(n_y, n_phi)      # (9, J), (J,)
    inv = 1.0 / lam
    a_log = -0.5 * (R * R)[:, None, None] * (inv[:, :, None] * np.eye(3))
    b_log = (R[:, None] * mp * inv)
    forms = [(a_log, b_log), (gs, -u_tilde), (sig, None)]
    coef = np.empty((R.size, 3, 9))
    ft = np.swapaxes(frame, 1, 2)
    for k, (a, b) in enumerate(forms):
        at = ft @ a @ frame
        coef[:, k, :6] = _pair_coefficients(at)
        coef[:, k, 6:] = 0.0 if b is None else np.einsum("nji,nj->ni", frame, b)
    vals = (coef.reshape(-1, 9) @ monomials).reshape(R.size, 3, -1)   # (N, 3, J)
    const = -0.5 * np.sum(np.log(2 * np.pi * lam) + mp * mp * inv, axis=1)
    vals[:, 0] += const[:, None] + log_w
    return _flux_sum(vals[:, 0], vals[:, 1], vals[:, 2], ndtr, scratch=True)


def _pair_coefficients(a):
    """(a₀₀, a₁₁, a₂₂, 2a₀₁, 2a₀₂, 2a₁₂) of symmetric a (N,3,3): coefficients of the monomials
    (p₀², p₁², p₂², p₀p₁, p₀p₂, p₁p₂)."""
    return np.stack([a[:, 0, 0], a[:, 1, 1], a[:, 2, 2], 2 * a[:, 0, 1], 2 * a[:, 0, 2],
                     2 * a[:, 1, 2]], axis=1)


def _pole_frame(u_tilde):
    """(N, 3, 3) with columns ê₃ = ũ/|ũ| (x̂ if ũ = 0), ê₁ = ê₃ × helper (normalised), ê₂ = ê₃ × ê₁."""
    norm = np.linalg.norm(u_tilde, axis=-1, keepdims=True)
    e3 = u_tilde / np.maximum(norm, 1e-300)
    e3 = np.where(norm > 0, e3, [1.0, 0.0, 0.0])
    helper = np.where(np.abs(e3[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    e1 = np.cross(e3, helper)
    e1 /= np.linalg.norm(e1, axis=-1, keepdims=True)
    e2 = np.cross(e3, e1)
    return np.stack([e3, e1, e2], axis=-1)


@functools.lru_cache(maxsize=64)
def _velocity_pole_pattern(n_y: int, n_phi: int):
    """Monomials (9, J) of the fixed node pattern P = (w, s cos ϕ, s sin ϕ) and its log weights (J,)
    for the velocity-pole rule: Gauss–Legendre in w = cos θ on [−1, 0] and [0, 1] separately (the
    flux kink n̂ ⟂ ũ is the equator), periodic trapezoid in ϕ."""
    xg, wg = np.polynomial.legendre.leggauss(n_y // 2)
    w = np.concatenate([0.5 * (xg - 1), 0.5 * (xg + 1)])
    ww = np.concatenate([0.5 * wg, 0.5 * wg])
    if n_y % 2:
        w, ww = np.append(w, 0.0), np.append(ww, 0.0)
    s = np.sqrt(1 - w * w)
    phi = 2 * np.pi * np.arange(n_phi) / n_phi
    p = np.stack([np.broadcast_to(w[:, None], (w.size, n_phi)), s[:, None] * np.cos(phi),
                  s[:, None] * np.sin(phi)]).reshape(3, -1)
    monomials = np.stack([p[0] * p[0], p[1] * p[1], p[2] * p[2], p[0] * p[1], p[0] * p[2],
                          p[1] * p[2], p[0], p[1], p[2]])
    log_w = (np.log(np.maximum(ww, 1e-300))[:, None] + np.log(2 * np.pi / n_phi)
             + np.zeros(n_phi)).ravel()
    return monomials, log_w


def _rate_thin_axis(R, lam, mp, u_tilde, gs, sig, n_y, n_phi, ndtr):
    """Σ w p flux with the thin-axis nodes (_thin_axis_nodes). The thin axis' Gaussian factor is
    integrated by the importance map, so it appears in neither the weights nor the density here.

    With n̂ = (w, c₁, c₂) and w constant on a latitude circle, every form is
    α + β c₁ + γ c₂ + δ c₁² + ε c₁c₂ + ζ c₂², coefficients per (row, latitude) from
    _ring_coefficients."""
    inv = 1.0 / lam
    zero = np.zeros_like(lam)
    # log p without the thin axis: −½ Σ_{i=1,2} (R cᵢ − ρ̄ᵢ)²/λᵢ − ½ Σ_{i=1,2} log 2πλᵢ
    a_log = np.zeros((R.size, 3, 3))
    a_log[:, 1, 1], a_log[:, 2, 2] = -0.5 * R * R * inv[:, 1], -0.5 * R * R * inv[:, 2]
    b_log = R[:, None] * mp * inv
    b_log[:, 0] = 0.0
    c_log = -0.5 * np.sum((np.log(2 * np.pi * lam) + mp * mp * inv)[:, 1:], axis=1)
    w, c1, c2, log_w = _thin_axis_nodes(mp, lam, R, u_tilde, n_y, n_phi)
    # the node functions (c₁, c₂, c₁², c₁c₂, c₂²) per ring (N, n_y, 5, n_ϕ), the coefficients of
    # the three forms per ring (N, n_y, 3, 5): one batched matrix product for all nodes
    basis = np.empty(c1.shape[:2] + (5,) + c1.shape[2:])
    basis[:, :, 0], basis[:, :, 1] = c1, c2
    np.multiply(c1, c1, out=basis[:, :, 2])
    np.multiply(c1, c2, out=basis[:, :, 3])
    np.multiply(c2, c2, out=basis[:, :, 4])
    coef = np.empty(w.shape + (3, 5))
    const = np.empty(w.shape + (3, 1))
    for k, (a, b, c) in enumerate(((a_log, b_log, c_log), (gs, -u_tilde, 0.0), (sig, zero, 0.0))):
        terms = _ring_coefficients(a, b, c, w)
        const[:, :, k, 0] = terms[0][:, :, 0]
        for j in range(5):
            coef[:, :, k, j] = terms[j + 1][:, :, 0]
    forms = [coef[:, :, k:k + 1] @ basis for k in range(3)]      # each (N, n_y, 1, n_ϕ)
    for k in range(3):
        forms[k] += const[:, :, k:k + 1]
    forms[0] += log_w[:, :, None]
    return _flux_sum(*forms, ndtr, scratch=True)


def _ring_coefficients(a, b, c, w):
    """Coefficients (each (N, n_y, 1)) of cᵀAc + bᵀc + c₀ as α + β c₁ + γ c₂ + δ c₁² + ε c₁c₂ +
    ζ c₂² on the latitude circles n̂₀ = w (N, n_y): α = a₀₀w² + b₀w + c₀, β = 2a₀₁w + b₁,
    γ = 2a₀₂w + b₂, δ = a₁₁, ε = 2a₁₂, ζ = a₂₂."""
    w = w[:, :, None]
    col = (slice(None), None, None)
    alpha = (a[:, 0, 0][col] * w + b[:, 0][col]) * w + np.asarray(c)[..., None, None]
    beta = 2 * a[:, 0, 1][col] * w + b[:, 1][col]
    gamma = 2 * a[:, 0, 2][col] * w + b[:, 2][col]
    return alpha, beta, gamma, a[:, 1, 1][col], 2 * a[:, 1, 2][col], a[:, 2, 2][col]


def _rate_patch(R, lam, mp, u_tilde, gs, sig, n_y, n_phi, ndtr):
    """Σ w p flux with the patch nodes (_patch_nodes)."""
    n, log_w = _patch_nodes(mp, lam, R, n_y, n_phi)
    c = tuple(n[..., i] for i in range(3))
    col = (slice(None), None, None)
    log_dens = log_w - 0.5 * np.sum(np.log(2 * np.pi * lam), axis=1)[col]
    for i in range(3):
        log_dens = log_dens - 0.5 * (R[col] * c[i] - mp[:, i][col]) ** 2 / lam[:, i][col]
    return _flux_sum(log_dens, _quadratic(gs, -u_tilde, c), _quadratic(sig, None, c), ndtr)


def _thin_axis_nodes(mp, lam, R, u_tilde, n_y, n_phi):
    """Nodes for R comparable with or larger than the thinnest sigma: pole along the thin axis,
    w = cos θ importance-mapped by that axis' Gaussian factor (module doc), the y range split at the
    two latitudes where the flux-kink circle is tangent to a latitude circle, and ϕ on the two arcs
    between the kink roots (Gauss–Legendre on each). Returns the eigenframe node components
    w = n̂₀ (N, n_y), n̂₁, n̂₂ (N, n_y, n_ϕ) and log weights (N, n_y, n_ϕ) that include Z, the
    mass of the thin axis' Gaussian factor (so neither that factor nor 1/h(w) appears).
    """
    w, log_wy = _thin_axis_latitudes(mp, lam, R, u_tilde, n_y)
    s = np.sqrt(np.maximum(1 - w * w, 0.0))
    phi, log_wphi = _phi_nodes(w, s, u_tilde, n_phi)
    c1, c2 = np.cos(phi), np.sin(phi)
    c1 *= s[:, :, None]
    c2 *= s[:, :, None]
    # ∫h(w)F dw = Z ∫F dy with h(w) = N(Rw − ρ̄₀; λ₀): weight Z per unit of the other factors
    log_wphi += log_wy[:, :, None]
    log_w = log_wphi
    pad = n_y - w.shape[1]
    if pad:
        rows = (w.shape[0], pad)
        w = np.concatenate([w, np.broadcast_to(w[:, :1], rows)], axis=1)
        c1, c2 = (np.concatenate([c, np.broadcast_to(c[:, :1], rows + (n_phi,))], axis=1)
                  for c in (c1, c2))
        log_w = np.concatenate([log_w, np.full(rows + (n_phi,), -np.inf)], axis=1)
    return w, c1, c2, log_w


def _thin_axis_latitudes(mp, lam, R, u_tilde, n_y):
    """The 3·(n_y // 3) latitudes w (N, 3k) of the thin-axis rule (_thin_axis_nodes) and their log
    weights (N, 3k): the y-panel Gauss weight times Z, the thin axis' Gaussian mass."""
    from scipy.special import log_ndtr, ndtri_exp

    a = mp[:, 0] / R
    b = np.sqrt(lam[:, 0]) / R
    # the tangency latitudes w* = ±|ũ⊥|/|ũ| (their y below), and log Φ at w = −1, 1, −w*, w*
    # (one call: these are small arrays)
    un = np.maximum(np.linalg.norm(u_tilde, axis=-1), 1e-300)
    w_star = np.hypot(u_tilde[:, 1], u_tilde[:, 2]) / un
    log_p4 = log_ndtr(np.stack([-1 - a, 1 - a, -w_star - a, w_star - a]) / b)
    k = n_y // 3
    log_pa, log_pb = log_p4[0], log_p4[1]
    ratio = np.exp(log_pa - log_pb)                             # Φ(α)/Φ(β) <= 1
    log_z = -np.log(R) + log_pb + np.log1p(-np.minimum(ratio, 1 - 1e-16))
    # y of the tangency latitudes, then three Gauss–Legendre panels in y
    edges = np.empty((a.size, 4))
    edges[:, 0], edges[:, 3] = 0.0, 1.0
    edges[:, 1:3] = np.clip((np.exp(log_p4[2:] - log_pb) - ratio) / np.maximum(1 - ratio, 1e-300),
                            0.0, 1.0).T
    edges = np.sort(edges, axis=-1)
    xg, wg = _cos_gauss(k)
    lo, width = edges[:, :-1, None], np.diff(edges, axis=-1)[:, :, None]
    y = (lo + width * xg).reshape(-1, 3 * k)
    wy = (width * wg).reshape(-1, 3 * k)
    # a tangency close to a pole would leave a sliver panel that wastes a third of the nodes:
    # then use one panel (the singularity sits in a corner of negligible weight)
    x1, w1 = _cos_gauss(3 * k)
    single = np.min(width[:, :, 0], axis=-1) < 0.1
    y = np.where(single[:, None], x1, y)
    wy = np.where(single[:, None], w1, wy)
    log_p = log_pb[:, None] + np.log(y + (1 - y) * ratio[:, None])
    w = np.clip(a[:, None] + b[:, None] * ndtri_exp(log_p), -1.0, 1.0)   # (N, 3k)
    return w, np.log(np.maximum(wy, 1e-300)) + log_z[:, None]


def _patch_nodes(mp, lam, R, n_r, n_psi):
    """Nodes for a cloud small compared with R in two or three directions: the density on the
    sphere is a patch around n* = argmax p(R n̂) (a trust-region problem, solved exactly below).

    With the tangent Hessian H of g(n̂) = (Rn̂ − ρ̄)ᵀC⁻¹(Rn̂ − ρ̄) at n*, p ≈ p* exp(−½ ξᵀHξ) for the
    tangent vector ξ (|ξ| = θ, the angle from n*; n̂ = cos θ n* + sin θ ξ̂, dA = R² sin θ/θ dξ).
    Whitening ξ = H^{-1/2} r (cos ψ, sin ψ) makes the patch exp(−r²/2); r is mapped by the
    (truncated at θ = π) Rayleigh CDF, u = v², Gauss–Legendre in v, trapezoid in ψ. Returns (n, log w)
    without the R² factor.
    """
    a = 1.0 / lam                                   # C⁻¹ in the eigenframe
    R = R[:, None]
    d = R * R * a                                   # stationarity: (R²A − x) n = R A ρ̄
    c = R * a * mp
    d_min = d[:, 2]
    cn = np.linalg.norm(c, axis=-1)
    lo, hi = d_min - cn - 1e-12 * (np.abs(d_min) + 1.0), d_min.copy()
    for _ in range(100):                            # bisection on the secular equation
        x = 0.5 * (lo + hi)
        with np.errstate(divide="ignore", invalid="ignore"):
            f = np.sum((c / (d - x[:, None])) ** 2, axis=-1) - 1
        big = ~(f < 0)
        hi = np.where(big, x, hi)
        lo = np.where(big, lo, x)
    x = lo
    with np.errstate(divide="ignore", invalid="ignore"):
        nstar = c / (d - x[:, None])
    nstar = np.where(np.isfinite(nstar), nstar, 0.0)
    rest = 1 - np.sum(nstar[:, :2] ** 2, axis=-1)
    hard = np.sum(nstar**2, axis=-1) < 1 - 1e-9      # hard case: fill the major axis
    nstar[:, 2] = np.where(hard, np.sign(nstar[:, 2] + 1e-300) * np.sqrt(np.maximum(rest, 0)), nstar[:, 2])
    nstar /= np.linalg.norm(nstar, axis=-1, keepdims=True)
    helper = np.where(np.abs(nstar[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    e1 = np.cross(nstar, helper)
    e1 /= np.linalg.norm(e1, axis=-1, keepdims=True)
    e2 = np.cross(nstar, e1)
    e = np.stack([e1, e2], axis=-1)                 # (N, 3, 2)
    h = np.einsum("nia,ni,nib->nab", e, d, e) - x[:, None, None] * np.eye(2)
    hl, hv = np.linalg.eigh(0.5 * (h + np.swapaxes(h, 1, 2)))
    hl = np.maximum(hl, 1.0 / np.pi**2)             # never wider than the sphere
    h = np.einsum("nak,nk,nbk->nab", hv, hl, hv)
    ell = np.einsum("nak,nk,nbk->nab", hv, 1 / np.sqrt(hl), hv)   # L = H^{-1/2}
    det_l = 1.0 / np.sqrt(hl[:, 0] * hl[:, 1])
    # The mirror image through the plane normal to the major axis is the second density maximum
    # when the mean lies (nearly) in that plane (a cloud centred inside a large sphere has its tails
    # on both sides; only one side has inward flux). Both patches are integrated, each weighted by
    # its share q_k/(q₁+q₂) of the patch Gaussians (a partition of unity: the sum is exact).
    flip = np.array([1.0, 1.0, -1.0])
    patches = [(nstar, e), (nstar * flip, e * flip[:, None])]
    out_n, out_lw = [], []
    for k, (ns, ek) in enumerate(patches):
        n, lw = _patch_map(ns, ek, ell, det_l, n_r, n_psi // 2)
        lq = [_patch_log_q(n, ps, pe, h) for ps, pe in patches]
        lw = lw + lq[k] - np.logaddexp(lq[0], lq[1])
        out_n.append(n)
        out_lw.append(lw)
    return np.concatenate(out_n, axis=2), np.concatenate(out_lw, axis=2)


def _patch_log_q(n, nstar, e, h):
    """log exp(−½ ξᵀHξ) of the patch Gaussian at sphere points n (log map about nstar)."""
    cosang = np.clip(np.einsum("nabi,ni->nab", n, nstar), -1.0, 1.0)
    theta = np.arccos(cosang)
    tang = np.einsum("nabi,nik->nabk", n, e)
    tn = np.linalg.norm(tang, axis=-1, keepdims=True)
    xi = theta[..., None] * tang / np.where(tn > 0, tn, 1.0)
    return -0.5 * np.einsum("nabk,nkl,nabl->nab", xi, h, xi)


def _patch_map(nstar, e, ell, det_l, n_r, n_psi):
    """Sphere nodes of one whitened-polar patch map (see _patch_nodes) and log weights."""
    psi = 2 * np.pi * np.arange(n_psi) / n_psi
    dirs = np.einsum("nab,bk->nka", ell, np.stack([np.cos(psi), np.sin(psi)]))  # (N, n_psi, 2)
    scale = np.linalg.norm(dirs, axis=-1)           # θ per unit r along ψ
    r_max = np.pi / scale
    cmax = -np.expm1(-0.5 * r_max**2)               # Rayleigh mass inside θ <= π
    xv, wv = _leggauss(n_r)
    v = 0.5 * (xv + 1)
    wv = 0.5 * wv
    uu = v * v                                      # u = v² removes the √u endpoint behaviour
    r = np.sqrt(-2 * np.log1p(-uu[None, :, None] * cmax[:, None, :]))   # (N, n_r, n_psi)
    theta = r * scale[:, None, :]
    xi_hat = dirs / scale[..., None]
    t3 = np.einsum("nia,nka->nki", e, xi_hat)       # tangent directions in 3-D (N, n_psi, 3)
    n = (np.cos(theta)[..., None] * nstar[:, None, None, :]
         + np.sin(theta)[..., None] * t3[:, None, :, :])
    with np.errstate(divide="ignore"):
        lw = (np.log(np.maximum(np.sinc(theta / np.pi), 0.0)) + np.log(det_l)[:, None, None]
              + np.log(cmax)[:, None, :] + 0.5 * r * r
              + np.log(2 * v * wv)[None, :, None] + np.log(2 * np.pi / n_psi))
    return n, lw


@functools.lru_cache(maxsize=128)
def _leggauss(n: int):
    """Gauss–Legendre nodes and weights on [−1, 1] (cached: the sphere rules ask for the same few
    counts on every call)."""
    return np.polynomial.legendre.leggauss(n)


@functools.lru_cache(maxsize=128)
def _cos_gauss(k: int):
    """Gauss–Legendre on [0, 1] after y = (1 − cos πξ)/2: the flux kink through the poles makes the
    latitude integral behave like √(1 − w²) at the ends; the substitution removes that endpoint
    singularity (spectral convergence again instead of N⁻³)."""
    x, w = _leggauss(k)
    xi = 0.5 * (x + 1)
    return 0.5 * (1 - np.cos(np.pi * xi)), 0.25 * np.pi * np.sin(np.pi * xi) * w


def _phi_nodes(w, s, u0, n_phi):
    """ϕ nodes and log weights (N, n_y, n_phi) on the two arcs between the roots of n̂(w, ϕ)·ũ = 0.

    The flux max(0, −n̂·u) has a kink where n̂ is normal to the velocity; ũ = ū − K ρ̄ is the
    conditional mean velocity (the R n̂ᵀKn̂ part is neglected). On each latitude circle the kink is
    at cos(ϕ − ϕᵤ) = c = −w ũ₀ /(s |ũ⊥|); splitting there and using Gauss–Legendre on each arc keeps
    the ϕ integral spectrally accurate (a plain trapezoid would converge only as N⁻²).
    """
    xg, wg = _leggauss(n_phi // 2)
    u_perp = np.hypot(u0[:, 1], u0[:, 2])
    phi_u = np.arctan2(u0[:, 2], u0[:, 1])
    with np.errstate(divide="ignore", invalid="ignore"):
        c = -w * u0[:, 0:1] / (s * u_perp[:, None])
    c = np.where(np.isfinite(c), c, 2.0)
    alpha = np.where(np.abs(c) < 1, np.arccos(np.clip(c, -1, 1)), 0.5 * np.pi)  # half-arc (N, n_y)
    start = (phi_u[:, None] - alpha)[..., None]
    arc1 = 2 * alpha[..., None]
    arc2 = 2 * np.pi - arc1
    phi = np.concatenate([start + 0.5 * arc1 * (xg + 1), start + arc1 + 0.5 * arc2 * (xg + 1)], axis=-1)
    with np.errstate(divide="ignore"):
        log_wphi = np.concatenate([np.log(0.5 * arc1) + np.log(wg), np.log(0.5 * arc2) + np.log(wg)],
                                  axis=-1)
    return phi, log_wphi
