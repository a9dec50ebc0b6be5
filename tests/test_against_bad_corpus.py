"""The bad-CDM corpus against its table of expected errors (fixtures/cdm/bad/expected.json).

The table was written by scripts/make_bad_cdms.py from what each case breaks (the line it edited,
the keyword it removed or spoiled), not from the reader's output.
"""

import json
import subprocess
import sys

import pytest

from rmm.cdm import parse_cdm, read_cdm
from rmm.errors import CdmError
from support.cdm_paths import BAD, SKELETON_KVN, SKELETON_XML

EXPECTED = json.loads((BAD / "expected.json").read_text())


def test_corpus_is_complete():
    files = {p.name for p in BAD.iterdir() if p.name != "expected.json"}
    assert files == set(EXPECTED)
    assert len(files) >= 25


@pytest.mark.parametrize("name", sorted(EXPECTED))
def test_bad_cdm_gives_its_error(name):
    e = EXPECTED[name]
    with pytest.raises(CdmError) as info:
        read_cdm(BAD / name)
    err = info.value
    assert err.line == e["line"] and err.key == e["key"]
    want = f"{BAD / name}:{e['line']}: {e['key']}: {e['reason']}"
    got = str(err)
    if e["exact"]:
        assert got == want
    else:
        assert got.startswith(want)
    assert "\n" not in err.one_line()


LENIENT_READS = sorted(n for n, e in EXPECTED.items() if e.get("lenient") == "reads")


def _orekit_classes() -> dict[str, list[str]]:
    """OREKIT_CLASSES of scripts/make_bad_cdms.py (the script that wrote the corpus)."""
    import importlib.util

    path = BAD.parents[2] / "scripts" / "make_bad_cdms.py"
    spec = importlib.util.spec_from_file_location("make_bad_cdms", path)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module.OREKIT_CLASSES


@pytest.mark.parametrize("name", LENIENT_READS)
def test_lenient_reads_what_strict_refuses(name):
    e = EXPECTED[name]
    res = read_cdm(BAD / name, lenient=True)
    assert any(w.startswith(f"{BAD / name}:{e['line']}: {e['key']}: {e['reason']}")
               for w in res.warnings)


def test_the_recoverable_deviations_are_these():
    assert LENIENT_READS == [
        "bad_enum.kvn", "incompatible_unit.kvn", "unit_on_dimensionless.kvn", "unknown_key.kvn",
        "v2_key_in_v1.kvn", "wrong_unit_velocity_in_m.kvn", "xml_incompatible_unit.xml"]


@pytest.mark.parametrize("name", sorted(n for n in EXPECTED if n not in LENIENT_READS))
def test_lenient_reading_refuses_the_rest(name):
    e = EXPECTED[name]
    e = {**e, **e["lenient"]} if isinstance(e.get("lenient"), dict) else e
    with pytest.raises(CdmError) as info:
        read_cdm(BAD / name, lenient=True)
    assert str(info.value).startswith(f"{BAD / name}:{e['line']}: {e['key']}: {e['reason']}")


def test_orekits_seven_broken_file_classes_are_refused_by_both_readings():
    classes = _orekit_classes()
    assert len(classes) == 7
    for cls, names in classes.items():
        assert names, cls
        for name in names:
            assert name in EXPECTED and name not in LENIENT_READS, (cls, name)
            for lenient in (False, True):
                with pytest.raises(CdmError):
                    read_cdm(BAD / name, lenient=lenient)


def test_wrong_unit_value_taken_in_standard_unit():
    res = read_cdm(BAD / "wrong_unit_velocity_in_m.kvn", lenient=True)
    assert res.cdm.relative.relative_velocity_rtn[1] == -10500.0


def test_huge_file_refused_before_parsing(tmp_path):
    p = tmp_path / "huge.kvn"
    block = SKELETON_KVN.read_bytes()
    with p.open("wb") as f:
        f.write(block)
        f.write(b"COMMENT padding padding padding padding padding padding\n" * 190_000)
    assert p.stat().st_size > 10_000_000
    with pytest.raises(CdmError) as info:
        read_cdm(p)
    assert str(info.value).startswith(f"{p}: FILE: file is {p.stat().st_size} bytes, over the "
                                      f"10000000-byte limit; refused")


def test_compatible_unit_converted_with_warning():
    text = SKELETON_KVN.read_text().replace(
        "MISS_DISTANCE                       = 111.803                 [m]",
        "MISS_DISTANCE                       = 0.060                   [km]")
    res = parse_cdm(text.encode(), name="km.kvn")
    assert res.cdm.relative.miss_distance == 60.0  # never 0.06 m
    assert res.warnings == ["km.kvn:8: MISS_DISTANCE: unit [km] converted to m: "
                            "0.060 km = 60.0 m"]


def test_xml_parser_itself_does_not_resolve_entities():
    """Defence in depth: even past the DOCTYPE refusal, the parser resolves nothing."""
    from lxml import etree

    from rmm.cdm.xml import _get_parser

    doc = (b'<?xml version="1.0"?><!DOCTYPE cdm [<!ENTITY xxe SYSTEM "file:///etc/passwd">]>'
           b'<cdm><ORIGINATOR>&xxe;</ORIGINATOR></cdm>')
    root = etree.fromstring(doc, _get_parser())
    assert "root:" not in etree.tostring(root, encoding="unicode")


def test_cli_one_line_per_bad_file_no_traceback():
    names = sorted(EXPECTED)
    args = [str(BAD / n) for n in names] + [str(SKELETON_KVN), str(SKELETON_XML)]
    proc = subprocess.run([sys.executable, "-m", "rmm", "validate", *args], capture_output=True,
                          text=True, timeout=60)
    assert proc.returncode == 2
    errors = [ln for ln in proc.stderr.splitlines() if not ln.startswith("warning: ")]
    assert len(errors) == len(names)
    for name, line in zip(names, errors, strict=True):
        e = EXPECTED[name]
        assert line.startswith(f"rmm: {BAD / name}:{e['line']}: {e['key']}: ")
    assert "Traceback" not in proc.stderr
    assert proc.stdout.splitlines() == [f"{SKELETON_KVN}: OK", f"{SKELETON_XML}: OK"]
