"""Property: random valid CDMs survive KVN -> model -> XML -> model -> KVN -> model exactly, and the
builder's inline path gives the same model as its reference path."""

from datetime import UTC, datetime, timedelta

from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from rmm.cdm import parse_cdm, to_kvn, to_xml
from rmm.cdm.builder import build
from rmm.cdm.keywords import ENUMS, EXTRA_ROWS, ROW_KEYS, SPECS, XYZ_KEYS
from rmm.cdm.kvn import lex_kvn
from rmm.cdm.times import format_time

TEXT = st.text(alphabet="ABCDEFGHIJKLMNOPQRSTUVWXYZ0123456789 -_.,:/()+", min_size=1,
               max_size=24).map(str.strip).filter(bool)
NUMBER = st.floats(allow_nan=False, allow_infinity=False, width=64)
TIME = st.datetimes(min_value=datetime(1957, 10, 4), max_value=datetime(2100, 1, 1)).map(
    lambda d: d.replace(tzinfo=UTC))
COMMENT = st.text(alphabet="abcdefghijklmnopqrstuvwxyz ABC=[]0123456789.<>&'\"", max_size=30
                  ).map(str.strip)


def value_for(draw, spec):
    if spec.type == "float":
        return repr(draw(NUMBER))
    if spec.type == "int":
        return str(draw(st.integers(-10**6, 10**9)))
    if spec.type == "intlist":
        return " ".join(map(str, draw(st.lists(st.integers(0, 100), min_size=1, max_size=4))))
    if spec.type == "time":
        t = draw(TIME)
        if draw(st.booleans()):
            return format_time(t)
        doy = (t - datetime(t.year, 1, 1, tzinfo=UTC)).days + 1
        return f"{t.year:04d}-{doy:03d}T{t:%H:%M:%S}.{t.microsecond:06d}Z"
    if spec.type == "str":
        return draw(TEXT)
    return draw(st.sampled_from(sorted(ENUMS[spec.type])))


def section(draw, part, version, skip=()):
    lines = []
    for c in draw(st.lists(COMMENT, max_size=2)):
        lines.append(f"COMMENT {c}")
    for spec in SPECS.values():
        if spec.part != part or spec.keyword in skip or spec.group in ("cov", "cov9", "xyz"):
            continue
        if spec.v2 and version == "1.0":
            continue
        if spec.group in ("state", "relsv") or spec.mandatory or draw(st.booleans()):
            if spec.type == "float" and not spec.mandatory and spec.index < 0 \
                    and draw(st.integers(0, 9)) == 0:
                value = "NaN"
            else:
                value = value_for(draw, spec)
            unit = f" [{spec.unit}]" if spec.unit and draw(st.booleans()) else ""
            lines.append(f"{spec.keyword} = {value}{unit}")
    return lines


def covariance(draw, version):
    lines = []
    if version == "1.0" or draw(st.booleans()):
        keys = [s.keyword for s in SPECS.values() if s.group == "cov"]
        for row in EXTRA_ROWS:
            if draw(st.booleans()):
                keys += ROW_KEYS[row]
        lines += [f"{k} = {draw(NUMBER)!r}" for k in keys]
    if version == "2.0" and draw(st.booleans()):
        lines += [f"{k} = {draw(NUMBER)!r}" for k in XYZ_KEYS]
    return lines


@st.composite
def kvn_cdm(draw):
    version = draw(st.sampled_from(["1.0", "2.0"]))
    lines = [f"CCSDS_CDM_VERS = {version}"] + section(draw, "H", version) + section(draw, "R",
                                                                                  version)
    for name in ("OBJECT1", "OBJECT2"):
        lines.append(f"OBJECT = {name}")
        lines += section(draw, "M", version, skip=("OBJECT", "ALT_COV_TYPE"))
        lines += section(draw, "D", version)
        lines += covariance(draw, version)
        if version == "2.0":
            for k in draw(st.lists(st.sampled_from(["A", "B_2", "OPS"]), unique=True,
                                   max_size=2)):
                lines.append(f"USER_DEFINED_{k} = {draw(TEXT)}")
    return "\n".join(lines) + "\n"


@settings(max_examples=80, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(kvn_cdm())
def test_random_cdm_round_trips_exactly(text):
    a = parse_cdm(text.encode(), lenient=False).cdm
    b = parse_cdm(to_xml(a).encode()).cdm
    c = parse_cdm(to_kvn(b).encode()).cdm
    assert a == b
    assert b == c
    assert to_kvn(a) == to_kvn(c)
    assert to_xml(a) == to_xml(c)


@settings(max_examples=100, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(kvn_cdm())
def test_inline_path_equals_reference_path(text):
    tokens = lex_kvn(text)
    fast = build(tokens, name="x", lenient=False, warnings=[], xml=False, inline=True)
    slow = build(tokens, name="x", lenient=False, warnings=[], xml=False, inline=False)
    assert fast == slow
    assert to_kvn(fast) == to_kvn(slow)


@given(TIME)
def test_time_text_round_trip(t):
    from rmm.cdm.times import fast_time, parse_time

    text = format_time(t)
    assert parse_time(text) == t == fast_time(text)
    assert parse_time(text + "Z") == t
    doy = (t - datetime(t.year, 1, 1, tzinfo=UTC)).days + 1
    assert parse_time(f"{t.year:04d}-{doy:03d}T{t:%H:%M:%S}.{t.microsecond:06d}") == t
    assert parse_time(format_time(t)[:-3] + "9999") == t.replace(
        microsecond=t.microsecond // 1000 * 1000) + timedelta(microseconds=1000)
