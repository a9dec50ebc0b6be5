"""The CDM commands through typer's CliRunner and `python -m rmm` (exit codes, one line, no
traceback)."""

import json
import subprocess
import sys

from typer.testing import CliRunner

from rmm.cdm import read_cdm
from rmm.cli import app
from support.cdm_paths import BAD, SAMPLES, SKELETON_KVN, SKELETON_XML

runner = CliRunner()


def run(*args):
    return runner.invoke(app, [str(a) for a in args])


def test_validate_ok_and_bad():
    r = run("validate", SKELETON_KVN, SKELETON_XML)
    assert r.exit_code == 0, r.output
    r = run("validate", SKELETON_KVN, BAD / "missing_tca.kvn", BAD / "xml_billion_laughs.xml")
    assert r.exit_code == 2
    errs = [ln for ln in r.stderr.splitlines()]
    assert errs == [
        f"rmm: {BAD / 'missing_tca.kvn'}:7: TCA: mandatory keyword missing from relative metadata/data"
        " (rmm assess refuses it too)",
        f"rmm: {BAD / 'xml_billion_laughs.xml'}:2: DOCTYPE: DOCTYPE declarations are not allowed in a "
        "CDM (refused: entity expansion and external DTDs/entities are unsafe) (rmm assess "
        "refuses it too)"]


def test_validate_stays_strict_and_says_whether_assess_reads_the_file():
    f = BAD / "wrong_unit_velocity_in_m.kvn"
    r = run("validate", f)
    assert r.exit_code == 2
    assert r.stderr.splitlines() == [
        f"rmm: {f}:14: RELATIVE_VELOCITY_T: unit [m] is not a speed (standard m/s) (rmm assess reads "
        "this file, with a warning)"]


def test_validate_warnings_exit_0_with_lenient():
    f = BAD / "wrong_unit_velocity_in_m.kvn"
    assert run("validate", f).exit_code == 2
    r = run("validate", "--lenient", f)
    assert r.exit_code == 0
    assert r.stderr.startswith(f"warning: {f}:14: RELATIVE_VELOCITY_T: unit [m] is not a speed")


def test_validate_converted_unit_warns_exit_0():
    r = run("validate", SKELETON_XML)
    assert r.exit_code == 0
    assert "MISS_DISTANCE: unit [km] converted to m" in r.stderr


def test_missing_file_one_line():
    r = run("validate", "/nonexistent/x.kvn")
    assert r.exit_code == 2 and r.stderr == "rmm: /nonexistent/x.kvn: FILE: no such file\n"


def test_show_human():
    r = run("show", SKELETON_KVN)
    assert r.exit_code == 0
    out = r.stdout
    assert "TCA                2026-12-16T03:04:05.123456Z" in out
    assert "miss distance      111.803 m" in out
    assert "TESTSAT-1" in out and "DEBRIS FRAGMENT" in out and "EME2000" in out
    assert "covariance 6x6 RTN" in out
    r = run("show", SKELETON_XML)
    assert "covariance none" in r.stdout


def test_show_json_uses_standard_keys_and_units():
    r = run("show", "--json", SKELETON_XML)
    assert r.exit_code == 0
    doc = json.loads(r.stdout)
    assert set(doc) == {"header", "relative", "object1", "object2"}
    assert set(doc["object1"]) == {"metadata", "data"}
    assert doc["header"]["CCSDS_CDM_VERS"] == "2.0"
    assert doc["relative"]["TCA"] == "2026-12-16T03:04:05.123457Z"
    assert doc["relative"]["MISS_DISTANCE"] == 111.803
    assert doc["relative"]["COMMENT"] == ["HBR = 0.012 [km]"]
    d = doc["object1"]["data"]
    assert d["X"] == 7000.0 and d["Y_DOT"] == 7.5  # km, km/s as in the message
    assert d["APOAPSIS_ALTITUDE"] == 640.5 and d["CR_R"] == 400.0
    assert d["USER_DEFINED_OPS_PRIORITY"] == "HIGH"
    assert doc["object2"]["data"]["AREA_PC"] is None  # NaN
    assert "CR_R" not in doc["object2"]["data"]


def test_show_bad_file():
    r = run("show", BAD / "bad_number.kvn")
    assert r.exit_code == 2 and r.stdout == ""
    assert r.stderr.count("\n") == 1 and "MISS_DISTANCE: '1.2.3' is not a number" in r.stderr


def test_convert_round_trip(tmp_path):
    xml = tmp_path / "a.xml"
    kvn = tmp_path / "b.kvn"
    assert run("convert", SKELETON_KVN, "--to", "xml", "-o", xml).exit_code == 0
    assert run("convert", xml, "--to", "kvn", "-o", kvn).exit_code == 0
    assert read_cdm(kvn).cdm == read_cdm(SKELETON_KVN).cdm
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.xml", "b.kvn"]  # no temp left


def test_convert_refuses_bad_target_and_input(tmp_path):
    assert run("convert", SKELETON_KVN, "--to", "json").exit_code == 2
    copy = tmp_path / "c.kvn"
    copy.write_bytes(SKELETON_KVN.read_bytes())
    r = run("convert", copy, "--to", "kvn", "-o", copy)
    assert r.exit_code == 2 and "refusing to overwrite the input" in r.stderr
    r = run("convert", BAD / "truncated.kvn", "--to", "xml", "-o", tmp_path / "t.xml")
    assert r.exit_code == 2 and not (tmp_path / "t.xml").exists()
    r = run("convert", SKELETON_KVN, "--to", "xml", "-o", tmp_path / "nodir" / "x.xml")
    assert r.exit_code == 2 and r.stderr.count("\n") == 1


def test_convert_to_stdout():
    r = run("convert", SKELETON_KVN, "--to", "xml")
    assert r.exit_code == 0 and r.stdout.startswith("<?xml")


def test_python_dash_m_and_lenient_cara():
    args = [sys.executable, "-m", "rmm", "validate", str(SKELETON_KVN)]
    p = subprocess.run(args, capture_output=True, text=True, timeout=60)
    assert p.returncode == 0 and p.stdout == f"{SKELETON_KVN}: OK\n"
    if SAMPLES.is_dir():
        files = sorted(str(f) for f in SAMPLES.glob("*.cdm"))
        p = subprocess.run([sys.executable, "-m", "rmm", "validate", "--lenient", *files],
                           capture_output=True, text=True, timeout=60)
        assert p.returncode == 0 and "Traceback" not in p.stderr
        p = subprocess.run([sys.executable, "-m", "rmm", "validate", *files],
                           capture_output=True, text=True, timeout=60)
        assert p.returncode == 2 and "Traceback" not in p.stderr


def _plain_sections(path):
    """{section: {KEY: value text}} by splitting the KVN lines (an independent reading)."""
    sections, name = {"header": {}, "relative": {}}, "header"
    for line in path.read_text().splitlines():
        if not line.strip() or line.startswith("COMMENT"):
            continue
        k, _, v = line.partition("=")
        k, v = k.strip(), v.split("[")[0].strip()
        if k == "OBJECT":
            name = v.lower()
            sections[name] = {}
        elif k in ("TCA", "MISS_DISTANCE", "CONJUNCTION_ID"):
            name = "relative"
        sections[name][k] = v
    return sections


def test_show_json_values_are_the_message_values():
    from rmm.cli.cdm import to_json_dict

    for path in [SKELETON_KVN, *sorted((SKELETON_KVN.parents[3] / "fixtures" / "cdm").glob(
            "*.kvn"))[:4]]:
        doc = to_json_dict(read_cdm(path).cdm)
        for name, plain in _plain_sections(path).items():
            got = dict(doc[name]) if name in ("header", "relative") else {
                **doc[name]["metadata"], **doc[name]["data"]}
            for k, text in plain.items():
                v = got[k]
                if isinstance(v, float):
                    assert v == float(text), (path.name, k)
                elif isinstance(v, int):
                    assert v == int(text), (path.name, k)
                elif k in ("TCA", "CREATION_DATE") or "TIME" in k or "EPOCH" in k \
                        or k.endswith("_PERIOD"):
                    assert v.endswith("Z") and v[:19] == text[:19], (path.name, k)
                else:
                    assert v == text, (path.name, k)
