"""Unit tests of the lexers, units and times, against hand-worked expectations."""

from datetime import UTC, datetime

import pytest

from rmm.cdm import parse_cdm
from rmm.cdm.kvn import lex_kvn
from rmm.cdm.times import fast_time, parse_time
from rmm.cdm.tokens import COMMENT, KEY, SECTION_END, SECTION_START, Token
from rmm.cdm.units import convert_factor, describe, normalise
from rmm.cdm.xml import lex_xml
from rmm.errors import CdmError


def test_kvn_tokens_lines_units_comments():
    text = ("CCSDS_CDM_VERS = 1.0\r\n\r\nCOMMENT  hello = world [x]\r\n"
            "MISS_DISTANCE                      =0.060     [ km ]  \r\n"
            "RESIDUALS_ACCEPTED =85.4 [\nOBJECT_NAME = SAT [A]\nCOMMENT\n")
    toks = [Token(*t) for t in lex_kvn(text)]
    assert toks == [
        Token(KEY, "CCSDS_CDM_VERS", "1.0", None, 1),
        Token(COMMENT, "COMMENT", "hello = world [x]", None, 3),
        Token(KEY, "MISS_DISTANCE", "0.060", "km", 4),
        Token(KEY, "RESIDUALS_ACCEPTED", "85.4", "[", 5),
        Token(KEY, "OBJECT_NAME", "SAT", "A", 6),
        Token(COMMENT, "COMMENT", "", None, 7),
    ]


def test_kvn_line_without_equals_is_an_error():
    with pytest.raises(CdmError, match=r"^f:2: GARBAGE: line is not"):
        lex_kvn("CCSDS_CDM_VERS = 1.0\nGARBAGE here\n", "f")


def test_kvn_control_character_refused():
    with pytest.raises(CdmError, match=r"^f:2: FILE: control character 0x0c"):
        lex_kvn("A = 1\nB = \x0c2\n", "f")


def test_xml_tokens():
    data = (b'<?xml version="1.0"?>\n<cdm xmlns="urn:x" id="CCSDS_CDM_VERS" version="2.0">\n'
            b'<header><COMMENT> c </COMMENT>\n<ORIGINATOR>ME</ORIGINATOR>'
            b'<MESSAGE_FOR/></header>\n<body><segment><data><userDefinedParameters>\n'
            b'<USER_DEFINED parameter="P1">v</USER_DEFINED></userDefinedParameters>\n'
            b'<X units="">1</X></data></segment></body></cdm>')
    toks = [Token(*t) for t in lex_xml(data)]
    assert toks[0] == Token(KEY, "CCSDS_CDM_VERS", "2.0", None, 2)
    assert Token(COMMENT, "COMMENT", "c", "H", 3) in toks  # unit field: the section holding it
    assert Token(KEY, "ORIGINATOR", "ME", None, 4) in toks
    assert Token(KEY, "MESSAGE_FOR", "", None, 4) in toks
    assert Token(KEY, "USER_DEFINED_P1", "v", None, 6) in toks
    assert Token(KEY, "X", "1", "", 7) in toks
    assert Token(SECTION_START, "header", "", None, 3) in toks
    assert all(t.kind != SECTION_END for t in toks)


def test_units():
    assert convert_factor("km", "m") == 1000.0
    assert convert_factor("m", "km") == 1e-3
    assert convert_factor("km**2/s", "m**2/s") == 1e6
    assert convert_factor("d", "s") == 86400.0
    assert convert_factor("kg", "m") is None
    assert convert_factor("m", "m/s") is None
    assert convert_factor("furlong", "m") is None
    assert normalise("m ^2") == "m**2"
    assert normalise("KM") == "km" and normalise("M/S") == "m/s"
    assert describe("m/s") == "a speed (standard m/s)"


@pytest.mark.parametrize("text, expected", [
    ("2010-04-30T23:59:59.5", datetime(2010, 4, 30, 23, 59, 59, 500000, tzinfo=UTC)),
    ("2010-120T23:59:59.5Z", datetime(2010, 4, 30, 23, 59, 59, 500000, tzinfo=UTC)),
    ("2024-060T00:00:00", datetime(2024, 2, 29, tzinfo=UTC)),        # leap year, day 60
    ("2023-060T00:00:00", datetime(2023, 3, 1, tzinfo=UTC)),
    ("2024-366T12:00:00.000001", datetime(2024, 12, 31, 12, 0, 0, 1, tzinfo=UTC)),
    ("2010-12-31T23:59:59.99999951", datetime(2011, 1, 1, tzinfo=UTC)),  # rounds up, carries
    ("2010-12-31T23:59:59.1234564", datetime(2010, 12, 31, 23, 59, 59, 123456, tzinfo=UTC)),
])
def test_times(text, expected):
    assert parse_time(text) == expected
    f = fast_time(text)
    assert f is None or f == expected


@pytest.mark.parametrize("text", ["2010-04-31T00:00:00", "2010-02-29T00:00:00",
                                  "2010-366T00:00:00", "2010-000T00:00:00",
                                  "2010-04-30T24:00:00", "2010-04-30T23:60:00",
                                  "2010-04-30 23:00:00", "2010-4-30T23:00:00",
                                  "2010-04-30T23:00", "20100430T230000", "2010-04-30T23:00:00.",
                                  "2010-04-30T23:00:00.5+01:00", "２０１０-04-30T23:00:00",
                                  "2010-04-30T23:00:60"])
def test_impossible_or_malformed_times(text):
    with pytest.raises(ValueError):
        parse_time(text)
    assert fast_time(text) is None


def test_impossible_date_names_the_key():
    text = ("CCSDS_CDM_VERS = 1.0\nCREATION_DATE = 2010-04-31T00:00:00\n")
    with pytest.raises(CdmError, match=r"^f:2: CREATION_DATE: impossible date/time"):
        parse_cdm(text.encode(), name="f")
