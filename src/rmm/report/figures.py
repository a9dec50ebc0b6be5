"""The report's PNG figures (matplotlib, Agg canvas; imported only inside these functions).

Each `plot_*` takes one input dataclass from `rmm.report.model` and returns PNG bytes. No pyplot global
state: figures are `matplotlib.figure.Figure` objects rendered on an Agg canvas, so a report can be
written from any thread and nothing depends on the user's matplotlib backend.
"""

from __future__ import annotations

import math
import struct
import threading
import zlib
from datetime import timedelta

import numpy as np

from rmm import fmt
from rmm.geometry import encounter
from rmm.report.model import BplaneInput, HistoryInput, ManeuverInput, TradeSpaceInput
from rmm.risk import maxpc

PC_FLOOR = 1e-30  # Pc values below this (or 0) are drawn at this value on log axes
WIDTH_IN = 10.0  # figure width [inch]


# --------------------------------------------------------------------------- maths for the plots

def principal_axes(cov_xy: np.ndarray) -> tuple[float, float, float]:
    """(sigma_major, sigma_minor, angle_deg of the major axis from x) of a 2x2 covariance: the
    one rule, rmm.geometry.encounter.principal_axes, with the angle in degrees for matplotlib."""
    major, minor, angle = encounter.principal_axes(cov_xy)
    return float(major), float(minor), math.degrees(float(angle))


def small_hbr_pc_field(x: np.ndarray, y: np.ndarray, cov_xy: np.ndarray, hbr: float):
    """Pc at positions (x, y) of the secondary from the small-HBR forms, and l^2.

    Aida eq. 6: l^2 = (x_m/σx)^2 + (y_m/σy)^2 in the principal axes (written as the Mahalanobis form
    d^T C^-1 d, which is the same in any axes). Aida eq. 4: Pc = Rc^2/(2 σx σy) exp(-l^2/2) where
    l^2 >= 2; Aida eq. 5: Pc_max = Rc^2/(e σx σy l^2) where l^2 < 2 (the maximum Pc applies there,
    Aida §2.4). Both agree on l^2 = 2. Clipped to 1.
    """
    l2 = encounter.mahalanobis_2d(np.stack(np.broadcast_arrays(x, y), -1), cov_xy) ** 2  # eq. 6
    sx, sy = encounter.principal_axes(cov_xy)[:2]
    pc = np.where(l2 < 2.0, maxpc.pc_max_small_hbr(l2, hbr, sx, sy),  # Aida eq. 5
                  maxpc.pc_small_hbr(l2, hbr, sx, sy))  # Aida eq. 4
    return np.clip(pc, 0.0, 1.0), l2


def along_track_path(miss_xy, along_xy, sigma, n_sigma: float = 3.0) -> np.ndarray:
    """(2,2) end points of the relative-position path when one object moves ±n_sigma·σT along track.

    A shift s of an object along its track moves the relative position by ±s·û; its projection on
    the original encounter plane is the path (the out-of-plane part is a TCA shift; Aida §2.4).
    """
    miss = np.asarray(miss_xy, dtype=float)
    u = np.asarray(along_xy, dtype=float)
    return np.stack([miss - n_sigma * sigma * u, miss + n_sigma * sigma * u])


def log10_pc(pc, floor: float = PC_FLOOR) -> np.ndarray:
    """log10 of a Pc grid for contouring; 0 (below the sweep's certified floor) and anything under
    `floor` read log10(floor), NaN stays NaN."""
    pc = np.asarray(pc, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.log10(np.where(np.isnan(pc), np.nan, np.maximum(pc, floor)))


def pc_level_l2(levels, hbr: float, sigma_x: float, sigma_y: float) -> np.ndarray:
    """l^2 of the small-HBR Pc levels: the level sets of the field are the ellipses l^2 = const
    (Aida eq. 6), so each Pc contour is an exact covariance ellipse of l = sqrt(l^2) sigma.

    Aida eq. 5 inverted, l^2 = R^2 / (e sx sy Pc), where that is below 2; else Aida eq. 4
    inverted, l^2 = -2 ln(2 sx sy Pc / R^2). The two meet at l^2 = 2, Pc = R^2 / (2 e sx sy).
    """
    pc = np.asarray(levels, dtype=float)
    with np.errstate(divide="ignore"):
        l2_max = hbr**2 / (math.e * sigma_x * sigma_y * pc)  # Aida eq. 5
        l2_density = -2.0 * np.log(2.0 * sigma_x * sigma_y * pc / hbr**2)  # Aida eq. 4
    return np.where(l2_max < 2.0, l2_max, l2_density)


def view_pc_levels(box, cov_xy: np.ndarray, hbr: float, max_decades: int = 8) -> np.ndarray:
    """Decade levels 10^k < 1 of the small-HBR Pc field within the view `box` (m), at most
    `max_decades` of them, the highest first kept: from the lowest Pc in view to the highest.

    l^2 is a convex quadratic: its largest value over the box is at a corner (the lowest Pc),
    its smallest is 0 where the box holds the origin, else on an edge (the highest Pc).
    """
    (x0, x1), (y0, y1) = box
    a, b, c = cov_xy[0, 0], 0.5 * (cov_xy[0, 1] + cov_xy[1, 0]), cov_xy[1, 1]
    corners = np.array([[x0, y0], [x0, y1], [x1, y0], [x1, y1]])
    # on an edge x = const, l^2 is smallest at y = b x / a; on y = const at x = b y / c
    nearest = [[x, np.clip(b * x / a, y0, y1)] for x in (x0, x1)]
    nearest += [[np.clip(b * y / c, x0, x1), y] for y in (y0, y1)]
    if x0 <= 0.0 <= x1 and y0 <= 0.0 <= y1:
        nearest.append([0.0, 0.0])
    pc, _ = small_hbr_pc_field(*np.concatenate([corners, nearest]).T, cov_xy, hbr)
    lowest, highest = float(pc[:4].min()), float(pc[4:].max())
    if not (np.isfinite(lowest) and lowest < 1.0):
        return np.array([])
    hi = math.floor(math.log10(highest)) if highest < 1.0 else -1
    lo = math.ceil(math.log10(lowest)) if lowest > 0.0 else hi - max_decades + 1
    return 10.0 ** np.arange(max(lo, hi - max_decades + 1), hi + 1)


# --------------------------------------------------------------------------- matplotlib helpers

def _figure(height_in: float, dpi: int):
    """A figure with a fixed layout (positions in figure fractions, set by each plot).

    Not matplotlib's constrained layout: it costs a third of the render time (an extra text-layout
    pass) and the report's layouts are fixed anyway; every figure was checked by eye at 100 %.
    """
    from matplotlib.figure import Figure

    fig = Figure(figsize=(WIDTH_IN, height_in), dpi=dpi)
    _canvas_class()(fig)
    return fig


_LAYOUTS = threading.local()  # per thread: {(layout, dpi): (figure, axes)} kept for reuse


def _layout(key: str, height_in: float, dpi: int, make_axes, reuse: bool):
    """(figure, axes) of a fixed layout. With `reuse`, the figure this thread drew last time with
    this layout, wiped of everything the figure functions draw (`_wipe`): making the axes and
    their ticks is a third of a figure's cost, and a batch worker draws the same five layouts
    for every report. The figure functions set every property they use on each call, so a
    reused figure draws exactly what a new one does (tests/test_report_operator.py compares
    the PNG bytes)."""
    if not reuse:
        fig = _figure(height_in, dpi)
        return fig, make_axes(fig)
    kept = getattr(_LAYOUTS, "figures", None)
    if kept is None:
        kept = _LAYOUTS.figures = {}
    hit = kept.get((key, dpi))
    if hit is None:
        fig = _figure(height_in, dpi)
        hit = kept[(key, dpi)] = (fig, make_axes(fig))
    else:
        _wipe(*hit)
    return hit


def _wipe(fig, axes) -> None:
    """Remove what a figure function added to a layout, and reset what it relies on."""
    from matplotlib.transforms import Bbox

    for art in [*fig.legends, *fig.texts, *fig.artists]:
        art.remove()
    for ax in axes:
        for kind in ("collections", "lines", "patches", "texts", "images"):
            for art in list(getattr(ax, kind)):
                if art in getattr(ax, kind):  # a contour set takes its labels with it
                    art.remove()
        if ax.legend_ is not None:
            ax.legend_.remove()
        ax.dataLim.set_points(Bbox.null().get_points())
        ax.ignore_existing_data_limits = True
        ax.set_autoscale_on(True)
        ax.set_visible(True)


# plane figures (10 x 8 inch): the area the plot box is fitted into (figure fractions), the
# colorbar beside it, the legend below
_PLANE_AREA = (0.08, 0.20, 0.76, 0.70)
_PLANE_MIN_ASPECT = 0.5  # width / height of the view at least this (room for the x tick labels)


PNG_COMPRESS_LEVEL = 1  # zlib level of the figures' PNGs


def _png(fig) -> bytes:
    fig.canvas.draw()
    return png_bytes(np.asarray(fig.canvas.buffer_rgba()), fig.dpi)


def _png_chunk(kind: bytes, data: bytes) -> bytes:
    return (struct.pack(">I", len(data)) + kind + data
            + struct.pack(">I", zlib.crc32(kind + data) & 0xFFFFFFFF))


def png_bytes(rgba: np.ndarray, dpi: float) -> bytes:
    """A PNG of an (h, w, 4) uint8 image (PNG 1.2: IHDR, pHYs, one IDAT, IEND): 8-bit RGB when
    every pixel is opaque (the figures are), else RGBA; rows unfiltered, zlib level 1.

    What matplotlib's savefig does through Pillow, without Pillow's per-row adaptive filter
    search: 9 ms instead of 25 ms for a 1000 x 950 figure, and ~15 % smaller (the figures are
    large flat areas, which zlib alone compresses well). Lossless either way: tests decode it.
    """
    rgba = np.ascontiguousarray(rgba, dtype=np.uint8)
    h, w, _ = rgba.shape
    opaque = bool(np.all(rgba[..., 3] == 255))
    channels = 3 if opaque else 4
    raw = np.empty((h, 1 + w * channels), dtype=np.uint8)
    raw[:, 0] = 0  # filter type None on every row
    # the pixels written straight into the rows, one channel at a time: a copy of the RGB
    # view as a whole (3 of every 4 bytes) is a slow strided loop in numpy (6 ms against 1 ms
    # for a 1000 x 800 figure)
    pixels = raw[:, 1:].reshape(h, w, channels)  # splitting the last axis: a view of the rows
    if not np.may_share_memory(pixels, raw):
        raise AssertionError("png_bytes: the row view is a copy")
    for c in range(channels):
        pixels[..., c] = rgba[..., c]
    ppm = round(dpi / 0.0254)
    return b"".join([
        b"\x89PNG\r\n\x1a\n",
        _png_chunk(b"IHDR", struct.pack(">IIBBBBB", w, h, 8, 2 if opaque else 6, 0, 0, 0)),
        _png_chunk(b"pHYs", struct.pack(">IIB", ppm, ppm, 1)),
        _png_chunk(b"IDAT", zlib.compress(raw.tobytes(), PNG_COMPRESS_LEVEL)),
        _png_chunk(b"IEND", b""),
    ])


def _canvas_class():
    """FigureCanvasAgg whose renderer keeps every text it rasterised (and its extent) for the
    rest of the process.

    matplotlib 3.11 lays out and rasterises each text glyph by glyph at every draw (~2 ms per
    label, most of a report's render time), although a report's texts repeat from figure to
    figure and from report to report (tick labels, axis labels, legend entries). The cached
    bitmap is the one matplotlib <= 3.10 drew (the whole string rendered by FreeType at once,
    placed on the nearest pixel: text can move by up to a pixel against 3.11's sub-pixel
    placement; tests/test_report_operator.py checks it against the stock renderer). It calls two
    private matplotlib internals (RendererAgg._prepare_font, RendererAgg._renderer.
    draw_text_image): without the FT2Font calls it needs, or at the first exception in the
    cached path (a matplotlib that changed them), the stock renderer draws every text for the
    rest of the process, so a matplotlib upgrade can make reports slower, never wrong or
    broken. Measured: a warm leo_high_pc report 0.40 s CPU with the cache, 0.75 s without."""
    global _CANVAS
    if _CANVAS is not None:
        return _CANVAS
    from matplotlib.backends.backend_agg import FigureCanvasAgg, RendererAgg, get_hinting_flag
    from matplotlib.ft2font import FT2Font

    if not all(hasattr(FT2Font, n) for n in ("set_text", "draw_glyphs_to_bitmap", "get_image",
                                             "get_bitmap_offset", "get_descent")):
        _CANVAS = FigureCanvasAgg
        return _CANVAS

    class CachingRenderer(RendererAgg):
        def draw_text(self, gc, x, y, s, prop, angle, ismath=False, mtext=None):
            if ismath or _shaped(mtext) or not _CACHE_WORKS[0]:
                return super().draw_text(gc, x, y, s, prop, angle, ismath, mtext)
            try:
                return self._draw_cached(gc, x, y, s, prop, angle)
            except Exception:  # matplotlib internals changed: its own renderer from now on
                _CACHE_WORKS[0] = False
                return super().draw_text(gc, x, y, s, prop, angle, ismath, mtext)

        def _draw_cached(self, gc, x, y, s, prop, angle):
            aa = bool(gc.get_antialiased())
            hit = _TEXT_IMAGES.get((s, prop, self.dpi, aa))
            if hit is None:
                font = self._prepare_font(prop)
                font.set_text(s, 0, flags=get_hinting_flag())
                font.draw_glyphs_to_bitmap(antialiased=aa)
                xo, yo = font.get_bitmap_offset()
                hit = (np.array(font.get_image()), xo / 64.0, yo / 64.0, font.get_descent() / 64.0)
                _remember(_TEXT_IMAGES, (s, prop.copy(), self.dpi, aa), hit)
            image, xo, yo, d = hit
            xd = d * math.sin(math.radians(angle))
            yd = d * math.cos(math.radians(angle))
            # matplotlib 3.10's placement: y is downwards, the bitmap's bottom side
            self._renderer.draw_text_image(image, round(x + xo + xd), round(y + yo + yd) + 1,
                                           angle, gc)

        def get_text_width_height_descent(self, s, prop, ismath):
            if ismath is not False:
                return super().get_text_width_height_descent(s, prop, ismath)
            hit = _TEXT_EXTENTS.get((s, prop, self.dpi))
            if hit is None:
                hit = super().get_text_width_height_descent(s, prop, ismath)
                _remember(_TEXT_EXTENTS, (s, prop.copy(), self.dpi), hit)
            return hit

    class CachingCanvas(FigureCanvasAgg):
        def get_renderer(self):
            w, h = self.figure.bbox.size
            key = (w, h, self.figure.dpi)
            if getattr(self, "_rmm_key", None) != key:
                self._rmm_key = key
                self.renderer = CachingRenderer(w, h, self.figure.dpi)
            return self.renderer

    _CANVAS = CachingCanvas
    return _CANVAS


def _shaped(mtext) -> bool:
    """A text with font features or a language set: left to matplotlib's own shaping."""
    if mtext is None:
        return False
    return bool(getattr(mtext, "get_fontfeatures", lambda: None)()
                or getattr(mtext, "get_language", lambda: None)())


_CANVAS = None
_CACHE_WORKS = [True]  # cleared for the process when the cached path fails (private internals)
_TEXT_IMAGES: dict = {}
_TEXT_EXTENTS: dict = {}
_TEXT_CACHE_MAX = 5000  # entries (a bitmap is a few kB, a report draws ~150 texts): emptied when full


def _remember(cache: dict, key, value) -> None:
    if len(cache) >= _TEXT_CACHE_MAX:
        cache.clear()
    cache[key] = value


def _log_formatter():
    from matplotlib.ticker import FuncFormatter

    return FuncFormatter(lambda v, _pos: f"{v:.0e}" if v > 0 else "0")


def _null_formatter():
    from matplotlib.ticker import NullFormatter

    return NullFormatter()


def _plain_log_axis(axis) -> None:
    """Label a log axis '1e-05' instead of matplotlib's mathtext 10^-5 (mathtext parsing costs
    ~50 ms per distinct label in a fresh process), decades only: the unlabelled minor ticks
    (up to 8 per decade, 60 on a 7-decade axis) cost ~2 ms each to make and draw, most of
    maneuver_epoch.png's time, and the grid follows the decades anyway."""
    from matplotlib.ticker import FuncFormatter, LogLocator, NullLocator

    axis.set_major_locator(LogLocator(base=10.0, numticks=12))
    axis.set_major_formatter(FuncFormatter(lambda v, _pos: f"{v:.0e}" if v > 0 else "0"))
    axis.set_minor_locator(NullLocator())


def _length_unit(extent_m: float) -> tuple[float, str]:
    """Divisor and unit name so that plane coordinates read well (m below 5 km, km above)."""
    return (1000.0, "km") if extent_m >= 5000.0 else (1.0, "m")


def _draw_encounter_background(ax, miss_xy, cov_xy, hbr, box, div, *, points_per_m: float,
                               cax=None, fig=None):
    """Pc contours, the l^2 < 2 region, 1σ/3σ ellipses, the hard-body circle, primary marker.

    Returns the legend handles it created.
    """
    from matplotlib import colormaps
    from matplotlib.collections import PatchCollection
    from matplotlib.colors import LogNorm
    from matplotlib.lines import Line2D
    from matplotlib.patches import Circle, Ellipse, Patch

    if cax is not None:
        cax.set_visible(False)  # shown by _level_bar when there are contour levels
    smaj, smin, ang = principal_axes(cov_xy)
    handles = []

    def ellipse(l2: float, **style):  # the covariance ellipse l^2 = const (Aida eq. 6)
        k = math.sqrt(l2)
        return Ellipse((0, 0), 2 * k * smaj / div, 2 * k * smin / div, angle=ang, **style)

    if smin > 0.0:
        ax.add_patch(ellipse(2.0, fc="#f6c89f", alpha=0.55, lw=0, zorder=0))
        handles.append(Patch(facecolor="#f6c89f", alpha=0.55,
                             label="max-Pc region, l² < 2 (Aida eq. 5)"))
        levels = view_pc_levels(box, cov_xy, hbr)
        if levels.size >= 2:
            # the Pc contours: exact ellipses, one collection (no contouring of a grid)
            colors = colormaps["viridis"](LogNorm(levels[0], levels[-1])(levels))
            rings = [ellipse(l2) for l2 in pc_level_l2(levels, hbr, smaj, smin)]
            ax.add_collection(PatchCollection(rings, facecolors="none", edgecolors=colors,
                                              linewidths=1.1, zorder=1, gid="pc_contours"),
                              autolim=False)
            if cax is not None:
                _level_bar(cax, levels, colors)
            handles.append(Line2D([], [], color="#3b528b", lw=1.1,
                                  label="Pc contours (decades, Aida eqs. 4–6)"))
    for n, ls in ((1, "-"), (3, "--")):
        ax.add_patch(ellipse(n * n, fill=False, ec="#444444", ls=ls, lw=1.3, zorder=2))
        handles.append(Line2D([], [], color="#444444", ls=ls, lw=1.3,
                              label=f"combined covariance {n}σ"))
    # the primary's cross fits inside the hard-body circle, which is drawn over it: a small
    # circle must not disappear under the marker (it is the point of the figure)
    ms = primary_marker_size(hbr * points_per_m)
    ax.plot([0], [0], marker="+", color="black", ms=ms, mew=1.2, ls="none", zorder=3,
            gid="primary")
    ax.add_patch(Circle((0, 0), hbr / div, fill=True, fc="#d62728", alpha=0.35, ec="#d62728",
                        lw=1.5, zorder=4, gid="hbr_circle"))
    handles.append(Line2D([], [], marker="+", color="black", ms=10, mew=1.2, ls="none",
                          label="primary (origin)"))
    handles.append(Line2D([], [], marker="o", mfc="#d62728", mec="#d62728", alpha=0.5, ms=10,
                          ls="none", label=f"hard-body circle, HBR {hbr:g} m"))
    return handles


def _legend_below(fig, handles, *, ncol: int, fontsize: float, bottom_px: float = 4.0) -> None:
    """A frameless legend centred along the bottom of the figure, entries column by column, as
    `fig.legend(handles, loc="lower center", ncol=..., frameon=False)` lays it out (handle 2 em,
    pad 0.8 em, column gap 2 em, row pitch 1.5 em), drawn as plain texts and lines: matplotlib's
    legend machinery (offset boxes, handler artists) was a seventh of a figure's cost."""
    from matplotlib.font_manager import FontProperties
    from matplotlib.lines import Line2D
    from matplotlib.patches import Rectangle

    if not handles:
        return
    renderer = fig.canvas.get_renderer()
    prop = FontProperties(size=fontsize)
    em = fontsize * fig.dpi / 72.0
    width, height = fig.bbox.width, fig.bbox.height
    # matplotlib's split: n entries over ncol columns, the first n % ncol one entry longer
    n, ncol = len(handles), min(ncol, len(handles))
    sizes = [n // ncol + (k < n % ncol) for k in range(ncol)]
    starts = np.cumsum([0, *sizes])
    cols = [handles[a:b] for a, b in zip(starts[:-1], starts[1:], strict=True)]
    rows = sizes[0]
    text_w = [max(renderer.get_text_width_height_descent(h.get_label(), prop, False)[0]
                  for h in col) for col in cols]
    hl, pad, gap, pitch = 2.0 * em, 0.8 * em, 2.0 * em, 1.5 * em
    total = sum(hl + pad + w for w in text_w) + gap * (len(cols) - 1)
    if total > width - 2 * em and ncol > 1:  # too wide: one column fewer, one row more
        return _legend_below(fig, handles, ncol=ncol - 1, fontsize=fontsize, bottom_px=bottom_px)
    x = (width - total) / 2
    top = bottom_px + 0.6 * em + (rows - 1) * pitch

    def fx(px: float) -> float:
        return px / width

    def fy(px: float) -> float:
        return px / height

    for col, tw in zip(cols, text_w, strict=True):
        for r, h in enumerate(col):
            y = top - r * pitch
            if isinstance(h, Line2D):
                if h.get_linestyle() not in ("None", "none", "", " "):
                    line = Line2D([fx(x), fx(x + hl)], [fy(y), fy(y)], transform=fig.transFigure)
                    line.update_from(h)
                    line.set_marker("None")
                    fig.add_artist(line)
                if h.get_marker() not in ("None", "none", "", " ", None):
                    mark = Line2D([fx(x + hl / 2)], [fy(y)], transform=fig.transFigure)
                    mark.update_from(h)
                    mark.set_linestyle("None")
                    fig.add_artist(mark)
            else:
                box = Rectangle((fx(x), fy(y - 0.35 * em)), fx(hl), fy(0.7 * em),
                                transform=fig.transFigure)
                box.update_from(h)
                fig.add_artist(box)
            fig.text(fx(x + hl + pad), fy(y), h.get_label(), fontsize=fontsize, ha="left",
                     va="center_baseline")
        x += hl + pad + tw + gap


def _level_bar(cax, levels: np.ndarray, colors) -> None:
    """The colour key of the Pc contour lines: one line per decade level on a log axis (what a
    matplotlib colorbar of the contour set draws, without its machinery: a colorbar takes its
    axes over and cannot be drawn again on a reused one)."""
    from matplotlib.ticker import FixedLocator, NullLocator

    cax.set_visible(True)
    cax.set_yscale("log")
    cax.set_xlim(0.0, 1.0)
    cax.set_ylim(levels[0], levels[-1])
    cax.hlines(levels, 0.0, 1.0, colors=colors, lw=1.5)
    cax.set_xticks([])
    cax.yaxis.set_major_locator(FixedLocator(levels))
    cax.yaxis.set_major_formatter(_log_formatter())
    cax.yaxis.set_minor_locator(NullLocator())
    cax.yaxis.tick_right()
    cax.yaxis.set_label_position("right")
    cax.set_ylabel("Pc contour level (Aida eqs. 4–6), log scale")


def _fill_bar(cax, levels: np.ndarray, colors, label: str) -> None:
    """The colour key of filled contours: one band per level interval."""
    from matplotlib.collections import PolyCollection
    from matplotlib.ticker import MaxNLocator

    cax.set_xlim(0.0, 1.0)
    cax.set_ylim(levels[0], levels[-1])
    bands = [[(0.0, lo), (1.0, lo), (1.0, hi), (0.0, hi)]
             for lo, hi in zip(levels[:-1], levels[1:], strict=True)]
    cax.add_collection(PolyCollection(bands, facecolors=colors[:len(bands)], linewidths=0),
                       autolim=False)
    cax.set_xticks([])
    cax.yaxis.set_major_locator(MaxNLocator(8))
    cax.yaxis.tick_right()
    cax.yaxis.set_label_position("right")
    cax.set_ylabel(label)


def primary_marker_size(hbr_pt: float) -> float:
    """Size [pt] of the '+' marking the primary for a hard-body circle of radius `hbr_pt` [pt]:
    its arms (half the size) stay inside the circle; never below 4 pt (the circle, drawn over it
    with a solid edge, then stays visible around its centre)."""
    return float(np.clip(1.6 * hbr_pt, 4.0, 12.0))


def view_box(points: np.ndarray, margin: float = 0.08, min_aspect: float = _PLANE_MIN_ASPECT):
    """((x0, x1), (y0, y1)) holding `points` with `margin` on each side, the narrower side widened
    to at least `min_aspect` of the other: the view follows its content (a tall covariance ellipse
    gets a tall, narrow plot, not a wide one that is mostly empty)."""
    p = np.asarray(points, dtype=float).reshape(-1, 2)
    p = p[np.all(np.isfinite(p), axis=1)]
    lo, hi = p.min(axis=0), p.max(axis=0)
    span = np.maximum(hi - lo, 1e-9) * (1 + 2 * margin)
    span = np.maximum(span, [span[1] * min_aspect, span[0] * min_aspect])
    mid = 0.5 * (lo + hi)
    half = 0.5 * span
    return (mid[0] - half[0], mid[0] + half[0]), (mid[1] - half[1], mid[1] + half[1])


def plane_axes_rect(box, fig_size_in, area=_PLANE_AREA) -> tuple[float, float, float, float]:
    """The plot box (figure fractions) of a view `box` [m] at equal scales, as large as fits in
    `area` and centred in it; the colorbar goes right beside it."""
    (x0, x1), (y0, y1) = box
    fw, fh = fig_size_in
    aw, ah = area[2] * fw, area[3] * fh
    scale = min(aw / (x1 - x0), ah / (y1 - y0))  # inch per metre
    w, h = (x1 - x0) * scale / fw, (y1 - y0) * scale / fh
    return (area[0] + (area[2] - w) / 2, area[1] + (area[3] - h) / 2, w, h)


def _plane_figure(box, dpi: int, reuse: bool = False):
    """(figure, plot axes, colorbar axes, points per metre) of an encounter-plane figure."""
    fig, (ax, cax) = _layout("plane", 8.0, dpi, lambda f: (f.add_axes(_PLANE_AREA),
                                                           f.add_axes(_PLANE_AREA)), reuse)
    rect = plane_axes_rect(box, fig.get_size_inches())
    ax.set_position(rect)
    cax.set_position((rect[0] + rect[2] + 0.025, rect[1] + 0.02 * rect[3], 0.018,
                      0.96 * rect[3]))
    points_per_m = rect[2] * fig.get_size_inches()[0] * 72.0 / (box[0][1] - box[0][0])
    return fig, ax, cax, points_per_m


def _ellipse_points(cov_xy: np.ndarray, n_sigma: float) -> np.ndarray:
    smaj, smin, ang = principal_axes(cov_xy)
    t = np.linspace(0, 2 * np.pi, 73)
    a = math.radians(ang)
    e = np.stack([n_sigma * smaj * np.cos(t), n_sigma * smin * np.sin(t)], axis=-1)
    rot = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
    return e @ rot.T


_PLANE_XLABEL = "x: toward primary's radial direction"
_PLANE_YLABEL = "y: completes the encounter plane"



def plot_bplane(d: BplaneInput, dpi: int = 100) -> bytes:
    return _png(bplane_figure(d, dpi, reuse=True))


def bplane_figure(d: BplaneInput, dpi: int = 100, reuse: bool = False):
    """bplane.png (Aida §2.4, Fig. 2)."""
    from matplotlib.lines import Line2D

    miss = np.asarray(d.miss_xy, dtype=float)
    paths = []
    if d.along_track_xy1 is not None and d.sigma_t1:
        paths.append(("primary", along_track_path(miss, d.along_track_xy1, d.sigma_t1),
                      d.sigma_t1, "#1f77b4"))
    if d.along_track_xy2 is not None and d.sigma_t2:
        paths.append(("secondary", along_track_path(miss, d.along_track_xy2, d.sigma_t2),
                      d.sigma_t2, "#9467bd"))
    pts = [np.zeros((1, 2)), miss[None], _ellipse_points(d.cov_xy, 3.2)]
    pts += [p for _, p, _, _ in paths]
    box = view_box(np.concatenate(pts))
    div, unit = _length_unit(max(abs(v) for v in (*box[0], *box[1])))
    fig, ax, cax, ppm = _plane_figure(box, dpi, reuse)
    handles = _draw_encounter_background(ax, miss, d.cov_xy, d.hbr, box, div, points_per_m=ppm,
                                         cax=cax, fig=fig)
    for who, p, sig, color in paths:  # the primary drawn on top, narrower: they often overlap
        lw = 2.2 if who == "primary" else 4.5
        ax.plot(p[:, 0] / div, p[:, 1] / div, color=color, lw=lw, solid_capstyle="round",
                alpha=1.0 if who == "primary" else 0.55, zorder=6 if who == "primary" else 5)
        handles.append(Line2D([], [], color=color, lw=lw, alpha=1.0 if who == "primary" else 0.55,
                              label=f"±3σ along-track path, {who} (σT {fmt.length(sig)})"))
    ax.plot([miss[0] / div], [miss[1] / div], "o", ms=9, mfc="#d62728", mec="black", zorder=7)
    handles.append(Line2D([], [], marker="o", ms=9, mfc="#d62728", mec="black", ls="none",
                          label=f"secondary: miss {fmt.length(float(np.hypot(*miss)))}, "
                                f"Pc {fmt.pc(d.pc)}"))
    _plane_axes(ax, box, div, unit)
    ax.set_title(d.label.title("Collision probability in the encounter plane (B-plane)"), y=1.0)
    _legend_below(fig, handles, ncol=3, fontsize=8.5)
    return fig


_OPTION_STYLES = ["-", "--", "-.", ":"]
_OPTION_COLORS = ["#1f77b4", "#ff7f0e", "#2ca02c", "#9467bd", "#8c564b", "#e377c2", "#17becf",
                  "#bcbd22"]


def _option_style(i: int) -> dict:
    return {"color": _OPTION_COLORS[i % len(_OPTION_COLORS)],
            "ls": _OPTION_STYLES[i % len(_OPTION_STYLES)]}


def _dv_label(dv: float) -> str:
    return f"Δv {fmt.speed(dv, sign=True)}"


def plot_maneuver_bplane(d: ManeuverInput, dpi: int = 100) -> bytes:
    return _png(maneuver_bplane_figure(d, dpi, reuse=True))


def maneuver_bplane_figure(d: ManeuverInput, dpi: int = 100, reuse: bool = False):
    """maneuver_bplane.png: post-maneuver relative positions in the original plane (Aida Figs. 3, 5)."""
    from matplotlib.lines import Line2D

    xy = np.asarray(d.xy, dtype=float)
    err = np.asarray(d.bplane_error, dtype=bool)
    t = np.asarray(d.epoch_offsets_s, dtype=float)
    box = view_box(np.concatenate([xy.reshape(-1, 2), np.zeros((1, 2)),
                               _ellipse_points(d.cov_xy, 3.2)]))
    div, unit = _length_unit(max(abs(v) for v in (*box[0], *box[1])))
    fig, ax, cax, ppm = _plane_figure(box, dpi, reuse)
    handles = _draw_encounter_background(ax, d.miss_xy, d.cov_xy, d.hbr, box, div,
                                         points_per_m=ppm, cax=cax, fig=fig)
    hour_idx = _hour_marks(t)
    for j, dv in enumerate(np.asarray(d.dv_mps, dtype=float)):
        st = _option_style(j)
        p = xy[:, j] / div
        ax.plot(p[:, 0], p[:, 1], lw=1.8, zorder=5, **st)
        ax.plot(p[hour_idx, 0], p[hour_idx, 1], "o", ms=3.5, color=st["color"], zorder=5)
        ax.plot(p[-1:, 0], p[-1:, 1], "s", ms=6, mfc="white", mec=st["color"], mew=1.5, zorder=6)
        _halo(ax, p[:, 0], p[:, 1], err[:, j])
        handles.append(Line2D([], [], lw=1.8, **st, label=_dv_label(dv)))
    ax.plot([d.miss_xy[0] / div], [d.miss_xy[1] / div], "o", ms=9, mfc="#d62728", mec="black",
            zorder=7)
    handles.append(Line2D([], [], marker="o", ms=9, mfc="#d62728", mec="black", ls="none",
                          label="no burn (maneuver at TCA)"))
    handles.append(Line2D([], [], marker="o", ms=3.5, color="#555555", ls="none",
                          label="dots: every full hour before TCA"))
    if t.size:
        handles.append(Line2D([], [], marker="s", ms=6, mfc="white", mec="#555555", mew=1.5,
                              ls="none", label=f"square: burn at {fmt.epoch(float(t[-1]))}"))
    if err.any():
        handles.append(Line2D([], [], **_HALO,
                              label=f"B-plane error > {d.bplane_tolerance_m:g} m (Aida §3.4)"))
    _plane_axes(ax, box, div, unit)
    span = f"burn {fmt.epoch(float(t.min()))} to {fmt.epoch(float(t.max()))}" if t.size else ""
    ax.set_title(d.label.title(f"Maneuver effect in the original encounter plane "
                               f"({d.direction} Δv, {span})"), y=1.0)
    _legend_below(fig, handles, ncol=4, fontsize=8.5)
    return fig


_HALO = {"color": "#d62728", "lw": 7.0, "alpha": 0.28, "solid_capstyle": "round"}


def _halo(ax, x, y, mask) -> None:
    """A wide translucent red band behind the points where `mask` is set (B-plane error check)."""
    mask = np.asarray(mask, dtype=bool)
    if mask.any():
        ax.plot(np.where(mask, x, np.nan), np.where(mask, y, np.nan), zorder=4, **_HALO)


def _hour_marks(t: np.ndarray) -> np.ndarray:
    """Indices of the epochs closest to each full hour before TCA (excluding 0)."""
    if t.size == 0 or t.max() < 3600:
        return np.array([], dtype=int)
    hours = np.arange(1, int(t.max() // 3600) + 1) * 3600.0
    idx = np.abs(t[None, :] - hours[:, None]).argmin(axis=1)
    return np.unique(idx)


def plot_maneuver_epoch(d: ManeuverInput, dpi: int = 100) -> bytes:
    return _png(maneuver_epoch_figure(d, dpi, reuse=True))


def maneuver_epoch_figure(d: ManeuverInput, dpi: int = 100, reuse: bool = False):
    """maneuver_epoch.png: Pc and R/T/N separations vs maneuver epoch per option (Aida Fig. 4)."""
    from matplotlib.lines import Line2D

    t_h = np.asarray(d.epoch_offsets_s, dtype=float) / 3600.0
    pc = np.clip(np.nan_to_num(np.asarray(d.pc, dtype=float), nan=PC_FLOOR), PC_FLOOR, 1.0)
    sep = np.asarray(d.sep_rtn, dtype=float)
    err = np.asarray(d.bplane_error, dtype=bool)
    sep_all = np.abs(sep)
    div, unit = _length_unit(float(np.nanmax(sep_all)) if sep_all.size else 0.0)
    def make(f):
        axes = f.subplots(4, 1, sharex=True, height_ratios=[1.6, 1, 1, 1])
        f.subplots_adjust(left=0.11, right=0.97, top=0.92, bottom=0.125, hspace=0.1)
        return list(axes)

    fig, axes = _layout("epoch", 9.5, dpi, make, reuse)
    handles = []
    for j, dv in enumerate(np.asarray(d.dv_mps, dtype=float)):
        st = _option_style(j)
        axes[0].semilogy(t_h, pc[:, j], lw=1.6, **st)
        _halo(axes[0], t_h, pc[:, j], err[:, j])
        for k in range(3):
            axes[k + 1].plot(t_h, sep[:, j, k] / div, lw=1.4, **st)
        handles.append(Line2D([], [], lw=1.6, **st, label=_dv_label(dv)))
    if d.target_pc:
        axes[0].axhline(d.target_pc, color="black", lw=1.2, ls=(0, (6, 3)))
        handles.append(Line2D([], [], color="black", lw=1.2, ls=(0, (6, 3)),
                              label=f"target Pc {fmt.pc(d.target_pc)}"))
    if err.any():
        handles.append(Line2D([], [], **_HALO,
                              label=f"B-plane error > {d.bplane_tolerance_m:g} m (Aida §3.4)"))
    handles += _mark_table_epochs(axes, d, t_h, pc)
    positive = pc > PC_FLOOR
    lo = max(float(pc[positive].min()) if positive.any() else 1e-12, 1e-20)
    hi = max(float(pc.max()), d.target_pc or 0.0, lo)
    axes[0].set_ylim(min(lo, d.target_pc or lo) / 3, min(1.0, hi * 3))
    if not positive.any():
        axes[0].text(0.5, 0.5, f"Pc below {PC_FLOOR:.0e} (reported as 0) at every epoch and option",
                     transform=axes[0].transAxes, ha="center", va="center", fontsize=11,
                     color="#444444")
    # the sweep is a 2-D Pc at every point, whatever method the event's options use (the
    # table says which: rmm.maneuver.recheck)
    axes[0].set_ylabel("2-D Pc of the sweep (log)")
    _plain_log_axis(axes[0].yaxis)
    names = ("radial R", "along-track T", "cross-track N")
    for k in range(3):
        axes[k + 1].set_ylabel(f"{names[k]}\nseparation [{unit}]")
        axes[k + 1].axhline(0, color="#999999", lw=0.7)
    for ax in axes:
        ax.grid(True, color="#dddddd", lw=0.6)
    if t_h.size:
        axes[-1].set_xlim(float(t_h.max()), float(t_h.min()))  # time runs left to right, TCA right
    axes[-1].set_xlabel("maneuver epoch [hours before TCA]")
    axes[0].set_title(d.label.title(f"Pc and R/T/N separation vs maneuver epoch ({d.direction} Δv)"),
                      y=1.0)
    _legend_below(fig, handles, ncol=3, fontsize=9)
    return fig


def _mark_table_epochs(axes, d: ManeuverInput, t_h: np.ndarray, pc: np.ndarray) -> list:
    """Each option's burn epoch from the options table as a dot on its Pc curve; the recommended
    option as a star there and a vertical line through all panels. Returns legend handles."""
    from matplotlib.lines import Line2D

    if d.table_epoch_s is None or t_h.size == 0:
        return []
    handles = []
    rows = []
    for j, e in enumerate(np.asarray(d.table_epoch_s, dtype=float)):
        i = int(np.argmin(np.abs(t_h - e / 3600.0)))
        rows.append(i)
        if j != d.recommended:
            axes[0].plot([t_h[i]], [pc[i, j]], "o", ms=6, mfc="white",
                         mec=_option_style(j)["color"], mew=1.6, zorder=6)
    handles.append(Line2D([], [], marker="o", ms=6, mfc="white", mec="#555555", mew=1.6,
                          ls="none", label="burn epoch of each option in the table"))
    j = d.recommended
    if j is not None:
        i = rows[j]
        for ax in axes:
            ax.axvline(t_h[i], color="#d62728", lw=1.0, ls=":", zorder=1)
        axes[0].plot([t_h[i]], [pc[i, j]], "*", ms=17, mfc="#ffd700", mec="black", mew=1.0,
                     zorder=7, gid="recommended")
        handles.append(Line2D([], [], marker="*", ms=14, mfc="#ffd700", mec="black", ls="none",
                              label=f"recommended: Δv {fmt.speed(float(d.dv_mps[j]), sign=True)} "
                                    f"at {fmt.epoch(float(d.epoch_offsets_s[i]))}, "
                                    f"Pc {fmt.pc(float(d.pc[i, j]))}"))
    return handles


def plot_tradespace(d: TradeSpaceInput, dpi: int = 100) -> bytes:
    return _png(tradespace_figure(d, dpi, reuse=True))


def tradespace_figure(d: TradeSpaceInput, dpi: int = 100, reuse: bool = False):
    """tradespace.png: miss distance (and Pc) over Δv × phasing time (McKinley Fig. 2)."""
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    dv_cm = np.asarray(d.dv_mps, dtype=float) * 100.0
    ph_h = np.asarray(d.phasing_s, dtype=float) / 3600.0
    miss = np.asarray(d.miss_distance_m, dtype=float)
    div, unit = _length_unit(float(np.nanmax(miss)))
    X, Y = np.meshgrid(dv_cm, ph_h)
    # a twin axis (ground track) cannot be wiped off a reused figure: a new figure then
    gt = d.ground_track_error_m is not None
    fig, (ax, cax) = _layout("trade", 7.5, dpi, lambda f: (
        f.add_axes((0.08, 0.16, 0.70, 0.73)), f.add_axes((0.905, 0.16, 0.018, 0.73))),
        reuse and not gt)
    # the miss distance is smooth in Δv: its bands on ~41 Δv columns look the same, at a
    # fraction of the contouring cost (the Pc lines and the worse region use every column)
    step = max(1, (dv_cm.size - 1) // 40)
    step = step if (dv_cm.size - 1) % step == 0 else 1  # the thinned grid ends on the last Δv
    Xm, Ym, mm = X[:, ::step], Y[:, ::step], miss[:, ::step] / div
    cf = ax.contourf(Xm, Ym, mm, levels=14, cmap="Blues")
    cl = ax.contour(Xm, Ym, mm, levels=cf.levels[1::2], colors="#08306b", linewidths=0.6)
    ax.clabel(cl, fmt="%.0f" if unit == "m" else "%.3g", fontsize=8, inline=True)
    _fill_bar(cax, np.asarray(cf.levels), cf.get_facecolor(),
              f"post-maneuver miss distance [{unit}]")
    handles = []
    # just below the no-burn value: the level itself is touched along Δv = 0 and phasing = 0
    worse_level = d.no_burn_miss_m * (1 - 1e-3)
    if np.nanmin(miss) < worse_level:
        ax.contour(X, Y, miss, levels=[worse_level], colors="black", linewidths=2.2,
                   linestyles="--")
        worse = np.where(miss < worse_level, 1.0, 0.0)
        if worse.any():
            import matplotlib

            with matplotlib.rc_context({"hatch.color": "#666666", "hatch.linewidth": 0.6}):
                ax.contourf(X, Y, worse, levels=[0.5, 1.5], colors="none", hatches=["//"])
                handles.append(Patch(facecolor="none", hatch="//", edgecolor="#666666", lw=0.6,
                                     label="burn reduces the miss distance"))
    handles.append(Line2D([], [], color="black", lw=2.2, ls="--",
                          label=f"miss = no-burn value ({fmt.length(d.no_burn_miss_m)})"))
    if d.pc is not None:
        logpc = log10_pc(d.pc)
        levels = np.log10([lv for lv in sorted(d.pc_levels)
                           if np.nanmin(logpc) < math.log10(lv) < np.nanmax(logpc)])
        styles = ["-", (0, (4, 2)), ":", "-."]
        ls = [styles[k % len(styles)] for k in range(levels.size)][::-1]  # highest solid
        if levels.size:
            # one contour call over log10 Pc: the levels of one field cannot cross, and log10 Pc
            # is near-quadratic in position, so its linear interpolation has no staircase
            cs = ax.contour(X, Y, logpc, levels=levels, colors="#b2182b", linewidths=1.5,
                            linestyles=ls)
            cs.set_gid("pc_contours")
        for lv, style in zip(levels[::-1], ls[::-1], strict=True):
            handles.append(Line2D([], [], color="#b2182b", lw=1.5, ls=style,
                                  label=f"Pc = {fmt.pc(10.0 ** lv)}"))
    ax.set_xlabel("Δv [cm/s] (+ along velocity)")
    ax.set_ylabel("phasing time: burn epoch before TCA [h]")
    if gt:
        ax2 = ax.twinx()
        ge = np.asarray(d.ground_track_error_m, dtype=float)
        gdiv, gunit = _length_unit(float(np.nanmax(np.abs(ge))))
        ax2.plot(dv_cm, ge / gdiv, color="#d62728", lw=2.0, ls=(0, (5, 2)))
        ax2.set_ylabel(f"max ground-track error [{gunit}] (McKinley eqs. 13–14)", color="#d62728")
        ax2.tick_params(axis="y", colors="#d62728")
        handles.append(Line2D([], [], color="#d62728", lw=2.0, ls=(0, (5, 2)),
                              label="max ground-track error (right axis)"))
    ax.set_title(d.label.title(f"Maneuver trade space: miss distance over Δv × phasing time "
                               f"({d.source}, in-track burn)"), y=1.0)
    _legend_below(fig, handles, ncol=3, fontsize=9)
    return fig


def _plane_axes(ax, box, div: float, unit: str) -> None:
    """Limits (box in m, shown in `unit` = m / div), equal aspect, labels and grid of an
    encounter-plane figure (bplane.png, maneuver_bplane.png)."""
    ax.set_xlim(box[0][0] / div, box[0][1] / div)
    ax.set_ylim(box[1][0] / div, box[1][1] / div)
    ax.set_aspect("equal", adjustable="box")
    ax.set_xlabel(f"{_PLANE_XLABEL} [{unit}]")
    ax.set_ylabel(f"{_PLANE_YLABEL} [{unit}]")
    ax.grid(True, color="#dddddd", lw=0.6, zorder=-1)


def history_time_limits(t: list) -> tuple:
    """x limits of history.png: the CDMs' creation times with 5 % margins, at least an hour wide
    (CDMs created at the same time would otherwise get matplotlib's ±2 years)."""
    lo, hi = min(t), max(t)
    pad = max((hi - lo) * 0.05, (timedelta(hours=1) - (hi - lo)) / 2)
    return lo - pad, hi + pad


def plot_history(d: HistoryInput, dpi: int = 100) -> bytes:
    return _png(history_figure(d, dpi, reuse=True))


def history_figure(d: HistoryInput, dpi: int = 100, reuse: bool = False):
    """history.png: Pc, miss distance, covariance size vs CDM creation time."""
    from matplotlib.dates import AutoDateLocator, ConciseDateFormatter

    order = np.argsort(np.array([c.timestamp() for c in d.creation]))
    t = [d.creation[i] for i in order]
    pc = np.clip(np.nan_to_num(np.asarray(d.pc, dtype=float)[order], nan=PC_FLOOR), PC_FLOOR, 1)
    miss = np.asarray(d.miss_distance_m, dtype=float)[order]
    sig = np.asarray(d.sigma_m, dtype=float)[order]
    def make(f):
        axes = f.subplots(3, 1, sharex=True)
        f.subplots_adjust(left=0.11, right=0.97, top=0.91, bottom=0.09, hspace=0.08)
        return list(axes)

    fig, axes = _layout("history", 8.0, dpi, make, reuse)
    axes[0].semilogy(t, pc, "o-", color="#1f77b4", label="Pc (recommended method)")
    axes[0].axhline(d.alert_pc, color="#d62728", ls="--", lw=1.2,
                    label=f"alert threshold {fmt.pc(d.alert_pc)}")
    axes[0].set_ylabel("Pc (log)")
    _plain_log_axis(axes[0].yaxis)
    axes[0].legend(loc="best", fontsize=9)
    mdiv, munit = _length_unit(float(np.nanmax(miss)))
    axes[1].plot(t, miss / mdiv, "o-", color="#2ca02c")
    axes[1].set_ylabel(f"miss distance [{munit}]")
    sdiv, sunit = _length_unit(float(np.nanmax(sig)))
    axes[2].plot(t, sig / sdiv, "o-", color="#9467bd")
    axes[2].set_ylabel(f"covariance size\n√(σmaj·σmin) [{sunit}]")
    loc = AutoDateLocator()
    axes[2].xaxis.set_major_locator(loc)
    axes[2].xaxis.set_major_formatter(ConciseDateFormatter(loc))
    axes[2].set_xlabel("CDM creation time [UTC]")
    axes[2].set_xlim(*history_time_limits(t))
    for ax in axes:
        ax.grid(True, color="#dddddd", lw=0.6)
    axes[0].set_title(d.label.title(f"Prediction history over {len(t)} CDMs"), y=1.0)
    return fig
