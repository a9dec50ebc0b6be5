"""The standard normal CDF and its log for `rmm.risk.pc2d`, without importing scipy for small arrays.

`import scipy.special` costs ~0.2 s in a fresh process (scipy 1.17 clones the numpy namespace for its
array-API layer), which alone would put `rmm assess` on one CDM over its 0.5 s budget. For small
arrays (one CDM: a few thousand quadrature nodes) the CDF is computed from `math.erfc`, accurate to
about one ulp; large batches use `scipy.special` (vectorised C, the fastest path).

    ndtr(t)      = Phi(t) = erfc(-t/sqrt 2) / 2
    log_ndtr(t)  = log Phi(t); below t = -37 (where erfc underflows) the asymptotic series
                   log Phi(t) = -t^2/2 - log(-t) - log(2 pi)/2 + log(1 - 1/t^2 + 3/t^4 - 15/t^6 ...)
                   with 8 terms (truncation < 1e-20 relative there).
"""

from __future__ import annotations

import math

import numpy as np

SMALL = 200_000  # elements; below this the math.erfc path is cheaper than importing scipy
_ERFC = np.frompyfunc(math.erfc, 1, 1)
_RSQRT2 = 1.0 / math.sqrt(2.0)
_HALF_LOG_2PI = 0.5 * math.log(2.0 * math.pi)
_DEEP = -37.0


def _small_ndtr(t: np.ndarray) -> np.ndarray:
    return 0.5 * np.asarray(_ERFC(-t * _RSQRT2), dtype=float)


def _small_log_ndtr(t: np.ndarray) -> np.ndarray:
    out = np.empty_like(t)
    deep = t < _DEEP
    pos = t > 0.0  # log(1 - Phi(-t)) without losing the tiny complement
    mid = ~deep & ~pos
    with np.errstate(divide="ignore"):
        out[mid] = np.log(_small_ndtr(t[mid]))
        out[pos] = np.log1p(-_small_ndtr(-t[pos]))
    td = t[deep]
    if td.size:
        x = 1.0 / (td * td)
        series = np.ones_like(td)
        term = np.ones_like(td)
        for k in range(1, 8):  # (-1)^k (2k-1)!! / t^(2k)
            term = -term * (2 * k - 1) * x
            series += term
        out[deep] = -0.5 * td * td - np.log(-td) - _HALF_LOG_2PI + np.log(series)
    return out


def ndtr(t) -> np.ndarray:
    t = np.asarray(t, dtype=float)
    if t.size > SMALL:
        from scipy import special

        return special.ndtr(t)
    return _small_ndtr(t)


def log_ndtr(t) -> np.ndarray:
    t = np.asarray(t, dtype=float)
    if t.size > SMALL:
        from scipy import special

        return special.log_ndtr(t)
    return _small_log_ndtr(t)


def erfcinv(y: float) -> float:
    """The x with erfc(x) = y, y in (0, 2), for one number (the window tolerances γ of nc3d and
    the usage-violation indicators), without importing scipy: Newton on log erfc(x) − log y from
    x = √(−ln y) (or 0), to within one ulp of math.erfc (tests/test_ndtr_against_scipy.py)."""
    y = float(y)
    if not 0.0 < y < 2.0:
        if y == 0.0:
            return math.inf
        if y == 2.0:
            return -math.inf
        return math.nan
    if y > 1.0:
        return -erfcinv(2.0 - y)
    x = math.sqrt(-math.log(y)) if y < 0.5 else 0.5 * (1.0 - y) * math.sqrt(math.pi)
    target = math.log(y)
    for _ in range(60):
        fx = math.erfc(x)
        step = (math.log(fx) - target) * fx / (-2.0 / math.sqrt(math.pi) * math.exp(-x * x))
        x -= step
        if abs(step) <= 1e-15 * max(1.0, abs(x)):
            break
    return x
