r"""A lower bound of the distance between two two-body orbits at every time, from their radial
and cross-track separation, without moving them.

For the orbits of rmm.risk.mc.orbits (r = U cos F + W sin F + O, |r| = a D, D = 1 − φ(F),
φ(F) = a_f cos F + a_g sin F; CARA note §1.3), at any time t with eccentric longitudes F₁, F₂ and
s = 2 |sin((F₂ − F₁)/2)| in [0, 2]:

1. Radial and cross-track parts. With θ the angle between r₁ and r₂ (law of cosines)

       d² = |r₂ − r₁|² = (|r₂| − |r₁|)² + 2 |r₁| |r₂| (1 − cos θ).

   ĥ₁, the unit normal of orbit 1, is perpendicular to r₁, so (r₂·ĥ₁)² <= |r₂|² sin²θ =
   |r₂|² (1 − cos θ)(1 + cos θ) <= 2 |r₂|² (1 − cos θ), and

       d² >= R² + κ N²,   R = |r₂| − |r₁|,   N = r₂·ĥ₁,   κ = a₁(1 − e₁) / (a₂(1 + e₂)) <= |r₁|/|r₂|.

2. One angle. N = (U₂·ĥ₁) cos F₂ + (W₂·ĥ₁) sin F₂ + O₂·ĥ₁ exactly, and R = R̃(F₂) +
   a₁ (φ₁(F₁) − φ₁(F₂)) with the sinusoid

       R̃(F) = (a₂ − a₁) + (a₁ a_f₁ − a₂ a_f₂) cos F + (a₁ a_g₁ − a₂ a_g₂) sin F,

   where φ₁(F) = e₁ cos(F − ω₁) changes by at most e₁ s between F₁ and F₂. The curve
   p(F) = (R̃(F), √κ N(F)) = b + M (cos F, sin F) is an ellipse in the plane, and
   d >= |p(F₂)| − a₁ e₁ s (where |R̃| <= a₁e₁s, d >= √κ |N| >= |p| − a₁e₁s; elsewhere the
   triangle inequality on (|R̃| − a₁e₁s, √κ N)).

3. The ellipse's distance from the origin. For M invertible, q = −M⁻¹ b and any unit u,
   |b + M u| = |M (u − q)| >= σ_min |u − q| >= σ_min | |q| − 1 |; with σ_min = |det M| / σ_max
   and |q| = |adj(M) b| / |det M|

       P = | |adj(M) b| − |det M| | / σ_max <= min_F |p(F)|,

   a form that holds for singular M too (continuity) and needs no division by det M.

4. The along-track part. By the triangle inequality d >= |r₁(F₂) − r₁(F₁)| − |r₂(F₂) − r₁(F₂)|.
   The chord |U₁ (cos F₂ − cos F₁) + W₁ (sin F₂ − sin F₁)| = s |W₁ cos F̄ − U₁ sin F̄| (F̄ the mean
   of F₁, F₂) >= b₁ s, where b₁ = a₁ √(1 − e₁²), the semi-minor axis, is the smaller singular value
   of [U₁ W₁] = [f̂ ĝ] S₁ (S₁ = [[p₁, p₂], [p₂, q₁]] of rmm.risk.mc.orbits: trace a + b, determinant
   a b); and |r₂(F) − r₁(F)| <= c₀ = σ_max[ΔU ΔW] + |ΔO| for every F. So d >= b₁ s − c₀.

5. Together d >= max(P − a₁e₁ s, b₁ s − c₀) for some s in [0, 2]; the first term decreases and
   the second increases with s, so

       d >= P − a₁ e₁ min(2, (P + c₀) / (a₁ e₁ + b₁))     at every time t,

   the coupling term being ~ e₁ (P + c₀): ~0.2 m for the GEO fixture, ~1.6 m for the formation.

The bound is that value less a rounding allowance of 1e-12 (a₁ + a₂) (the coefficients are
formed from coordinates of size a to ~1e-16 relative: ~1e-8 m at GEO; the distance from the
origin to an ellipse moves by at most the change of its coefficients). It ignores the along-track
separation but for step 4, so it helps where the pair's radial/cross-track relative ellipse keeps
away from the origin: co-located GEO pairs and formations, whose distance is mostly set by the
relative orbit, where the Monte Carlo clears ~92-97 % of the slow pairs with it before any
propagation. Each pair's bound uses that pair's numbers only.
"""

from __future__ import annotations

import numpy as np

__all__ = ["separation_bound"]

_ROUNDING = 1e-12          # x (a₁ + a₂): allowance for rounding in the bound [m]


def separation_bound(o1, o2) -> np.ndarray:
    """Lower bound of |r₂(t) − r₁(t)| over all times t for each pair of the Orbits o1, o2
    (module docstring) [m]; may be negative (no bound)."""
    a1, a2 = o1.a, o2.a
    e1 = np.sqrt(o1.af * o1.af + o1.ag * o1.ag)
    e2 = np.sqrt(o2.af * o2.af + o2.ag * o2.ag)
    p = _ellipse_distance(o1, o2, e1, e2)
    ae = a1 * e1
    b1 = a1 * np.sqrt(1.0 - e1 * e1)                      # semi-minor axis of orbit 1
    s_cross = (np.maximum(p, 0.0) + _same_angle_distance(o1, o2)) / (ae + b1)
    return p - ae * np.minimum(2.0, s_cross) - _ROUNDING * (a1 + a2)


def _ellipse_distance(o1, o2, e1, e2):
    """P of the module docstring (steps 1-3)."""
    a1, a2 = o1.a, o2.a
    # ĥ₁ ∝ U₁ × W₁ (both lie in orbit 1's plane)
    hx = o1.uy * o1.wz - o1.uz * o1.wy
    hy = o1.uz * o1.wx - o1.ux * o1.wz
    hz = o1.ux * o1.wy - o1.uy * o1.wx
    inv_h = 1.0 / np.sqrt(hx * hx + hy * hy + hz * hz)
    hx, hy, hz = hx * inv_h, hy * inv_h, hz * inv_h
    nc = o2.ux * hx + o2.uy * hy + o2.uz * hz                 # N = nc cos F + ns sin F + n0
    ns = o2.wx * hx + o2.wy * hy + o2.wz * hz
    n0 = o2.ox * hx + o2.oy * hy + o2.oz * hz
    r0 = a2 - a1                                              # R̃ = r0 + rc cos F + rs sin F
    rc = a1 * o1.af - a2 * o2.af
    rs = a1 * o1.ag - a2 * o2.ag
    sk = np.sqrt(a1 * (1.0 - e1) / (a2 * (1.0 + e2)))       # √κ
    # p = b + M u: b = (r0, √κ n0), M = [[rc, rs], [√κ nc, √κ ns]]
    m10, m11, b1 = sk * nc, sk * ns, sk * n0
    det = np.abs(rc * m11 - rs * m10)
    adj = np.sqrt((m11 * r0 - rs * b1) ** 2 + (rc * b1 - m10 * r0) ** 2)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.abs(adj - det) / _sigma_max(rc * rc + rs * rs, m10 * m10 + m11 * m11,
                                              rc * m10 + rs * m11)


def _same_angle_distance(o1, o2):
    """c₀ >= |r₂(F) − r₁(F)| for every F: σ_max[ΔU ΔW] + |ΔO|."""
    dux, duy, duz = o2.ux - o1.ux, o2.uy - o1.uy, o2.uz - o1.uz
    dwx, dwy, dwz = o2.wx - o1.wx, o2.wy - o1.wy, o2.wz - o1.wz
    dox, doy, doz = o2.ox - o1.ox, o2.oy - o1.oy, o2.oz - o1.oz
    guu = dux * dux + duy * duy + duz * duz
    gww = dwx * dwx + dwy * dwy + dwz * dwz
    guw = dux * dwx + duy * dwy + duz * dwz
    return _sigma_max(guu, gww, guw) + np.sqrt(dox * dox + doy * doy + doz * doz)


def _sigma_max(p, q, x):
    """Largest singular value of matrices whose Gram matrix is [[p, x], [x, q]]."""
    return np.sqrt(0.5 * (p + q + np.sqrt((p - q) ** 2 + 4.0 * x * x)))
