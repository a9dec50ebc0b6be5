"""How rmm writes numbers for people: Pc, lengths, speeds, percentages, epochs and UTC times,
and the one pair of ISO 8601 helpers every layer uses for times kept as text (`iso`, `parse_iso`;
CDM time fields themselves are read by rmm.cdm.times).

One set of rules for every command's text output and for the report (summary.txt/.html, the mail
subject, figure legends and titles), so an operator reads the same value the same way everywhere:

- lengths and speeds to the millimetre (per second) from 1 up, 4 significant digits below
  (a GEO pair's 0.0348 m/s is not "0.000 km/s", a 5 mm sigma not "0.0 m");
- Pc with 4 significant digits (`2.997e-03`), exactly 0 as `0`;
- relative differences as signed percentages, with small ones kept visible (`+0.012 %`);
- maneuver epochs as the time before TCA, `TCA-0:37:00.0` (tenths of a second);
- UTC times as ISO 8601 with microseconds, `2027-01-21T07:30:45.560700Z` (never truncated).

Missing values (None, NaN) read `missing` ("n/a" unless the caller's table uses "-").
"""

from __future__ import annotations

import math
from datetime import UTC, datetime

NA = "n/a"


def _missing(x) -> bool:
    return x is None or (isinstance(x, float) and not math.isfinite(x))


def number(x: float, *, sign: bool = False) -> str:
    """The length/speed rule without a unit: 3 decimals from 1 up (and 0), else 4 significant."""
    x = float(x)
    s = "+" if sign else ""
    if x == 0 or abs(x) >= 1:
        return f"{x + 0.0:{s}.3f}"  # + 0.0: no "-0.000"
    return f"{x:{s}.4g}"


def length(m: float | None, *, sign: bool = False, missing: str = NA) -> str:
    """A length [m]: `70.243 m`, `0.005123 m`."""
    return missing if _missing(m) else f"{number(m, sign=sign)} m"


def speed(mps: float | None, *, sign: bool = False, missing: str = NA) -> str:
    """A speed [m/s]: `13182.163 m/s`, `0.03481 m/s`, Δv `-0.02 m/s` (with sign=True `+0.01 m/s`)."""
    return missing if _missing(mps) else f"{number(mps, sign=sign)} m/s"


def seconds(s: float | None, *, sign: bool = False, missing: str = NA) -> str:
    """A short duration [s] by the same rule: `-0.006869 s`, `+1.250 s`."""
    return missing if _missing(s) else f"{number(s, sign=sign)} s"


def pc(p: float | None, *, missing: str = NA) -> str:
    """A probability: `2.997e-03`; exactly 0 as `0`."""
    if _missing(p):
        return missing
    return "0" if p == 0 else f"{p:.3e}"


def percent(fraction: float | None, *, missing: str = NA) -> str:
    """A relative difference as a signed percentage: `+12.3 %`, `-0.042 %`, `0 %`."""
    if _missing(fraction):
        return missing
    pct = 100.0 * fraction
    if pct == 0:
        return "0 %"
    return f"{pct:+.1f} %" if abs(pct) >= 0.1 else f"{pct:+.2g} %"


def epoch(offset_s: float) -> str:
    """A maneuver epoch given in seconds before TCA: `TCA-0:37:00.0`."""
    tenths = round(float(offset_s) * 10)  # round first: 119.98 s is 0:02:00.0, not 0:01:60.0
    sign = "-" if tenths >= 0 else "+"
    m, t = divmod(abs(tenths), 600)
    return f"TCA{sign}{m // 60:d}:{m % 60:02d}:{t // 10:02d}.{t % 10:d}"


def iso(t: datetime | None) -> str | None:
    """A datetime as rmm keeps times in results and state: ISO 8601 with microseconds and `Z`
    for UTC (`2027-01-21T07:30:45.560700Z`); None stays None."""
    if t is None:
        return None
    return t.isoformat(timespec="microseconds").replace("+00:00", "Z")


def parse_iso(text: str | None) -> datetime | None:
    """The inverse of `iso`: ISO 8601 text (`Z` or an offset; none means UTC) as an aware
    datetime; None or "" gives None, and text that is not a time raises ValueError."""
    if not text:
        return None
    d = datetime.fromisoformat(str(text).replace("Z", "+00:00"))
    return d if d.tzinfo else d.replace(tzinfo=UTC)


def _as_datetime(t) -> datetime | None:
    if isinstance(t, datetime):
        return t if t.tzinfo else t.replace(tzinfo=UTC)
    try:
        return parse_iso(str(t))
    except ValueError:
        return None


def utc(t, *, missing: str = NA) -> str:
    """A UTC time (datetime or ISO text) as `2027-01-21T07:30:45.560700Z`; text that is not a
    time is returned as it is."""
    if t is None or t == "":
        return missing
    d = _as_datetime(t)
    if d is None:
        return str(t)
    d = d.astimezone(UTC)
    return d.strftime("%Y-%m-%dT%H:%M:%S.") + f"{d.microsecond:06d}Z"

