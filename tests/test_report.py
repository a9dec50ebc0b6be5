"""The report folder: every file, PNGs that decode at the expected size, a parseable MIME message
with its attachments, the same Pc in the summary as in result.json, all-or-nothing replacement.

Independent references: the PNG header is read with `struct` and the pixels decoded by
matplotlib.image; the .eml is parsed with the standard library's `email` parser; the Pc compared is
the one the test put into the assessment, not one the report computed.
"""

from __future__ import annotations

import json
import os
import re
import struct
import subprocess
import sys
import threading
import time
from email import policy
from email.parser import BytesParser
from pathlib import Path

import numpy as np
import pytest

import support.report_samples as samples  # noqa: E402
from rmm import fsutil  # noqa: E402
from rmm.assess.products import plan_maneuvers  # noqa: E402
from rmm.config import Settings  # noqa: E402
from rmm.maneuver import Conjunction, sweep  # noqa: E402
from rmm.report import ReportInput, write_report, write_report_input  # noqa: E402

FIGURES = ["bplane.png", "maneuver_bplane.png", "maneuver_epoch.png", "tradespace.png",
           "history.png"]
SUMMARIES = ["result.json", "summary.eml", "summary.html", "summary.txt"]
# figure size [inch] x dpi 100 (rmm.report.figures: 10 inch wide)
EXPECTED_PX = {"bplane.png": (1000, 800), "maneuver_bplane.png": (1000, 800),
               "maneuver_epoch.png": (1000, 950), "tradespace.png": (1000, 750),
               "history.png": (1000, 800)}


def png_size(data: bytes) -> tuple[int, int]:
    assert data[:8] == b"\x89PNG\r\n\x1a\n", "not a PNG signature"
    length, kind = struct.unpack(">I4s", data[8:16])
    assert kind == b"IHDR" and length == 13
    return struct.unpack(">II", data[16:24])


@pytest.fixture(scope="module")
def full_report(tmp_path_factory):
    """One report with every figure (history from three CDMs of the same event)."""
    out = tmp_path_factory.mktemp("reports")
    settings = Settings()
    hist = []
    for k, miss_t in enumerate((400.0, 260.0, 150.0)):
        a, _ = samples.synthetic_assessment(
            miss_rtn=(30.0, miss_t, 0.0), message_id=f"SYNTH-{k}", conjunction_id="EVT-42",
            created=samples.TCA - samples.timedelta(days=3 - k))
        hist.append(a)
    a, (r1, v1, r2, v2, cov, hbr) = samples.synthetic_assessment(
        message_id="SYNTH-2", conjunction_id="EVT-42",
        created=samples.TCA - samples.timedelta(days=1))
    man = plan_maneuvers(Conjunction.make(r1, v1, r2, v2, cov, hbr), settings)
    path = write_report(a, man, out, settings, history=hist)
    return path, a


def test_report_folder_has_every_file(full_report):
    path, _ = full_report
    assert path.name == "EVT-42"
    assert sorted(os.listdir(path)) == sorted(FIGURES + SUMMARIES)
    assert [p.name for p in path.parent.iterdir()] == ["EVT-42"]  # no temp folder left behind


@pytest.mark.parametrize("name", FIGURES)
def test_png_decodes_at_expected_size(full_report, name):
    import matplotlib.image

    path, _ = full_report
    data = (path / name).read_bytes()
    assert png_size(data) == EXPECTED_PX[name]
    img = matplotlib.image.imread(path / name)
    assert img.shape[:2] == EXPECTED_PX[name][::-1]
    assert img[..., :3].std() > 0.05  # not a blank canvas


def test_eml_parses_and_carries_the_figures(full_report):
    path, a = full_report
    msg = BytesParser(policy=policy.default).parse((path / "summary.eml").open("rb"))
    subj = msg["Subject"]
    assert "RED" in subj and "SAT-A" in subj and "FENGYUN 1C DEB" in subj
    assert "2026-12-16T03:14:15.926000Z" in subj and f"{a.pc.foster:.3e}" in subj
    assert msg.get_content_type() == "multipart/mixed"
    types = [p.get_content_type() for p in msg.walk()]
    assert "multipart/alternative" in types and "multipart/related" in types
    pngs = {p.get_filename(): p.get_content() for p in msg.walk()
            if p.get_content_type() == "image/png"}
    assert sorted(pngs) == sorted(FIGURES)
    for name, data in pngs.items():
        assert data == (path / name).read_bytes()
    text = msg.get_body(preferencelist=("plain",)).get_content()
    html = msg.get_body(preferencelist=("html",)).get_content()
    assert "Recommended maneuver options" in text and "Recommended maneuver options" in html
    for p in msg.walk():  # every image the HTML references by cid is in the message
        if p.get_content_type() == "image/png":
            assert f"cid:{p['Content-ID'].strip().strip('<>')}" in html
    attached = [p.get_filename() for p in msg.iter_attachments()]
    assert "result.json" in attached


def test_summary_states_the_same_pc_as_result_json(full_report):
    path, a = full_report
    result = json.loads((path / "result.json").read_text())
    text = (path / "summary.txt").read_text()
    html = (path / "summary.html").read_text()
    assert result["pc"]["foster"] == pytest.approx(a.pc.foster, rel=1e-12)
    assert result["pc_headline"] == pytest.approx(a.pc.foster, rel=1e-12)
    shown = re.search(r"Pc foster: .*?\s(\d\.\d\d\de[-+]\d\d)\n", text).group(1)
    assert float(shown) == pytest.approx(result["pc"]["foster"], rel=5e-3)
    assert shown in result["subject"] and shown in html
    assert f"{a.pc_reported:.3e}" in text
    assert result["hbr_source"] == "config" and "source: config" in text
    assert set(result["files"]) == set(FIGURES + SUMMARIES)
    rows = result["maneuver"]["options"]
    assert [o["dv_mps"] for o in rows] == [-0.02, -0.01, 0.01, 0.02]
    for o in rows:  # each row's numbers appear in the text table
        assert f"{o['dv_mps']:+.4g} m/s" in text and f"{o['pc']:.3e}" in text


def test_options_table_matches_the_sweep(full_report):
    """The listed epoch is the latest one on the sweep grid whose Pc is at or below the target."""
    path, _ = full_report
    result = json.loads((path / "result.json").read_text())
    a, (r1, v1, r2, v2, cov, hbr) = samples.synthetic_assessment(message_id="SYNTH-2")
    s = sweep(r1, v1, r2, v2, cov, hbr, [-0.02, -0.01, 0.01, 0.02],
              np.arange(0.0, 6 * 3600 + 1, 60.0))
    for j, o in enumerate(result["maneuver"]["options"]):
        good = s.pc[:, j] <= 1e-6
        if o["meets_target"]:
            assert o["epoch_offset_s"] == s.epoch_offsets_s[good].min()
            assert o["pc"] == pytest.approx(s.pc[s.epoch_offsets_s == o["epoch_offset_s"], j][0])
        else:
            assert not good.any()
            assert o["pc"] == pytest.approx(s.pc[:, j].min())


def visible(folder: Path) -> list[str]:
    return sorted(p for p in os.listdir(folder) if not p.startswith("."))


def summary_only(message_id: str, pc: float) -> ReportInput:
    s = samples.summary()
    s.update(message_id=message_id, conjunction_id=None, pc={"foster": pc, "chan": pc, "max": pc})
    return ReportInput(summary=s)


def test_no_history_png_for_a_single_cdm(tmp_path):
    inp = samples.report_input(history_too=False)
    path = write_report_input(inp, tmp_path, Settings())
    assert "history.png" not in os.listdir(path)
    assert "bplane.png" in os.listdir(path)


def _reader(target: Path, stop: threading.Event, seen: list, bad: list) -> None:
    full = sorted(SUMMARIES)
    while not stop.is_set():
        try:
            names = sorted(os.listdir(target))
        except FileNotFoundError:
            seen.append("absent")
            continue
        if names != full:
            bad.append(names)
            continue
        try:
            json.loads((target / "result.json").read_text())
        except FileNotFoundError:
            seen.append("absent")
            continue
        except ValueError as exc:
            bad.append(f"partial result.json: {exc}")
        seen.append("full")


@pytest.mark.parametrize("exchange", [True, False], ids=["renameat2", "two-renames"])
def test_replacement_never_shows_a_half_report(tmp_path, monkeypatch, exchange):
    if exchange:
        a, b = tmp_path / "a", tmp_path / "b"
        a.mkdir(), b.mkdir(), (a / "in-a").touch()
        if not fsutil._exchange(a, b):
            pytest.skip("renameat2(RENAME_EXCHANGE) not available here")
        assert (b / "in-a").exists()
        a.rmdir(), (b / "in-a").unlink(), b.rmdir()
    else:
        monkeypatch.setattr(fsutil, "_exchange", lambda a, b: False)
    target = write_report_input(summary_only("EVT-A", 1e-4), tmp_path, Settings())
    stop, seen, bad = threading.Event(), [], []
    t = threading.Thread(target=_reader, args=(target, stop, seen, bad))
    t.start()
    try:
        for k in range(40):
            write_report_input(summary_only("EVT-A", 1e-4 * (k + 2)), tmp_path, Settings())
    finally:
        stop.set()
        t.join()
    assert not bad, bad[:3]
    assert seen.count("full") > 10
    result = json.loads((target / "result.json").read_text())
    assert result["pc"]["foster"] == pytest.approx(4.1e-3)
    assert visible(tmp_path) == ["EVT-A"]


def test_exception_mid_write_leaves_the_old_report(tmp_path, monkeypatch):
    from rmm.report import summary as sm

    target = write_report_input(summary_only("EVT-B", 1e-4), tmp_path, Settings())
    before = {p.name: p.read_bytes() for p in target.iterdir()}

    def boom(*args, **kwargs):
        raise OSError("disk full (simulated)")

    monkeypatch.setattr(sm, "summary_eml", boom)
    with pytest.raises(OSError, match="simulated"):
        write_report_input(summary_only("EVT-B", 9e-4), tmp_path, Settings())
    assert {p.name: p.read_bytes() for p in target.iterdir()} == before
    assert sorted(os.listdir(tmp_path)) == ["EVT-B"]  # temp folder removed, nothing replaced


CRASH = """
import os, sys
sys.path.insert(0, {tests!r})
import support.report_samples as samples
from rmm.config import Settings
from rmm.report import ReportInput, write_report_input
from rmm.report import summary as sm
def die(*a, **k):
    os._exit(9)  # the process dies half way: no cleanup, no exception handlers
sm.summary_eml = die
s = samples.summary(); s.update(message_id="EVT-C", conjunction_id=None)
write_report_input(ReportInput(summary=s), {out!r}, Settings())
"""


def test_crash_mid_write_leaves_the_old_report(tmp_path):
    from rmm.report import write as w

    target = write_report_input(summary_only("EVT-C", 1e-4), tmp_path, Settings())
    before = {p.name: p.read_bytes() for p in target.iterdir()}
    code = CRASH.format(tests=str(Path(__file__).parent), out=str(tmp_path))
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, timeout=60)
    assert proc.returncode == 9, proc.stderr.decode()
    assert {p.name: p.read_bytes() for p in target.iterdir()} == before
    leftovers = [p for p in tmp_path.iterdir() if p.name != "EVT-C"]
    assert leftovers and all(p.name.startswith(".EVT-C.tmp-") for p in leftovers)
    # the next write removes temp folders once they are stale
    old = time.time() - w.STALE_TMP_S - 5
    for p in leftovers:
        os.utime(p, (old, old))
    write_report_input(summary_only("EVT-C", 2e-4), tmp_path, Settings())
    hidden = [p for p in os.listdir(tmp_path) if p.startswith(".")]
    assert visible(tmp_path) == ["EVT-C"] and all(".EVT-C.old-" in p for p in hidden)


def test_crash_between_fallback_renames_is_recovered(tmp_path):
    """The two-rename fallback: target moved aside, process dies before the new one lands."""
    target = write_report_input(summary_only("EVT-D", 1e-4), tmp_path, Settings())
    before = {p.name: p.read_bytes() for p in target.iterdir()}
    os.rename(target, tmp_path / ".EVT-D.old-deadbeef")  # state right after the first rename
    assert fsutil.recover_dir(target)
    assert {p.name: p.read_bytes() for p in target.iterdir()} == before


def test_atomic_write_leaves_no_partial_file(tmp_path):
    p = tmp_path / "x.txt"
    fsutil.atomic_write_text(p, "old")

    with pytest.raises(TypeError):
        fsutil.atomic_write_bytes(p, object())  # type: ignore[arg-type]
    assert p.read_text() == "old"
    assert os.listdir(tmp_path) == ["x.txt"]


def test_report_files_get_ordinary_permissions(tmp_path):
    old = os.umask(0o022)
    try:
        target = write_report_input(summary_only("EVT-P", 1e-4), tmp_path, Settings())
    finally:
        os.umask(old)
    assert target.stat().st_mode & 0o777 == 0o755
    assert {p.stat().st_mode & 0o777 for p in target.iterdir()} == {0o644}


def test_report_name_is_sanitised():
    from rmm.report import report_name

    assert report_name({"conjunction_id": "EVT 2026/07:1"}) == "EVT_2026_07_1"
    assert report_name({"message_id": "../../etc/passwd"}) == "etc_passwd"
    assert report_name({}) == "report"


def test_assess_without_report_does_not_import_matplotlib():
    code = ("import sys, rmm.cli, rmm.report, rmm.pipeline.reports; "
            "print('matplotlib' in sys.modules)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert out.stdout.strip() == "False", out.stderr


def test_small_hbr_field_matches_aida_eqs_4_to_6():
    """Pc field of the contours against eqs. 4-6 written out in principal axes by hand."""
    from rmm.report.figures import small_hbr_pc_field

    sx, sy, ang, hbr = 50.0, 400.0, np.radians(30.0), 8.0
    rot = np.array([[np.cos(ang), -np.sin(ang)], [np.sin(ang), np.cos(ang)]])
    cov = rot @ np.diag([sx**2, sy**2]) @ rot.T
    for xm, ym in ((10.0, 20.0), (200.0, -900.0), (60.0, 0.0)):
        x, y = rot @ np.array([xm, ym])
        l2 = (xm / sx) ** 2 + (ym / sy) ** 2  # Aida eq. 6
        expect = (hbr**2 / (np.e * sx * sy * l2) if l2 < 2  # Aida eq. 5
                  else hbr**2 / (2 * sx * sy) * np.exp(-l2 / 2))  # Aida eq. 4
        pc, l2_got = small_hbr_pc_field(np.array(x), np.array(y), cov, hbr)
        assert l2_got == pytest.approx(l2, rel=1e-10)
        assert pc == pytest.approx(expect, rel=1e-10)


def _rotated_cov(sx: float, sy: float, deg: float) -> np.ndarray:
    a = np.radians(deg)
    rot = np.array([[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]])
    return rot @ np.diag([sx**2, sy**2]) @ rot.T


@pytest.mark.parametrize("hbr", [5.0, 20.0])
def test_pc_contour_ellipses_are_level_sets_of_the_field(hbr):
    """Each contour drawn as the ellipse l^2 = pc_level_l2(level): the field of eqs. 4-6 on that
    ellipse (points in any direction) is the level, on both sides of l^2 = 2 (eqs. 5 and 4)."""
    from rmm.report.figures import pc_level_l2, principal_axes, small_hbr_pc_field

    cov = _rotated_cov(50.0, 400.0, 30.0)
    smaj, smin, ang = principal_axes(cov)
    levels = 10.0 ** np.arange(-12.0, 0.0)
    l2 = pc_level_l2(levels, hbr, smaj, smin)
    assert np.any(l2 < 2.0) and np.any(l2 > 2.0)  # levels on both sides: eqs. 5 and 4
    t = np.linspace(0.0, 2 * np.pi, 13)
    a = np.radians(ang)
    for level, k2 in zip(levels, l2, strict=True):
        u = np.sqrt(k2) * np.stack([smaj * np.cos(t), smin * np.sin(t)])  # principal axes
        x = np.cos(a) * u[0] - np.sin(a) * u[1]
        y = np.sin(a) * u[0] + np.cos(a) * u[1]
        pc, _ = small_hbr_pc_field(x, y, cov, hbr)
        assert pc == pytest.approx(np.full_like(pc, level), rel=1e-9)


@pytest.mark.parametrize("box", [((-300.0, 300.0), (-900.0, 900.0)),  # the origin in view
                                 ((-4000.0, 4000.0), (-9000.0, 9000.0)),
                                 ((150.0, 700.0), (-200.0, 1500.0))])  # the origin outside
def test_view_levels_are_the_decades_of_the_field_in_view(box):
    """The decade levels chosen from the box's corners and edges against the field evaluated on
    a dense grid over the box (the rule of the contouring the ellipses replace)."""
    from rmm.report.figures import small_hbr_pc_field, view_pc_levels

    cov, hbr = _rotated_cov(40.0, 300.0, 20.0), 10.0
    gx, gy = np.meshgrid(np.linspace(*box[0], 801), np.linspace(*box[1], 801))
    pc, _ = small_hbr_pc_field(gx, gy, cov, hbr)
    v = pc[(pc > 0) & (pc < 1)]
    hi = int(np.floor(np.log10(v.max()))) if pc.max() < 1 else -1
    lo = max(int(np.ceil(np.log10(v.min()))), hi - 7)
    assert list(view_pc_levels(box, cov, hbr)) == pytest.approx(list(10.0 ** np.arange(lo, hi + 1)))


def test_replaced_reports_are_purged_after_the_grace_period(tmp_path):
    from rmm.report import write as w

    for k in range(3):
        write_report_input(summary_only("EVT-E", 1e-4 * (k + 1)), tmp_path, Settings())
    hidden = [p for p in tmp_path.iterdir() if p.name.startswith(".EVT-E.old-")]
    assert len(hidden) == 2
    old = time.time() - w.OLD_GRACE_S - 1
    for p in hidden:
        os.utime(p, (old, old))
    write_report_input(summary_only("EVT-E", 5e-4), tmp_path, Settings())
    left = sorted(p.name for p in tmp_path.iterdir())
    assert left[-1] == "EVT-E" and len(left) == 2  # only the one just replaced is kept


# --------------------------------------------------------------------------- the CLI, on fixtures

ROOT = Path(__file__).parents[1]
FIX = ROOT / "fixtures" / "cdm"


def rmm(*args: str, cwd: Path) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "rmm", *args], capture_output=True, text=True,
                          cwd=cwd, timeout=300)


@pytest.mark.skipif(not (FIX / "leo_high_pc.kvn").exists(), reason="fixtures/cdm not present")
def test_readme_first_command_writes_the_report(tmp_path):
    """`rmm assess fixtures/cdm/leo_high_pc.kvn --out report`, as in the README."""
    proc = rmm("assess", str(FIX / "leo_high_pc.kvn"), "--out", "report", cwd=tmp_path)
    assert proc.returncode == 1, proc.stderr  # 1 = alert (README exit codes)
    assert "Pc foster" in proc.stdout  # the table is still printed
    folders = list((tmp_path / "report").iterdir())
    assert len(folders) == 1 and "report written to" in proc.stderr
    files = sorted(os.listdir(folders[0]))
    assert files == sorted(set(FIGURES + SUMMARIES) - {"history.png"})
    result = json.loads((folders[0] / "result.json").read_text())
    assert result["risk"] == "RED" and result["maneuver"]["options"]
    assert not [f for f in result["flags"] if "no maneuver sweep" in f]
    ours = json.loads(rmm("assess", str(FIX / "leo_high_pc.kvn"), "--json", cwd=tmp_path).stdout)
    assert result["pc"]["foster"] == ours["pc"]["foster"]
    assert result["message_id"] == ours["message_id"]


@pytest.mark.skipif(not (FIX / "leo_event_3.kvn").exists(), reason="fixtures/cdm not present")
def test_three_cdms_of_one_event_give_one_report_with_history(tmp_path):
    files = [str(FIX / f"leo_event_{k}.kvn") for k in (1, 2, 3)]
    proc = rmm("assess", *files, "--out", "out", "--json", cwd=tmp_path)
    assert proc.returncode == 1, proc.stderr
    lines = [json.loads(x) for x in proc.stdout.splitlines()]
    assert len(lines) == 3
    folders = list((tmp_path / "out").iterdir())
    assert len(folders) == 1
    assert "history.png" in os.listdir(folders[0])
    newest = max(lines, key=lambda r: r["creation_date"])
    result = json.loads((folders[0] / "result.json").read_text())
    assert result["message_id"] == newest["message_id"]
    assert folders[0].name == newest["conjunction_id"]


@pytest.mark.skipif(not (FIX / "leo_zero_pc.kvn").exists(), reason="fixtures/cdm not present")
def test_below_threshold_no_report_unless_asked(tmp_path):
    proc = rmm("assess", str(FIX / "leo_zero_pc.kvn"), "--out", "out", cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert "no report written" in proc.stderr
    assert not (tmp_path / "out").exists() or not list((tmp_path / "out").iterdir())
    proc = rmm("assess", str(FIX / "leo_zero_pc.kvn"), "--report", cwd=tmp_path)
    assert proc.returncode == 2 and "need --out" in proc.stderr


def test_events_grouped_by_id_else_pair_and_tca():
    from datetime import timedelta

    from rmm.pipeline.reports import ReportRun

    run = ReportRun(Path("unused"), Settings())
    made = []
    for k, (cid, dt_s) in enumerate([("E1", 0), ("E1", 5000), (None, 0), (None, 200),
                                     (None, 450), (None, 4000)]):
        a, _ = samples.synthetic_assessment(message_id=f"M{k}", conjunction_id=cid)
        a.tca = (samples.TCA + timedelta(seconds=dt_s)).isoformat()
        run.add(a)
        made.append(a)
    groups = sorted(sorted(a.message_id for a in g) for g in run.events())
    # M2-M3-M4 chain within 300 s steps; M5 is an hour later; the id groups M0 and M1 regardless
    assert groups == [["M0", "M1"], ["M2", "M3", "M4"], ["M5"]]


def test_a_failing_figure_is_flagged_and_the_rest_written(tmp_path, monkeypatch):
    from rmm.report import figures as f

    def broken(d, dpi=100):
        raise ValueError("simulated plotting bug")

    monkeypatch.setattr(f, "plot_tradespace", broken)
    settings = Settings.model_validate({"report": {"workers": 1}})
    path = write_report_input(samples.report_input(history_too=False), tmp_path, settings)
    assert "tradespace.png" not in os.listdir(path) and "bplane.png" in os.listdir(path)
    result = json.loads((path / "result.json").read_text())
    assert any("tradespace.png not drawn" in x and "simulated" in x for x in result["flags"])
    assert "tradespace.png not drawn" in (path / "summary.txt").read_text()


def test_no_fork_while_other_threads_run(monkeypatch):
    """Forking beside another thread can deadlock the child (seen under pytest-xdist in a worker
    that had loaded a JVM for the Orekit tests: native threads, invisible to `threading`)."""
    import concurrent.futures

    from rmm.report.write import render_figures

    def no_pool(*a, **k):
        raise AssertionError("forked a process pool while another thread was running")

    monkeypatch.setattr(concurrent.futures, "ProcessPoolExecutor", no_pool)
    stop = threading.Event()
    t = threading.Thread(target=stop.wait)
    t.start()
    try:
        inp = ReportInput(summary=samples.summary(), history=samples.history())
        out = render_figures(inp, dpi=50, workers=2)
    finally:
        stop.set()
        t.join()
    assert list(out) == ["history.png"]


def test_history_axis_spans_the_cdms_even_when_created_at_once():
    """Two CDMs created at the same second: the time axis is an hour around them, not the ±2
    years matplotlib picks for a zero span; a real span gets 5 % margins."""
    import datetime as dt

    from rmm.report.figures import history_time_limits

    t0 = dt.datetime(2027, 1, 19, 5, 6, 45, tzinfo=dt.UTC)
    lo, hi = history_time_limits([t0, t0])
    assert (lo, hi) == (t0 - dt.timedelta(minutes=30), t0 + dt.timedelta(minutes=30))
    t1 = t0 + dt.timedelta(days=2)
    lo, hi = history_time_limits([t1, t0])
    assert (lo, hi) == (t0 - dt.timedelta(hours=2.4), t1 + dt.timedelta(hours=2.4))
