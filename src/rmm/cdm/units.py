"""Units of CDM values: the standard unit of each keyword and the conversions between compatible
units.

Every unit string the reader accepts maps to (dimension, factor to SI). Two units are compatible
when their dimensions are equal; a value `v [u]` is `v * factor(u)` in SI. Angles stay in degrees
and percentages in percent (the model is SI for lengths, speeds, areas, masses and times).
"""

from __future__ import annotations

# unit text -> (dimension, factor to SI)
UNITS: dict[str, tuple[str, float]] = {
    "m": ("L", 1.0),
    "km": ("L", 1e3),
    "cm": ("L", 1e-2),
    "m/s": ("L/T", 1.0),
    "km/s": ("L/T", 1e3),
    "m**2": ("L2", 1.0),
    "km**2": ("L2", 1e6),
    "m**2/s": ("L2/T", 1.0),
    "km**2/s": ("L2/T", 1e6),
    "m**2/s**2": ("L2/T2", 1.0),
    "km**2/s**2": ("L2/T2", 1e6),
    "m**2/s**3": ("L2/T3", 1.0),
    "km**2/s**3": ("L2/T3", 1e6),
    "m**2/s**4": ("L2/T4", 1.0),
    "km**2/s**4": ("L2/T4", 1e6),
    "m/s**2": ("L/T2", 1.0),
    "km/s**2": ("L/T2", 1e3),
    "m**2/kg": ("L2/M", 1.0),
    "km**2/kg": ("L2/M", 1e6),
    "m**3/kg": ("L3/M", 1.0),
    "m**3/(kg*s)": ("L3/MT", 1.0),
    "m**3/(kg*s**2)": ("L3/MT2", 1.0),
    "m**4/kg**2": ("L4/M2", 1.0),
    "kg": ("M", 1.0),
    "g": ("M", 1e-3),
    "W/kg": ("P/M", 1.0),
    "s": ("T", 1.0),
    "min": ("T", 60.0),
    "h": ("T", 3600.0),
    "d": ("T", 86400.0),
    "deg": ("A", 1.0),
    "%": ("%", 1.0),
}

DIMENSION_NAMES = {
    "L": "a length", "L/T": "a speed", "L2": "an area", "L2/T": "a position-velocity covariance",
    "L2/T2": "a velocity variance", "L/T2": "an acceleration", "L2/M": "an area over mass",
    "M": "a mass", "T": "a time span", "A": "an angle", "%": "a percentage",
}


_BY_LOWER = {u.lower(): u for u in UNITS}


def normalise(unit: str) -> str:
    """Unit text as written, with spaces removed, `^` read as `**` and the case of a known unit
    restored (`KM` is km)."""
    unit = unit.replace(" ", "")
    if "^" in unit:
        unit = unit.replace("^", "**")
    if unit not in UNITS:
        unit = _BY_LOWER.get(unit.lower(), unit)
    return unit


def si_factor(unit: str) -> float:
    """Factor from `unit` to SI (1.0 for a unit not in the table, e.g. a dimensionless keyword)."""
    entry = UNITS.get(unit)
    return entry[1] if entry else 1.0


def convert_factor(given: str, standard: str | None) -> float | None:
    """Factor turning a value in `given` into a value in `standard`, or None when incompatible."""
    if standard is None:
        return None
    g = UNITS.get(given)
    s = UNITS.get(standard)
    if g is None or s is None or g[0] != s[0]:
        return None
    return g[1] / s[1]


def describe(standard: str | None) -> str:
    """'a length (standard m)' — for messages about incompatible units."""
    if standard is None:
        return "a dimensionless value (no unit)"
    dim = UNITS.get(standard, ("?", 1.0))[0]
    name = DIMENSION_NAMES.get(dim, "a quantity")
    return f"{name} (standard {standard})"
