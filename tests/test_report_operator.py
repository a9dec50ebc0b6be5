"""What the operator reads (issue 15): the numbers in summary.txt/.html and the CLI follow one rule
(rmm.fmt), an event needing no maneuver says so, the progress bar leaks no markup, history.png
counts messages, and the figures' data: the B-plane view fits its content, the hard-body circle is
not hidden by the primary's marker, the trade-space Pc contours of different levels never cross,
maneuver_epoch.png marks the recommended option, the text-caching canvas draws what matplotlib's
own renderer draws.

References are independent of the code under test: hand-written expected strings, the old
(widened) view box, a segment-intersection test written here, matplotlib's stock Agg renderer.
"""

from __future__ import annotations

import io
import json
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

import support.report_samples as samples  # noqa: E402
from rmm.config import Settings  # noqa: E402
from rmm.report import summary as sm  # noqa: E402

ROOT = Path(__file__).parents[1]
FIX = ROOT / "fixtures" / "cdm"


def _summary(**changes) -> dict:
    s = samples.summary()
    s.update(changes)
    s.setdefault("alert_pc", 1e-5)
    return s


# --------------------------------------------------------------------------- numbers in the text

def test_slow_relative_speed_keeps_four_significant_digits():
    text = sm.summary_text(_summary(relative_speed_mps=0.0348), [])
    assert "relative speed  0.0348 m/s" in text
    assert "0.000 km/s" not in text
    html = sm.summary_html(_summary(relative_speed_mps=0.0348), [])
    assert "0.0348 m/s" in html


def test_tca_is_not_truncated():
    s = _summary(tca="2027-01-21T07:30:45.560700Z")
    text = sm.summary_text(s, [])
    assert "2027-01-21T07:30:45.560700Z" in text and ".560 " not in text
    assert "2027-01-21T07:30:45.560700Z" in sm.subject(s)


def test_epochs_lengths_and_percent_read_the_same_in_every_place():
    man = {"direction": "intrack", "target_pc": 1e-6, "needed": True, "recommended": 0,
           "options": [{"epoch_offset_s": 2220.0, "dv_mps": -0.02, "pc": 8.02e-7,
                        "miss_distance_m": 128.04, "delta_sma_m": -36.5, "meets_target": True}]}
    text = sm.summary_text(_summary(maneuver=man, pc_relative_difference=1.2e-4), [])
    assert "TCA-0:37:00.0" in text and "TCA-0.62 h" not in text
    assert "-0.02 m/s" in text and "128.040 m" in text and "-36.500 m" in text
    assert "(foster differs by +0.012 %)" in text


def test_cli_table_and_summary_show_the_same_strings():
    from rmm.cli.assess import format_text
    from rmm.report.adapt import summary_from

    a, _ = samples.synthetic_assessment()
    a.pc_relative_difference = -5.3e-7
    a.relative_speed_mps = 0.0348
    cli = format_text(a)
    report = sm.summary_text(summary_from(a), [])
    for expect in ("-5.3e-05 %", "0.0348 m/s", f"{a.pc.foster:.3e}",
                   f"{a.miss_distance_m:.3f} m"):
        assert expect in cli and expect in report, expect


@pytest.mark.parametrize(("value", "text"), [(0.0, "0.000"), (1.0, "1.000"), (70.2431, "70.243"),
                                             (0.0348123, "0.03481"), (-0.000898912, "-0.0008989"),
                                             (-0.0, "0.000")])
def test_length_rule(value, text):
    from rmm import fmt

    assert fmt.number(value) == text
    assert fmt.length(value) == f"{text} m" and fmt.speed(value) == f"{text} m/s"


# --------------------------------------------------------------------------- no maneuver needed

def test_an_event_needing_no_maneuver_says_so():
    from rmm.assess.products import plan_maneuvers
    from rmm.maneuver import Conjunction
    from rmm.report.adapt import options_from
    from support.synthetic import leo_crossing

    r1, v1, r2, v2, cov, hbr = leo_crossing(miss_rtn=(30.0, 3000.0, 0.0))
    man = plan_maneuvers(Conjunction.make(r1, v1, r2, v2, cov, hbr), Settings())
    table = options_from(man)
    assert table["needed"] is False and table["recommended"] is None
    assert all(o["meets_target"] for o in table["options"])  # what used to be listed as "met"
    text = sm.summary_text(_summary(maneuver=table), [])
    assert "no maneuver needed" in text
    assert "meets target" not in text and "Recommended maneuver options" not in text
    assert "no maneuver needed" in sm.summary_html(_summary(maneuver=table), [])


def rmm(*args, cwd=None) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, "-m", "rmm", *map(str, args)], capture_output=True,
                          text=True, cwd=cwd, timeout=300)


def test_maneuver_cli_says_no_maneuver_needed_and_what_it_wrote(tmp_path):
    proc = rmm("maneuver", FIX / "leo_zero_pc.kvn", "--out", tmp_path / "grid",
               "--epochs", "0:1h:10min")
    assert proc.returncode == 0, proc.stderr
    assert "No maneuver needed" in proc.stdout
    assert "  met" not in proc.stdout and "NOT met" not in proc.stdout
    for name in ("maneuver_grid.csv", "maneuver_grid.npz"):
        assert f"wrote {tmp_path / 'grid' / name}" in proc.stdout
        assert (tmp_path / "grid" / name).is_file()
    data = json.loads(rmm("maneuver", FIX / "leo_zero_pc.kvn", "--json",
                          "--epochs", "0:1h:10min").stdout)
    assert data["maneuver_needed"] is False


# --------------------------------------------------------------------------- batch progress bar

def test_progress_bar_leaks_no_markup_after_an_alert_line():
    from rich.console import Console

    from rmm.cli.batch import _ProgressBar

    buf = io.StringIO()
    bar = _ProgressBar(console=Console(file=buf, force_terminal=True, width=120))
    bar.start(3)
    bar.result({"file": "inbox/[odd] name.kvn", "alert": True, "message_id": "M1",
                "pc": {"recommended": 3e-3}})
    bar.result({"file": "inbox/b.kvn", "error": "inbox/b.kvn:3: TCA: missing"})
    bar.stop()
    out = buf.getvalue()
    assert "ALERT  inbox/[odd] name.kvn  M1  Pc=3.000e-03" in out
    assert "[progress.description]" not in out and "assessing" in out


# --------------------------------------------------------------------------- history

def test_history_counts_distinct_messages():
    from rmm.report.adapt import history_from

    pts = []
    for k in range(3):
        a, _ = samples.synthetic_assessment(message_id=f"M{k}", conjunction_id="E",
                                            created=samples.TCA - samples.timedelta(days=3 - k))
        xml = replace(a, file=a.file + ".xml")  # the XML copy of the same message
        pts += [a, xml]
    h = history_from(pts)
    assert len(h.creation) == 3 and h.pc.size == 3
    from rmm.report.figures import history_figure

    title = history_figure(h, dpi=50).axes[0].get_title()
    assert "over 3 CDMs" in title


def test_kvn_and_xml_copies_are_one_history_point(tmp_path):
    files = [FIX / f"leo_event_{k}.{ext}" for k in (1, 2, 3) for ext in ("kvn", "xml")]
    proc = rmm("assess", *files, "--out", tmp_path, "--json")
    assert proc.returncode == 1, proc.stderr
    (folder,) = [p for p in tmp_path.iterdir() if not p.name.startswith(".")]
    result = json.loads((folder / "result.json").read_text())
    assert len(result["history"]) == 3
    assert len({h["message_id"] for h in result["history"]}) == 3


# --------------------------------------------------------------------------- figure data

def _tall_bplane():
    """leo_high_pc's encounter plane: a tall ellipse (sigma 130 x 25 m), miss 70 m, HBR 20 m."""
    from rmm.report.model import BplaneInput

    ang = np.radians(86.7)
    rot = np.array([[np.cos(ang), -np.sin(ang)], [np.sin(ang), np.cos(ang)]])
    cov = rot @ np.diag([129.6**2, 25.06**2]) @ rot.T
    return BplaneInput(samples.LABEL, np.array([63.6, -29.8]), cov, 20.0,
                       along_track_xy1=np.array([0.02, 1.0]), sigma_t1=40.0,
                       along_track_xy2=np.array([-0.01, 1.0]), sigma_t2=250.0, pc=3e-3)


def test_bplane_view_fits_its_content():
    from rmm.report.figures import bplane_figure

    d = _tall_bplane()
    ax = bplane_figure(d, dpi=50).axes[0]
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    # the content: the 3-sigma ellipse, the miss, the along-track paths (±3 sigma_T)
    w, v = np.linalg.eigh(d.cov_xy)
    t = np.linspace(0, 2 * np.pi, 721)
    ell = (v @ (3 * np.sqrt(w)[:, None] * np.stack([np.cos(t), np.sin(t)]))).T
    paths = [d.miss_xy + s * d.sigma_t2 * d.along_track_xy2 for s in (-3, 3)]
    pts = np.vstack([ell, d.miss_xy, *paths, [0.0, 0.0]])
    cx, cy = np.ptp(pts[:, 0]), np.ptp(pts[:, 1])
    assert x0 <= pts[:, 0].min() and x1 >= pts[:, 0].max()
    assert y0 <= pts[:, 1].min() and y1 >= pts[:, 1].max()
    assert (y1 - y0) <= 1.3 * cy
    # the old view widened x to 1.32 x the height (±600 m for content within ±150 m)
    assert (x1 - x0) <= max(1.3 * cx, 0.55 * (y1 - y0)) < 1.32 * (y1 - y0) / 2


@pytest.mark.parametrize("hbr", [20.0, 5.0, 0.5])
def test_hard_body_circle_is_drawn_over_a_marker_that_fits_inside(hbr):
    from rmm.report.figures import bplane_figure

    d = replace(_tall_bplane(), hbr=hbr)
    fig = bplane_figure(d, dpi=100)
    ax = fig.axes[0]
    fig.canvas.draw()
    (circle,) = [p for p in ax.patches if p.get_gid() == "hbr_circle"]
    (marker,) = [ln for ln in ax.lines if ln.get_gid() == "primary"]
    assert circle.get_zorder() > marker.get_zorder()
    px_per_m = ax.transData.transform([1.0, 0.0])[0] - ax.transData.transform([0.0, 0.0])[0]
    radius_px = hbr * px_per_m
    arm_px = marker.get_markersize() / 2 * fig.dpi / 72
    if radius_px >= 2.5:  # a circle a few pixels wide is not covered by the cross
        assert arm_px <= radius_px


def _segments(path) -> np.ndarray:
    """(k, 2, 2) line segments of a contour path (polylines split at each MOVETO)."""
    v = np.asarray(path.vertices, dtype=float)
    codes = path.codes if path.codes is not None else np.full(len(v), 2)
    keep = codes[1:] != 1  # a segment ends at every vertex that is not the start of a new line
    return np.stack([v[:-1], v[1:]], axis=1)[keep]


def _crossings(a: np.ndarray, b: np.ndarray) -> int:
    """Number of proper intersections between two sets of segments (orientation test)."""
    p, r = a[:, None, 0], a[:, None, 1] - a[:, None, 0]
    q, s = b[None, :, 0], b[None, :, 1] - b[None, :, 0]
    den = r[..., 0] * s[..., 1] - r[..., 1] * s[..., 0]
    qp = q - p
    with np.errstate(divide="ignore", invalid="ignore"):
        t = (qp[..., 0] * s[..., 1] - qp[..., 1] * s[..., 0]) / den
        u = (qp[..., 0] * r[..., 1] - qp[..., 1] * r[..., 0]) / den
    return int(np.sum((den != 0) & (t > 1e-9) & (t < 1 - 1e-9) & (u > 1e-9) & (u < 1 - 1e-9)))


@pytest.fixture(scope="module")
def geo_products():
    from rmm.assess import assess_file
    from rmm.assess.conjunction import conjunction_from_cdm
    from rmm.assess.products import plan_maneuvers

    settings = Settings()
    a = assess_file(FIX / "geo_slow.kvn", settings)
    c = conjunction_from_cdm(FIX / "geo_slow.kvn", settings, hbr_override=a.hbr_m).conjunction
    return a, plan_maneuvers(c, settings)


def test_tradespace_pc_contours_of_different_levels_never_cross(geo_products):
    from rmm.report.adapt import tradespace_from
    from rmm.report.figures import tradespace_figure

    a, man = geo_products
    d = tradespace_from(a, man)
    assert d.pc_levels == (1e-5, 1e-6)
    ax = tradespace_figure(d, dpi=50).axes[0]
    (cs,) = [c for c in ax.collections if c.get_gid() == "pc_contours"]
    assert list(cs.levels) == sorted(cs.levels)  # one field, levels in order
    lines = [_segments(p) for p in cs.get_paths()]
    assert len(lines) == 2 and all(len(x) > 50 for x in lines)
    assert _crossings(lines[0], lines[1]) == 0


def test_maneuver_epoch_marks_the_recommended_option(geo_products):
    from rmm.report.adapt import maneuver_input_from, options_from
    from rmm.report.figures import maneuver_epoch_figure

    a, man = geo_products
    table = options_from(man)
    j = table["recommended"]
    assert j is not None
    ok = [o for o in table["options"] if o["meets_target"]]
    best = min(abs(o["dv_mps"]) for o in ok)
    assert abs(table["options"][j]["dv_mps"]) == best  # the smallest burn meeting the target
    d = maneuver_input_from(a, man)
    fig = maneuver_epoch_figure(d, dpi=50)
    (star,) = [ln for ln in fig.axes[0].lines if ln.get_gid() == "recommended"]
    x, y = star.get_data()
    i = int(np.flatnonzero(d.epoch_offsets_s == table["options"][j]["epoch_offset_s"])[0])
    assert x[0] == pytest.approx(d.epoch_offsets_s[i] / 3600) and y[0] == pytest.approx(d.pc[i, j])
    labels = [t.get_text() for t in fig.texts]  # the legend below the panels
    assert any(t.startswith("recommended: Δv") for t in labels)
    text = sm.summary_text(_summary(maneuver=table), [])
    assert text.count("<- recommended") == 1


def test_text_caching_canvas_draws_what_matplotlib_draws():
    """The cached text bitmaps (matplotlib 3.10's whole-string rendering) against the stock 3.11
    renderer: the same ink within 1 %, its centre within a pixel, in every text region."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    from rmm.report.figures import maneuver_epoch_figure

    d = samples.maneuver()
    images = []
    for stock in (True, False):
        fig = maneuver_epoch_figure(d, dpi=100)
        if stock:
            FigureCanvasAgg(fig)
        fig.canvas.draw()
        images.append(255.0 - np.asarray(fig.canvas.buffer_rgba())[..., :3].mean(axis=-1))
    a, b = images
    for y0, y1, x0, x1 in ((0, 70, 0, 1000), (70, 820, 0, 110), (820, 950, 0, 1000)):
        ra, rb = a[y0:y1, x0:x1], b[y0:y1, x0:x1]
        assert rb.sum() == pytest.approx(ra.sum(), rel=0.01)
        yy, xx = np.mgrid[y0:y1, x0:x1]
        for grid in (yy, xx):
            assert abs((grid * ra).sum() / ra.sum() - (grid * rb).sum() / rb.sum()) < 1.0


def test_a_reused_figure_draws_what_a_new_one_draws(geo_products):
    """The figures a process draws again for its next report (figures._layout) give the same PNG
    bytes as a figure made new, after drawing another event's inputs on them first."""
    from rmm.report import figures as f
    from rmm.report.adapt import bplane_from, maneuver_input_from, tradespace_from

    a, man = geo_products
    other = samples.report_input()
    mine = {"bplane": bplane_from(a), "maneuver_bplane": maneuver_input_from(a, man),
            "maneuver_epoch": maneuver_input_from(a, man), "tradespace": tradespace_from(a, man),
            "history": samples.history(4)}
    first = {"bplane": other.bplane, "maneuver_bplane": other.maneuver,
             "maneuver_epoch": other.maneuver, "tradespace": other.tradespace,
             "history": other.history}
    for name, d in mine.items():
        plot, build = getattr(f, f"plot_{name}"), getattr(f, f"{name}_figure")
        plot(first[name], dpi=60)  # another event drawn on the kept figure first
        again = plot(d, dpi=60)
        assert again == f._png(build(d, dpi=60, reuse=False)), name


def test_legends_stay_inside_the_figure(geo_products):
    from rmm.report import figures as f
    from rmm.report.adapt import maneuver_input_from

    a, man = geo_products
    fig = f.maneuver_epoch_figure(maneuver_input_from(a, man), dpi=100)
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    boxes = [t.get_window_extent(renderer) for t in fig.texts]
    assert boxes and all(b.x0 >= 0 and b.x1 <= fig.bbox.width for b in boxes)
    lowest_axes = min(ax.get_position().y0 for ax in fig.axes) * fig.bbox.height
    xlabel = fig.axes[-1].xaxis.label.get_window_extent(renderer)
    assert max(b.y1 for b in boxes) < min(xlabel.y0, lowest_axes)


@pytest.mark.parametrize("opaque", [True, False])
def test_png_encoder_is_lossless(opaque):
    """rmm's PNG writer against Pillow's decoder: the same pixels, the size and dpi stated."""
    from PIL import Image

    from rmm.report.figures import png_bytes

    rng = np.random.default_rng(7)
    rgba = rng.integers(0, 256, size=(37, 53, 4), dtype=np.uint8)
    rgba[:10, :] = 255  # flat areas, as in a figure
    if opaque:
        rgba[..., 3] = 255
    img = Image.open(io.BytesIO(png_bytes(rgba, 100)))
    assert img.size == (53, 37) and img.mode == ("RGB" if opaque else "RGBA")
    assert np.array_equal(np.asarray(img.convert("RGBA")), rgba)
    assert img.info["dpi"] == pytest.approx((100, 100), abs=0.01)


def test_text_cache_falls_back_when_matplotlib_internals_change(monkeypatch):
    """A matplotlib whose text internals changed (here: FT2Font.get_bitmap_offset raises) still
    draws every figure: the stock renderer takes over for the process, pixel for pixel."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    from rmm.report import figures as f

    d = samples.maneuver()
    stock = f.maneuver_epoch_figure(d, dpi=60, reuse=False)
    FigureCanvasAgg(stock)
    stock.canvas.draw()
    f._canvas_class()  # the caching canvas exists before the internals "change"

    from matplotlib.ft2font import FT2Font

    def broken(self):
        raise AttributeError("get_bitmap_offset is gone")

    monkeypatch.setattr(FT2Font, "get_bitmap_offset", broken)  # used by the cached path only
    monkeypatch.setattr(f, "_TEXT_IMAGES", {})
    monkeypatch.setattr(f, "_CACHE_WORKS", [True])
    fig = f.maneuver_epoch_figure(d, dpi=60, reuse=False)
    fig.canvas.draw()
    assert f._CACHE_WORKS == [False]
    assert np.array_equal(np.asarray(fig.canvas.buffer_rgba()), np.asarray(stock.canvas.buffer_rgba()))
