# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True, initializedcheck=False
"""Compiled sphere sums of nc3d (rmm.risk.nc3d.sphere_rate and its rules), each the same lines as
the numpy path, row by row in C:

    eigenframe(q, lam, rho, u, cov, R) -> mp, ũ, gs, Σ      (sphere_rate's per-row moments)
    thin_axis_rate(R, lam, mp, ũ, gs, Σ, w, log_wy, xg, wg)  (_rate_thin_axis: forms + sum)
    thin_axis_sum(w, log_wy, u_tilde, a, b, c, xg, wg) -> (N,) Σ_nodes exp(log w) E[max(0, X)]
    velocity_pole_rate(R, lam, mp, ũ, gs, Σ, monomials, log_w)  (_rate_velocity_pole)
    flux_sum(log_w, m, s2)                                   (_flux_sum, for the patch rule)
    latitude_panels(log_p4, R, xg, wg, x1, w1)               (_thin_axis_latitudes' y panels)

thin_axis_sum:

Same nodes, weights and formula as the numpy path (_phi_nodes, _ring_coefficients, _flux_sum),
evaluated node by node in C loops instead of arrays of (rows × latitudes × ϕ nodes):

  w, log_wy (N, K): the latitudes n̂₀ = w of the K rings and their log weights (importance-map
      weight and Z, from rmm.risk.nc3d._thin_axis_latitudes); s = √max(1 − w², 0);
  u_tilde (N, 3): ũ in the eigenframe (the flux-kink roots on each ring, _phi_nodes);
  a (N, 3, 3, 3), b (N, 3, 3), c (N, 3): the three forms cᵀA_f c + b_fᵀc + c_f (f = log density
      without the thin axis, mean normal velocity, its variance), turned into ring coefficients
      α + β c₁ + γ c₂ + δ c₁² + ε c₁c₂ + ζ c₂² as _ring_coefficients does;
  xg, wg: Gauss–Legendre nodes and weights of one ϕ arc (n_ϕ/2 of them, symmetric about 0).

cos ϕ and sin ϕ of the nodes come from the addition theorem: arc 1 (half-width h₁ = α) is centred
on ϕᵤ and arc 2 (h₂ = π − α) on ϕᵤ + π, the nodes are mid ± h|x_j| (the Gauss rule is symmetric),
and cos, sin of h₂|x_j| = π|x_j| − h₁|x_j| follow from those of h₁|x_j| and the fixed π|x_j|: one
sincos per node pair of arc 1, i.e. a quarter of the nodes, plus one per row for ϕᵤ (each value
within an ulp or two of cos/sin of the rounded ϕ, the size of the rounding of ϕ itself; the rates
move by ≲ 2e-14 relative against computing every ϕ).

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
numpy path to rounding (≲ 2e-14 relative, the ϕ node rounding above; Nc ~1e-15;
tests/test_nc3d_compiled_against_numpy.py).
"""

from libc.math cimport M_PI, acos, atan2, cos, erfc, exp, fabs, hypot, isfinite, log, log1p, sin, sqrt

import numpy as np

cdef double INV_SQRT_2PI = 1.0 / sqrt(2.0 * M_PI)
cdef double RSQRT2 = 1.0 / sqrt(2.0)


cdef double PHI_ONE = 8.5      # x = m/s above: Φ(x) rounds to 1 and s φ(x) < 1e-18 m: flux = m
cdef double FLUX_ZERO = -38.7  # x below: erfc(−x/√2) and exp(−x²/2) are both exactly 0.0


cdef double PHI_ONE2 = PHI_ONE * PHI_ONE
cdef double FLUX_ZERO2 = FLUX_ZERO * FLUX_ZERO


cdef double NEGLIGIBLE = 2.0 ** -60   # of the row's running sum (tail_term)


cdef inline double tail_term(double v0, double m, double s2, double total) noexcept nogil:
    """exp(v0) E[max(0, X)], X ~ N(m, s2) = exp(v0) (m Φ(m/s) + s φ(m/s)) (max(m, 0) exp(v0) when
    s2 <= 0), as rmm.risk.nc3d._flux_sum. The two tails, told apart by m² against x² s² (no √ or
    division there), skip the erfc and the second exp: their double result is known (module doc).
    A node whose term is provably below 2⁻⁶⁰ of the row's running sum `total` gives 0 (so the
    skipped terms of a row add up to at most n_nodes · 2⁻⁶⁰ <= 1e-15 of its sum), without its
    erfc and, in the lower tail, its second exp. The bounds:
      −38.7 < x = m/s < −8.5: flux = s(φ(x) + xΦ(x)) <= s φ(x)/x² (Mills' ratio,
          Φ(x) >= φ(x)(1/|x| − 1/|x|³)): one exp, of v0 − x²/2;
      otherwise: flux <= max(m, 0) + s φ(0) (E max(0, X) <= max(m, 0) + E max(0, X − m)),
          times exp(v0), which the term needs anyway."""
    cdef double sd, x, mm, bound, ev
    if s2 > 0.0:
        mm = m * m
        if mm > PHI_ONE2 * s2:
            if m > 0.0:
                return m * exp(v0)
            if mm > FLUX_ZERO2 * s2:
                return 0.0
            bound = exp(v0 - 0.5 * (mm / s2)) * sqrt(s2) * INV_SQRT_2PI * (s2 / mm)
            if bound < NEGLIGIBLE * total:
                return 0.0
        sd = sqrt(s2)
        ev = exp(v0)
        if ev * ((m if m > 0.0 else 0.0) + sd * INV_SQRT_2PI) < NEGLIGIBLE * total:
            return 0.0                # flux <= max(m, 0) + s φ(0) (E max(0, X − m) = s φ(0))
        x = m / sd
        return (0.5 * erfc(-x * RSQRT2) * m + exp((x * x) * -0.5) * sd * INV_SQRT_2PI) * ev
    return m * exp(v0) if m > 0.0 else 0.0


def thin_axis_sum(const double[:, ::1] w, const double[:, ::1] log_wy,
                  const double[:, ::1] u_tilde, const double[:, :, :, ::1] a,
                  const double[:, :, ::1] b, const double[:, ::1] c,
                  const double[::1] xg, const double[::1] wg):
    """Σ_nodes exp(log w) E[max(0, X)] per row (N,) of the thin-axis rule (module doc)."""
    cdef Py_ssize_t n_rows = w.shape[0], n_rings = w.shape[1], half = xg.shape[0]
    cdef Py_ssize_t i, r, j, f
    out = np.empty(n_rows)
    cdef double[::1] res = out
    cdef double total, wr, sr, u0, u_perp, phi_u, cr, alpha, arc1, arc2, lwy
    cdef double c1, c2, d, cd, sd, cd2, sd2, cmu, smu, h1, h2, lwa, lwb
    cdef double cpx[32]
    cdef double spx[32]
    cdef double cphi[128]
    cdef double sphi[128]
    cdef double lw[128]
    cdef double f0[128]
    cdef double f1[128]
    cdef double f2[128]
    cdef double q11, q12, q22
    cdef Py_ssize_t n_phi = 2 * half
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
        for j in range(half // 2):
            cpx[j] = cos(M_PI * xg[half - 1 - j])
            spx[j] = sin(M_PI * xg[half - 1 - j])
        for i in range(n_rows):
            total = 0.0
            u0 = u_tilde[i, 0]
            u_perp = hypot(u_tilde[i, 1], u_tilde[i, 2])
            phi_u = atan2(u_tilde[i, 2], u_tilde[i, 1])
            cmu = cos(phi_u)
            smu = sin(phi_u)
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
                arc1 = 2 * alpha
                arc2 = 2 * M_PI - arc1
                h1 = 0.5 * arc1
                h2 = 0.5 * arc2
                # cos, sin of ϕ = mid ± h|x_j| on each arc (the Gauss nodes are symmetric), by the
                # addition theorem: arc 1 is centred on ϕᵤ, arc 2 on ϕᵤ + π, and with h₂ = π − h₁,
                # cos, sin of h₂|x_j| follow from those of h₁|x_j| and of π|x_j| (fixed): one
                # sincos per node pair of arc 1 only (each value within an ulp or two)
                for j in range(half // 2):
                    d = h1 * xg[half - 1 - j]
                    cd = cos(d)
                    sd = sin(d)
                    cphi[half - 1 - j] = cmu * cd - smu * sd
                    sphi[half - 1 - j] = smu * cd + cmu * sd
                    cphi[j] = cmu * cd + smu * sd
                    sphi[j] = smu * cd - cmu * sd
                    cd2 = cpx[j] * cd + spx[j] * sd          # cos(π|x| − h₁|x|)
                    sd2 = spx[j] * cd - cpx[j] * sd
                    cphi[2 * half - 1 - j] = -cmu * cd2 + smu * sd2
                    sphi[2 * half - 1 - j] = -smu * cd2 - cmu * sd2
                    cphi[half + j] = -cmu * cd2 - smu * sd2
                    sphi[half + j] = -smu * cd2 + cmu * sd2
                if half % 2:
                    cphi[half // 2] = cmu
                    sphi[half // 2] = smu
                    cphi[half + half // 2] = -cmu
                    sphi[half + half // 2] = -smu
                lwa = log(h1)
                lwb = log(h2)
                for j in range(half):
                    lw[j] = (lwa + log_wg[j]) + lwy
                    lw[half + j] = (lwb + log_wg[j]) + lwy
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
                    total += tail_term(f0[j], f1[j], f2[j], total)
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
                total += tail_term(v0, m[i, j], s2[i, j], total)
            res[i] = total
    return out


def eigenframe(const double[:, :, ::1] q, double[:, ::1] lam, const double[:, ::1] rho,
               const double[:, ::1] u, const double[:, :, ::1] cov, const double[::1] R):
    """The per-row moments of rmm.risk.nc3d.sphere_rate in the eigenframe of C_ρρ (its numpy
    lines, row by row in C): from eigh's q (N, 3, 3) and λ (N, 3, clamped here in place as there),
    returns mp = qᵀρ̄ (axis 0 signed so that mp₀ >= 0), ũ = qᵀū − K mp, gs = −R (K + Kᵀ)/2 and
    Σ = qᵀC_uu q − K (qᵀC_uρ q)ᵀ with K = (qᵀC_uρ q) diag(1/λ) — arrays (N, 3), (N, 3),
    (N, 3, 3), (N, 3, 3)."""
    cdef Py_ssize_t n = q.shape[0], i, j, k, l
    if lam.shape[0] != n or rho.shape[0] != n or u.shape[0] != n or cov.shape[0] != n \
            or R.shape[0] != n or cov.shape[1] != 6 or cov.shape[2] != 6:
        raise ValueError("inconsistent shapes")
    mp_a, ut_a = np.empty((n, 3)), np.empty((n, 3))
    gs_a, sig_a = np.empty((n, 3, 3)), np.empty((n, 3, 3))
    cdef double[:, ::1] mp = mp_a, ut = ut_a
    cdef double[:, :, ::1] gs = gs_a, sig = sig_a
    cdef double qs[3][3]
    cdef double t[3][3]
    cdef double cup[3][3]
    cdef double cuu[3][3]
    cdef double gain[3][3]
    cdef double mv[3]
    cdef double floor, sign, acc, half_r
    with nogil:
        for i in range(n):
            floor = 1e-14 * lam[i, 2] + 1e-300          # λ = max(λ, 1e-14 λ_max + 1e-300)
            for j in range(3):
                if lam[i, j] < floor:
                    lam[i, j] = floor
            for j in range(3):
                mp[i, j] = (q[i, 0, j] * rho[i, 0] + q[i, 1, j] * rho[i, 1]) + q[i, 2, j] * rho[i, 2]
            sign = -1.0 if mp[i, 0] < 0 else 1.0
            for k in range(3):
                qs[k][0] = q[i, k, 0] * sign
                qs[k][1] = q[i, k, 1]
                qs[k][2] = q[i, k, 2]
            mp[i, 0] = mp[i, 0] * sign
            for j in range(3):
                mv[j] = (qs[0][j] * u[i, 0] + qs[1][j] * u[i, 1]) + qs[2][j] * u[i, 2]
            # cup = qᵀ C_uρ q, cuu = qᵀ C_uu q  (left to right: (qᵀ C) q)
            for j in range(3):
                for k in range(3):
                    t[j][k] = (qs[0][j] * cov[i, 3, k] + qs[1][j] * cov[i, 4, k]) + qs[2][j] * cov[i, 5, k]
            for j in range(3):
                for k in range(3):
                    cup[j][k] = (t[j][0] * qs[0][k] + t[j][1] * qs[1][k]) + t[j][2] * qs[2][k]
            for j in range(3):
                for k in range(3):
                    t[j][k] = ((qs[0][j] * cov[i, 3, 3 + k] + qs[1][j] * cov[i, 4, 3 + k])
                               + qs[2][j] * cov[i, 5, 3 + k])
            for j in range(3):
                for k in range(3):
                    cuu[j][k] = (t[j][0] * qs[0][k] + t[j][1] * qs[1][k]) + t[j][2] * qs[2][k]
            for j in range(3):
                for k in range(3):
                    gain[j][k] = cup[j][k] / lam[i, k]
            for j in range(3):
                for k in range(3):
                    acc = (gain[j][0] * cup[k][0] + gain[j][1] * cup[k][1]) + gain[j][2] * cup[k][2]
                    sig[i, j, k] = cuu[j][k] - acc
                ut[i, j] = mv[j] - ((gain[j][0] * mp[i, 0] + gain[j][1] * mp[i, 1])
                                    + gain[j][2] * mp[i, 2])
            half_r = -R[i] * 0.5
            for j in range(3):
                for k in range(3):
                    gs[i, j, k] = half_r * (gain[j][k] + gain[k][j])
    return mp_a, ut_a, gs_a, sig_a


def thin_axis_rate(const double[::1] R, const double[:, ::1] lam, const double[:, ::1] mp,
                   const double[:, ::1] u_tilde, const double[:, :, ::1] gs,
                   const double[:, :, ::1] sig, const double[:, ::1] w,
                   const double[:, ::1] log_wy, const double[::1] xg, const double[::1] wg):
    """thin_axis_sum with the three forms built here from the eigenframe moments, as
    rmm.risk.nc3d._rate_thin_axis builds them: log p without the thin axis
    (A = diag(0, −R²/2λ₁, −R²/2λ₂), b = (0, R mp₁/λ₁, R mp₂/λ₂),
    c = −½ Σ_{i=1,2} (log 2πλᵢ + mpᵢ²/λᵢ)), the mean normal velocity (gs, −ũ, 0) and its variance
    (Σ, 0, 0)."""
    cdef Py_ssize_t n = R.shape[0], i, j, k
    if lam.shape[0] != n or mp.shape[0] != n or u_tilde.shape[0] != n or gs.shape[0] != n \
            or sig.shape[0] != n:
        raise ValueError("inconsistent shapes")
    a_a, b_a, c_a = np.zeros((n, 3, 3, 3)), np.zeros((n, 3, 3)), np.zeros((n, 3))
    cdef double[:, :, :, ::1] a = a_a
    cdef double[:, :, ::1] b = b_a
    cdef double[:, ::1] c = c_a
    cdef double inv1, inv2
    with nogil:
        for i in range(n):
            inv1 = 1.0 / lam[i, 1]
            inv2 = 1.0 / lam[i, 2]
            a[i, 0, 1, 1] = -0.5 * R[i] * R[i] * inv1
            a[i, 0, 2, 2] = -0.5 * R[i] * R[i] * inv2
            b[i, 0, 1] = R[i] * mp[i, 1] * inv1
            b[i, 0, 2] = R[i] * mp[i, 2] * inv2
            c[i, 0] = -0.5 * ((log(2 * M_PI * lam[i, 1]) + mp[i, 1] * mp[i, 1] * inv1)
                              + (log(2 * M_PI * lam[i, 2]) + mp[i, 2] * mp[i, 2] * inv2))
            for j in range(3):
                b[i, 1, j] = -u_tilde[i, j]
                for k in range(3):
                    a[i, 1, j, k] = gs[i, j, k]
                    a[i, 2, j, k] = sig[i, j, k]
    return thin_axis_sum(w, log_wy, u_tilde, a, b, c, xg, wg)


def velocity_pole_rate(const double[::1] R, const double[:, ::1] lam, const double[:, ::1] mp,
                       const double[:, ::1] u_tilde, const double[:, :, ::1] gs,
                       const double[:, :, ::1] sig, const double[:, ::1] monomials,
                       const double[::1] log_w):
    """rmm.risk.nc3d._rate_velocity_pole row by row: the pole frame E = [ê₃ ê₁ ê₂] (_pole_frame),
    the three forms turned into it (EᵀAE, Eᵀb: the 9 coefficients of the fixed node monomials
    (p₀², p₁², p₂², p₀p₁, p₀p₂, p₁p₂, p₀, p₁, p₂), monomials (9, J)), then Σ_j term per node."""
    cdef Py_ssize_t n = R.shape[0], n_nodes = log_w.shape[0], i, j, k, l, f
    if lam.shape[0] != n or mp.shape[0] != n or u_tilde.shape[0] != n or gs.shape[0] != n \
            or sig.shape[0] != n or monomials.shape[0] != 9 or monomials.shape[1] != n_nodes:
        raise ValueError("inconsistent shapes")
    out = np.empty(n)
    cdef double[::1] res = out
    cdef double e[3][3]           # columns ê₃, ê₁, ê₂
    cdef double am[3][3][3]       # the three forms' matrices
    cdef double bv[3][3]          # and vectors
    cdef double t[3][3]
    cdef double at[3][3]
    cdef double co[3][9]
    cdef double e3[3]
    cdef double hp[3]
    cdef double e1[3]
    cdef double e2[3]
    cdef double inv[3]
    cdef double fv[3][128]
    cdef Py_ssize_t j0, nb
    cdef double norm, nrm1, const, total, v0, rr
    with nogil:
        for i in range(n):
            # _pole_frame
            norm = sqrt((u_tilde[i, 0] * u_tilde[i, 0] + u_tilde[i, 1] * u_tilde[i, 1])
                        + u_tilde[i, 2] * u_tilde[i, 2])
            for k in range(3):
                e3[k] = u_tilde[i, k] / (norm if norm > 1e-300 else 1e-300)
            if not (norm > 0):
                e3[0], e3[1], e3[2] = 1.0, 0.0, 0.0
            if fabs(e3[0]) < 0.9:
                hp[0], hp[1], hp[2] = 1.0, 0.0, 0.0
            else:
                hp[0], hp[1], hp[2] = 0.0, 1.0, 0.0
            e1[0] = e3[1] * hp[2] - e3[2] * hp[1]
            e1[1] = e3[2] * hp[0] - e3[0] * hp[2]
            e1[2] = e3[0] * hp[1] - e3[1] * hp[0]
            nrm1 = sqrt((e1[0] * e1[0] + e1[1] * e1[1]) + e1[2] * e1[2])
            for k in range(3):
                e1[k] = e1[k] / nrm1
            e2[0] = e3[1] * e1[2] - e3[2] * e1[1]
            e2[1] = e3[2] * e1[0] - e3[0] * e1[2]
            e2[2] = e3[0] * e1[1] - e3[1] * e1[0]
            for k in range(3):
                e[k][0], e[k][1], e[k][2] = e3[k], e1[k], e2[k]
            # the forms: log p (diag −R²/2λ, R mp/λ), mean normal velocity (gs, −ũ), variance (Σ)
            rr = R[i]
            for k in range(3):
                inv[k] = 1.0 / lam[i, k]
                bv[0][k] = rr * mp[i, k] * inv[k]
                bv[1][k] = -u_tilde[i, k]
                bv[2][k] = 0.0
                for l in range(3):
                    am[0][k][l] = -0.5 * (rr * rr) * inv[k] if k == l else 0.0
                    am[1][k][l] = gs[i, k, l]
                    am[2][k][l] = sig[i, k, l]
            for f in range(3):
                for k in range(3):          # t = Eᵀ A, at = t E
                    for l in range(3):
                        t[k][l] = (e[0][k] * am[f][0][l] + e[1][k] * am[f][1][l]) + e[2][k] * am[f][2][l]
                for k in range(3):
                    for l in range(3):
                        at[k][l] = (t[k][0] * e[0][l] + t[k][1] * e[1][l]) + t[k][2] * e[2][l]
                co[f][0], co[f][1], co[f][2] = at[0][0], at[1][1], at[2][2]
                co[f][3], co[f][4], co[f][5] = 2 * at[0][1], 2 * at[0][2], 2 * at[1][2]
                for k in range(3):
                    co[f][6 + k] = (e[0][k] * bv[f][0] + e[1][k] * bv[f][1]) + e[2][k] * bv[f][2]
            const = -0.5 * ((log(2 * M_PI * lam[i, 0]) + mp[i, 0] * mp[i, 0] * inv[0])
                            + (log(2 * M_PI * lam[i, 1]) + mp[i, 1] * mp[i, 1] * inv[1])
                            + (log(2 * M_PI * lam[i, 2]) + mp[i, 2] * mp[i, 2] * inv[2]))
            total = 0.0
            for j0 in range(0, n_nodes, 128):
                nb = min(128, n_nodes - j0)
                for j in range(nb):         # the forms of 128 nodes: branch-free, vectorised
                    for f in range(3):
                        fv[f][j] = ((((((((co[f][0] * monomials[0, j0 + j]
                                           + co[f][1] * monomials[1, j0 + j])
                                          + co[f][2] * monomials[2, j0 + j])
                                         + co[f][3] * monomials[3, j0 + j])
                                        + co[f][4] * monomials[4, j0 + j])
                                       + co[f][5] * monomials[5, j0 + j])
                                      + co[f][6] * monomials[6, j0 + j])
                                     + co[f][7] * monomials[7, j0 + j])
                                    + co[f][8] * monomials[8, j0 + j])
                for j in range(nb):
                    v0 = fv[0][j] + (const + log_w[j0 + j])
                    if v0 < -746.0:       # exp(v0) == 0: the term is exactly 0
                        continue
                    total += tail_term(v0, fv[1][j], fv[2][j], total)
            res[i] = total
    return out


def latitude_panels(const double[:, ::1] log_p4, const double[::1] R, const double[::1] xg,
                    const double[::1] wg, const double[::1] x1, const double[::1] w1):
    """The y panels of rmm.risk.nc3d._thin_axis_latitudes row by row (its numpy lines after the
    log Φ values log_p4 (4, N) at w = −1, 1, −w*, w*): three panels (xg, wg: k-point rule on
    [0, 1]) split at the tangency y values, or one (x1, w1: 3k points) when a panel is thinner than
    0.1. Returns log p = log Φ of the nodes' w (for ndtri_exp) and log(w_y Z), both (N, 3k)."""
    cdef Py_ssize_t n = R.shape[0], k = xg.shape[0], i, j, p
    if log_p4.shape[0] != 4 or log_p4.shape[1] != n or wg.shape[0] != k \
            or x1.shape[0] != 3 * k or w1.shape[0] != 3 * k:
        raise ValueError("inconsistent shapes")
    lp_a, lw_a = np.empty((n, 3 * k)), np.empty((n, 3 * k))
    cdef double[:, ::1] log_p = lp_a, log_w = lw_a
    cdef double ratio, log_z, y1, y2, den, yv, wv, lpb
    cdef double edges[4]
    cdef double width[3]
    with nogil:
        for i in range(n):
            lpb = log_p4[1, i]
            ratio = exp(log_p4[0, i] - lpb)                  # Φ(α)/Φ(β) <= 1
            log_z = (-log(R[i]) + lpb) + log1p(-(ratio if ratio < 1 - 1e-16 else 1 - 1e-16))
            den = 1 - ratio
            if not (den >= 1e-300):
                den = 1e-300
            y1 = (exp(log_p4[2, i] - lpb) - ratio) / den
            y2 = (exp(log_p4[3, i] - lpb) - ratio) / den
            y1 = 0.0 if y1 < 0.0 else (1.0 if y1 > 1.0 else y1)
            y2 = 0.0 if y2 < 0.0 else (1.0 if y2 > 1.0 else y2)
            edges[0], edges[3] = 0.0, 1.0
            edges[1], edges[2] = (y1, y2) if y1 <= y2 else (y2, y1)
            for p in range(3):
                width[p] = edges[p + 1] - edges[p]
            if width[0] < 0.1 or width[1] < 0.1 or width[2] < 0.1:
                for j in range(3 * k):
                    yv = x1[j]
                    log_p[i, j] = lpb + log(yv + (1 - yv) * ratio)
                    wv = w1[j]
                    log_w[i, j] = log(wv if wv > 1e-300 else 1e-300) + log_z
            else:
                for p in range(3):
                    for j in range(k):
                        yv = edges[p] + width[p] * xg[j]
                        log_p[i, p * k + j] = lpb + log(yv + (1 - yv) * ratio)
                        wv = width[p] * wg[j]
                        log_w[i, p * k + j] = log(wv if wv > 1e-300 else 1e-300) + log_z
    return lp_a, lw_a
