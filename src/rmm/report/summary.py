"""The email-ready summary: text, HTML, a MIME message (.eml) and the machine-readable result.json.

Input is the summary dict (what `rmm.report.adapt` builds from an assessment and a maneuver sweep):

  risk, file, message_id, conjunction_id, creation_date, originator,
  object1 / object2 {designator, name}, tca (ISO 8601 UTC), tca_shift_s,
  miss_distance_m, miss_rtn_m [R, T, N] | None, relative_speed_mps,
  hbr_m, hbr_source, pc {foster, chan, max}, pc_reported, covariance_repaired, flags [str],
  alert_pc, maneuver | None: {direction, target_pc, options [{epoch_offset_s, dv_mps, pc,
  miss_distance_m, delta_sma_m, ground_track_error_m?}], flags [str]}

result.json holds the same dict plus `pc_headline`, `pc_relative_difference`, `subject` and `files`
(and, from `write_report`, the full `assessment` JSON and the `history` points), so the summary and
result.json state the same numbers.
"""

from __future__ import annotations

import base64
import html
import json
import random
from datetime import UTC, datetime
from email.message import EmailMessage
from email.utils import format_datetime, make_msgid
from typing import Any

from rmm import fmt

NA = fmt.NA
HEADLINE_METHOD = "foster"
METHOD_NAMES = {
    "foster": "Foster, exact 2-D integral (Aida eq. 1)",
    "chan": "Chan series (Chan eqs. 1-3)",
    "max": "maximum Pc (Alfano covariance scaling, Aida eqs. 2-3, or Frisbee)",
    "nc3d": "curvilinear 3-D Nc (Hall 2021, as CARA's Pc3D_Hall)",
    "montecarlo": "two-body Monte Carlo (equinoctial sampling, as CARA's SDMC)",
}


def object_name(obj: dict[str, Any] | None) -> str:
    obj = obj or {}
    name, des = obj.get("name"), obj.get("designator")
    if name and des and str(des) not in str(name):
        return f"{name} ({des})"
    return str(name or des or "unknown object")


def headline_method(s: dict[str, Any]) -> str:
    return str(s.get("pc_headline_method") or HEADLINE_METHOD)


def headline_pc(s: dict[str, Any]) -> float | None:
    """The Pc the risk level uses: `pc_headline` when given, else the foster Pc."""
    if "pc_headline" in s:
        return s["pc_headline"]
    return (s.get("pc") or {}).get(HEADLINE_METHOD)


def relative_difference(s: dict[str, Any]) -> float | None:
    """(foster - reported) / reported, None when either is missing or the reported one is 0."""
    if s.get("pc_relative_difference") is not None:
        return s["pc_relative_difference"]
    ours, rep = (s.get("pc") or {}).get("foster"), s.get("pc_reported")
    if ours is None or not rep:
        return None
    return (ours - rep) / rep


def _tca(s: dict[str, Any]) -> str:
    return fmt.utc(s.get("tca"))


def subject(s: dict[str, Any]) -> str:
    """Severity, objects, TCA and Pc on one line."""
    return (f"[rmm {s.get('risk', '?')}] {object_name(s.get('object1'))} vs "
            f"{object_name(s.get('object2'))} - TCA {_tca(s)} - Pc {fmt.pc(headline_pc(s))}")


def result_json(s: dict[str, Any], files: list[str]) -> str:
    out = dict(s)
    out["pc_headline_method"] = headline_method(s)
    out["pc_headline"] = headline_pc(s)
    out["pc_relative_difference"] = relative_difference(s)
    out["subject"] = subject(s)
    out["files"] = sorted(files)
    return json.dumps(out, indent=2, sort_keys=True, default=str, allow_nan=False) + "\n"


# --------------------------------------------------------------------------- rows shared by both bodies

def _sections(s: dict[str, Any]) -> list[tuple[str, list[tuple[str, str]]]]:
    rtn = s.get("miss_rtn_m")
    miss = fmt.length(s.get("miss_distance_m"))
    if rtn:
        r, t, n = (fmt.number(x, sign=True) for x in rtn)
        miss += f"  (R {r}, T {t}, N {n} m)"
    event = [("message id", str(s.get("message_id") or "n/a")),
             ("conjunction id", str(s.get("conjunction_id") or "n/a")),
             ("CDM file", str(s.get("file") or "n/a")),
             ("CDM created", str(s.get("creation_date") or "n/a")),
             ("originator", str(s.get("originator") or "n/a")),
             ("object 1 (primary)", object_name(s.get("object1"))),
             ("object 2 (secondary)", object_name(s.get("object2")))]
    geometry = [("TCA", _tca(s)),
                ("TCA refinement", fmt.seconds(s.get("tca_shift_s"), sign=True)),
                ("miss distance", miss),
                ("relative speed", fmt.speed(s.get("relative_speed_mps")))]
    pcs = s.get("pc") or {}
    prob = [(f"Pc {m}: {METHOD_NAMES.get(m, m)}", fmt.pc(v)) for m, v in pcs.items()]
    rd = relative_difference(s)
    rep = fmt.pc(s.get("pc_reported"))
    if rd is not None:
        rep += f"  (foster differs by {fmt.percent(rd)})"
    prob.append(("Pc reported in the CDM", rep))
    if s.get("pc_headline_reason"):
        prob.append(("recommended", f"{headline_method(s)}: {s['pc_headline_reason']}"))
    hbr = s.get("hbr_m")
    prob.append(("hard-body radius", f"{NA if hbr is None else f'{hbr:g} m'} "
                                     f"(source: {s.get('hbr_source')})"))
    flags = list(s.get("flags") or [])
    validity = [("covariance repaired", "yes" if s.get("covariance_repaired") else "no"),
                ("validity flags", "; ".join(flags) if flags else "none")]
    return [("Event", event), ("Geometry", geometry), ("Collision probability", prob),
            ("Validity", validity)]


_OPTION_COLS = ("burn epoch", "dv", "Pc", "Pc from", "miss distance", "delta SMA",
                "meets target")
# where an option's Pc comes from (rmm.maneuver.recheck): the sweep's 2-D Pc unless the event's
# recommended method replaced it
PC_FROM = {"foster": "2-D", "nc3d": "3-D Nc", "montecarlo": "Monte Carlo"}


def _target(man: dict[str, Any]) -> str:
    if man.get("target_miss_m") is not None:
        return f"target miss distance {fmt.length(man['target_miss_m'])}"
    return f"target Pc {fmt.pc(man.get('target_pc'))}"


def _option_table(s: dict[str, Any]) -> tuple[tuple[str, ...], list[tuple[str, ...]]]:
    """(column names, rows) of the options table; a ground-track column when it was computed."""
    opts = (s.get("maneuver") or {}).get("options") or []
    best = (s.get("maneuver") or {}).get("recommended")
    gt = any(o.get("ground_track_error_m") is not None for o in opts)
    cols = _OPTION_COLS + (("max ground-track error",) if gt else ()) + ("",)
    rows = []
    for k, o in enumerate(opts):
        method = o.get("pc_method", "foster")
        row = (fmt.epoch(o["epoch_offset_s"]), fmt.speed(o["dv_mps"], sign=True),
               fmt.pc(o.get("pc")), PC_FROM.get(method, method),
               fmt.length(o.get("miss_distance_m")),
               fmt.length(o.get("delta_sma_m"), sign=True),
               {True: "yes", False: "no"}.get(o.get("meets_target"), "n/a"))
        if gt:
            row += (fmt.length(o.get("ground_track_error_m")),)
        rows.append(row + ("<- recommended" if k == best else "",))
    return cols, rows


def no_maneuver_needed(man: dict[str, Any]) -> str | None:
    """The sentence that replaces the options table when the event needs no maneuver (the Pc
    without a burn already meets the target, or the miss distance does), else None."""
    if man.get("needed", True):
        return None
    if man.get("target_miss_m") is not None:
        return (f"no maneuver needed: the miss distance without a maneuver, "
                f"{fmt.length(man.get('miss_no_burn_m'))}, already meets the {_target(man)}")
    return (f"no maneuver needed: Pc without a maneuver {fmt.pc(man.get('pc_no_burn'))} is already "
            f"at or below the {_target(man)}")


def _headline(s: dict[str, Any]) -> str:
    return (f"{s.get('risk', '?')} conjunction: {object_name(s.get('object1'))} vs "
            f"{object_name(s.get('object2'))}, TCA {_tca(s)}, Pc {fmt.pc(headline_pc(s))} "
            f"({headline_method(s)}); alert threshold {fmt.pc(s.get('alert_pc'))}")


def summary_text(s: dict[str, Any], figures: list[str]) -> str:
    lines = [_headline(s), ""]
    for title, rows in _sections(s):
        lines.append(title)
        width = max(len(k) for k, _ in rows)
        lines += [f"  {k.ljust(width)}  {v}" for k, v in rows]
        lines.append("")
    man = s.get("maneuver")
    if man and no_maneuver_needed(man):
        lines += ["Maneuver", f"  {no_maneuver_needed(man)}"]
        lines += [f"  note: {f}" for f in man.get("flags") or []]
        lines.append("")
    elif man:
        lines.append(f"Recommended maneuver options ({man.get('direction', 'intrack')} burn, "
                     f"{_target(man)})")
        if man.get("rule"):
            lines.append(f"  ({man['rule']})")
        cols, rows = _option_table(s)
        if rows:
            widths = [max(len(c), *(len(r[i]) for r in rows)) for i, c in enumerate(cols)]
            lines.append(("  " + "  ".join(c.ljust(w) for c, w in zip(cols, widths, strict=True)))
                         .rstrip())
            lines += [("  " + "  ".join(v.ljust(w) for v, w in zip(r, widths, strict=True))).rstrip()
                      for r in rows]
        else:
            lines.append("  no option on the sweep grid reaches the target")
        for f in man.get("flags") or []:
            lines.append(f"  note: {f}")
        lines.append("")
    else:
        lines += ["Maneuver options: not computed for this report", ""]
    if figures:
        lines.append("Figures: " + ", ".join(figures))
    return "\n".join(lines).rstrip() + "\n"


def summary_html(s: dict[str, Any], figures: list[str], *, cids: dict[str, str] | None = None) -> str:
    """HTML body. With `cids` (file name -> content id) images are embedded for the .eml."""
    e = html.escape
    parts = ["<!DOCTYPE html>", '<html><head><meta charset="utf-8">',
             f"<title>{e(subject(s))}</title>",
             "<style>body{font-family:sans-serif;max-width:60em}"
             "table{border-collapse:collapse;margin-bottom:1em}"
             "td,th{border:1px solid #ccc;padding:2px 8px;text-align:left}"
             "th{background:#eee}</style></head><body>",
             f"<h2>{e(_headline(s))}</h2>"]
    for title, rows in _sections(s):
        parts.append(f"<h3>{e(title)}</h3><table>")
        parts += [f"<tr><th>{e(k)}</th><td>{e(v)}</td></tr>" for k, v in rows]
        parts.append("</table>")
    man = s.get("maneuver")
    if man and no_maneuver_needed(man):
        parts.append(f"<h3>Maneuver</h3><p>{e(no_maneuver_needed(man))}</p>")
        parts += [f"<p>Note: {e(f)}</p>" for f in man.get("flags") or []]
    elif man:
        parts.append(f"<h3>Recommended maneuver options ({e(str(man.get('direction')))} burn, "
                     f"{e(_target(man))})</h3>")
        if man.get("rule"):
            parts.append(f"<p>{e(man['rule'])}</p>")
        cols, rows = _option_table(s)
        if rows:
            parts.append("<table><tr>" + "".join(f"<th>{e(c)}</th>" for c in cols)
                         + "</tr>")
            parts += ["<tr>" + "".join(f"<td>{e(v)}</td>" for v in r) + "</tr>" for r in rows]
            parts.append("</table>")
        else:
            parts.append("<p>No option on the sweep grid reaches the target.</p>")
        parts += [f"<p>Note: {e(f)}</p>" for f in man.get("flags") or []]
    for f in figures:
        src = f"cid:{cids[f][1:-1]}" if cids else f
        parts.append(f'<h3>{e(f)}</h3><p><img src="{e(src)}" alt="{e(f)}" '
                     'style="max-width:100%"></p>')
    parts.append("</body></html>")
    return "\n".join(parts) + "\n"


def summary_eml(s: dict[str, Any], figures: dict[str, bytes], *, sender: str | None = None,
                recipients: list[str] | None = None, result: str | None = None) -> bytes:
    """multipart/mixed[ alternative[ text, related[ html, PNGs ] ], result.json ]."""
    names = sorted(figures)
    msg = EmailMessage()
    msg["Subject"] = subject(s)
    msg["From"] = sender or "rmm <rmm@localhost>"
    if recipients:
        msg["To"] = ", ".join(recipients)
    msg["Date"] = format_datetime(datetime.now(UTC))
    msg["Message-ID"] = make_msgid(domain="rmm.localhost")
    msg.set_content(summary_text(s, names))
    cids = {n: make_msgid(idstring=n.split(".")[0], domain="rmm.localhost") for n in names}
    msg.add_alternative(summary_html(s, names, cids=cids), subtype="html")
    html_part = msg.get_payload()[1]
    for n in names:
        _add_png(html_part, figures[n], n, cids[n])
    if result is not None:
        msg.add_attachment(result.encode("utf-8"), maintype="application", subtype="json",
                           filename="result.json")
    _set_boundaries(msg)
    return msg.as_bytes()


def _add_png(html_part: EmailMessage, data: bytes, name: str, cid: str) -> None:
    """The PNG `data` as an inline part related to `html_part`: what `add_related(data, "image",
    "png", ...)` writes (base64 in lines of 76 characters), encoded in one call: the email
    package encodes 57 bytes per Python call, 15 ms for a report's four figures."""
    html_part.add_related(b"", maintype="image", subtype="png", cid=cid, filename=name,
                          disposition="inline")
    html_part.get_payload()[-1].set_payload(base64.encodebytes(data).decode("ascii"))


def _set_boundaries(msg: EmailMessage) -> None:
    """Every multipart's boundary, chosen the way email.generator chooses it (15 '=', 19 random
    digits, '=='), one that occurs in no part's headers or body. Left to the generator, the
    search is a regular expression over the whole encoded message at each nesting level
    (17 ms for a report with four figures)."""
    texts = [str(p.get_payload()) + "".join(f"{k}: {v}" for k, v in p.items())
             for p in msg.walk() if not p.is_multipart()]
    for part in msg.walk():
        if part.is_multipart():
            boundary = None
            while boundary is None or any(boundary in t for t in texts):
                boundary = "=" * 15 + f"{random.randrange(2**63 - 1):019d}" + "=="
            part.set_boundary(boundary)
