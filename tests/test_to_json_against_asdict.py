"""`Assessment.to_json` (a fast path per exact type) against the straightforward reference:
`dataclasses.asdict`, then every container turned into plain lists/dicts, numpy values into Python
ones and NaN/±inf into None. Equal values AND equal types (a numpy float left in the result would
compare equal but pickle, and dump, differently), on every fixture CDM, the bad corpus (error
results), the real CARA samples when present, and hand-made results with the awkward values."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from rmm.assess import (
    Assessment,
    Encounter2D,
    McSummary,
    Nc3dSummary,
    ObjectSummary,
    PcResult,
    assess_files,
)
from support.cdm_paths import BAD, SAMPLES
from support.json_reference import reference
from support.quick_settings import quick_mc

ROOT = Path(__file__).resolve().parents[1]
FIXTURES = ROOT / "fixtures" / "cdm"


def same(a, b) -> bool:
    """Equal, with the same type at every level (True == 1 == 1.0 would hide a wrong type)."""
    if type(a) is not type(b):
        return False
    if isinstance(a, dict):
        return list(a) == list(b) and all(same(a[k], b[k]) for k in a)
    if isinstance(a, list):
        return len(a) == len(b) and all(same(x, y) for x, y in zip(a, b, strict=True))
    return a == b


def check(a: Assessment) -> None:
    got = a.to_json()
    want = reference(dataclasses.asdict(a))
    assert same(got, want), (a.file, got, want)
    assert json.dumps(got, sort_keys=True, allow_nan=False) == json.dumps(want, sort_keys=True)


def cdm_files() -> list[Path]:
    files = [p for p in FIXTURES.rglob("*") if p.is_file() and p.suffix not in (".json", ".md")]
    if SAMPLES.is_dir():
        files += sorted(p for p in SAMPLES.iterdir() if p.is_file())
    return sorted(files)


def test_every_fixture_and_bad_cdm_equals_reference():
    files = cdm_files()
    done = assess_files(files, quick_mc())        # the JSON shape, not the decision
    assert len(done) == len(files)
    errors = [a for a in done if a.error]
    assert errors and len(errors) < len(done)  # both kinds are covered
    assert any(f.is_relative_to(BAD) for f in files)
    for a in done:
        check(a)


def awkward() -> Assessment:
    """NaN and infinities everywhere a float can be, numpy scalars and arrays, tuples, nesting."""
    nan, inf = float("nan"), float("inf")
    return Assessment(
        file="x.kvn", message_id="M", tca_shift_s=nan, miss_distance_m=np.float64(3.5),
        miss_distance_reported_m=np.float32(inf), miss_rtn_m=[1.0, nan, -inf, np.float64(2.0), np.int64(3)],
        relative_speed_mps=np.float64("nan"), relative_velocity_rtn_mps=np.array([1.0, np.nan, 2.0]),
        objects=[ObjectSummary("OBJECT1", designator="1", hbr_m=inf, has_covariance=np.bool_(True)),
                 ObjectSummary("OBJECT2", hbr_m=np.int64(2))],
        encounter=Encounter2D(miss_xy_m=(1.0, nan), cov_xy_m2=np.array([[1.0, np.inf], [0.0, 2.0]]),
                              sigma_major_m=-inf, sigma_minor_m=np.float64(1.0), angle_deg=0,
                              mahalanobis=nan),
        pc=PcResult(foster=nan, chan=np.float64(1e-300), nc3d=np.float64(nan),
                    montecarlo_ci95=(0.0, inf), montecarlo_samples=np.int32(7), recommended=1e-4),
        nc3d=Nc3dSummary(window="segment", converged=np.bool_(True), conjunction_s=[nan, 1.0],
                         pop_iterations_mean=np.float32(2.5), indicators={"offset": inf}),
        montecarlo=McSummary(why="--mc", sampling="equinoctial", ci95=(0.0, nan),
                             hits=np.int64(3)),
        covariance_repaired=np.bool_(False), violations=["a", "b"],
        indicators={"offset": nan, "nested": {"deep": [np.float64(inf), (1, 2.5)]}, "ok": 1.5,
                    "np": np.float64(0.5)},
        indicator_cutoffs={"offset": np.float64(1.0)}, alert=True, alert_pc=inf,
        warnings=["w"], error=None,
    )


def test_awkward_values_equal_reference():
    check(awkward())
    check(Assessment())
    check(Assessment(error="x.kvn:3: TCA: not a date"))


def test_subclasses_take_the_general_path():
    class Text(str):
        pass

    @dataclasses.dataclass
    class MoreObject(ObjectSummary):
        extra: float = float("nan")

    a = Assessment(message_id=Text("M-1"), objects=[MoreObject("OBJECT1", hbr_m=1.0)],
                   tca_shift_s=np.float64(2.0))
    check(a)
    assert type(a.to_json()["tca_shift_s"]) is float
    assert a.to_json()["objects"][0]["extra"] is None


@pytest.mark.parametrize("value", [float("nan"), float("inf"), -float("inf"), np.float64("nan")])
def test_non_finite_is_none_at_every_depth(value):
    a = Assessment(miss_rtn_m=[value], indicators={"k": value, "l": [[value]]}, hbr_m=value)
    data = a.to_json()
    assert data["miss_rtn_m"] == [None] and data["hbr_m"] is None
    assert data["indicators"] == {"k": None, "l": [[None]]}
