"""Write fixtures/cdm/bad/: broken CDMs made from the hand-written valid skeletons, and
fixtures/cdm/bad/expected.json: the error each must produce, written down here from what each case
breaks (file, line, keyword, reason), not from the reader's output.

Each entry also says what the lenient reading (the default of rmm assess, maneuver and batch) does:
"lenient": "reads" for a recoverable deviation (read with a warning whose text is the strict
error's), {"line", "key", "reason"} where it stops at a later error, and nothing when it refuses
the file with the same error. Orekit's seven broken-file classes (its CDM parser tests) are named in
OREKIT_CLASSES below and are refused by both readings.

    python scripts/make_bad_cdms.py

The >10 MB file is not committed: tests/test_against_bad_corpus.py makes it in tmp_path.
"""

from __future__ import annotations

import json
import random
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
KVN = (ROOT / "tests" / "data" / "cdm" / "skeleton_v1.kvn").read_text()
XML = (ROOT / "tests" / "data" / "cdm" / "skeleton_v2.xml").read_text()
OUT = ROOT / "fixtures" / "cdm" / "bad"

cases: dict[str, dict] = {}


def idx(lines: list[str], key: str, nth: int = 1) -> int:
    """0-based index of the nth line whose keyword (or XML element) is `key`."""
    seen = 0
    for i, line in enumerate(lines):
        s = line.strip()
        if s.split("=")[0].strip() == key or s.startswith(f"<{key}>") or s.startswith(f"<{key} "):
            seen += 1
            if seen == nth:
                return i
    raise KeyError(key)


# Orekit's broken-file classes -> the corpus files of each (refused strictly and leniently)
OREKIT_CLASSES = {
    "missing TCA": ["missing_tca.kvn", "xml_missing_tca.xml"],
    "missing covariance block": ["missing_covariance.kvn"],
    "missing state vector": ["missing_state_vector.kvn"],
    # a keyword that is not the standard's in place of a mandatory one, or a standard keyword in
    # the wrong section; an unknown *extra* keyword (unknown_key.kvn) is a recoverable deviation
    "wrong keyword": ["wrong_keyword.kvn", "relative_key_in_segment.kvn"],
    "bad entry format": ["bad_number.kvn", "not_kvn_line.kvn", "xml_bad_number.xml"],
    "invalid TCA": ["impossible_date.kvn", "invalid_tca_format.kvn", "xml_impossible_date.xml"],
    "empty mandatory value": ["empty_mandatory_value.kvn"],
}


def add(name: str, text: str | bytes, line: int, key: str, reason: str,
        exact: bool = True, lenient: str | dict | None = None) -> None:
    data = text.encode() if isinstance(text, str) else text
    (OUT / name).write_bytes(data)
    cases[name] = {"line": line, "key": key, "reason": reason, "exact": exact}
    if lenient is not None:
        cases[name]["lenient"] = lenient


def kvn_lines() -> list[str]:
    return KVN.splitlines()


def join(lines: list[str]) -> str:
    return "\n".join(lines) + "\n"


def main() -> None:
    OUT.mkdir(parents=True, exist_ok=True)
    for old in OUT.iterdir():
        old.unlink()

    L = kvn_lines()
    rel_first = idx(L, "TCA")  # first relative keyword
    obj1 = idx(L, "OBJECT", 1)
    obj2 = idx(L, "OBJECT", 2)

    # 1 missing TCA: the relative section then starts at MISS_DISTANCE (same line number)
    x = kvn_lines()
    del x[rel_first]
    add("missing_tca.kvn", join(x), rel_first + 1, "TCA",
        "mandatory keyword missing from relative metadata/data")

    # 2 missing whole state vector of OBJECT1
    x = kvn_lines()
    i = idx(x, "X", 1)
    del x[i:i + 6]
    add("missing_state_vector.kvn", join(x), obj1 + 1, "X",
        "state vector keyword missing from OBJECT1 data")

    # 3 missing Z_DOT of OBJECT2
    x = kvn_lines()
    del x[idx(x, "Z_DOT", 2)]
    add("missing_z_dot.kvn", join(x), obj2 + 1, "Z_DOT",
        "state vector keyword missing from OBJECT2 data")

    # 4 missing covariance key
    x = kvn_lines()
    del x[idx(x, "CT_T", 1)]
    add("missing_covariance_key.kvn", join(x), obj1 + 1, "CT_T",
        "covariance keyword missing from OBJECT1 data")

    # 5 bad number
    x = kvn_lines()
    i = idx(x, "MISS_DISTANCE")
    x[i] = "MISS_DISTANCE                       = 1.2.3                   [m]"
    add("bad_number.kvn", join(x), i + 1, "MISS_DISTANCE", "'1.2.3' is not a number")

    # 6 impossible date
    x = kvn_lines()
    i = idx(x, "TCA")
    x[i] = "TCA                                 = 2010-04-31T00:00:00.000"
    add("impossible_date.kvn", join(x), i + 1, "TCA",
        "impossible date/time '2010-04-31T00:00:00.000' (day is out of range for month)")

    # 7 impossible day of year
    x = kvn_lines()
    i = idx(x, "CREATION_DATE")
    x[i] = "CREATION_DATE                       = 2010-366T00:00:00.000"
    add("impossible_day_of_year.kvn", join(x), i + 1, "CREATION_DATE",
        "impossible day of year 366 in '2010-366T00:00:00.000'")

    # 8 incompatible unit: a mass on a distance
    x = kvn_lines()
    i = idx(x, "MISS_DISTANCE")
    x[i] = "MISS_DISTANCE                       = 111.803                 [kg]"
    add("incompatible_unit.kvn", join(x), i + 1, "MISS_DISTANCE",
        "unit [kg] is not a length (standard m)", lenient="reads")

    # 9 wrong unit as real CARA senders write it: [m] on a velocity (reads with --lenient)
    x = kvn_lines()
    i = idx(x, "RELATIVE_VELOCITY_T")
    x[i] = "RELATIVE_VELOCITY_T                 = -10500.0                [m]"
    add("wrong_unit_velocity_in_m.kvn", join(x), i + 1, "RELATIVE_VELOCITY_T",
        "unit [m] is not a speed (standard m/s)", lenient="reads")

    # 10 unit on a keyword without unit
    x = kvn_lines()
    i = idx(x, "COLLISION_PROBABILITY")
    x[i] = "COLLISION_PROBABILITY               = 1.234e-05               [m]"
    add("unit_on_dimensionless.kvn", join(x), i + 1, "COLLISION_PROBABILITY",
        "unit [m] is not a dimensionless value (no unit)", lenient="reads")

    # 11 duplicate key
    x = kvn_lines()
    i = idx(x, "ORIGINATOR")
    x.insert(i + 1, x[i])
    add("duplicate_key.kvn", join(x), i + 2, "ORIGINATOR",
        f"duplicate keyword (first at line {i + 1})")

    # 12 OBJECT2 before OBJECT1
    x = kvn_lines()
    seg1, seg2 = x[obj1:obj2], x[obj2:]
    x = x[:obj1] + seg2 + seg1
    add("object2_before_object1.kvn", join(x), obj1 + 1, "OBJECT", "OBJECT2 before OBJECT1")

    # 13 missing OBJECT2 segment
    x = kvn_lines()[:obj2]
    add("missing_segment.kvn", join(x), obj2, "OBJECT", "OBJECT2 segment missing")

    # 14 truncated file: cut inside OBJECT2's X line
    x = kvn_lines()
    i = idx(x, "X", 2)
    text = join(x[:i]) + x[i][:45]
    add("truncated.kvn", text, obj2 + 1, "Y", "state vector keyword missing from OBJECT2 data")

    # 15 empty, 16 blank, 17 binary garbage, 18 not UTF-8
    add("empty.kvn", b"", 1, "FILE", "empty file")
    add("blank.kvn", b"\n  \r\n\t\n", 1, "FILE", "file has only blank space")
    rnd = random.Random(1234)
    garbage = bytes(rnd.randrange(256) for _ in range(3000))
    garbage = garbage[:100].replace(b"\x00", b"\x01") + b"\x00" + garbage[101:]
    add("binary_garbage.bin", garbage, garbage.count(b"\n", 0, 100) + 1, "FILE",
        "binary data (NUL byte), not a CDM")
    x = kvn_lines()
    i = idx(x, "OBJECT_NAME", 2)
    data = join(x).encode().replace(b"DEBRIS FRAGMENT", b"D\xe9BRIS")
    add("not_utf8.kvn", data, i + 1, "FILE", "not UTF-8 text (byte 0xe9), not a CDM")

    # 19 bad version, 20 no version line
    x = kvn_lines()
    x[0] = "CCSDS_CDM_VERS                      = 3.0"
    add("bad_version.kvn", join(x), 1, "CCSDS_CDM_VERS",
        "unsupported version '3.0' (expected 1.0 or 2.0)")
    x = kvn_lines()[1:]
    add("no_version.kvn", join(x), 2, "CCSDS_CDM_VERS",
        "must be the first keyword (found CREATION_DATE)")

    # 21 unknown key
    x = kvn_lines()
    i = idx(x, "RELATIVE_SPEED")
    x.insert(i, "RELATIVE_ACCELERATION               = 1.0")
    add("unknown_key.kvn", join(x), i + 1, "RELATIVE_ACCELERATION", "unknown keyword",
        lenient="reads")

    # 22 a line that is not KVN
    x = kvn_lines()
    i = idx(x, "OBJECT_TYPE", 1)
    x.insert(i, "THIS LINE IS NOT KVN")
    add("not_kvn_line.kvn", join(x), i + 1, "THIS", "line is not `KEYWORD = value [unit]`")

    # 23 NaN on a mandatory key
    x = kvn_lines()
    i = idx(x, "MISS_DISTANCE")
    x[i] = "MISS_DISTANCE                       = NaN                     [m]"
    add("nan_mandatory.kvn", join(x), i + 1, "MISS_DISTANCE",
        "NaN is not allowed for this keyword")

    # 24 bad enumeration value
    x = kvn_lines()
    i = idx(x, "MANEUVERABLE", 1)
    x[i] = "MANEUVERABLE                        = MAYBE"
    add("bad_enum.kvn", join(x), i + 1, "MANEUVERABLE", "'MAYBE' is not one of N/A, NO, YES",
        lenient="reads")

    # 25 missing mandatory metadata key
    x = kvn_lines()
    del x[idx(x, "REF_FRAME", 1)]
    add("missing_ref_frame.kvn", join(x), obj1 + 1, "REF_FRAME",
        "mandatory keyword missing from OBJECT1 metadata")

    # 26 missing mandatory header key
    x = kvn_lines()
    del x[idx(x, "MESSAGE_ID")]
    add("missing_message_id.kvn", join(x), 1, "MESSAGE_ID",
        "mandatory keyword missing from header")

    # 27 relative keyword inside a segment
    x = kvn_lines()
    i = idx(x, "MISS_DISTANCE")
    line = x.pop(i)
    j = idx(x, "OBJECT_NAME", 1)
    x.insert(j, line)
    add("relative_key_in_segment.kvn", join(x), j + 1, "MISS_DISTANCE",
        "relative-section keyword inside the OBJECT1 segment")

    # 28 CDM 2.0 keyword in a 1.0 message
    x = kvn_lines()
    i = idx(x, "MASS", 1)
    x.insert(i + 1, "HBR                                 = 5.0                     [m]")
    add("v2_key_in_v1.kvn", join(x), i + 2, "HBR",
        "CDM 2.0 keyword in a CCSDS_CDM_VERS = 1.0 message", lenient="reads")

    # 29 incomplete relative position vector
    x = kvn_lines()
    del x[idx(x, "RELATIVE_POSITION_T")]
    add("partial_relative_position.kvn", join(x), rel_first + 1, "RELATIVE_POSITION_T",
        "missing from relative metadata/data (the other components of the vector are given)")

    # 30 not an integer
    x = kvn_lines()
    i = idx(x, "OBS_USED", 2)
    x[i] = "OBS_USED                            = 38.5"
    add("bad_integer.kvn", join(x), i + 1, "OBS_USED", "'38.5' is not an integer")

    # 31 a third segment
    x = kvn_lines()
    x = x + x[obj2:]
    add("third_segment.kvn", join(x), len(kvn_lines()) + 1, "OBJECT", "second OBJECT2 segment")

    # 32 the whole RTN covariance of OBJECT2 missing (mandatory in CDM 1.0)
    x = kvn_lines()
    i = idx(x, "CR_R", 2)
    del x[i:i + 21]
    add("missing_covariance.kvn", join(x), obj2 + 1, "CR_R",
        "covariance keyword missing from OBJECT2 data")

    # 33 a mandatory keyword misspelled: unknown strictly; leniently ignored, then missing
    x = kvn_lines()
    i = idx(x, "MISS_DISTANCE")
    x[i] = x[i].replace("MISS_DISTANCE", "MISS_DISTANSE")
    add("wrong_keyword.kvn", join(x), i + 1, "MISS_DISTANSE", "unknown keyword",
        lenient={"line": rel_first + 1, "key": "MISS_DISTANCE",
                 "reason": "mandatory keyword missing from relative metadata/data"})

    # 34 TCA in a format that is not a CCSDS time
    x = kvn_lines()
    i = idx(x, "TCA")
    x[i] = "TCA                                 = 16/12/2026 03:04:05"
    add("invalid_tca_format.kvn", join(x), i + 1, "TCA", "not a CDM time '16/12/2026 03:04:05'",
        exact=False)

    # 35 an empty mandatory value (an empty optional one is read as absent, with a warning)
    x = kvn_lines()
    i = idx(x, "MESSAGE_ID")
    x[i] = "MESSAGE_ID                          ="
    add("empty_mandatory_value.kvn", join(x), i + 1, "MESSAGE_ID", "empty value")

    # ---- XML ----
    X = XML.splitlines()

    def xml_case(name, lines, line, key, reason, exact=True, lenient=None):
        add(name, join(lines), line, key, reason, exact, lenient)

    doctype = "DOCTYPE declarations are not allowed in a CDM (refused: entity expansion and " \
              "external DTDs/entities are unsafe)"
    laughs = ['<?xml version="1.0"?>', '<!DOCTYPE cdm [', ' <!ENTITY lol "lol">']
    for k in range(1, 10):
        laughs.append(f' <!ENTITY lol{k} "' + f"&lol{k - 1 if k > 1 else ''};" * 10 + '">')
    laughs += [']>', '<cdm id="CCSDS_CDM_VERS" version="1.0"><header><COMMENT>&lol9;</COMMENT>'
               '</header></cdm>']
    xml_case("xml_billion_laughs.xml", laughs, 2, "DOCTYPE", doctype)
    xml_case("xml_external_entity.xml",
             ['<?xml version="1.0"?>',
              '<!DOCTYPE cdm [ <!ENTITY xxe SYSTEM "file:///etc/passwd"> ]>',
              '<cdm id="CCSDS_CDM_VERS" version="1.0"><header>'
              '<ORIGINATOR>&xxe;</ORIGINATOR></header></cdm>'], 2, "DOCTYPE", doctype)
    xml_case("xml_external_dtd.xml",
             ['<?xml version="1.0"?>',
              '<!DOCTYPE cdm SYSTEM "http://example.invalid/cdm.dtd">'] + X[2:], 2, "DOCTYPE",
             doctype)
    x = list(X)
    i = idx(x, "TCA")
    x.pop(i)
    xml_case("xml_missing_tca.xml", x, idx(x, "CONJUNCTION_ID") + 1, "TCA",
             "mandatory keyword missing from relative metadata/data")
    x = list(X)
    i = idx(x, "X", 1)
    x[i] = '          <X units="km">7000,0</X>'
    xml_case("xml_bad_number.xml", x, i + 1, "X", "'7000,0' is not a number")
    x = list(X)
    i = idx(x, "MISS_DISTANCE")
    x[i] = '      <MISS_DISTANCE units="kg">0.111803</MISS_DISTANCE>'
    xml_case("xml_incompatible_unit.xml", x, i + 1, "MISS_DISTANCE",
             "unit [kg] is not a length (standard m)", lenient="reads")
    x = list(X)
    i = idx(x, "TCA")
    x.insert(i + 1, x[i])
    xml_case("xml_duplicate_key.xml", x, i + 2, "TCA", f"duplicate keyword (first at line {i + 1})")
    x = list(X)
    i = idx(x, "OBJECT_NAME", 1)
    x[i] = "        <OBJECT_NAME>TESTSAT-1</OBJECT_NAMES>"
    xml_case("xml_not_well_formed.xml", x, i + 1, "XML", "not well-formed XML: ", exact=False)
    x = list(X)
    x[2] = x[2].replace("<cdm ", "<oem ")
    x[-1] = "</oem>"
    xml_case("xml_wrong_root.xml", x, 3, "oem", "root element is <oem>, not <cdm>")
    x = list(X)
    x[2] = x[2].replace('version="2.0"', 'version="9.9"')
    xml_case("xml_bad_version.xml", x, 3, "CCSDS_CDM_VERS",
             "unsupported version '9.9' (expected 1.0 or 2.0)")
    x = list(X)
    start = [k for k, s in enumerate(x) if s.strip() == "<segment>"][1]
    end = [k for k, s in enumerate(x) if s.strip() == "</segment>"][1]
    del x[start:end + 1]
    # reported at the last element read (lxml gives no line for </body>)
    xml_case("xml_missing_segment.xml", x, idx(x, "USER_DEFINED", 1) + 1, "OBJECT",
             "OBJECT2 segment missing")
    x = list(X)
    i = idx(x, "TCA")
    x[i] = "      <TCA>2026-02-30T03:04:05Z</TCA>"
    xml_case("xml_impossible_date.xml", x, i + 1, "TCA",
             "impossible date/time '2026-02-30T03:04:05Z' (day is out of range for month)")
    # libxml2 reports the premature end on the line after the last (complete) line
    xml_case("xml_truncated.xml", X[: len(X) // 2], len(X) // 2 + 1, "XML",
             "not well-formed XML: ",
             exact=False)

    (OUT / "expected.json").write_text(json.dumps(cases, indent=1, sort_keys=True) + "\n")
    print(f"{len(cases)} bad CDMs in {OUT.relative_to(ROOT)}")


if __name__ == "__main__":
    main()
