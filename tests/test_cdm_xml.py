"""The XML lexer (lxml with rmm's safe settings) on edge cases a CDM may hold: values as lxml gives
them, declarations refused wherever they stand, and the fast parser settings (blank text dropped)
against a plain lxml parse of the same bytes, over every XML input we have."""

import pytest

from rmm.cdm import read_cdm, to_xml
from rmm.cdm import xml as X
from rmm.errors import CdmError
from support.cdm_paths import BAD, DATA, ROOT, SAMPLES


def corpus() -> list[tuple[str, bytes, bool]]:
    """(name, bytes, lenient) of every XML input: files, and KVN files converted with to_xml."""
    out = []
    for folder in (DATA, ROOT / "fixtures" / "cdm", BAD):
        for p in sorted(folder.glob("*.xml")):
            out.append((p.name, p.read_bytes(), folder == BAD))
        if folder != BAD:
            for p in sorted(folder.glob("*.kvn")):
                out.append((p.name + ".xml", to_xml(read_cdm(p).cdm).encode(), False))
    if SAMPLES.is_dir():  # the CARA samples (KVN), through to_xml
        for p in sorted(SAMPLES.glob("*.cdm")):
            out.append((p.name + ".xml", to_xml(read_cdm(p, lenient=True).cdm).encode(), True))
    return out


CORPUS = corpus()

CORPUS = corpus()


def lexed(data: bytes):
    try:
        return "tokens", X.lex_xml(data, "f")
    except CdmError as exc:
        return "error", str(exc)


EDGE = [  # (what, body of <cdm version="2.0"> ... </cdm>): things the walk must get exactly right
    ("default namespace", b'<header xmlns="urn:x"><ORIGINATOR>ME</ORIGINATOR></header>'),
    ("prefixed namespace", b'<c:header xmlns:c="urn:x"><c:COMMENT>x</c:COMMENT>'
                           b'<c:MISS_DISTANCE units="m">1</c:MISS_DISTANCE></c:header>'),
    ("namespaced attribute", b'<X xmlns:q="urn:q" q:units="km" units="m">1</X>'
                             b'<Y xmlns:q="urn:q" q:units="km">2</Y>'),
    ("CDATA", b"<ORIGINATOR><![CDATA[ A<B ]]></ORIGINATOR>"),
    ("text then CDATA", b"<ORIGINATOR> A <![CDATA[B]]> C </ORIGINATOR>"),
    ("character references", b"<ORIGINATOR>&#160;x&#xA0;&amp;&lt;</ORIGINATOR>"
                             b'<X units="&#107;m&amp;">1</X>'),
    ("Unicode blank space", "<ORIGINATOR>\u2003\u00a0Zoë\u3000</ORIGINATOR>".encode()),
    ("non-ASCII names", "<Ünknown>1</Ünknown><éléments><X>2</X></éléments>".encode()),
    ("long names and units", b"<" + b"A" * 70 + b' units="' + b"k" * 70 + b'">1</' + b"A" * 70
                             + b"><" + b"A" * 64 + b' units="' + b"k" * 64 + b'">2</' + b"A" * 64
                             + b">"),
    ("empty and blank elements", b'<X/><Y></Y><Z>   </Z><W units="">  </W><V units=" m ">1</V>'),
    ("keyword with children", b"<TCA><X>1</X></TCA><TCA>t<X>1</X></TCA><TCA>  <X/>  </TCA>"),
    ("comment forms", b"<header><COMMENT>a\n  b\r\n c </COMMENT><COMMENT/>"
                      b"<COMMENT><X/></COMMENT><COMMENT>t<X/></COMMENT></header>"),
    ("user defined", b'<segment><data><userDefinedParameters>'
                     b'<USER_DEFINED parameter=" P1 ">v</USER_DEFINED>'
                     b'<USER_DEFINED>w</USER_DEFINED><USER_DEFINED parameter="">u</USER_DEFINED>'
                     b'</userDefinedParameters></data></segment>'),
    ("comments and PIs dropped", b"<X>1<!-- c -->2</X><?pi x?><Y><!-- c --> 3 </Y>"),
    ("mixed content", b"<X>1<b/>2</X><Y>\n<Z>3</Z>\n</Y>"),
    ("deep nesting", b"<a>" * 60 + b"<X>1</X>" + b"</a>" * 60),
    ("many lines", b"\n" * 300 + b"<X>1</X>" + b"\n" * 300 + b"<Y>2</Y>"),
]


def document(body: bytes) -> bytes:
    return b'<?xml version="1.0" encoding="UTF-8"?>\n<cdm version="2.0">\n' + body + b"\n</cdm>"


def test_edge_case_values_as_lxml_gives_them():
    """A few of the edge cases spelled out (independent of either walk's code)."""
    toks = X.lex_xml(document(EDGE[5][1] + EDGE[6][1] + EDGE[4][1]))
    assert (0, "ORIGINATOR", "x\u00a0&<", None, 3) in toks     # NBSP stripped only at the ends
    assert (0, "X", "1", "km&", 3) in toks
    assert (0, "ORIGINATOR", "Zoë", None, 3) in toks
    assert (0, "ORIGINATOR", "A B C", None, 3) in toks


def test_declaration_pre_check_misses_nothing():
    """The '!' pre-check in front of the DOCTYPE/ENTITY scan: declarations after many other '!'
    (comments, CDATA, text) are still refused with the exact message and line."""
    lead = b'<?xml version="1.0"?>\n<!-- !! <!x -->\n'
    for decl, key in ((b"<!DOCTYPE cdm>", "DOCTYPE"), (b"<!ENTITY e 'x'>", "ENTITY"),
                      (b'<!DOCTYPE cdm [<!ENTITY e "x">]>', "DOCTYPE")):
        data = lead + b"!" * 50 + b"\n" + decl + b"\n<cdm version='1.0'><X>!</X></cdm>"
        with pytest.raises(CdmError) as info:
            X.lex_xml(data, "f")
        assert str(info.value).startswith(f"f:4: {key}: {key} declarations are not allowed")
    assert X.lex_xml(b"<cdm version='1.0'><X><![CDATA[<!D]]>!E</X></cdm>")[1][2] == "<!D!E"


def plain_tokens(data: bytes):
    """lex_xml with a plain lxml parser (keeps blank text nodes) instead of the fast one."""
    from lxml import etree

    plain = etree.XMLParser(resolve_entities=False, load_dtd=False, no_network=True,
                            remove_comments=True, remove_pis=True)
    saved = X._get_parser
    X._get_parser = lambda: plain
    try:
        return lexed(data)
    finally:
        X._get_parser = saved


@pytest.mark.parametrize("name, data, lenient", CORPUS, ids=[c[0] for c in CORPUS])
def test_fast_parser_against_plain_parser(name, data, lenient):
    """Dropping blank text nodes (remove_blank_text) changes no token."""
    assert lexed(data) == plain_tokens(data)


def test_corpus_is_all_there():
    assert len(CORPUS) >= 30 + 34
