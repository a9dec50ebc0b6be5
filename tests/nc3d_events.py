"""nc3d inputs exactly as `rmm assess` builds them, for the fixture scenarios and for perturbed
copies of them (object 2's X/Y/Z moved by up to ±0.3 km, as bench/batch.py makes its 10,000 CDMs).

Each CDM goes through rmm.assess.assess_cdm with rmm.risk.nc3d's entry points replaced by a
recorder, so the states (frames, TCA refinement), covariances (checked RTN → inertial) and HBR are
those assess would hand to nc3d; nothing here computes them itself."""

from __future__ import annotations

import random
from pathlib import Path

import numpy as np

from cdm_paths import bench_batch

FIXTURES = Path(__file__).parents[1] / "fixtures" / "cdm"
perturbed = bench_batch().perturbed   # object 2's X/Y/Z moved by up to ±0.3 km


class _Recorded(Exception):
    pass


def nc3d_inputs(text: str, name: str = "<cdm>"):
    """(r1, v1, cov1, r2, v2, cov2, hbr) that rmm.assess passes to nc3d for this KVN text, or
    None when assess never gets to nc3d."""
    import rmm.risk.nc3d_cartesian as mod
    from rmm.assess import assess_cdm
    from rmm.cdm import parse_cdm
    from rmm.config import Settings
    from rmm.errors import GeometryError

    seen = []

    def record(r1, v1, cov1, r2, v2, cov2, hbr, **_kw):
        seen.append(tuple(np.array(x, dtype=float) for x in (r1, v1, cov1, r2, v2, cov2, hbr)))
        raise GeometryError("recorded")          # an RmmError: assess carries on without nc3d

    def record_many(r1, v1, cov1, r2, v2, cov2, hbr, **_kw):
        rows = [np.asarray(x, dtype=float) for x in (r1, v1, cov1, r2, v2, cov2, hbr)]
        for i in range(rows[-1].size):
            seen.append(tuple(x.reshape((-1,) + x.shape[x.ndim - k:])[i] for x, k in
                              zip(rows, (1, 1, 2, 1, 1, 2, 0), strict=True)))
        return [GeometryError("recorded")] * rows[-1].size

    saved = mod.nc3d, mod.nc3d_many
    mod.nc3d, mod.nc3d_many = record, record_many   # assess may call either
    try:
        cdm = parse_cdm(text.encode(), name=name).cdm
        assess_cdm(cdm, settings=Settings())
    finally:
        mod.nc3d, mod.nc3d_many = saved
    return seen[0] if seen else None


def scenario_texts():
    """{fixture stem: KVN text} for every fixture scenario."""
    return {p.stem: p.read_text() for p in sorted(FIXTURES.glob("*.kvn"))}


KEYS = ("r1", "v1", "c1", "r2", "v2", "c2", "hbr")


def _stacked(names: list[str], rows: list[tuple]):
    return names, {k: np.stack([r[j] for r in rows]) for j, k in enumerate(KEYS)}


def fixture_events():
    """(names, stacked inputs dict) of the fixture scenarios that reach nc3d, sorted by name."""
    rows = {stem: nc3d_inputs(text, stem) for stem, text in scenario_texts().items()}
    names = sorted(k for k, v in rows.items() if v is not None)
    return _stacked(names, [rows[n] for n in names])


def event_mix(n: int, seed: int = 12345):
    """(names (n,), stacked inputs dict) of n perturbed events, cycling through the scenarios."""
    texts = scenario_texts()
    stems = sorted(texts)
    rng = random.Random(seed)
    names, rows = [], []
    i = 0
    while len(rows) < n:
        stem = stems[i % len(stems)]
        i += 1
        got = nc3d_inputs(perturbed(texts[stem], rng, f"{stem}-{i}"), stem)
        if got is not None:
            names.append(stem)
            rows.append(got)
    return _stacked(names, rows)
