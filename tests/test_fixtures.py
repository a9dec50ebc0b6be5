"""The fixture CDMs against their own state vectors, against the XML twin, against a fresh
generation, and the sender's Pc against a 3-D Monte Carlo; plus the real CARA samples' relative
position reproduced from their states.

The fixtures are read with a tiny independent KVN/XML reader (key = value [unit]), so most checks do
not depend on rmm.cdm; test_rmm_cdm_model_agrees_with_states repeats the main one through rmm.cdm.
"""

from __future__ import annotations

import importlib.util
import re
import sys
import zlib
from datetime import datetime
from pathlib import Path

import numpy as np
import pytest

from rmm.geometry.encounter import encounter_geometry, refine_tca
from rmm.geometry.frames import cov_rtn_to_inertial, state_in_inertial

ROOT = Path(__file__).resolve().parents[1]
FIXTURES = ROOT / "fixtures" / "cdm"
SAMPLES = Path(__file__).resolve().parent / "data" / "cara"  # NASA CARA samples (README there)
STEMS = sorted(p.stem for p in FIXTURES.glob("*.kvn"))
REQUIRED = ["leo_head_on", "leo_shallow_angle", "geo_slow", "formation_pair", "leo_high_pc",
            "leo_zero_pc", "leo_itrf", "leo_eme2000", "leo_no_secondary_cov", "cdm2_hbr",
            "leo_long_along_track", "leo_event_1", "leo_event_2", "leo_event_3"]
STATE = ["X", "Y", "Z", "X_DOT", "Y_DOT", "Z_DOT"]
AXES = ["R", "T", "N", "RDOT", "TDOT", "NDOT"]


# ------------------------------------------------------------------------------------ readers

def read_kvn(path: Path) -> dict:
    """{'top': {...}, 'objects': [{...}, {...}], 'comments': [...]}: values as strings."""
    top: dict[str, str] = {}
    objects: list[dict[str, str]] = []
    comments: list[str] = []
    cur = top
    for raw in path.read_text(encoding="utf-8").splitlines():
        line = raw.strip()
        if not line:
            continue
        if line.startswith("COMMENT"):
            comments.append(line[7:].strip())
            continue
        key, value = (x.strip() for x in line.split("=", 1))
        value = re.sub(r"\s*\[[^\]]*\]$", "", value)
        if key == "OBJECT":
            cur = {}
            objects.append(cur)
        assert key not in cur, f"{path.name}: duplicate {key}"
        cur[key] = value
    return {"top": top, "objects": objects, "comments": comments}


def read_xml(path: Path) -> dict:
    from lxml import etree

    root = etree.parse(str(path), etree.XMLParser(resolve_entities=False, no_network=True))
    top: dict[str, str] = {"CCSDS_CDM_VERS": root.getroot().get("version")}
    objects, comments = [], []
    for el in root.iter():
        if len(el) or not isinstance(el.tag, str):
            continue
        if el.tag == "COMMENT":
            comments.append(el.text)
            continue
        seg = [a for a in el.iterancestors() if a.tag == "segment"]
        if seg:
            index = list(seg[0].getparent().iterchildren("segment")).index(seg[0])
            while len(objects) <= index:
                objects.append({})
            objects[index][el.tag] = el.text or ""
        else:
            top[el.tag] = el.text or ""
    return {"top": top, "objects": objects, "comments": comments}


def decimals(text: str) -> int:
    mantissa = text.lower().split("e")[0]
    return len(mantissa.split(".")[1]) if "." in mantissa else 0


def half_unit(text: str) -> float:
    """Half of the last printed digit of a fixed-point number."""
    return 0.5 * 10.0 ** -decimals(text)


def states(cdm: dict):
    out = []
    for obj in cdm["objects"]:
        s = np.array([float(obj[k]) for k in STATE]) * 1e3
        out.append(state_in_inertial(s, obj["REF_FRAME"]))
    return out


def covariance(obj: dict) -> np.ndarray:
    c = np.zeros((6, 6))
    for i in range(6):
        for j in range(i + 1):
            c[i, j] = c[j, i] = float(obj[f"C{AXES[i]}_{AXES[j]}"])
    return c


def hbr_of(cdm: dict) -> float:
    for c in cdm["comments"]:
        m = re.search(r"hard-body radius ([0-9.]+) m", c)
        if m:
            return float(m.group(1))
    raise AssertionError("no sender HBR comment")


@pytest.fixture(scope="module", params=STEMS)
def fixture(request):
    return request.param, read_kvn(FIXTURES / f"{request.param}.kvn")


# ------------------------------------------------------------------------------------ tests

def test_required_scenarios_present_in_both_encodings():
    assert len(STEMS) >= 12
    for stem in REQUIRED:
        assert (FIXTURES / f"{stem}.kvn").is_file(), stem
        assert (FIXTURES / f"{stem}.xml").is_file(), stem
    ids = [read_kvn(FIXTURES / f"{s}.kvn")["top"]["MESSAGE_ID"] for s in STEMS]
    assert len(set(ids)) == len(ids), "MESSAGE_ID must be unique"


def test_relative_values_agree_with_states(fixture):
    stem, cdm = fixture
    (r1, v1), (r2, v2) = states(cdm)
    enc = encounter_geometry(r1, v1, np.eye(3), r2, v2, np.eye(3))
    top = cdm["top"]
    checks = [("MISS_DISTANCE", enc.miss_distance), ("RELATIVE_SPEED", enc.relative_speed)]
    checks += [(f"RELATIVE_POSITION_{c}", enc.relative_position_rtn[i]) for i, c in
               enumerate("RTN")]
    checks += [(f"RELATIVE_VELOCITY_{c}", enc.relative_velocity_rtn[i]) for i, c in
               enumerate("RTN")]
    for key, ours in checks:
        text = top[key]
        # printed precision, plus float noise of differencing 7e6-m coordinates
        tol = half_unit(text) + 1e-9 * 4.3e7 * 1e-6
        assert abs(float(text) - float(ours)) <= tol, (stem, key, text, float(ours))


def _same_value(a: str, b: str) -> bool:
    try:
        return float(a) == float(b)
    except ValueError:
        pass
    try:
        return datetime.fromisoformat(a) == datetime.fromisoformat(b)
    except ValueError:
        return a == b


def test_xml_twin_has_identical_content(fixture):
    # independent readers: every KVN key has the same value in the XML (numbers and times
    # compared as values: the XML is written by rmm.cdm, which may print 11.66 for 11.660) ...
    stem, kvn = fixture
    xml = read_xml(FIXTURES / f"{stem}.xml")
    for ours, theirs in [(kvn["top"], xml["top"])] + list(zip(kvn["objects"], xml["objects"],
                                                               strict=True)):
        assert ours.keys() == theirs.keys()
        bad = [k for k in ours if not _same_value(ours[k], theirs[k])]
        assert not bad, (stem, bad)
    assert xml["comments"] == kvn["comments"]
    # ... and rmm.cdm reads both strictly into equal models
    from rmm.cdm import read_cdm

    a, b = read_cdm(FIXTURES / f"{stem}.kvn"), read_cdm(FIXTURES / f"{stem}.xml")
    assert not a.warnings and not b.warnings
    assert a.cdm == b.cdm


def test_rmm_cdm_model_agrees_with_states(fixture):
    # the same consistency through rmm.cdm (SI model): what rmm assess will see
    from rmm.cdm import read_cdm
    from rmm.geometry.frames import pair_in_inertial

    stem, text = fixture
    cdm = read_cdm(FIXTURES / f"{stem}.kvn").cdm
    o1, o2 = cdm.object1, cdm.object2
    r1, v1, r2, v2 = pair_in_inertial(o1.data.state, o1.metadata.ref_frame, o2.data.state,
                                      o2.metadata.ref_frame)
    enc = encounter_geometry(r1, v1, np.eye(3), r2, v2, np.eye(3))
    rel = cdm.relative
    top = text["top"]
    np.testing.assert_allclose(rel.relative_position_rtn, enc.relative_position_rtn, rtol=0,
                               atol=half_unit(top["RELATIVE_POSITION_R"]) + 1e-6)
    np.testing.assert_allclose(rel.relative_velocity_rtn, enc.relative_velocity_rtn, rtol=0,
                               atol=half_unit(top["RELATIVE_VELOCITY_R"]) + 1e-9)
    assert abs(rel.miss_distance - enc.miss_distance) <= half_unit(top["MISS_DISTANCE"]) + 1e-6
    assert abs(rel.relative_speed - enc.relative_speed) <= half_unit(top["RELATIVE_SPEED"]) + 1e-9
    if stem == "leo_high_pc":
        assert cdm.comment_hbr == 20.0
    if stem == "cdm2_hbr":
        assert (o1.data.hbr, o2.data.hbr) == (4.0, 2.5)


def test_states_are_real_orbits_and_tca_is_closest_approach(fixture):
    stem, cdm = fixture
    (r1, v1), (r2, v2) = states(cdm)
    for r, v in ((r1, v1), (r2, v2)):
        energy = v @ v / 2 - 3.986004418e14 / np.linalg.norm(r)
        a = -3.986004418e14 / (2 * energy)
        assert energy < 0
        h = np.linalg.norm(np.cross(r, v))
        e = np.sqrt(max(0.0, 1 - h * h / (3.986004418e14 * a)))
        assert a * (1 - e) > 6378137.0 + 300e3, f"{stem}: perigee too low"
    dt, *_ = refine_tca(r1, v1, r2, v2)
    # TCA is rounded to the ms: the true TCA is sub-ms away, except for the slow encounters where
    # the mm rounding of the positions moves it by up to |Δr_round| / |Δv|
    limit = 5e-4 if np.linalg.norm(v2 - v1) > 100 else 0.05
    assert abs(dt) <= limit, (stem, dt)


def test_covariances_physical(fixture):
    stem, cdm = fixture
    for k, obj in enumerate(cdm["objects"]):
        cov = covariance(obj)
        if stem == "leo_no_secondary_cov" and k == 1:
            assert not np.any(cov)
            continue
        assert np.linalg.eigvalsh(cov)[0] > 0, f"{stem} object {k + 1}: not positive definite"
        var = np.diag(cov)
        assert var[1] == var[:3].max(), f"{stem}: along-track must be the largest position sigma"
        corr = cov / np.sqrt(np.outer(var, var))
        assert np.abs(corr - np.eye(6)).max() > 0.3, "realistic correlations expected"
        for key in (k for k in obj if k.startswith("C") and "_" in k and k[1:].split("_")[0]
                    in AXES):
            digits = len(obj[key].lower().split("e")[0].replace("-", "").replace(".", ""))
            # the equinoctial debris Gaussians carry 11 digits (their T/Rdot correlations are
            # near ±1: 7 digits would make them NPD, scripts/make_fixtures.py)
            assert digits <= (11 if stem.startswith("leo_debris") and k == 1 else 7), (stem, key)


def test_scenarios_are_what_their_names_say():
    def geo(stem):
        cdm = read_kvn(FIXTURES / f"{stem}.kvn")
        (r1, v1), (r2, v2) = states(cdm)
        ang = np.degrees(np.arccos(v1 @ v2 / np.linalg.norm(v1) / np.linalg.norm(v2)))
        return cdm, float(np.linalg.norm(r2 - r1)), float(np.linalg.norm(v2 - v1)), ang

    _, _, speed, _ = geo("leo_head_on")
    assert 13.5e3 < speed < 15.2e3
    _, _, speed, ang = geo("leo_shallow_angle")
    assert 5 <= ang <= 10 and 500 <= speed <= 1500
    cdm, _, speed, _ = geo("geo_slow")
    assert speed < 0.1 and abs(np.linalg.norm(states(cdm)[0][0]) - 42164e3) < 50e3
    _, miss, speed, _ = geo("formation_pair")
    assert 100 < miss < 1000 and 0.5 < speed < 2
    _, miss, _, _ = geo("leo_zero_pc")
    assert 25e3 < miss < 35e3
    cdm = read_kvn(FIXTURES / "leo_itrf.kvn")
    assert all(o["REF_FRAME"] == "ITRF" for o in cdm["objects"])
    assert all(o["REF_FRAME"] == "EME2000" for o in read_kvn(FIXTURES / "leo_eme2000.kvn")
               ["objects"])
    cdm = read_kvn(FIXTURES / "leo_high_pc.kvn")
    assert "HBR = 20.0 [m]" in cdm["comments"]
    assert 1e-3 <= float(cdm["top"]["COLLISION_PROBABILITY"]) <= 1e-2
    cdm = read_kvn(FIXTURES / "cdm2_hbr.kvn")
    assert cdm["top"]["CCSDS_CDM_VERS"] == "2.0"
    assert all("HBR" in o for o in cdm["objects"])
    assert "CONJUNCTION_ID" in cdm["top"] and "COLLISION_MAX_PROBABILITY" in cdm["top"]
    cdm = read_kvn(FIXTURES / "leo_no_secondary_cov.kvn")
    assert cdm["top"]["CCSDS_CDM_VERS"] == "1.0"
    cdm = read_kvn(FIXTURES / "leo_long_along_track.kvn")
    assert np.sqrt(float(cdm["objects"][1]["CT_T"])) > 10e3
    for stem, lo, hi in [("leo_head_on", 1e-4, 1e-3), ("leo_shallow_angle", 1e-4, 1),
                         ("geo_slow", 1e-4, 1), ("formation_pair", 1e-4, 1),
                         ("leo_zero_pc", 0, 1e-20)]:
        pc = float(read_kvn(FIXTURES / f"{stem}.kvn")["top"]["COLLISION_PROBABILITY"])
        assert lo <= pc <= hi, (stem, pc)


def test_event_history_is_one_event():
    from datetime import timedelta

    cdms = [read_kvn(FIXTURES / f"leo_event_{k}.kvn") for k in (1, 2, 3)]
    t = [datetime.fromisoformat(c["top"]["TCA"]) for c in cdms]
    created = [datetime.fromisoformat(c["top"]["CREATION_DATE"]) for c in cdms]
    assert max(t) - min(t) < timedelta(seconds=1)
    assert created == sorted(created) and len(set(created)) == 3
    for k in (0, 1):
        assert cdms[0]["objects"][k]["OBJECT_DESIGNATOR"] == cdms[2]["objects"][k][
            "OBJECT_DESIGNATOR"]
    assert len({c["top"]["CONJUNCTION_ID"] for c in cdms}) == 1
    sig = [float(c["objects"][1]["CT_T"]) for c in cdms]
    assert sig[0] > sig[1] > sig[2]
    miss = [float(c["top"]["MISS_DISTANCE"]) for c in cdms]
    assert len(set(miss)) == 3


def test_sender_pc_against_3d_monte_carlo(fixture):
    # sample the two objects' 3-D positions at the refined TCA, count the pairs whose separation
    # projected perpendicular to the relative velocity is within the HBR: an estimate of the same
    # 2-D Pc that involves neither the encounter-frame code nor dblquad
    stem, cdm = fixture
    pc = float(cdm["top"]["COLLISION_PROBABILITY"])
    if pc < 1e-4:
        pytest.skip(f"{stem}: Pc {pc:.1e} too small for a quick Monte Carlo")
    hbr = hbr_of(cdm)
    (r1, v1), (r2, v2) = states(cdm)
    _, r1, v1, r2, v2 = refine_tca(r1, v1, r2, v2)
    cov = sum(cov_rtn_to_inertial(covariance(o), r, v)[:3, :3] for o, r, v in
              zip(cdm["objects"], (r1, r2), (v1, v2), strict=True))
    n = 2_000_000
    rng = np.random.default_rng(zlib.crc32(stem.encode()))
    d = rng.multivariate_normal(r2 - r1, cov, size=n, method="eigh")
    z = (v2 - v1) / np.linalg.norm(v2 - v1)
    perp = d - np.outer(d @ z, z)
    est = np.mean(np.einsum("ij,ij->i", perp, perp) <= hbr * hbr)
    sd = np.sqrt(pc * (1 - pc) / n)
    assert abs(est - pc) <= 3.3 * sd + 5e-4 * pc, (stem, est, pc)  # 99.9 % interval + rounding


def _load_script():
    spec = importlib.util.spec_from_file_location("make_fixtures",
                                                  ROOT / "scripts" / "make_fixtures.py")
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod  # dataclasses look their module up there
    try:
        spec.loader.exec_module(mod)
    finally:
        sys.modules.pop(spec.name, None)
    return mod


def test_committed_fixtures_equal_fresh_generation(tmp_path):
    _load_script().generate(tmp_path)
    fresh = sorted(p.name for p in tmp_path.iterdir())
    committed = sorted(p.name for p in FIXTURES.iterdir() if p.is_file())
    assert fresh == committed
    for name in fresh:
        assert (tmp_path / name).read_bytes() == (FIXTURES / name).read_bytes(), (
            f"{name} differs from a fresh `python scripts/make_fixtures.py`")


# ------------------------------------------------------------------------- real CARA samples

# These CARA test CDMs follow the standard (object 2 relative to object 1, in object 1's RTN) ...
CARA_STANDARD = ["OmitronTestCase_Test07_NonPDCovariance.cdm", "OmitronTestCase_Test08_3DNc.cdm",
                 "SingleCovTestCase1-1.cdm", "SingleCovTestCase1-3.cdm",
                 "SingleCovTestCase1-7.cdm", "SingleCovTestCase1-10.cdm",
                 "SingleCovTestCase1-14.cdm"]
# ... these state object 1 relative to object 2 (r1 − r2, still in object 1's RTN): a sender
# quirk worth knowing before "fixing" a sign to match them
CARA_REVERSED = ["AlfanoTestCase01.cdm", "AlfanoTestCase04.cdm", "AlfanoTestCase09.cdm",
                 "OmitronTestCase_Test01_HighPc.cdm", "OmitronTestCase_Test03_MaxIntrackSigma.cdm",
                 "FrisbeeMaxPcTestCase_Test01.cdm"]


def _cara(name):
    assert SAMPLES.is_dir(), SAMPLES
    return read_kvn(SAMPLES / name)


@pytest.mark.parametrize("name,sign", [(n, 1) for n in CARA_STANDARD]
                         + [(n, -1) for n in CARA_REVERSED])
def test_cara_relative_position_from_states(name, sign):
    # Tolerance per component: the last printed digit (CARA prints 0.1 m or 1 µm), plus the
    # millimetre rounding of both state vectors (≤ 2 mm), plus |dt|·|Δv_i|, because the sender
    # evaluated RTN values from its unrounded ephemeris near ITS closest approach while the
    # printed states are at the printed TCA, dt away (dt = the TCA refinement of the states).
    cdm = _cara(name)
    (r1, v1), (r2, v2) = states(cdm)
    enc = encounter_geometry(r1, v1, np.eye(3), r2, v2, np.eye(3))
    dt, *_ = refine_tca(r1, v1, r2, v2)
    for i, c in enumerate("RTN"):
        text = cdm["top"][f"RELATIVE_POSITION_{c}"]
        tol = 2 * half_unit(text) + 2e-3 + abs(dt) * abs(enc.relative_velocity_rtn[i])
        assert abs(sign * float(text) - enc.relative_position_rtn[i]) <= tol, (name, c)
    text = cdm["top"]["MISS_DISTANCE"]
    assert abs(float(text) - enc.miss_distance) <= 2 * half_unit(text) + 2e-3
