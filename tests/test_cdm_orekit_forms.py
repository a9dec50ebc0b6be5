"""Three forms that Orekit's CDM parser reads (issue 14, item 2) and rmm used to refuse or lose:

- an empty value of an optional keyword: absent (Orekit since its issue 1319), with a warning, in
  both readings; written back empty. An empty mandatory value stays an error
  (fixtures/cdm/bad/empty_mandatory_value.kvn);
- COLLISION_PERCENTILE = 50 51 52: in CDM 2.0 a list of integers (Orekit issue 940);
- a CDM 2.0 keyword in a message labelled CCSDS_CDM_VERS = 1.0: read with a warning by the lenient
  reading (rmm assess's default), refused by the strict one (rmm validate).

Each is read from KVN and XML and written back as given: to_kvn / to_xml of the model read again
give the same model, and the keyword is in the written text with its value.
"""

from __future__ import annotations

import re

import pytest

from rmm.cdm import parse_cdm, to_kvn, to_xml
from rmm.errors import CdmError
from support.cdm_paths import SKELETON_KVN, SKELETON_XML

KVN = SKELETON_KVN.read_text()
XML = SKELETON_XML.read_text()


def _kvn_line(key: str, value: str) -> str:
    return f"{key:<36}= {value}".rstrip()


def _replace_kvn(text: str, key: str, line: str, nth: int = 1) -> str:
    lines = text.splitlines()
    hits = [i for i, ln in enumerate(lines) if ln.split("=")[0].strip() == key]
    lines[hits[nth - 1]] = line
    return "\n".join(lines) + "\n"


def _round_trips(cdm, lenient: bool):
    for text in (to_kvn(cdm), to_xml(cdm)):
        again = parse_cdm(text.encode(), name="again", lenient=lenient).cdm
        assert again == cdm
    return to_kvn(cdm), to_xml(cdm)


@pytest.mark.parametrize("lenient", [False, True])
def test_empty_optional_value_is_absent_with_a_warning_and_written_back(lenient):
    kvn = _replace_kvn(KVN, "MASS", "MASS                                =")
    res = parse_cdm(kvn.encode(), name="e.kvn", lenient=lenient)
    line = kvn.splitlines().index("MASS                                =") + 1
    assert res.cdm.object1.data.mass is None
    assert f"e.kvn:{line}: MASS: empty value of an optional keyword: taken as absent" in \
        res.warnings
    k, x = _round_trips(res.cdm, lenient)
    assert "\nMASS                               =\n" in k and "<MASS></MASS>" in x
    # XML: an empty element, and the self-closed form
    for form in ('<MASS units="kg"></MASS>', "<MASS/>"):
        xml = re.sub(r'<MASS units="kg">[^<]*</MASS>', form, XML, count=1)
        res = parse_cdm(xml.encode(), name="e.xml", lenient=lenient)
        assert res.cdm.object1.data.mass is None
        assert any(": MASS: empty value of an optional keyword" in w for w in res.warnings)
        _round_trips(res.cdm, lenient)


def test_empty_mandatory_value_stays_an_error():
    kvn = _replace_kvn(KVN, "ORIGINATOR", "ORIGINATOR                          =")
    for lenient in (False, True):
        with pytest.raises(CdmError, match="ORIGINATOR: empty value$"):
            parse_cdm(kvn.encode(), name="e.kvn", lenient=lenient)


@pytest.mark.parametrize("lenient", [False, True])
def test_collision_percentile_is_a_list_of_integers_in_cdm_2(lenient):
    xml = XML.replace("</TCA>", "</TCA>\n      <COLLISION_PERCENTILE>50 51 52</COLLISION_PERCENTILE>", 1)
    cdm = parse_cdm(xml.encode(), name="p.xml", lenient=lenient).cdm
    assert cdm.relative.collision_percentile == [50, 51, 52]
    k, x = _round_trips(cdm, lenient)
    assert re.search(r"^COLLISION_PERCENTILE +=  ?50 51 52$", k, re.M)
    assert "<COLLISION_PERCENTILE>50 51 52</COLLISION_PERCENTILE>" in x
    kvn2 = to_kvn(cdm).replace("= 50 51 52", "= 75")
    assert parse_cdm(kvn2.encode(), lenient=lenient).cdm.relative.collision_percentile == [75]
    with pytest.raises(CdmError, match=r"COLLISION_PERCENTILE: '50 5x' is not an integer or a "
                                       r"list of integers"):
        parse_cdm(to_kvn(cdm).replace("= 50 51 52", "= 50 5x").encode(), lenient=lenient)


def test_cdm_2_keyword_in_a_1_0_message_read_with_a_warning_and_written_back():
    kvn = _replace_kvn(KVN, "OBJECT_TYPE", "OBJECT_TYPE                         = PAYLOAD\n"
                       + _kvn_line("COVARIANCE_SOURCE", "HAC Covariance"))
    with pytest.raises(CdmError, match="COVARIANCE_SOURCE: CDM 2.0 keyword in a "
                                       "CCSDS_CDM_VERS = 1.0 message$"):
        parse_cdm(kvn.encode(), name="v.kvn")
    res = parse_cdm(kvn.encode(), name="v.kvn", lenient=True)
    cdm = res.cdm
    assert cdm.header.version == "1.0"
    assert cdm.object1.metadata.covariance_source == "HAC Covariance"
    assert any(w.endswith("COVARIANCE_SOURCE: CDM 2.0 keyword in a CCSDS_CDM_VERS = 1.0 message")
               for w in res.warnings)
    k, x = _round_trips(cdm, lenient=True)
    assert "CCSDS_CDM_VERS                     = 1.0" in k
    assert re.search(r"^COVARIANCE_SOURCE +=  ?HAC Covariance$", k, re.M)
    assert 'version="1.0"' in x and "<COVARIANCE_SOURCE>HAC Covariance</COVARIANCE_SOURCE>" in x
