"""Print the equinoctial Monte Carlo's estimates next to CARA's values, with the settings of
tests/test_montecarlo_against_cara.py (same cases, windows, sample counts and seeds).

    python scripts/mc_against_cara.py [--cartesian]
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "tests"))  # tests/support

from rmm.risk.montecarlo import clopper_pearson, coppola_bounds, montecarlo_pc  # noqa: E402
from support.mc_reference import cara_case  # noqa: E402
from test_montecarlo_against_cara import A09_SAMPLES, KEP2BODY, OMITRON, alfano2009_cases  # noqa: E402


def line(label, res, cara, extra=""):
    lo, hi = res.ci95
    print(f"{label:34s} {res.estimate:11.5g} [{lo:10.4g}, {hi:10.4g}] {res.hits:8d}/{res.trials:<9d}"
          f" {cara:11.5g} {res.estimate / cara:7.3f} {res.elapsed_s:6.1f}s {extra}")


def main(sampling="equinoctial"):
    print(f"sampling: {sampling}")
    print(f"{'case':34s} {'ours':>11s} {'95 % interval':>25s} {'hits/trials':>18s} {'CARA':>11s} "
          f"{'ratio':>7s} {'time':>7s}")
    for name, hbr, window, expected, n in KEP2BODY:
        res = montecarlo_pc(*cara_case(name), hbr=hbr, window=window, limits=window,
                            n_samples=n, seed=2018, sampling=sampling)
        line(f"{name[:-4]} HBR {hbr:g}", res, expected, f"window {window}")
    for name, hbr, expected, n, raw in OMITRON:
        case = cara_case(name)
        window = coppola_bounds(*case, hbr)
        res = montecarlo_pc(*case, hbr=hbr, window=window, n_samples=n, seed=2023,
                            sampling=sampling)
        line(f"Omitron {name.split('_')[1]} HBR {hbr:g}", res, expected,
             f"window {res.window[0]:.4g}..{res.window[1]:.4g} s" + (" (raw)" if raw else ""))
    for c in alfano2009_cases():
        args = [np.array(c[k], float) for k in ("r1_m", "v1_mps", "C1_eci_m2", "r2_m", "v2_mps",
                                                "C2_eci_m2")]
        w = (-float(c["window_limit_s"]), float(c["window_limit_s"]))
        res = montecarlo_pc(*args, hbr=c["hbr_m"], window=w, limits=w,
                            n_samples=A09_SAMPLES[c["case"]], seed=2009, sampling=sampling)
        e = c["expected"]
        lo, hi = clopper_pearson(res.hits, res.trials, 0.999)
        inside = "inside" if lo <= e["pc_mc"] <= hi else "OUTSIDE"
        extra = f"CARA 95% [{e['pc_mc_ci95'][0]:.5g}, {e['pc_mc_ci95'][1]:.5g}], {inside} our 99.9%"
        if res.contact_at_start:
            extra += (f"; in contact at start {res.contact_at_start} (with them "
                      f"{res.estimate_with_start:.4g}, Alfano {e['pc_mc_alfano2009_1e8']:.4g})")
        line(f"Alfano 2009 case {c['case']} HBR {c['hbr_m']:g}", res, e["pc_mc"], extra)


if __name__ == "__main__":
    main("cartesian" if "--cartesian" in sys.argv[1:] else "equinoctial")
