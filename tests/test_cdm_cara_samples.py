"""The 34 real NASA CARA CDMs (tests/data/cara, see its README): read with lenient=True, values checked
against the file text read independently here (plain string handling, not the reader)."""

import re

import numpy as np
import pytest

from rmm.cdm import parse_cdm, read_cdm, to_kvn, to_xml
from rmm.errors import CdmError
from support.cdm_paths import SAMPLES

FILES = sorted(SAMPLES.glob("*.cdm")) if SAMPLES.is_dir() else []
pytestmark = pytest.mark.skipif(not FILES, reason=f"CARA samples not found at {SAMPLES}")


def plain_values(path):
    """[(keyword, value text)] of the file, by splitting lines at the first '='."""
    out = []
    for line in path.read_text().splitlines():
        if line.startswith("COMMENT") or "=" not in line:
            continue
        k, _, v = line.partition("=")
        out.append((k.strip(), v.split("[")[0].strip()))
    return out


def test_all_34_present():
    assert len(FILES) == 34


@pytest.mark.parametrize("path", FILES, ids=lambda p: p.name)
def test_sample_reads_lenient(path):
    res = read_cdm(path, lenient=True)
    cdm = res.cdm
    vals = plain_values(path)
    tca = next(v for k, v in vals if k == "TCA")
    assert cdm.relative.tca.year == int(tca[:4])
    assert cdm.relative.miss_distance == float(next(v for k, v in vals if k == "MISS_DISTANCE"))
    xs = [float(v) * 1e3 for k, v in vals if k == "X"]
    assert [cdm.object1.data.state[0], cdm.object2.data.state[0]] == xs
    hbr = re.search(r"^COMMENT HBR\s*=\s*([0-9.]+)", path.read_text(), re.M)
    if hbr:
        assert cdm.comment_hbr == float(hbr.group(1))
        assert cdm.object1.data.comment_hbr == cdm.object2.data.comment_hbr == float(hbr.group(1))
    for seg in (cdm.object1, cdm.object2):
        c = seg.data.covariance_rtn
        assert c.shape == (6, 6) and np.array_equal(c, c.T)
    for w in res.warnings:
        assert w.startswith(f"{path}:")


def test_hbr_found_in_19_samples():
    found = [p.name for p in FILES if read_cdm(p, lenient=True).cdm.comment_hbr is not None]
    expected = [p.name for p in FILES if "COMMENT HBR" in p.read_text()]
    assert found == expected and len(found) == 19


def test_nan_fields_become_none_and_round_trip():
    path = SAMPLES / "AlfanoTestCase01.cdm"
    cdm = read_cdm(path, lenient=True).cdm
    d = cdm.object1.data
    assert d.recommended_od_span is None and d.obs_available is None and d.area_pc is None
    assert "NaN" in to_kvn(cdm) and "NaN" in to_xml(cdm)


def test_maneuverable_na_and_velocity_in_m_quirk():
    path = SAMPLES / "SingleCovTestCase1-1.cdm"
    cdm = read_cdm(path, lenient=True).cdm
    assert "N/A" in {cdm.object1.metadata.maneuverable, cdm.object2.metadata.maneuverable}
    with pytest.raises(CdmError, match="RELATIVE_VELOCITY_R: unit \\[m\\] is not a speed"):
        read_cdm(SAMPLES / "AlfanoTestCase01.cdm")


@pytest.mark.parametrize("path", FILES, ids=lambda p: p.name)
def test_sample_round_trips(path):
    cdm = read_cdm(path, lenient=True).cdm
    via_xml = parse_cdm(to_xml(cdm).encode()).cdm
    assert via_xml == cdm
    assert parse_cdm(to_kvn(via_xml).encode()).cdm == cdm
