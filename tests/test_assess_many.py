"""`assess_many` / `rmm batch` (chunks of CDMs assessed with one array call per step) against the
independent reference of each CDM assessed alone (`assess_file`, one file per call): the fixtures,
a few hundred perturbed CDMs from tests/support/generators.py, the bad corpus, and synthetic
events that each break one step (their refusal must stay theirs).

Everything must be equal exactly except the numbers nc3d gives: rmm.risk.nc3d.nc3d_many's result
for an event may depend on the other events of its chunk within its contract (relative 1e-9), so
those compare to 1e-9; every text, flag, method name and error is still compared exactly."""

from __future__ import annotations

import json
import random
from pathlib import Path

import numpy as np
import pytest

from rmm.assess import Assessment, assess_cdm, assess_file, assess_files, assess_many
from rmm.pipeline.batch import run_batch
from support.assess_reference import crossing_states, fake_cdm, rtn_cov
from support.generators import make_inbox
from support.quick_settings import QUICK_MC_TOML, quick_mc

ROOT = Path(__file__).resolve().parents[1]
FIXTURES = ROOT / "fixtures" / "cdm"
SETTINGS = quick_mc()  # chunks and workers change nothing; the decision at full size: elsewhere


@pytest.fixture(scope="module")
def corpus(tmp_path_factory) -> list[Path]:
    """Fixtures (KVN, XML), the bad corpus, and 60 perturbed CDMs, shuffled together (60, not
    rmm 0.1's 240: a perturbed slow encounter now costs seconds of 3-D Nc and Monte Carlo)."""
    folder = tmp_path_factory.mktemp("perturbed")
    make_inbox(folder, 60)
    files = [p for p in FIXTURES.rglob("*") if p.is_file() and p.suffix not in (".json", ".md")]
    files += sorted(folder.rglob("*.kvn"))
    random.Random(3).shuffle(files)
    return files


# numbers of CARA's usage-violation indicators: rmm.risk.usage.usage_violations_many batches the
# peak-overlap iterations of a chunk's events, so they may differ from one event alone in the last
# bits (the decisions do not); everything else must be equal exactly
BATCHED = ("indicators", "usage")
BATCHED_RTOL = 1e-9
def _json(r) -> dict:
    return r if isinstance(r, dict) else r.to_json()


def _unbatched(data: dict) -> dict:
    """`data` with the batched numbers taken out."""
    out = json.loads(json.dumps(data))
    for section in BATCHED:
        if isinstance(out.get(section), dict):
            out[section] = {k: v for k, v in out[section].items() if not isinstance(v, float)}
    return out


def _batched(data: dict) -> list[tuple[str, float]]:
    return [(f"{section}.{k}", v) for section in BATCHED
            for k, v in sorted((data.get(section) or {}).items()) if isinstance(v, float)]


def assert_same(got, expected) -> None:
    """Equal exactly, but for the batched numbers (equal to BATCHED_RTOL)."""
    got, expected = [_json(r) for r in got], [_json(r) for r in expected]
    assert len(got) == len(expected)
    for g, e in zip(got, expected, strict=True):
        where = e.get("file") or e.get("message_id")
        assert _unbatched(g) == _unbatched(e), where
        a, b = _batched(g), _batched(e)
        assert [k for k, _ in a] == [k for k, _ in b], where
        for (name, x), (_, y) in zip(a, b, strict=True):
            assert x == pytest.approx(y, rel=BATCHED_RTOL, abs=1e-300), f"{where} {name}"


def _text(results) -> list[str]:
    return [json.dumps(_json(r), sort_keys=True) for r in results]


def test_chunks_equal_each_file_alone(corpus):
    alone = [assess_file(p, SETTINGS) for p in corpus]
    assert any(a.error is None for a in alone) and any(a.error for a in alone)
    assert_same(assess_files(corpus, SETTINGS), alone)
    for size in (7, 64):  # other chunk boundaries, other neighbours
        chunked = []
        for k in range(0, len(corpus), size):
            chunked += assess_files(corpus[k:k + size], SETTINGS)
        assert_same(chunked, alone)


def test_batch_with_two_workers_equals_rmm_assess_of_each_file(corpus, tmp_path):
    inbox = tmp_path / "inbox"
    inbox.mkdir()
    for i, p in enumerate(corpus):
        (inbox / f"{i:04d}_{p.name}").write_bytes(p.read_bytes())
    config = tmp_path / "quick-mc.toml"
    config.write_text(QUICK_MC_TOML)                                 # as SETTINGS
    summary = run_batch(inbox, tmp_path / "out", workers=2, chunk_size=50, config_path=config)
    assert summary.processed + summary.skipped == summary.found > 120  # (.bin is not a CDM name)
    own = [assess_file(Path(r["file"]), SETTINGS) for r in summary.results]
    assert_same([{k: v for k, v in r.items() if k not in ("sha256", "event_key")}
                 for r in summary.results], own)
    for result in summary.results:
        on_disk = tmp_path / "out" / "results" / f"{result['sha256']}.json"
        assert json.loads(on_disk.read_text()) == result


def _synthetic_events() -> list:
    """Good crossings with, between them, one event per refusal or failure a step can have."""
    s1, s2 = crossing_states()
    c = rtn_cov(40.0, 400.0, 30.0)
    good = [fake_cdm(*crossing_states(miss_r=10.0 * k, dt_off=0.01 * k), c, c,
                     message_id=f"GOOD-{k}") for k in range(1, 6)]
    radial = np.r_[s1[:3], s1[:3] / np.linalg.norm(s1[:3]) * 7.5e3]  # r × v = 0: no RTN frame
    hyper = np.r_[s2[:3], s2[3:] * 1.6]  # escape speed: nc3d refuses, 2-D Pc stays
    bad = [
        fake_cdm(s1, s2, None, None, message_id="NO-COV"),
        fake_cdm(s1, s2, c, c, method2="DEFAULT", message_id="DEFAULT-COV"),
        fake_cdm(s1, s1, c, c, message_id="SAME-STATE"),  # zero relative speed
        fake_cdm(radial, s2, c, c, message_id="RADIAL-1"),
        fake_cdm(s1, radial, c, c, message_id="RADIAL-2"),
        fake_cdm(s1, radial, c, None, message_id="RADIAL-2-NO-COV"),
        fake_cdm(s1, hyper, c, c, message_id="HYPERBOLIC"),
        fake_cdm(s1, s2, c, None, message_id="FRISBEE"),
        fake_cdm(s1, s2, c, np.diag([-1.0, 1, 1, 1, 1, 1]), message_id="NEGATIVE-VARIANCE"),
        fake_cdm(s1, np.r_[s2[:3], np.nan, 0, 0], c, c, message_id="NAN-STATE"),
        fake_cdm(s1, s2, c, c, hbr1=0.0, hbr2=0.0, message_id="ZERO-HBR"),
    ]
    events = []
    for k, b in enumerate(bad):
        events += [good[k % len(good)], b]
    return events


def test_a_bad_event_changes_nothing_for_the_others():
    events = _synthetic_events()
    alone = _text(assess_cdm(e, settings=SETTINGS) for e in events)
    assert_same(assess_many(events, SETTINGS), [json.loads(t) for t in alone])
    errors = {json.loads(t)["message_id"]: json.loads(t)["error"] for t in alone}
    assert errors["GOOD-1"] is None and errors["HYPERBOLIC"] is None
    assert "neither object has a covariance" in errors["NO-COV"]
    assert "DEFAULT" in errors["DEFAULT-COV"]
    assert "unit vector" in errors["RADIAL-1"]


def test_an_unforeseen_failure_fails_only_its_cdm(monkeypatch):
    """A step that raises for one event (here a poisoned foster) costs that event only."""
    import rmm.risk.pc2d as pc2d

    events = _synthetic_events()
    alone = _text(assess_cdm(e, settings=SETTINGS) for e in events)
    real = pc2d.foster
    poison = 0.123  # the HBR of the one event that makes the step raise

    def foster(miss, cov, hbr):
        if np.any(np.asarray(hbr) == poison):
            raise ValueError("poisoned")
        return real(miss, cov, hbr)

    monkeypatch.setattr(pc2d, "foster", foster)
    s1, s2 = crossing_states()
    c = rtn_cov(40.0, 400.0, 30.0)
    mixed = events[:4] + [fake_cdm(s1, s2, c, c, hbr1=poison, hbr2=0.0)] + events[4:]
    got = assess_many(mixed, SETTINGS)
    assert got[4].error.startswith("internal error (a bug, please report it): ValueError")
    assert_same(got[:4] + got[5:], [json.loads(t) for t in alone])


def test_assessment_round_trips_through_json(corpus):
    for p in corpus[:60]:
        data = assess_file(p, SETTINGS).to_json()
        assert Assessment.from_json(dict(data, sha256="x", event_key=None)).to_json() == data


def test_no_chunk_falls_back_to_one_by_one(corpus):
    """The corpus (bad files included) and the synthetic failures are all handled by the array
    steps; the one-by-one fallback is for bugs only (it is slow, and would hide them)."""
    from rmm.assess import Assessment as A
    from rmm.assess.steps2d import _assess_chunk
    from rmm.cdm import read_cdm

    cdms = []
    for p in corpus:
        try:
            cdms.append(read_cdm(p).cdm)
        except Exception:
            pass
    cdms += _synthetic_events()
    _assess_chunk(cdms, [A() for _ in cdms], SETTINGS, None)  # raises if a step is not robust
