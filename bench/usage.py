"""CPU time per event of CARA's 2-D usage-violation indicators (rmm.risk.usage, UsageViolationPc2D)
with the curvilinear 3-D Nc (rmm.risk.nc3d.nc3d, default settings) as the baseline in the same run,
and the six indicator values of every event.

Events: the fixture CDMs (fixtures/cdm/*.kvn) and NASA CARA's 34 sample CDMs (tests/data/cara,
read leniently), as CARA builds its inputs: the CDM states at the CDM's TCA as inertial, the RTN
covariances rotated with diag(R, R) of the CDM's own states. All events are kept, also those with
a zero velocity covariance (CARA's PcMultiStep would not call UsageViolationPc2D on them: flag
'zv'). HBR: the CDM's "COMMENT HBR", else 10 m (fixtures) / 20 m (CARA samples). CARA's Pc2D and
Pc3D (CARA note §7.1-7.2) are shown where known. CPU time of this process, best of --repeat runs.

    python bench/usage.py [--repeat N] [--only SUBSTRING] [--no-nc3d]

Target (issue 13): a few ms to tens of ms per event.
"""

from __future__ import annotations

import argparse
import json
import math
import statistics
import sys
import warnings
from pathlib import Path

import numpy as np

from rmm.errors import RmmError
from rmm.risk.nc3d import nc3d
from rmm.risk.usage import usage_violations, usage_violations_many

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))  # tests/support: the one way bench reaches test helpers
from support.cdm_mix import CARA, best_cpu, cdm_mix  # noqa: E402


def cara_reference():
    """{CDM stem: (CARA Pc2D, CARA Pc3D)} where CARA's tests or csv give them."""
    cases = json.loads((CARA / "cara-alfano2009.json").read_text())["cases"]
    out = {f"AlfanoTestCase{c['case']:02d}": (c["expected"].get("pc2d_circle"), c["expected"]["pc3d_hall"])
           for c in cases if c["case"] <= 11}
    out["OmitronTestCase_Test08_3DNc"] = (2.2660816e-20, 1.9271201e-05)
    out["OmitronTestCase_Test07_NonPDCovariance"] = (0.0, 0.0)
    return out


def events():
    """[(name, (r1, v1, c1, r2, v2, c2), hbr)] of the mix (module doc), every event kept."""
    return [(path.stem, st, hbr) for path, st, hbr in cdm_mix()]


def fmt(x, spec=".3g"):
    return "-" if x is None or (isinstance(x, float) and math.isnan(x)) else format(x, spec)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--only", default="")
    ap.add_argument("--no-nc3d", action="store_true")
    args = ap.parse_args()
    mix = [e for e in events() if args.only in e[0]]
    ref = cara_reference()
    usage_violations(*mix[0][1], mix[0][2])                 # warm-up
    print(f"{'event':36s} {'HBR':>5s} {'NPD':>3s} {'Extended':>9s} {'Offset':>9s} {'Inaccur.':>9s} "
          f"{'L':>9s} {'conv':>4s} {'ref':>3s} {'POP':>3s} {'zv':>2s} {'ms':>6s} | "
          f"{'CARA 2D':>9s} {'CARA 3D':>9s} | {'nc3d ms':>7s}  fired")
    t_uv, t_nc = [], []
    for name, st, hbr in mix:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            u, dt = best_cpu(lambda st=st, hbr=hbr: usage_violations(*st, hbr), args.repeat)
            if not args.no_nc3d:
                _, dt_nc = best_cpu(lambda st=st, hbr=hbr: nc3d(*st, hbr), 1)
                t_nc.append(dt_nc)
        t_uv.append(dt)
        pc2, pc3 = ref.get(name, (None, None))
        nc_ms = f"{1e3 * t_nc[-1]:7.1f}" if t_nc else "      -"
        if isinstance(u, RmmError):
            print(f"{name[:36]:36s} {hbr:5.1f} error: {u}")
            continue
        npd = "".join("1" if f else "0" for f in (u.npd_primary, u.npd_secondary, u.npd_combined))
        print(f"{name[:36]:36s} {hbr:5.1f} {npd:>3s} {fmt(u.extended):>9s} {fmt(u.offset):>9s} "
              f"{fmt(u.inaccurate):>9s} {fmt(u.log_pc_correction):>9s} "
              f"{'yes' if u.converged else 'NO':>4s} {u.refinements:3d} {u.pop_evaluations:3d} "
              f"{'zv' if u.zero_velocity_covariance else '':>2s} {1e3 * dt:6.1f} | {fmt(pc2):>9s} "
              f"{fmt(pc3):>9s} | {nc_ms}  {','.join(u.fired) or '-'}"
              + (f"  ({u.reason})" if u.reason else ""))
    def columns(evs):
        return [np.array([e[1][k] for e in evs]) for k in range(6)] + [np.array([e[2] for e in evs])]

    cols = columns(mix)
    _, t_many = best_cpu(lambda: usage_violations_many(*cols), args.repeat)
    fast = [e for e in mix if e[0].startswith("leo_") and "zero" not in e[0]] * 10
    if fast:
        fcols = columns(fast)
        _, t_fast = best_cpu(lambda: usage_violations_many(*fcols), args.repeat)
        _, t_fast1 = best_cpu(lambda: [usage_violations(*e[1], e[2]) for e in fast], 1)
    med, worst = statistics.median(t_uv), max(t_uv)
    print(f"\n{len(mix)} events; usage_violations CPU per event: median {1e3 * med:.1f} ms, "
          f"worst {1e3 * worst:.1f} ms ({mix[int(np.argmax(t_uv))][0]})"
          + (f"; nc3d median {1e3 * statistics.median(t_nc):.1f} ms" if t_nc else "")
          + ". Target: a few ms to tens of ms.")
    print(f"usage_violations_many over the {len(mix)} events in one call: {1e3 * t_many:.0f} ms, "
          f"{1e3 * t_many / len(mix):.1f} ms per event (one by one: {1e3 * sum(t_uv):.0f} ms).")
    if fast:
        print(f"fast LEO fixtures x 10 ({len(fast)} events): usage_violations_many "
              f"{1e3 * t_fast / len(fast):.1f} ms per event, one by one "
              f"{1e3 * t_fast1 / len(fast):.1f} ms per event.")
    print(f"RESULT usage_median_ms {1e3 * med:.1f} ms")
    print(f"RESULT usage_worst_ms {1e3 * worst:.1f} ms")
    print(f"RESULT usage_many_per_event_ms {1e3 * t_many / len(mix):.1f} ms")
    print(f"RESULT usage_many_over_single {t_many / sum(t_uv):.3f} x")
    if fast:
        print(f"RESULT usage_many_fast_leo_per_event_ms {1e3 * t_fast / len(fast):.1f} ms")
        print(f"RESULT usage_many_fast_leo_over_single {t_fast / t_fast1:.3f} x")
    if t_nc:
        ratio = statistics.median(np.array(t_uv) / np.array(t_nc))
        print(f"RESULT usage_over_nc3d {ratio:.3f} x")


if __name__ == "__main__":
    main()
