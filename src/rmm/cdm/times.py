"""CDM times: `YYYY-MM-DDThh:mm:ss[.f...][Z]` or day-of-year `YYYY-DDDThh:mm:ss[.f...][Z]`, UTC.

Fractional seconds are kept to the microsecond (rounded half up; digits beyond are read and
rounded). Returns timezone-aware UTC datetimes. `parse_time` raises ValueError with a short reason;
the builder turns it into a CdmError naming the key and line.
"""

from __future__ import annotations

from datetime import UTC, datetime, timedelta

_DIGITS = frozenset("0123456789")


def _int(text: str, what: str) -> int:
    if not text or not _DIGITS.issuperset(text):
        raise ValueError(f"bad {what} {text!r}")
    return int(text)


def fast_time(text: str) -> datetime | None:
    """The common calendar form `YYYY-MM-DDThh:mm:ss[.ffffff][Z]` via the C parser, or None when
    the text is anything else (then `parse_time` decides, with its error messages)."""
    if text[-1:] == "Z":
        text = text[:-1]
    n = len(text)
    if (n == 19 or 21 <= n <= 26 and text[19] == ".") and text[10] == "T" and text[4] == "-" \
            and text[7] == "-" and text[13] == ":" and text[16] == ":" and text.isascii() \
            and text[:4].isdigit():
        try:
            dt = datetime.fromisoformat(text)
        except ValueError:
            return None
        return dt.replace(tzinfo=UTC) if dt.tzinfo is None else None
    if (n == 17 or 19 <= n <= 24 and text[17] == ".") and text[8] == "T" and text[4] == "-" \
            and text[11] == ":" and text[14] == ":" and text.isascii():
        return _fast_doy(text, n)
    return None


def _fast_doy(text: str, n: int) -> datetime | None:
    """Day-of-year form `YYYY-DDDThh:mm:ss[.ffffff]` (CARA's), or None (then `parse_time`)."""
    y, d, h, mi, s = text[:4], text[5:8], text[9:11], text[12:14], text[15:17]
    f = text[18:] if n > 17 else "0"
    if not (y.isdigit() and d.isdigit() and h.isdigit() and mi.isdigit() and s.isdigit()
            and f.isdigit()):
        return None
    year, doy, second = int(y), int(d), int(s)
    leap = year % 4 == 0 and (year % 100 != 0 or year % 400 == 0)
    if not 1 <= doy <= (366 if leap else 365) or second == 60:
        return None
    try:
        dt = datetime(year, 1, 1, int(h), int(mi), second, int((f + "00000")[:6]), tzinfo=UTC)
    except ValueError:
        return None
    return dt + timedelta(days=doy - 1) if doy > 1 else dt


def parse_time(text: str) -> datetime:
    """The UTC datetime of a CDM time string (ValueError with a reason if it is not one)."""
    s = text[:-1] if text.endswith("Z") else text
    date, sep, clock = s.partition("T")
    if not sep:
        raise ValueError(f"not a CDM time {text!r} (expected YYYY-MM-DDThh:mm:ss[.fff])")
    parts = date.split("-")
    if len(parts) == 3 and len(parts[0]) == 4 and len(parts[1]) == 2 and len(parts[2]) == 2:
        year, month, day = (_int(p, "date field") for p in parts)
        doy = None
    elif len(parts) == 2 and len(parts[0]) == 4 and len(parts[1]) == 3:
        year, doy = _int(parts[0], "year"), _int(parts[1], "day of year")
        month = day = 1
    else:
        raise ValueError(f"not a CDM date {date!r} (expected YYYY-MM-DD or YYYY-DDD)")
    hms, dot, frac = clock.partition(".")
    hp = hms.split(":")
    if len(hp) != 3 or not all(len(p) == 2 for p in hp):
        raise ValueError(f"not a CDM time of day {clock!r} (expected hh:mm:ss[.fff])")
    hour, minute, second = (_int(p, "time field") for p in hp)
    micro = 0
    carry = 0
    if dot:
        _int(frac, "fraction of second")
        digits = (frac + "000000")[:6]
        micro = int(digits)
        if len(frac) > 6 and frac[6] >= "5":
            micro += 1
            if micro == 1_000_000:
                micro, carry = 0, 1
    if second == 60:
        raise ValueError(f"leap second {clock!r} is not supported")
    try:
        dt = datetime(year, month, day, hour, minute, second, micro, tzinfo=UTC)
    except ValueError as exc:
        raise ValueError(f"impossible date/time {text!r} ({exc})") from None
    if doy is not None:
        days_in_year = 366 if (year % 4 == 0 and (year % 100 != 0 or year % 400 == 0)) else 365
        if not 1 <= doy <= days_in_year:
            raise ValueError(f"impossible day of year {doy} in {text!r}")
        dt += timedelta(days=doy - 1)
    if carry:
        dt += timedelta(seconds=1)
    return dt


def format_time(dt: datetime, z: bool = False) -> str:
    """Calendar form with microseconds, e.g. 2026-12-14T19:50:33.000000 (with a Z when `z`)."""
    dt = dt.astimezone(UTC) if dt.tzinfo is not None else dt
    text = (f"{dt.year:04d}-{dt.month:02d}-{dt.day:02d}T{dt.hour:02d}:{dt.minute:02d}:"
            f"{dt.second:02d}.{dt.microsecond:06d}")
    return text + "Z" if z else text
