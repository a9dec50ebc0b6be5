"""The compiled KVN reader (rmm.cdm._kvn_fast) against the pure-Python reader, its reference.

Both must give the same model (every field and array), the same warnings and the same error text
on: the hand-written CDMs, the scenario fixtures, the bad corpus, the 34 CARA samples, and
thousands of line-level mutations of them (units, numbers, times, enumerations, duplicates, moved
and deleted lines, line ends, tabs, non-ASCII text). The comparison runs only where the compiled
reader is built; test_compiled_reader_is_built makes a silent fallback to pure Python visible.
"""

import os
import random
import re
import subprocess
import sys

import pytest

from cdm_compare import assert_same, outcomes
from cdm_paths import BAD, DATA, ROOT, SAMPLES
from rmm.cdm import accel

FIXTURES = ROOT / "fixtures" / "cdm"
GOOD = sorted(DATA.glob("*.kvn")) + sorted(FIXTURES.glob("*.kvn"))
CARA = sorted(SAMPLES.glob("*.cdm")) if SAMPLES.is_dir() else []
BAD_FILES = sorted(p for p in BAD.iterdir() if p.name != "expected.json")
compiled_only = pytest.mark.skipif(accel.kvn is None, reason="the compiled reader is not in use "
                                   "(not built, or RMM_PURE_PYTHON=1): nothing to compare")


def test_compiled_reader_is_built():
    """The dev install (pip install -e '.[test]') builds the extension; a silent fallback to pure
    Python would make every comparison here vacuous and the reader slow."""
    if accel.forced_pure():
        pytest.skip("RMM_PURE_PYTHON=1 forces the pure-Python reader")
    assert accel.kvn is not None, "rmm.cdm._kvn_fast is not built: pip install -e '.[test]'"
    assert accel.reader() == "compiled"
    out = subprocess.run([sys.executable, "-m", "rmm", "--version"], capture_output=True,
                         text=True, check=True).stdout
    assert "cdm reader: compiled" in out
    assert "nc3d sphere sum: compiled" in out


def test_pure_python_switch():
    env = dict(os.environ, RMM_PURE_PYTHON="1")
    out = subprocess.run([sys.executable, "-m", "rmm", "--version"], capture_output=True,
                         text=True, check=True, env=env).stdout
    assert "cdm reader: pure Python" in out
    assert "nc3d sphere sum: numpy" in out
    with accel.pure_python():
        assert accel.reader() == "pure Python"


@compiled_only
@pytest.mark.parametrize("path", GOOD + CARA, ids=lambda p: p.name)
def test_good_files_take_the_compiled_path(path):
    """The compiled reader itself builds the model of every valid file (no hand-over to the
    Python reader), so the comparisons below test it and not the fallback."""
    lenient = path in CARA
    assert accel.kvn.parse_kvn(path.read_bytes(), str(path), lenient, []) is not None


@compiled_only
@pytest.mark.parametrize("path", GOOD + CARA + BAD_FILES, ids=lambda p: p.name)
@pytest.mark.parametrize("lenient", [False, True])
def test_same_outcome_on_the_corpora(path, lenient):
    assert_same(*outcomes(path.read_bytes(), lenient, str(path)))


# -- line-level mutations ----------------------------------------------------------------------
VALUES = ["NaN", "nan", "-NaN", "1e999", "-1e999", "1_0", "+.5", "5.", ".", "-", "0x1", "", " ",
          "1.5e", "1.5e+", "1e-400", "-0.0", "00012", "+7", "12345678901234567890", "1.5 2",
          "2010-04-31T00:00:00", "2010-366T00:00:00.000", "2012-366T23:59:59.9999995",
          "2000-001T00:00:00", "2000-001T00:00:00Z", "2000-02-29T24:00:00.000",
          "2001-02-29T00:00:00", "2000-01-01T00:00:60", "2000-01-01T00:00:00.1234567",
          "2000-01-01T00:00:00.", "2000-01-01T00:00:00.5Z", "2000-1-01T00:00:00", "0000-01-01T00:00:00",
          "2010-000T00:00:00", "2010-202T12:08:21.3", "yes", "n/a", "N/A", "Yes\t", "ſ", "YEſ",
          "payload", "ROCKET  BODY", "OBJECT1", "OBJECT2", "object2", "OBJECT3", "1.0", "2.0", "3.0",
          "a\tb", "é", "x = y", "[m]", "CALCULATED", "DEFAULT", "XYZ", "EME2000", "itrf"]
UNITS = ["", "[m]", "[km]", "[ m ]", "[M]", "[KM]", "[m/s]", "[km/s]", "[d]", "[s]", "[kg]", "[",
         "[]", "[m", "[m] x", "[m]]", "[%]", "[m**2]", "[km**2]", "[m^2]", "\t[m]"]
LINES = ["COMMENT", "COMMENT x", "COMMENTX = 1", "COMMENT\ty", "COMMENT HBR = 3 [m]", "", "  ",
         "\t", "garbage line", "OBJECT = OBJECT2", "OBJECT = OBJECT1", "CCSDS_CDM_VERS = 2.0",
         "HBR = 5 [m]", "USER_DEFINED_X = 1", "USER_DEFINED_X = 2", "UNKNOWN_KEY = 1",
         "TCA = 2010-202T12:08:21.000", "X = 1 [km]", "CR_R = 1 [m**2]", "ALT_COV_TYPE = XYZ",
         "CX_X = 1 [m**2]", "CDRG_R = 0 [m**3/kg]", "COMMENT é", "OBJECT_NAME = é", "\xa0",
         "X\xa0= 1", "OBJECT_NAME = a\u2028b", "=", "= 5", "x = 1", "CONJUNCTION_ID = 7",
         "COMMENT hbr = 2", "COMMENT Hbr: 4 km", "COMMENT HB", "COMMENT \uff28BR = 3 [m]"]
SEEDS = [p.read_bytes() for p in GOOD + CARA[::3]]


def mutate_line(rnd: random.Random, line: str) -> str:
    key, eq, rest = line.partition("=")
    op = rnd.randrange(6)
    if not eq or op == 0:
        return rnd.choice(LINES)
    value, _lb, unit = rest.partition("[")
    if op == 1:
        return f"{key}= {rnd.choice(VALUES)} {('[' + unit) if _lb else ''}"
    if op == 2:
        return f"{key}= {value.strip()} {rnd.choice(UNITS)}"
    if op == 3:
        return f"{key.strip().lower() if rnd.random() < .3 else key.strip()}\t=\t{rest.strip()}  "
    if op == 4:
        return f"{key}= {rnd.choice(VALUES)} {rnd.choice(UNITS)}"
    return line.replace(" ", "", rnd.randrange(3))


def mutate(rnd: random.Random, data: bytes) -> bytes:
    lines = data.decode("utf-8").split("\n")
    for _ in range(rnd.randint(1, 3)):
        i = rnd.randrange(len(lines))
        op = rnd.randrange(5)
        if op <= 1:
            lines[i] = mutate_line(rnd, lines[i])
        elif op == 2:
            lines.insert(rnd.randrange(len(lines)), lines[i])   # a duplicate, moved
        elif op == 3:
            del lines[i]
        else:
            lines.insert(i, rnd.choice(LINES))
    eol = rnd.choice(["\n"] * 6 + ["\r\n", "\r"])
    return eol.join(lines).encode("utf-8")


@compiled_only
@pytest.mark.parametrize("seed", range(16))
def test_same_outcome_on_mutations(seed):
    rnd = random.Random(seed)
    for _ in range(150):
        data = mutate(rnd, rnd.choice(SEEDS))
        lenient = rnd.random() < 0.5
        assert_same(*outcomes(data, lenient))


def random_number(rnd: random.Random) -> str:
    """A decimal number text: 1-25 digits, a point anywhere or none, an exponent or none."""
    digits = "".join(rnd.choice("0123456789") for _ in range(rnd.randint(1, 25)))
    if rnd.random() < 0.3:
        digits = "0" * rnd.randint(1, 5) + digits
    cut = rnd.randint(0, len(digits))
    text = digits[:cut] + ("." if rnd.random() < 0.8 else "") + digits[cut:]
    if rnd.random() < 0.6:
        text += rnd.choice("eE") + rnd.choice(["", "+", "-"]) + str(rnd.randint(0, 40))
    return rnd.choice(["", "-", "+"]) + text


@compiled_only
@pytest.mark.parametrize("seed", range(4))
def test_numbers_read_as_float_reads_them(seed):
    """The compiled number conversion (an exact fast path, else Python's) against float()."""
    rnd = random.Random(seed)
    base = (DATA / "skeleton_v1.kvn").read_text()
    for _ in range(150):
        a, b = random_number(rnd), random_number(rnd)
        text = re.sub(r"^MISS_DISTANCE .*$", f"MISS_DISTANCE = {a} [m]", base, count=1, flags=re.M)
        text = re.sub(r"^CR_R .*$", f"CR_R = {b} [m**2]", text, count=1, flags=re.M)
        compiled, pure = outcomes(text.encode(), False)
        assert_same(compiled, pure)
        if compiled[0] == "ok":
            assert compiled[1].relative.miss_distance == float(a)


@compiled_only
def test_bytes_like_inputs():
    class Data(bytes):
        pass

    raw = (DATA / "skeleton_v1.kvn").read_bytes()
    for data in (Data(raw), bytearray(raw), memoryview(raw), raw.decode()):
        assert_same(*outcomes(data, False))


def random_time(rnd: random.Random) -> str:
    """A calendar or day-of-year time text, in range or not, with 0-8 fraction digits."""
    year = rnd.choice(["2000", "1900", "2100", "2024", "0001", "0000", "9999", "2023"])
    if rnd.random() < 0.5:
        date = f"{year}-{rnd.randint(0, 13):02d}-{rnd.randint(0, 32):02d}"
    else:
        date = f"{year}-{rnd.randint(0, 367):03d}"
    text = f"{date}T{rnd.randint(0, 25):02d}:{rnd.randint(0, 61):02d}:{rnd.randint(0, 61):02d}"
    if rnd.random() < 0.7:
        text += "." + "".join(rnd.choice("0123456789") for _ in range(rnd.randint(0, 8)))
    return text + ("Z" if rnd.random() < 0.3 else "")


@compiled_only
@pytest.mark.parametrize("seed", range(3))
def test_times_read_as_the_python_reader_reads_them(seed):
    """The compiled calendar / day-of-year conversion against times.fast_time / parse_time."""
    rnd = random.Random(seed)
    base = (DATA / "skeleton_v1.kvn").read_text()
    for _ in range(200):
        text = re.sub(r"^TCA .*$", f"TCA = {random_time(rnd)}", base, count=1, flags=re.M)
        assert_same(*outcomes(text.encode(), False))
