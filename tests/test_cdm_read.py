"""Reading hand-written CDMs: every value checked against the text of the file (KVN and XML)."""

import re
from datetime import UTC, datetime

import numpy as np
import pytest

from rmm.cdm import parse_cdm, read_cdm, to_kvn, to_xml
from rmm.errors import CdmError
from support.cdm_paths import DATA, SKELETON_KVN, SKELETON_XML


@pytest.fixture
def skeleton_kvn() -> bytes:
    return SKELETON_KVN.read_bytes()


@pytest.fixture
def skeleton_xml() -> bytes:
    return SKELETON_XML.read_bytes()


def test_kvn_values_are_si(skeleton_kvn):
    cdm = parse_cdm(skeleton_kvn, name="s.kvn").cdm
    h, r = cdm.header, cdm.relative
    assert h.version == "1.0" and h.originator == "RMM-TEST" and h.message_id == "RMM_TEST_0001"
    assert h.creation_date == datetime(2026, 12, 14, 12, tzinfo=UTC)
    assert h.comment == ["Hand-written test CDM for the rmm reader (not a real event)"]
    assert r.tca == datetime(2026, 12, 16, 3, 4, 5, 123456, tzinfo=UTC)
    assert r.miss_distance == 111.803 and r.relative_speed == 12509.596
    assert np.array_equal(r.relative_position_rtn, [100.0, 0.0, 50.0])
    assert np.array_equal(r.relative_velocity_rtn, [0.0, -10500.0, 6800.0])
    assert r.collision_probability == 1.234e-05
    assert r.collision_probability_method == "FOSTER-1992"
    assert r.comment == ["HBR = 10 [m]"]
    assert cdm.comment_hbr == 10.0 and cdm.object1.data.comment_hbr == 10.0
    m1, d1 = cdm.object1.metadata, cdm.object1.data
    assert m1.object == "OBJECT1" and m1.object_designator == "99001"
    assert m1.ref_frame == "EME2000" and m1.maneuverable == "YES"
    assert cdm.object2.metadata.maneuverable == "N/A"
    assert np.array_equal(d1.state, [7000e3, 0, 0, 0, 7500.0, 0])
    assert d1.recommended_od_span == 2.5 * 86400 and d1.obs_used == 118
    assert d1.mass == 450.0 and d1.hbr is None
    c = d1.covariance_rtn
    assert c.shape == (6, 6) and np.array_equal(c, c.T)
    assert c[0, 0] == 400.0 and c[1, 0] == -150.0 and c[5, 4] == -2.0e-06 and c[5, 5] == 1e-4
    assert d1.covariance_rtn_9x9 is None
    assert cdm.object2.data.comment == ["OD of the secondary from the public catalogue"]


def test_xml_v2_values(skeleton_xml):
    res = parse_cdm(skeleton_xml, name="s.xml")
    cdm = res.cdm
    assert cdm.header.version == "2.0"
    assert cdm.header.creation_date == datetime(2026, 12, 14, 12, 0, 0, 500000, tzinfo=UTC)
    assert cdm.header.message_for is None  # empty optional element: absent, with a warning
    assert res.warnings[0] == "s.xml:8: MESSAGE_FOR: empty value of an optional keyword: taken " \
                              "as absent"
    r = cdm.relative
    assert r.miss_distance == pytest.approx(111.803, rel=1e-15)  # 0.111803 km, never 0.11 m
    assert any("MISS_DISTANCE: unit [km] converted to m" in w for w in res.warnings)
    assert res.warnings[1].startswith("s.xml:17: MISS_DISTANCE:")
    assert r.tca.microsecond == 123457  # 7 digits rounded to the microsecond
    assert r.conjunction_id == "EVT-2026-0042" and r.collision_max_probability == 3.1e-4
    assert r.approach_angle == 123.4
    assert cdm.comment_hbr == 12.0  # "HBR = 0.012 [km]"
    d1, d2 = cdm.object1.data, cdm.object2.data
    assert cdm.object1.metadata.object_name == "TESTSAT-1 & CO"
    assert d1.hbr == 5.0 and d2.hbr == 1.0
    assert d1.apoapsis_altitude == 640.5e3
    assert d1.covariance_extra_rows == ("CDRG",)
    m9 = d1.covariance_rtn_9x9
    assert m9[6, 0] == 0.1 and m9[0, 6] == 0.1 and m9[6, 6] == 1e-3 and m9[7, 7] == 0.0
    assert np.array_equal(m9[:6, :6], d1.covariance_rtn)
    assert np.array_equal(d1.covariance_xyz, d1.covariance_rtn)
    assert d1.user_defined == {"OPS_PRIORITY": "HIGH"}
    # one attribute per array keyword too (SI)
    assert r.relative_position_n == 50.0 and d1.x == 7000e3 and d1.y_dot == 7500.0
    assert d1.ct_r == -150.0 and d1.cdrg_drg == 1e-3 and d1.csrp_r is None and d1.cx_x == 400.0
    assert d2.cr_r is None
    assert d2.covariance_rtn is None and d2.area_pc is None  # NaN -> None
    assert cdm.object2.metadata.covariance_method == "DEFAULT"


@pytest.mark.parametrize("name", ["skeleton_v1.kvn", "skeleton_v2.xml"])
def test_round_trips_are_exact(name):
    cdm = read_cdm(DATA / name).cdm
    via_xml = parse_cdm(to_xml(cdm).encode()).cdm
    via_kvn = parse_cdm(to_kvn(via_xml).encode()).cdm
    assert cdm == via_xml == via_kvn
    assert to_kvn(via_kvn) == to_kvn(cdm)


def test_crlf_bom_blank_lines_and_tight_columns(skeleton_kvn):
    ref = parse_cdm(skeleton_kvn).cdm
    text = re.sub(r"(?m)^(\w+) +=  *", r"\1=", skeleton_kvn.decode()).replace("\n", "\r\n\r\n")
    other = parse_cdm(b"\xef\xbb\xbf" + text.encode()).cdm
    assert other == ref


def test_day_of_year_and_z(skeleton_kvn):
    text = skeleton_kvn.decode().replace("2026-12-16T03:04:05.123456", "2026-350T03:04:05.123456Z")
    assert parse_cdm(text.encode()).cdm.relative.tca == datetime(2026, 12, 16, 3, 4, 5, 123456,
                                                                tzinfo=UTC)


def test_file_too_big_refused_before_parsing(tmp_path):
    p = tmp_path / "big.kvn"
    p.write_bytes(b"CCSDS_CDM_VERS = 1.0\n" + b"COMMENT x\n" * 200)
    with pytest.raises(CdmError, match="over the 1000-byte limit"):
        read_cdm(p, max_bytes=1000)


def test_xml_comments_stay_in_their_section(skeleton_xml):
    text = skeleton_xml.decode()
    text = text.replace("      </metadata>\n      <data>\n        <odParameters>",
                        "        <COMMENT>end of meta</COMMENT>\n      </metadata>\n      <data>\n"
                        "        <COMMENT>start of data</COMMENT>\n        <odParameters>", 1)
    text = text.replace("    </relativeMetadataData>",
                        "      <COMMENT>end of relative</COMMENT>\n    </relativeMetadataData>")
    text = text.replace("      </data>\n    </segment>",
                        "        <COMMENT>end of data 1</COMMENT>\n      </data>\n"
                        "    </segment>", 1)
    cdm = parse_cdm(text.encode()).cdm
    assert cdm.relative.comment == ["HBR = 0.012 [km]", "end of relative"]
    assert cdm.object1.metadata.comment == ["primary", "end of meta"]
    assert cdm.object1.data.comment == ["start of data", "end of data 1"]
    assert cdm.object2.metadata.comment == []
    again = parse_cdm(to_kvn(cdm).encode()).cdm
    assert again == cdm and parse_cdm(to_xml(again).encode()).cdm == cdm


def test_kvn_comments_before_object_close_the_section_before(skeleton_kvn):
    cdm = parse_cdm(skeleton_kvn).cdm
    assert cdm.relative.comment == ["HBR = 10 [m]"]  # written just before OBJECT = OBJECT1
    assert cdm.object2.data.comment == ["OD of the secondary from the public catalogue"]


def test_model_equality_sees_differences(skeleton_kvn):
    a = parse_cdm(skeleton_kvn).cdm
    b = parse_cdm(skeleton_kvn).cdm
    assert a == b
    b.object2.data.covariance_rtn[5, 5] += 1e-12
    assert a != b
    c = parse_cdm(skeleton_kvn.replace(b"OBS_USED                            = 118",
                                       b"OBS_USED                            = 117")).cdm
    assert a != c


FIXTURES = sorted((DATA.parents[2] / "fixtures" / "cdm").glob("*.kvn")) + sorted(
    (DATA.parents[2] / "fixtures" / "cdm").glob("*.xml"))


@pytest.mark.skipif(not FIXTURES, reason="no scenario fixtures in fixtures/cdm")
@pytest.mark.parametrize("path", FIXTURES, ids=lambda p: p.name)
def test_scenario_fixtures_read_strict_and_round_trip(path):
    res = read_cdm(path)
    assert res.warnings == []
    cdm = res.cdm
    assert parse_cdm(to_xml(cdm).encode()).cdm == cdm
    assert parse_cdm(to_kvn(cdm).encode()).cdm == cdm


def test_read_cdm_file_kinds(tmp_path):
    """read_cdm reads with os.open / os.read: a directory, a missing file, a pipe and an open
    descriptor behave as with open()."""
    import os
    import threading

    with pytest.raises(CdmError, match="is a directory, not a CDM file"):
        read_cdm(tmp_path)
    with pytest.raises(CdmError, match="no such file"):
        read_cdm(tmp_path / "missing.kvn")
    data = SKELETON_KVN.read_bytes()
    want = parse_cdm(data).cdm
    fifo = tmp_path / "pipe.kvn"
    os.mkfifo(fifo)

    def write() -> None:
        with open(fifo, "wb") as f:
            for i in range(0, len(data), 1000):  # in pieces: short reads
                f.write(data[i:i + 1000])
                f.flush()

    writer = threading.Thread(target=write)
    writer.start()
    assert read_cdm(fifo).cdm == want
    writer.join()
    fd = os.open(SKELETON_KVN, os.O_RDONLY)
    assert read_cdm(fd).cdm == want
    with pytest.raises(OSError):
        os.fstat(fd)  # closed by read_cdm
