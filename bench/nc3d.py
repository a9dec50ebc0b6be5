"""CPU time per event of the curvilinear 3-D Nc (rmm.risk.nc3d.nc3d, CARA's Pc3D_Hall method,
default settings) and of the Cartesian one (rmm.risk.nc3d_cartesian.nc3d) in the same run.

Events: the fixture CDMs (fixtures/cdm/*.kvn, read by rmm.cdm.read_cdm) and NASA CARA's sample
CDMs (tests/data/cara/*.cdm, read leniently), each as CARA builds its inputs: the CDM states as
inertial (ITRF turned pseudo-inertial by rmm.geometry.frames), the RTN covariances rotated by diag(R, R).
Kept: both objects with a position covariance and a non-zero relative speed. HBR: the CDM's
"COMMENT HBR" when present, else 10 m (fixtures) / 20 m (CARA samples, as CARA's Omitron tests).
The machine is shared (2 cores, other developers): CPU time of this process is the cost of the
work; each event's time is the best of --repeat runs.

    python bench/nc3d.py [--repeat N] [--only SUBSTRING]

Reference: CARA's Pc3D_Hall under Octave on this machine over the same mix: median 2.6 s, max
20.8 s per event (issue 13). Targets: median <= 50 ms, worst <= 1 s.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import warnings
from pathlib import Path

import numpy as np

from rmm.errors import RmmError
from rmm.risk import nc3d_cartesian
from rmm.risk.nc3d import nc3d

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))  # tests/support: the one way bench reaches test helpers
from support.cdm_mix import best_cpu, cdm_mix  # noqa: E402


def events():
    """[(name, (r1, v1, c1, r2, v2, c2), hbr)] of the mix (module doc): both objects with a
    position covariance and a non-zero relative speed."""
    return [(path.name, st, hbr) for path, st, hbr in cdm_mix()
            if np.any(st[2][:3, :3]) and np.any(st[5][:3, :3])
            and np.linalg.norm(st[3] - st[1]) > 0.0]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--only", default="")
    args = ap.parse_args()
    mix = [e for e in events() if args.only in e[0]]
    nc3d(*mix[0][1], mix[0][2])                         # warm-up: imports, the Lebedev rule
    nc3d_cartesian.nc3d(*mix[0][1], mix[0][2])
    print(f"{'event':44s} {'HBR':>5s} {'Nc (curvilinear)':>16s} {'conv':>4s} {'evals':>5s} "
          f"{'pass':>4s} {'POPit':>5s} {'ms':>7s} | {'Nc (Cartesian)':>14s} {'ms':>7s}")
    new, old = [], []
    for name, st, hbr in mix:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            res, t_new = best_cpu(lambda st=st, hbr=hbr: nc3d(*st, hbr), args.repeat)
            cart, t_old = best_cpu(lambda st=st, hbr=hbr: nc3d_cartesian.nc3d(*st, hbr), args.repeat)
        new.append(t_new)
        old.append(t_old)
        if isinstance(res, RmmError):
            row = f"{'error: ' + str(res)[:40]:>46s}"
        else:
            nc = "-" if res.nc is None else f"{res.nc:.6e}"
            row = (f"{nc:>16s} {'yes' if res.converged else 'NO':>4s} {res.n_rate_evals:5d} "
                   f"{res.n_refine:4d} {res.pop_iter_max:5d}")
        nc_old = cart.nc if not isinstance(cart, RmmError) else float("nan")
        print(f"{name[:44]:44s} {hbr:5.1f} {row} {1e3 * t_new:7.1f} | {float(nc_old):14.6e} "
              f"{1e3 * t_old:7.1f}")
    med_new, med_old = statistics.median(new), statistics.median(old)
    print(f"\n{len(mix)} events; curvilinear nc3d CPU per event: median {1e3 * med_new:.1f} ms, "
          f"worst {1e3 * max(new):.1f} ms ({mix[int(np.argmax(new))][0]}); Cartesian nc3d: median "
          f"{1e3 * med_old:.1f} ms, worst {1e3 * max(old):.1f} ms. Targets: median <= 50 ms, "
          f"worst <= 1000 ms (CARA under Octave: 2.6 s, 20.8 s).")
    print(f"RESULT nc3d_median_ms {1e3 * med_new:.1f} ms")
    print(f"RESULT nc3d_worst_ms {1e3 * max(new):.1f} ms")
    print(f"RESULT nc3d_over_cartesian {med_new / med_old:.2f} x")


if __name__ == "__main__":
    main()
