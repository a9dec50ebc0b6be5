"""nc3d inputs exactly as `rmm assess` builds them, for the fixture scenarios and for perturbed
copies of them (object 2's X/Y/Z moved by up to ±0.3 km, as bench/batch.py makes its 10,000 CDMs).

Each CDM goes through rmm.assess.assess_cdm with rmm.risk.nc3d's entry points replaced by a
recorder, so the states (frames, TCA refinement), covariances (checked RTN → inertial) and HBR are
those assess would hand to nc3d; nothing here computes them itself."""

from __future__ import annotations

import random
from pathlib import Path

import numpy as np

from support.generators import perturbed

FIXTURES = Path(__file__).parents[2] / "fixtures" / "cdm"


def nc3d_inputs(text: str, name: str = "<cdm>"):
    """(r1, v1, cov1, r2, v2, cov2, hbr) that rmm.assess hands its 3-D step (rmm.assess.steps3d) for
    this KVN text, or None when assess never gets there. The 3-D step itself is replaced by a
    recorder (it would run CARA's decision, with its Monte Carlo)."""
    import rmm.assess.steps3d as step
    from rmm.assess import assess_cdm
    from rmm.cdm import parse_cdm
    from rmm.config import Settings

    seen = []

    def record(assessments, r1, v1, cov1, r2, v2, cov2, settings):
        for i, a in enumerate(assessments):
            seen.append(tuple(np.array(x, dtype=float) for x in (
                r1[i], v1[i], cov1[i], r2[i], v2[i], cov2[i], a.hbr_m)))

    saved = step.apply_3d_many
    step.apply_3d_many = record
    try:
        cdm = parse_cdm(text.encode(), name=name).cdm
        assess_cdm(cdm, settings=Settings())
    finally:
        step.apply_3d_many = saved
    return seen[0] if seen else None


def scenario_texts():
    """{fixture stem: KVN text} for every fixture scenario but the equinoctial debris ones
    (leo_debris_*): these events feed the Cartesian nc3d's batch-against-single tests, and on the
    debris the Cartesian method gives Nc = 0 (the failure issue 13 is about: tests/
    test_debris_fixtures.py), where its window is not defined."""
    return {p.stem: p.read_text() for p in sorted(FIXTURES.glob("*.kvn"))
            if not p.stem.startswith("leo_debris")}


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
