r"""Many two-body orbits at once, held as equinoctial elements and moved by their mean longitude.

Under two-body motion only λ changes, λ(t) = λ₀ + n t (CARA note §2.1), so moving a sample in
time is one solve of the equinoctial Kepler equation (CARA note §1.3)

    F + a_g cos F − a_f sin F = λ(t)

and a few multiplications. With a = (μ/n²)^(1/3), B = √(1 − a_f² − a_g²), b = 1/(1 + B) and the
equinoctial frame f̂, ĝ, the position and velocity of CARA note §1.3 regroup into three fixed
vectors per sample,

    U = p₁ f̂ + p₂ ĝ,  W = p₂ f̂ + q₁ ĝ,  O = −a (a_f f̂ + a_g ĝ),
    p₁ = a (1 − a_g² b), p₂ = a a_f a_g b, q₁ = a (1 − a_f² b),

    r(t) = U cos F + W sin F + O,   v(t) = (n/D) (W cos F − U sin F),   |r| = a D,
    D = 1 − a_f cos F − a_g sin F   (= ∂/∂F of the Kepler function).

Each sample keeps its current F with sin F and cos F. Newton steps on Kepler's equation move F by
small angles δ, and sin, cos of F + δ come from the angle-addition formulas with a Taylor series of
sin δ, cos δ (|δ| ≤ 0.5: truncation below 3e-17; larger steps use numpy's sin and cos), so a step
costs no trigonometric call. Newton stops for each sample on its own when the remaining error
κ δ² (κ = e / (2 (1 − e)) bounds |K''| / 2K') is below 1e-15 rad, i.e. ~1e-8 m in LEO. Every
operation is element by element: the result for a sample does not depend on which other samples
share its arrays (so not on batch size or worker count).

Many times at once (`states_at`, the grid searches): every sample at each of k times, (k, n)
arrays, without moving the orbits. At each time the mean orbit's F̄ (one solve per time, shared
by all samples: the orbits keep the mean elements as `ref`) is the start; the first Newton step
from it uses its sin and cos as scalars, moves each sample by about its own λ − λ̄ (~1e-5 rad for
the slow encounters' metre-level spreads) and needs the small-angle series only; a second step
on the whole arrays and the same per-sample test as above finish. A sample whose first step
exceeds 0.5 rad starts afresh from its own λ. The start is the same function of the time for
every sample, so each sample's result depends on its elements and the time only.

Arrays are one per coordinate ("structure of arrays"): numpy's element-wise loops over contiguous
float64 run several times faster than einsum over (n, 3) rows.
"""

from __future__ import annotations

import math

import numpy as np

from rmm.constants import MU_EARTH
from rmm.geometry.equinoctial import solve_kepler

__all__ = ["Orbits", "rotate"]

_TAYLOR_MAX = 0.5       # |δ| up to which the Taylor series of sin δ, cos δ is used
_SMALL_MAX = 1e-3       # |δ| up to which two terms of each series are exact (δ⁵/120 < 1e-17)
_KEPLER_TOL = 1e-15     # rad: remaining Newton error κ δ² at which a sample stops
_KEPLER_FULL = 2        # Newton steps every sample takes (whole arrays), then stragglers only
_KEPLER_MAX = 60
_BIG_STEP = 0.5         # rad of mean longitude beyond which a move starts afresh
_KAPPA_STARTER = 0.3 / (2 * 0.7)   # κ at e = 0.3: above, a long move starts from solve_kepler

# sin δ = δ Σ (−u)^k / (2k+1)!, cos δ − 1 = Σ_{k≥1} (−u)^k / (2k)!, u = δ²
_S = [(-1.0) ** k / math.factorial(2 * k + 1) for k in range(1, 7)]
_C = [(-1.0) ** k / math.factorial(2 * k) for k in range(1, 8)]


def _horner(coef, u):
    out = coef[-1] * u
    for c in coef[-2::-1]:
        out += c
        out *= u
    return out


def rotate(s, c, d, small: bool = False):
    """sin and cos of F + d from s = sin F, c = cos F (arrays broadcasting with d, of any
    shape), without trigonometric calls for |d| <= 0.5. small: most |d| are below 1e-3
    (Newton's polishing steps), where sin d = d − d³/6 and cos d − 1 = −d²/2 + d⁴/24 are exact
    to 1e-17; larger ones are redone with the full series. Each sample's result depends on its
    own d only. Returns (s', c')."""
    u = d * d
    if small:
        sd = d - d * u * (1.0 / 6.0)
        cm = u * (u * (1.0 / 24.0) - 0.5)
        fix = np.abs(d) > _SMALL_MAX
        if fix.any():
            di, ui = d[fix], u[fix]
            sd[fix] = di + di * _horner(_S, ui)
            cm[fix] = _horner(_C, ui)
    else:
        sd = d + d * _horner(_S, u)           # sin d
        cm = _horner(_C, u)                    # cos d − 1
    big = np.abs(d) > _TAYLOR_MAX
    if big.any():
        sd[big] = np.sin(d[big])
        cm[big] = np.cos(d[big]) - 1.0
    return s + (s * cm + c * sd), c + (c * cm - s * sd)


def _semi_major_axis(n, mu, ref):
    """a = (μ/n²)^(1/3). From the mean (n̄, ā): a₀ = ā (1 − 2x/3 + 5x²/9), x = n/n̄ − 1, then one
    Newton step on a³n² = μ (relative error ~ (x³)² < 1e-18 for |x| < 1e-3; others by cbrt)."""
    if ref is None:
        return np.cbrt(mu / (n * n))
    x = n * (1.0 / ref[0]) - 1.0
    a = ref[1] * (1.0 + x * (x * (5.0 / 9.0) - 2.0 / 3.0))
    a = (2.0 / 3.0) * a + (mu / 3.0) / (a * a * n * n)
    far = ~(np.abs(x) < 1e-3)
    if far.any():
        i = np.flatnonzero(far)
        a[i] = np.cbrt(mu / (n[i] * n[i]))
    return a


def _mean_kepler(ref, times):
    """F of the mean orbit ref = (λ̄, n̄, ā_f, ā_g) at the times (any shape): a start for the
    samples' own Newton, which decides their accuracy. Below e = 0.3 four Newton steps from the
    first-order start (converged to rounding for e <= 0.1), no bookkeeping; above, the
    bracketed solve."""
    lam0, n, af, ag = ref
    lam = lam0 + n * times
    if af * af + ag * ag > 0.09:
        return solve_kepler(lam, af, ag)
    f = lam + af * np.sin(lam) - ag * np.cos(lam)
    for _ in range(4):
        s, c = np.sin(f), np.cos(f)
        f = f - (f + ag * c - af * s - lam) / (1.0 - ag * s - af * c)
    return f


def _polish(f, s, c, target, af, ag, kappa, todo) -> None:
    """Newton on F + a_g cos F − a_f sin F = target at the flat positions `todo` of f, s, c,
    target (in place), each until its remaining error κδ² is below _KEPLER_TOL. af, ag, kappa
    are per sample: position p belongs to sample p mod n (the rows of a (k, n) array, flat)."""
    n = af.shape[0]
    for _ in range(_KEPLER_MAX):
        if todo.size == 0:
            return
        j = todo % n
        fi, si, ci, afi, agi = f[todo], s[todo], c[todo], af[j], ag[j]
        di = (fi + agi * ci - afi * si - target[todo]) / (agi * si + afi * ci - 1.0)
        si, ci = rotate(si, ci, di, small=True)
        f[todo], s[todo], c[todo] = fi + di, si, ci
        todo = todo[kappa[j] * di * di > _KEPLER_TOL]


class Orbits:
    """n two-body orbits (one per sample) at a current time t each (per sample).

    Built from elements E (6, n) = (n, a_f, a_g, χ, ψ, λ) at TCA with retrograde factor fr;
    `valid` marks samples whose elements describe an ellipse (n > 0, a_f² + a_g² < 1, finite);
    invalid ones are dropped by the caller (`take`). ref: (λ̄, n̄, ā_f, ā_g) of the mean orbit the
    samples were drawn around (the start of `states_at`'s Kepler solves), or None."""

    __slots__ = ("n", "af", "ag", "lam", "ux", "uy", "uz", "wx", "wy", "wz", "ox", "oy", "oz",
                 "a", "rp", "kappa", "t", "f", "s", "c", "mu", "ref")
    _SHARED = ("mu", "ref")            # run constants, not per sample

    @classmethod
    def from_elements(cls, el, fr: float, mu: float = MU_EARTH, f_ref=None, a_ref=None,
                      mean=None):
        """Orbits at TCA (t = 0). f_ref: (F, sin F, cos F) of the mean orbit at TCA, the start of
        every sample's Kepler solve (None: solved per sample from F = λ); a_ref: (n, a) of the
        mean orbit, the start of a = (μ/n²)^(1/3) by Newton (None: numpy's cbrt); mean: the mean
        orbit's elements (6,), kept as `ref` (None: each `states_at` solve starts per sample)."""
        o = cls()
        o.ref = None if mean is None else (float(mean[5]), float(mean[0]), float(mean[1]),
                                           float(mean[2]))
        n, af, ag, chi, psi, lam = (np.ascontiguousarray(el[k], dtype=float) for k in range(6))
        o.n, o.af, o.ag, o.lam, o.mu = n, af, ag, lam, mu
        e2 = af * af + ag * ag
        with np.errstate(invalid="ignore", divide="ignore"):
            a = _semi_major_axis(n, mu, a_ref)
            big_b = np.sqrt(1.0 - e2)
            ecc = np.sqrt(e2)
            o.kappa = ecc / (2.0 * (1.0 - ecc))
        b = 1.0 / (1.0 + big_b)
        # equinoctial frame f̂, ĝ (CARA note §1.3)
        c2, p2 = chi * chi, psi * psi
        inv_c = 1.0 / (1.0 + c2 + p2)
        fx, fy, fz = (1.0 - c2 + p2) * inv_c, 2.0 * chi * psi * inv_c, -2.0 * fr * chi * inv_c
        gx, gy, gz = (2.0 * fr * inv_c) * chi * psi, fr * (1.0 + c2 - p2) * inv_c, 2.0 * psi * inv_c
        p1 = a * (1.0 - ag * ag * b)
        p2_ = a * af * ag * b
        q1 = a * (1.0 - af * af * b)
        o.ux, o.uy, o.uz = p1 * fx + p2_ * gx, p1 * fy + p2_ * gy, p1 * fz + p2_ * gz
        o.wx, o.wy, o.wz = p2_ * fx + q1 * gx, p2_ * fy + q1 * gy, p2_ * fz + q1 * gz
        oa, og = -a * af, -a * ag
        o.ox, o.oy, o.oz = oa * fx + og * gx, oa * fy + og * gy, oa * fz + og * gz
        o.a = a
        o.rp = a * (1.0 - ecc)                              # perigee radius
        o.t = np.zeros_like(n)
        if f_ref is None:
            f = solve_kepler(lam, af, ag)
            o.f, o.s, o.c = f, np.sin(f), np.cos(f)
        else:
            o.f = np.full_like(n, f_ref[0])
            o.s = np.full_like(n, f_ref[1])
            o.c = np.full_like(n, f_ref[2])
            o._newton(lam)
        return o

    @staticmethod
    def valid(el) -> np.ndarray:
        """Samples whose elements are those of an ellipse."""
        n, af, ag = el[0], el[1], el[2]
        with np.errstate(invalid="ignore"):
            return np.isfinite(el).all(axis=0) & (n > 0) & (af * af + ag * ag < 1.0)

    def take(self, idx) -> Orbits:
        o = Orbits()
        for k in self.__slots__:
            v = getattr(self, k)
            setattr(o, k, v if k in self._SHARED else v[idx])
        return o

    def _newton(self, target, first=None, full=_KEPLER_FULL) -> None:
        """Newton on F + a_g cos F − a_f sin F = target from the current F (each sample until its
        own remaining error is below _KEPLER_TOL). first: the first residual if known; full:
        the steps taken on the whole arrays before the stragglers are picked out."""
        f, s, c, af, ag = self.f, self.s, self.c, self.af, self.ag
        d = None
        for k in range(full):
            res = f + ag * c - af * s - target if (k or first is None) else first
            d = res / (ag * s + af * c - 1.0)           # −K/K'
            s, c = rotate(s, c, d, small=k > 0)
            f = f + d
        _polish(f, s, c, target, af, ag, self.kappa,
                np.flatnonzero(self.kappa * d * d > _KEPLER_TOL))
        self.f, self.s, self.c = f, s, c

    def advance(self, t) -> None:
        """Move every sample to its time t (array or scalar) [s from TCA]."""
        t = np.broadcast_to(np.asarray(t, dtype=float), self.n.shape)
        dl = self.n * (t - self.t)                   # change of mean longitude
        target = self.lam + self.n * t
        big = np.abs(dl) > _BIG_STEP
        if big.any():                  # long moves: a fresh start, then Newton polishes
            i = np.flatnonzero(big)
            fi = self._fresh_start(target[i], self.af[i], self.ag[i], self.kappa[i])
            self.f[i], self.s[i], self.c[i] = fi, np.sin(fi), np.cos(fi)
            self._newton(target)
        else:                          # the current F solves Kepler for λ(t_now): residual −dl
            self._newton(target, first=-dl)
        self.t = np.array(t, dtype=float)

    def states_at(self, times):
        """Position and velocity of every sample at each of the times, six arrays (k, n) (x, y,
        z of r, then of v) [m, m/s]; times: (k,) common to all samples, or (k, n) [s from TCA].
        The orbits' current state is left as it is (module docstring: "Many times at once")."""
        s, c = self._solve_at(np.asarray(times, dtype=float))
        dd = 1.0 - self.af * c - self.ag * s                  # |r| / a
        k = self.n / dd
        return (self.ux * c + self.wx * s + self.ox,
                self.uy * c + self.wy * s + self.oy,
                self.uz * c + self.wz * s + self.oz,
                k * (self.wx * c - self.ux * s),
                k * (self.wy * c - self.uy * s),
                k * (self.wz * c - self.uz * s))

    def _solve_at(self, times):
        """sin F, cos F (k, n) solving Kepler for every sample at each time (states_at)."""
        af, ag = self.af, self.ag
        common = times.ndim == 1
        target = self.lam + self.n * (times[:, None] if common else times)
        if self.ref is None:                  # no mean orbit: each sample starts on its own
            f0 = self._fresh_start(target, af, ag, self.kappa)
        else:                                 # the mean orbit's F at each time
            f0 = _mean_kepler(self.ref, times)
            if common:
                f0 = f0[:, None]
        s0, c0 = np.sin(f0), np.cos(f0)
        # Newton's first step from the start (for the mean start: its own λ difference, first
        # order), then _KEPLER_FULL − 1 more on the whole arrays, then the stragglers
        d = (f0 + ag * c0 - af * s0 - target) / (ag * s0 + af * c0 - 1.0)
        s, c = rotate(s0, c0, d, small=True)
        f = f0 + d
        far = np.abs(d) > _BIG_STEP           # far from the mean: a fresh start of its own
        if far.any():
            i = np.nonzero(far)
            j = i[1]
            fi = self._fresh_start(target[i], af[j], ag[j], self.kappa[j])
            f[i], s[i], c[i], d[i] = fi, np.sin(fi), np.cos(fi), np.inf
        for _ in range(_KEPLER_FULL - 1):
            d = (f + ag * c - af * s - target) / (ag * s + af * c - 1.0)
            s, c = rotate(s, c, d, small=True)
            f = f + d
        shape = target.shape
        ff, sf, cf, tf = (np.ascontiguousarray(x).reshape(-1) for x in (f, s, c, target))
        _polish(ff, sf, cf, tf, af, ag, self.kappa,
                np.flatnonzero(np.ascontiguousarray(self.kappa * d * d) > _KEPLER_TOL))
        return sf.reshape(shape), cf.reshape(shape)

    @staticmethod
    def _fresh_start(lam, af, ag, kappa):
        """A start of Kepler's equation for λ (arrays of one shape): first order in e, or the
        bracketed solve above e = 0.3 (Newton then converges from anywhere: module docstring)."""
        f = lam + af * np.sin(lam) - ag * np.cos(lam)
        ecc = np.broadcast_to(kappa > _KAPPA_STARTER, f.shape)
        if ecc.any():
            af, ag = (np.broadcast_to(x, f.shape) for x in (af, ag))
            f[ecc] = solve_kepler(lam[ecc], af[ecc], ag[ecc])
        return f

    def state(self, accel: bool = True):
        """Position, velocity and gravitational acceleration at the current times: nine arrays
        (x, y, z of r, then of v, then of a) [m, m/s, m/s²]; accel=False: r and v only."""
        s, c = self.s, self.c
        dd = 1.0 - self.af * c - self.ag * s               # |r| / a
        rx = self.ux * c + self.wx * s + self.ox
        ry = self.uy * c + self.wy * s + self.oy
        rz = self.uz * c + self.wz * s + self.oz
        k = self.n / dd
        vx = k * (self.wx * c - self.ux * s)
        vy = k * (self.wy * c - self.uy * s)
        vz = k * (self.wz * c - self.uz * s)
        if not accel:
            return rx, ry, rz, vx, vy, vz
        rn = self.a * dd
        g = -self.mu / (rn * rn * rn)
        return rx, ry, rz, vx, vy, vz, g * rx, g * ry, g * rz
