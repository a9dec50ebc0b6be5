"""The event mix of the 3-D benchmarks (bench/nc3d.py, bench/usage.py): the fixture CDMs
(fixtures/cdm/*.kvn) and NASA CARA's sample CDMs (tests/data/cara/*.cdm, read leniently: CARA
labels velocities [m]), each as CARA builds its inputs: the CDM states at the CDM's TCA as
inertial (ITRF turned pseudo-inertial by rmm.geometry.frames), the RTN covariances rotated with
diag(R, R) of the CDM's own states. HBR: the CDM's "COMMENT HBR", else 10 m (fixtures) / 20 m
(CARA samples, as CARA's Omitron tests)."""

from __future__ import annotations

import time
from pathlib import Path

from rmm.cdm import read_cdm
from rmm.errors import RmmError
from rmm.geometry.frames import cov_rtn_to_inertial, pair_in_inertial

ROOT = Path(__file__).resolve().parents[2]
CARA = ROOT / "tests" / "data" / "cara"


def cdm_mix():
    """[(path, (r1, v1, c1, r2, v2, c2), hbr)] of every CDM of the mix with both covariances; a
    file that cannot be read is named on stdout and left out."""
    out = []
    sources = [(p, False, 10.0) for p in sorted((ROOT / "fixtures" / "cdm").glob("*.kvn"))]
    sources += [(p, True, 20.0) for p in sorted(CARA.glob("*.cdm"))]
    for path, lenient, default_hbr in sources:
        try:
            cdm = read_cdm(path, lenient=lenient).cdm
            o1, o2 = cdm.object1, cdm.object2
            c1, c2 = o1.data.covariance_rtn, o2.data.covariance_rtn
            if c1 is None or c2 is None:
                continue
            r1, v1, r2, v2 = pair_in_inertial(o1.data.state, o1.metadata.ref_frame,
                                              o2.data.state, o2.metadata.ref_frame)
        except RmmError as exc:
            print(f"skipped {path.name}: {exc}")
            continue
        states = (r1, v1, cov_rtn_to_inertial(c1, r1, v1), r2, v2, cov_rtn_to_inertial(c2, r2, v2))
        hbr = cdm.comment_hbr if cdm.comment_hbr is not None else default_hbr
        out.append((path, states, float(hbr)))
    return out


def best_cpu(fn, repeat):
    """(fn's last result, or the RmmError it raised; the least CPU time [s] of `repeat` runs)."""
    best, out = float("inf"), None
    for _ in range(repeat):
        t0 = time.process_time()
        try:
            out = fn()
        except RmmError as exc:
            out = exc
        best = min(best, time.process_time() - t0)
    return out, best
