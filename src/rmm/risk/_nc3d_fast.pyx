# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True, initializedcheck=False
"""Compiled inner sum of nc3d's thin-axis sphere rule (see rmm.risk.nc3d._rate_thin_axis).

    thin_axis_sum(w, log_wy, u_tilde, a, b, c, xg, wg) -> (N,) Σ_nodes exp(log w) E[max(0, X)]

Same nodes, weights and formula as the numpy path (_phi_nodes, _ring_coefficients, _flux_sum),
evaluated node by node in C loops instead of arrays of (rows × latitudes × ϕ nodes):

  w, log_wy (N, K): the latitudes n̂₀ = w of the K rings and their log weights (importance-map
      weight and Z, from rmm.risk.nc3d._thin_axis_latitudes); s = √max(1 − w², 0);
  u_tilde (N, 3): ũ in the eigenframe (the flux-kink roots on each ring, _phi_nodes);
  a (N, 3, 3, 3), b (N, 3, 3), c (N, 3): the three forms cᵀA_f c + b_fᵀc + c_f (f = log density
      without the thin axis, mean normal velocity, its variance), turned into ring coefficients
      α + β c₁ + γ c₂ + δ c₁² + ε c₁c₂ + ζ c₂² as _ring_coefficients does;
  xg, wg: Gauss–Legendre nodes and weights of one ϕ arc (n_ϕ/2 of them, symmetric about 0).

cos ϕ and sin ϕ of the node pairs ϕ = mid ± h|x_j| come from one sincos of h|x_j| and the addition
theorem (half the trigonometric calls; within an ulp or two of cos/sin of the rounded ϕ, the same
size as the rounding of ϕ itself).

Per node: f₀ = form₀ + log w_ϕ + log w_y, m = form₁, s² = form₂, s = √max(s², 0),
term = exp(f₀) (m Φ(m/s) + s φ(m/s)) (max(m, 0) exp(f₀) when s = 0), Φ(x) = erfc(−x/√2)/2 (as
rmm.risk._ndtr). The forms of a ring's nodes are one branch-free loop (vectorised by the
compiler); the terms another, which skips the work whose double result is known in advance:
  * exp(f₀) underflows to 0 (f₀ < −746): the term is exactly 0 (not evaluated);
  * x = m/s > 8.5: Φ(x) rounds to 1 (1 − Φ(8.5) < 1e-17) and m Φ + s φ = m + s(φ(x) − x(1 − Φ(x)))
    with 0 <= φ − x(1 − Φ) <= φ(x)/x² (Mills' ratio), i.e. within φ(8.5)/8.5³ = 1.3e-19 of m
    relative: the formula's double result is m (below half an ulp); term = m exp(f₀), no erfc;
  * x < −38.7: erfc(−x/√2) and exp(−x²/2) are both exactly 0.0 in double (below the smallest
    subnormal), so the formula evaluates to exactly 0: the term is skipped.
The tails are told apart without √ or division (m² against 8.5² s² and 38.7² s²). On the
bench/batch.py mix ~40 % of the nodes are in the x > 8.5 tail and ~33 % in the x < −38.7 one (a
nearly deterministic relative velocity), so only ~20 % need the erfc. Results agree with the
numpy path up to summation order (~1e-15 relative; tests/test_nc3d_compiled_against_numpy.py).
"""

from libc.math cimport M_PI, acos, atan2, cos, erfc, exp, hypot, isfinite, log, sin, sqrt

import numpy as np

cdef double INV_SQRT_2PI = 1.0 / sqrt(2.0 * M_PI)
cdef double RSQRT2 = 1.0 / sqrt(2.0)


cdef double PHI_ONE = 8.5      # x = m/s above: Φ(x) rounds to 1 and s φ(x) < 1e-18 m: flux = m
cdef double FLUX_ZERO = -38.7  # x below: erfc(−x/√2) and exp(−x²/2) are both exactly 0.0


cdef double PHI_ONE2 = PHI_ONE * PHI_ONE
cdef double FLUX_ZERO2 = FLUX_ZERO * FLUX_ZERO


cdef inline double term(double v0, double m, double s2) noexcept nogil:
    """exp(v0) E[max(0, X)], X ~ N(m, s2) = exp(v0) (m Φ(m/s) + s φ(m/s)) (max(m, 0) exp(v0) when
    s2 <= 0), as rmm.risk.nc3d._flux_sum. The two tails, told apart by m² against x² s² (no √ or
    division there), skip the erfc and the second exp: their double result is known (module doc)."""
    cdef double sd, x, mm
    if s2 > 0.0:
        mm = m * m
        if mm > PHI_ONE2 * s2:
            if m > 0.0:
                return m * exp(v0)
            if mm > FLUX_ZERO2 * s2:
                return 0.0
        sd = sqrt(s2)
        x = m / sd
        return (0.5 * erfc(-x * RSQRT2) * m + exp((x * x) * -0.5) * sd * INV_SQRT_2PI) * exp(v0)
    return m * exp(v0) if m > 0.0 else 0.0


def thin_axis_sum(const double[:, ::1] w, const double[:, ::1] log_wy,
                  const double[:, ::1] u_tilde, const double[:, :, :, ::1] a,
                  const double[:, :, ::1] b, const double[:, ::1] c,
                  const double[::1] xg, const double[::1] wg):
    """Σ_nodes exp(log w) E[max(0, X)] per row (N,) of the thin-axis rule (module doc)."""
    cdef Py_ssize_t n_rows = w.shape[0], n_rings = w.shape[1], half = xg.shape[0]
    cdef Py_ssize_t i, r, j, f, arc
    out = np.empty(n_rows)
    cdef double[::1] res = out
    cdef double total, wr, sr, u0, u_perp, phi_u, cr, alpha, start, arc1, arc2, a0, h, lwa, lwy
    cdef double c1, c2, v0, v1, v2, mid, cm, sm, d, cd, sd
    cdef double cphi[128]
    cdef double sphi[128]
    cdef double lw[128]
    cdef double f0[128]
    cdef double f1[128]
    cdef double f2[128]
    cdef double q11, q12, q22
    cdef Py_ssize_t o, n_phi = 2 * half
    cdef double co[3][6]          # per form: α, β, γ, δ, ε, ζ on the current ring
    cdef double log_wg[64]
    if half > 64:
        raise ValueError("at most 64 ϕ nodes per arc")
    if b.shape[0] != n_rows or a.shape[0] != n_rows or c.shape[0] != n_rows \
            or log_wy.shape[0] != n_rows or log_wy.shape[1] != n_rings \
            or u_tilde.shape[0] != n_rows or wg.shape[0] != half:
        raise ValueError("inconsistent shapes")
    for j in range(half):
        if xg[j] != -xg[half - 1 - j]:
            raise ValueError("the ϕ rule must be symmetric (x_j = −x_{n−1−j})")
    with nogil:
        for j in range(half):
            log_wg[j] = log(wg[j])
        for i in range(n_rows):
            total = 0.0
            u0 = u_tilde[i, 0]
            u_perp = hypot(u_tilde[i, 1], u_tilde[i, 2])
            phi_u = atan2(u_tilde[i, 2], u_tilde[i, 1])
            for r in range(n_rings):
                wr = w[i, r]
                lwy = log_wy[i, r]
                sr = 1.0 - wr * wr
                sr = sqrt(sr) if sr > 0.0 else 0.0
                # _ring_coefficients
                for f in range(3):
                    co[f][0] = (a[i, f, 0, 0] * wr + b[i, f, 0]) * wr + c[i, f]
                    co[f][1] = 2 * a[i, f, 0, 1] * wr + b[i, f, 1]
                    co[f][2] = 2 * a[i, f, 0, 2] * wr + b[i, f, 2]
                    co[f][3] = a[i, f, 1, 1]
                    co[f][4] = 2 * a[i, f, 1, 2]
                    co[f][5] = a[i, f, 2, 2]
                # _phi_nodes: the two arcs between the kink roots
                cr = -wr * u0 / (sr * u_perp)
                if not isfinite(cr):
                    cr = 2.0
                if cr < 1.0 and cr > -1.0:
                    alpha = acos(cr)
                else:
                    alpha = 0.5 * M_PI
                start = phi_u - alpha
                arc1 = 2 * alpha
                arc2 = 2 * M_PI - arc1
                for arc in range(2):
                    if arc == 0:
                        a0 = start
                        h = 0.5 * arc1
                    else:
                        a0 = start + arc1
                        h = 0.5 * arc2
                    lwa = log(h)
                    # cos, sin of ϕ_j = a0 + h (x_j + 1) = mid ± h|x_j| (the Gauss nodes are
                    # symmetric): one sincos per pair by the addition theorem (~1 ulp from cos ϕ_j)
                    mid = a0 + h
                    cm = cos(mid)
                    sm = sin(mid)
                    o = arc * half
                    for j in range(half // 2):
                        d = h * xg[half - 1 - j]
                        cd = cos(d)
                        sd = sin(d)
                        cphi[o + half - 1 - j] = cm * cd - sm * sd
                        sphi[o + half - 1 - j] = sm * cd + cm * sd
                        cphi[o + j] = cm * cd + sm * sd
                        sphi[o + j] = sm * cd - cm * sd
                    if half % 2:
                        cphi[o + half // 2] = cm
                        sphi[o + half // 2] = sm
                    for j in range(half):
                        lw[o + j] = (lwa + log_wg[j]) + lwy
                # the three forms at every node of the ring (a branch-free loop: vectorised)
                for j in range(n_phi):
                    c1 = cphi[j] * sr
                    c2 = sphi[j] * sr
                    q11 = c1 * c1
                    q12 = c1 * c2
                    q22 = c2 * c2
                    f0[j] = ((co[0][1] * c1 + co[0][2] * c2 + co[0][3] * q11 + co[0][4] * q12
                              + co[0][5] * q22) + co[0][0]) + lw[j]
                    f1[j] = (co[1][1] * c1 + co[1][2] * c2 + co[1][3] * q11 + co[1][4] * q12
                             + co[1][5] * q22) + co[1][0]
                    f2[j] = (co[2][1] * c1 + co[2][2] * c2 + co[2][3] * q11 + co[2][4] * q12
                             + co[2][5] * q22) + co[2][0]
                for j in range(n_phi):
                    if f0[j] < -746.0:       # exp(f0) == 0: the term is exactly 0
                        continue
                    total += term(f0[j], f1[j], f2[j])
            res[i] = total
    return out


def flux_sum(const double[:, :] log_w, const double[:, :] m, const double[:, :] s2):
    """Σ_j exp(log_w) E[max(0, X)], X ~ N(m, s2), per row (N,) (rmm.risk.nc3d._flux_sum, for the
    velocity-pole and patch rules): one pass over the nodes instead of one per numpy operation."""
    cdef Py_ssize_t n_rows = log_w.shape[0], n = log_w.shape[1], i, j
    cdef double total, v0
    if m.shape[0] != n_rows or s2.shape[0] != n_rows or m.shape[1] != n or s2.shape[1] != n:
        raise ValueError("inconsistent shapes")
    out = np.empty(n_rows)
    cdef double[::1] res = out
    with nogil:
        for i in range(n_rows):
            total = 0.0
            for j in range(n):
                v0 = log_w[i, j]
                if v0 < -746.0:       # exp(v0) == 0: the term is exactly 0
                    continue
                total += term(v0, m[i, j], s2[i, j])
            res[i] = total
    return out
