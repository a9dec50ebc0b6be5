"""Crafted XML CDMs for tests/test_cdm_xml_scan.py (a helper module, not a test file).

Each case is a valid CDM (a fixture through to_xml) with ONE local change: an XML 1.0 /
Namespaces well-formedness or namespace violation, something outside the strict scanner's subset,
or a valid variation it should read exactly as lxml does. `expect` says what the scanner
(rmm.cdm._xml_fast, `X._c_scan`) must do with it besides giving lxml's outcome:
  TAKE  a valid CDM inside the subset: the scanner reads it itself (returns a Cdm)
  BAIL  outside the subset, or not well-formed: the scanner hands it back (None or CdmError)
  None  either is fine (the differential check alone decides)
The expectations come from XML 1.0 (5th ed.), Namespaces in XML 1.0 (3rd ed.) and the scanner's
stated subset, not from any reader's output; the outcomes are compared with lxml's.
"""

from __future__ import annotations

import random

from cdm_paths import ROOT, SKELETON_XML
from rmm.cdm import read_cdm, to_xml

TAKE, BAIL = "take", "bail"

BASE = to_xml(read_cdm(ROOT / "fixtures" / "cdm" / "leo_high_pc.kvn").cdm).encode()
# a CDM 2.0 message with a USER_DEFINED parameter (its one '&amp;' taken out: '&' is outside
# the subset)
V2 = to_xml(read_cdm(SKELETON_XML).cdm).encode().replace(b" &amp; ", b" and ")

DECL = b'<?xml version="1.0" encoding="UTF-8"?>\n'
ROOT_TAG = b'<cdm id="CCSDS_CDM_VERS" version="1.0">'
ORIG = b"<ORIGINATOR>CSPOC</ORIGINATOR>"
MD = b'<MISS_DISTANCE units="m">70.351</MISS_DISTANCE>'
MD_KM = b'<MISS_DISTANCE units="km">0.070351</MISS_DISTANCE>'  # valid, and warns with its line
OBJN = b"<OBJECT_NAME>RMM-EO-3</OBJECT_NAME>"
HCOM = b"<COMMENT>HBR = 20.0 [m]</COMMENT>"
UD = b'<USER_DEFINED parameter="OPS_PRIORITY">HIGH</USER_DEFINED>'
XML_NS = b"http://www.w3.org/XML/1998/namespace"
XMLNS_NS = b"http://www.w3.org/2000/xmlns/"

assert BASE.startswith(DECL + ROOT_TAG) and BASE.endswith(b"</cdm>\n")
assert all(BASE.count(s) == 1 for s in (ORIG, MD, HCOM)) and V2.count(UD) == 1
assert b"&" not in V2


def sub(old: bytes, new: bytes, data: bytes = BASE) -> bytes:
    """`data` with the first `old` replaced by `new` (old must be there)."""
    assert old in data, old
    return data.replace(old, new, 1)


def after(anchor: bytes, extra: bytes, data: bytes = BASE) -> bytes:
    return sub(anchor, anchor + extra, data)


def body(extra: bytes) -> bytes:
    """`extra` inserted in <body>, after the header."""
    return after(b"</header>", extra)


def nest(levels: int) -> bytes:
    """`levels` nested <a> elements in the body (depth of the innermost: levels + 2)."""
    return body(b"<a>" * levels + b"</a>" * levels)


def md(tag_open: bytes) -> bytes:
    """MISS_DISTANCE (in km: a warning carrying its line) with the start tag written `tag_open`."""
    return sub(MD, tag_open + b"0.070351</MISS_DISTANCE>")


def decl(new: bytes) -> bytes:
    return sub(DECL, new)


def root(new: bytes) -> bytes:
    return sub(ROOT_TAG, new)


def attrs(n: int, prefix: bytes = b"a") -> bytes:
    return b"".join(b' %s%d="v%d"' % (prefix, i, i) for i in range(n))


LONG = b"N" * 1000
# the unchanged fixtures, and valid variations (the scanner must read those marked TAKE itself)
VALID: list[tuple[str, bytes, str | None]] = [
    ("fixture as is", BASE, TAKE),
    ("cdm 2.0 with user defined", V2, TAKE),
    ("no xml declaration", BASE[len(DECL):], TAKE),
    ("decl lower-case utf-8", decl(b'<?xml version="1.0" encoding="utf-8"?>\n'), TAKE),
    ("decl mixed-case Utf-8", decl(b'<?xml version="1.0" encoding="Utf-8"?>\n'), TAKE),
    ("decl standalone yes", decl(b'<?xml version="1.0" encoding="UTF-8" standalone="yes"?>\n'),
     TAKE),
    ("decl standalone no", decl(b'<?xml version="1.0" encoding="UTF-8" standalone="no"?>\n'),
     TAKE),
    ("decl without encoding", decl(b'<?xml version="1.0"?>\n'), None),
    ("decl single quotes", decl(b"<?xml version='1.0' encoding='UTF-8'?>\n"), None),
    ("decl spaces around =", decl(b'<?xml version = "1.0"  encoding =\t"UTF-8" ?>\n'), None),
    ("decl split over lines", decl(b'<?xml\nversion="1.0"\nencoding="UTF-8"\n?>\n'), None),
    ("crlf file", BASE.replace(b"\n", b"\r\n"), TAKE),
    ("crlf file, warning line", md(b'<MISS_DISTANCE units="km">').replace(b"\n", b"\r\n"),
     TAKE),
    ("mixed crlf and lf", BASE.replace(b"\n", b"\r\n", 40), TAKE),
    ("single-quoted attributes", BASE.replace(b'"m"', b"'m'"), TAKE),
    ("spaces around =", sub(MD, b'<MISS_DISTANCE units = "m">70.351</MISS_DISTANCE>'), TAKE),
    ("tab and newline around =", md(b"<MISS_DISTANCE\tunits\t=\n'km'\t>"), TAKE),
    ("space before >", sub(ORIG, b"<ORIGINATOR >CSPOC</ORIGINATOR >"), TAKE),
    ("newline in end tag", sub(ORIG, b"<ORIGINATOR>CSPOC</ORIGINATOR\n>"), TAKE),
    ("tab in start tag", md(b'<MISS_DISTANCE\tunits="km"\t>'), TAKE),
    ("multi-line start tag: line of '>'", md(b'<MISS_DISTANCE\n  units="km"\n\n>'), TAKE),
    ("multi-line start tag: crlf", md(b'<MISS_DISTANCE\r\n units="km"\r\n>'), TAKE),
    ("newline before attribute: line", md(b'<MISS_DISTANCE\nunits="km">'), TAKE),
    ("newline after = : line", md(b'<MISS_DISTANCE units=\n"km">'), TAKE),
    ("two warnings on two lines", sub(b'<SCREEN_VOLUME_X units="m">2000.0',
                                      b'<SCREEN_VOLUME_X\nunits="km">2.0',
                                      md(b'<MISS_DISTANCE\n\nunits="km">')), TAKE),
    ("multi-line comment before a warning", md(b'<!-- one\ntwo\n\nthree -->'
                                               b'<MISS_DISTANCE units="km">'), TAKE),
    ("comment between elements", after(ORIG, b"<!-- a comment -->"), TAKE),
    ("comments everywhere between elements", BASE.replace(b">\n", b"><!--c-->\n"), TAKE),
    ("empty comment", after(ORIG, b"<!---->"), TAKE),
    ("comment with single dashes", after(ORIG, b"<!-- - a-b -x- -->"), TAKE),
    ("comment with < and >", after(ORIG, b"<!-- <X> </cdm> a>b -->"), None),
    ("comment with ]]>", after(ORIG, b"<!-- ]]> -->"), None),
    ("comment before the root", sub(ROOT_TAG, b"<!-- c -->\n" + ROOT_TAG), None),
    ("comment after the root", BASE + b"<!-- c -->\n", None),
    ("comment inside leaf text", sub(ORIG, b"<ORIGINATOR>CS<!-- c -->POC</ORIGINATOR>"), None),
    ("comment as the only leaf content", sub(OBJN, b"<OBJECT_NAME><!--c--></OBJECT_NAME>"),
     None),
    ("blank around comment in leaf", sub(OBJN, b"<OBJECT_NAME> <!--c--> RMM-EO-3 "
                                               b"</OBJECT_NAME>"), None),
    ("> in text", sub(OBJN, b"<OBJECT_NAME>RMM>EO-3</OBJECT_NAME>"), TAKE),
    ("]] and ]> in text", sub(OBJN, b"<OBJECT_NAME>R]]M]>EO-3</OBJECT_NAME>"), TAKE),
    ("> in attribute value", md(b'<MISS_DISTANCE x="A>B" units="km">'), TAKE),
    ("> in units value", md(b'<MISS_DISTANCE units="k>m">'), None),
    ("]]> in attribute value", md(b'<MISS_DISTANCE x="A]]>B" units="km">'), None),
    ("' inside double quotes", md(b"<MISS_DISTANCE x=\"A'B\" units=\"km\">"), TAKE),
    ('" inside single quotes', md(b"<MISS_DISTANCE x='A\"B' units='km'>"), TAKE),
    ("/> inside an attribute value", md(b'<MISS_DISTANCE x="/>" units="km">'), TAKE),
    ("= inside an attribute value", md(b'<MISS_DISTANCE x="a=b" units="km">'), TAKE),
    ("tab in attribute value", sub(UD, b'<USER_DEFINED parameter="A\tB">H</USER_DEFINED>', V2),
     None),
    ("newline in attribute value", sub(UD, b'<USER_DEFINED parameter="A\nB">H</USER_DEFINED>',
                                       V2), None),
    ("crlf in attribute value", sub(UD, b'<USER_DEFINED parameter="A\r\nB">H</USER_DEFINED>',
                                    V2), None),
    ("tab in units value", md(b'<MISS_DISTANCE units="k\tm">'), None),
    ("newline in id value", root(b'<cdm id="CCSDS_CDM_VERS\n" version="1.0">'), None),
    ("newline in version value", root(b'<cdm id="CCSDS_CDM_VERS" version="\n1.0">'), None),
    ("crlf inside a text value", sub(OBJN, b"<OBJECT_NAME>RMM\r\nEO-3</OBJECT_NAME>"), None),
    ("crlf inside a comment", sub(HCOM, b"<COMMENT>HBR = 20.0\r\n [m]</COMMENT>"), None),
    ("tab inside a text value", sub(OBJN, b"<OBJECT_NAME>\tRMM\tEO-3\t</OBJECT_NAME>"), TAKE),
    ("self-closing with space", sub(b"<OBJECT_NAME>RMM-EO-3</OBJECT_NAME>",
                                    b"<OBJECT_NAME />"), None),
    ("self-closing", sub(OBJN, b"<OBJECT_NAME/>"), None),
    ("empty element", sub(OBJN, b"<OBJECT_NAME></OBJECT_NAME>"), None),
    ("blank element", sub(OBJN, b"<OBJECT_NAME>  \t </OBJECT_NAME>"), None),
    ("blank element with newline", sub(OBJN, b"<OBJECT_NAME>\n</OBJECT_NAME>"), None),
    ("self-closing comment", sub(HCOM, b"<COMMENT/>"), None),
    ("blank comment", sub(HCOM, b"<COMMENT>   </COMMENT>"), None),
    ("multi-line comment text", sub(HCOM, b"<COMMENT>HBR = 20.0 [m]\n  second\n</COMMENT>"),
     None),
    ("self-closing container", body(b"<relativeStateVector/>"), None),
    ("unknown element with digits . - _", after(ORIG, b"<X.Y-Z_1>1</X.Y-Z_1>"), None),
    ("unknown element, lenient warning line", after(ORIG, b"\n<UNKNOWN_KEY\n>1</UNKNOWN_KEY>"),
     None),
    ("element name starting with xml", after(ORIG, b"<xmlX>1</xmlX>"), None),
    ("attribute named xmlnsX (not a declaration)", md(b'<MISS_DISTANCE xmlnsX="u" '
                                                      b'units="km">'), None),
    ("mixed content: child in leaf", sub(OBJN, b"<OBJECT_NAME>RMM<b/>EO-3</OBJECT_NAME>"),
     None),
    ("only a child in leaf", sub(OBJN, b"<OBJECT_NAME><b>RMM</b></OBJECT_NAME>"), None),
    ("text in a container", sub(b"<header>", b"<header>junk")[0:], None),
    ("xml:space preserve", sub(b"<header>", b'<header xml:space="preserve">'), None),
    ("xml:lang attribute", sub(b"<header>", b'<header xml:lang="en">'), None),
    ("xmlns:xml bound to its own URI", sub(b"<header>", b'<header xmlns:xml="%s">' % XML_NS),
     None),
    ("default namespace on root", root(b'<cdm xmlns="urn:ccsds" id="CCSDS_CDM_VERS" '
                                       b'version="1.0">'), TAKE),
    ("default namespace on a leaf", md(b'<MISS_DISTANCE xmlns="urn:x" units="km">'), None),
    ("default namespace undeclared again", sub(b"<header>", b'<header xmlns="">'), None),
    ("declared prefixed attribute, no units", md(b'<MISS_DISTANCE xmlns:q="urn:q" '
                                                 b'q:units="km">'), None),
    ("declared prefixed and plain units", md(b'<MISS_DISTANCE xmlns:q="urn:q" q:units="m" '
                                             b'units="km">'), None),
    ("prefix declared after its use", md(b'<MISS_DISTANCE q:x="1" xmlns:q="urn:q" '
                                         b'units="km">'), None),
    ("prefix declared on an ancestor", sub(b"<body>", b'<body xmlns:q="urn:q">',
                                           md(b'<MISS_DISTANCE q:x="1" units="km">')), None),
    ("prefix rebound away from the URI of another prefix",
     sub(b"<body>", b'<body xmlns:a="urn:u">', md(b'<MISS_DISTANCE xmlns:a="urn:v" '
                                                b'xmlns:b="urn:u" a:k="1" b:k="2" units="km">')),
     None),
    ("prefix rebound on a child", sub(b"<body>", b'<body xmlns:q="urn:a">',
                                      md(b'<MISS_DISTANCE xmlns:q="urn:b" q:x="1" units="km">')),
     None),
    ("same local name, two URIs", md(b'<MISS_DISTANCE xmlns:a="urn:a" xmlns:b="urn:b" a:k="1" '
                                     b'b:k="2" units="km">'), None),
    ("prefixed version only on root", root(b'<cdm xmlns:p="urn:p" id="CCSDS_CDM_VERS" '
                                           b'p:version="1.0">'), None),
    ("version with blanks", root(b'<cdm id="CCSDS_CDM_VERS" version=" 1.0 ">'), TAKE),
    ("root without id", root(b'<cdm version="1.0">'), TAKE),
    ("root with wrong id", root(b'<cdm id="CDM" version="1.0">'), None),
    ("root without version", root(b'<cdm id="CCSDS_CDM_VERS">'), None),
    ("root upper case", root(b'<CDM id="CCSDS_CDM_VERS" version="1.0">').replace(
        b"</cdm>", b"</CDM>"), None),
    ("root self-closing", DECL + b'<cdm id="CCSDS_CDM_VERS" version="1.0"/>\n', None),
    ("attribute on a container", sub(b"<header>", b'<header units="m">'), None),
    ("20+ attributes", md(b"<MISS_DISTANCE" + attrs(25) + b' units="km">'), None),
    ("200 attributes", md(b"<MISS_DISTANCE" + attrs(200) + b' units="km">'), None),
    ("2000 attributes", md(b"<MISS_DISTANCE" + attrs(2000) + b' units="km">'), None),
    ("30 prefixed attributes", md(b'<MISS_DISTANCE xmlns:q="urn:q"' + attrs(30, b"q:a")
                                  + b' units="km">'), None),
    ("deep nesting 60", nest(60), None),
    ("nesting to depth 255", nest(253), None),
    ("nesting to depth 256", nest(254), None),
    ("nesting to depth 257", nest(255), None),
    ("long element name", after(ORIG, b"<" + LONG + b">1</" + LONG + b">"), None),
    ("long attribute name", md(b"<MISS_DISTANCE " + LONG + b'="1" units="km">'), None),
    ("long attribute value", md(b'<MISS_DISTANCE x="' + b"v" * 100_000 + b'" units="km">'),
     None),
    ("long text value", sub(HCOM, b"<COMMENT>" + b"t" * 100_000 + b"</COMMENT>"), None),
    ("name of 50000 chars (libxml2 limit)", after(ORIG, b"<" + b"N" * 50_000 + b"/>"), None),
    ("many lines then a warning", md(b"\n" * 70_000 + b'<MISS_DISTANCE units="km">'), None),
    ("many blank lines", BASE.replace(b"\n", b"\n\n\n"), TAKE),
    ("blank lines before the root (no decl)", b"\n\n  \n" + BASE[len(DECL):], None),
    ("utf-8 BOM", b"\xef\xbb\xbf" + BASE, TAKE),
    ("empty attribute value", md(b'<MISS_DISTANCE x="" units="km">'), TAKE),
    ("blank attribute value", md(b'<MISS_DISTANCE x=" " units="km">'), TAKE),
    ("--> in attribute value", md(b'<MISS_DISTANCE x="-->" units="km">'), TAKE),
    ("?> in attribute value", md(b'<MISS_DISTANCE x="?>" units="km">'), TAKE),
    ("--> and ?> in text", sub(OBJN, b"<OBJECT_NAME>RMM-->EO?>3</OBJECT_NAME>"), TAKE),
    ("space before > of root", root(b'<cdm id="CCSDS_CDM_VERS" version="1.0" >'), TAKE),
    ("space in root end tag", BASE.replace(b"</cdm>", b"</cdm  >"), TAKE),
    ("text in the root", sub(b"<header>", b"junk<header>"), None),
    ("text in the body after the segments", BASE.replace(b"</body>", b"junk</body>"), None),
    ("xml:space preserve on a blank leaf", sub(OBJN, b'<OBJECT_NAME xml:space="preserve">  '
                                                     b"</OBJECT_NAME>"), None),
    ("xml:space with a bad value", sub(b"<header>", b'<header xml:space="bogus">'), None),
    ("<!D inside a comment (not a declaration)", after(ORIG, b"<!-- <!Dx <!Ex -->"), None),
    # libxml2 keeps a blank text chunk only when the element's last child is text: the blank
    # between two comments after "RMM" stays (RMM EO-3), before any text it goes
    ("blank between comments after text", sub(OBJN, b"<OBJECT_NAME>RMM<!--c--> <!--c-->EO-3"
                                                    b"</OBJECT_NAME>"), None),
    ("blank between comments before text", sub(OBJN, b"<OBJECT_NAME><!--c--> <!--c-->RMM-EO-3"
                                                     b"</OBJECT_NAME>"), None),
    ("blanks between three comments in text", sub(OBJN, b"<OBJECT_NAME>RMM<!--a-->\t<!--b--> "
                                                        b"<!--c-->EO-3</OBJECT_NAME>"), None),
    ("newline between comments in text", sub(OBJN, b"<OBJECT_NAME>RMM<!--c-->\n<!--c-->EO-3"
                                                   b"</OBJECT_NAME>"), None),
    ("blank after a child in a leaf", sub(OBJN, b"<OBJECT_NAME><b/> <!--c-->RMM</OBJECT_NAME>"),
     None),
    ("text after comments in a comment element", sub(HCOM, b"<COMMENT><!--x-->HBR = <!--y-->"
                                                           b"20.0 [m]</COMMENT>"), None),
    ("newlines in an ignored attribute: line", md(b'<MISS_DISTANCE x="a\nb\n" units="km">'), None),
    ("crlf in an ignored attribute: line", md(b'<MISS_DISTANCE x="a\r\nb" units="km">'), None),
    ("multi-line end tag before: line", sub(b"</TCA>", b"</TCA\n\n>", md(b'<MISS_DISTANCE '
                                                                       b'units="km">')), TAKE),
    ("multi-line comment text before: line", sub(HCOM, b"<COMMENT>HBR = 20.0 [m]\n\n</COMMENT>",
                                                 md(b'<MISS_DISTANCE units="km">')), None),
    ("multi-line value: line", sub(MD, b'<MISS_DISTANCE units="km">\n0.070351\n'
                                       b"</MISS_DISTANCE>"), None),
    ("blanks in units value", md(b'<MISS_DISTANCE units="\tkm\r\n">'), None),
    ("decl then the root on the same line", decl(DECL.rstrip()), TAKE),
    ("decl with a blank before ?>", decl(b'<?xml version="1.0" encoding="UTF-8" ?>\n'), None),
    ("default namespace and prefix on one URI", md(b'<MISS_DISTANCE xmlns="urn:u" '
                                                   b'xmlns:a="urn:u" k="1" a:k="2" units="km">'),
     None),
    ("relative namespace URI", md(b'<MISS_DISTANCE xmlns:p="relative" units="km">'), None),
    ("namespace URI with the largest port", md(b'<MISS_DISTANCE xmlns:p="http://x:2147483647/a" '
                                               b'units="km">'), None),
    ("namespace URIs of common forms", md(b'<MISS_DISTANCE xmlns:a="urn:ietf:params:xml:ns:x" '
                                          b'xmlns:b="HTTP://X:80/p?q=1#f" xmlns:c="x:1:" '
                                          b'units="km">'), None),
    ("element named xmlns", after(ORIG, b"<xmlns>1</xmlns>"), None),
    # past line 65535 libxml2 stores 65535 and lxml's sourceline looks at the first child, or
    # the next sibling: an element whose text spans lines, an empty one, a container
    ("past line 65535: text on later lines", md(b"\n" * 70_000 + b'<MISS_DISTANCE units="km">\n'
                                                b"\n"), None),
    ("past line 65535: empty element", after(ORIG, b"\n" * 70_000 + b"<UNKNOWN_KEY/>\n\n"),
     None),
    ("past line 65535: container", after(ORIG, b"\n" * 70_000 + b"<UNKNOWN>\n<X>1</X>\n"
                                       b"</UNKNOWN>\n"), None),
    ("across line 65535: multi-line tag", md(b"\n" * 65_500 + b"<MISS_DISTANCE\n" * 1
                                             + b"\n" * 40 + b'units="km">'), None),
    ("xsi schema location on the root (real CDMs)", root(
        b'<cdm xmlns:xsi="http://www.w3.org/2001/XMLSchema-instance" '
        b'xsi:noNamespaceSchemaLocation="http://sanaregistry.org/r/ndmxml/ndmxml-1.0-master.xsd" '
        b'id="CCSDS_CDM_VERS" version="1.0">'), TAKE),
    ("default namespace on the header", sub(b"<header>", b'<header xmlns="urn:x">'), TAKE),
    ("default namespace on a COMMENT", sub(HCOM, b'<COMMENT xmlns="urn:x">HBR = 20.0 [m]'
                                                 b"</COMMENT>"), TAKE),
    ("default namespace on a USER_DEFINED", sub(UD, b'<USER_DEFINED xmlns="urn:x" '
                                                    b'parameter="OPS_PRIORITY">HIGH'
                                                    b"</USER_DEFINED>", V2), TAKE),
    ("default namespace on a segment", sub(b"<segment>", b'<segment xmlns="urn:x">'), TAKE),
    ("default namespace on root, undeclared on header", root(
        b'<cdm xmlns="urn:x" id="CCSDS_CDM_VERS" version="1.0">').replace(
        b"<header>", b'<header xmlns="">'), TAKE),
    ("id with blanks", root(b'<cdm id=" CCSDS_CDM_VERS " version="1.0">'), None),
    ("empty id", root(b'<cdm id="" version="1.0">'), None),
    ("empty version", root(b'<cdm id="CCSDS_CDM_VERS" version="">'), None),
    ("blank version", root(b'<cdm id="CCSDS_CDM_VERS" version="   ">'), None),
    ("version 2.0 on a 1.0 message", root(b'<cdm id="CCSDS_CDM_VERS" version="2.0">'), None),
    ("version 3.0", root(b'<cdm id="CCSDS_CDM_VERS" version="3.0">'), None),
    ("prefixed and plain version", root(b'<cdm xmlns:p="urn:p" p:version="2.0" '
                                        b'id="CCSDS_CDM_VERS" version="1.0">'), TAKE),
    ("prefixed id only", root(b'<cdm xmlns:p="urn:p" p:id="X" version="1.0">'), TAKE),
    ("empty units", md(b'<MISS_DISTANCE units="">'), None),
    ("blank units", md(b'<MISS_DISTANCE units=" ">'), None),
    ("bracketed units", md(b'<MISS_DISTANCE units="[km]">'), None),
    ("unterminated units bracket", md(b'<MISS_DISTANCE units="[km">'), None),
    ("user defined without parameter", sub(UD, b"<USER_DEFINED>HIGH</USER_DEFINED>", V2), None),
    ("user defined, empty parameter", sub(UD, b'<USER_DEFINED parameter="">H</USER_DEFINED>', V2),
     None),
    ("user defined, blanks around parameter", sub(UD, b'<USER_DEFINED parameter="  OPS_PRIORITY'
                                                      b'  ">HIGH</USER_DEFINED>', V2), None),
    ("user defined with units", sub(UD, b'<USER_DEFINED parameter="OPS_PRIORITY" units="km">'
                                        b"HIGH</USER_DEFINED>", V2), None),
    ("user defined, prefixed and plain parameter", sub(
        UD, b'<USER_DEFINED xmlns:p="urn:p" p:parameter="X" parameter="OPS_PRIORITY">HIGH'
            b"</USER_DEFINED>", V2), None),
    ("user defined, prefixed parameter only", sub(
        UD, b'<USER_DEFINED xmlns:p="urn:p" p:parameter="X">HIGH</USER_DEFINED>', V2), None),
    ("user defined self-closing", sub(UD, b'<USER_DEFINED parameter="OPS_PRIORITY"/>', V2), None),
    ("user defined with a child", sub(UD, b'<USER_DEFINED parameter="OPS_PRIORITY"><X/>'
                                          b"</USER_DEFINED>", V2), None),
    ("COMMENT with a child", sub(HCOM, b"<COMMENT><X/></COMMENT>"), None),
    ("COMMENT with text and a child", sub(HCOM, b"<COMMENT>a<X/></COMMENT>"), None),
    ("COMMENT with units", sub(HCOM, b'<COMMENT units="m">HBR = 20.0 [m]</COMMENT>'), None),
    ("COMMENT lines with CRLF and blanks", sub(HCOM, b"<COMMENT>a\r\n  b  \r\n\r\nc</COMMENT>"),
     None),
    ("COMMENT with leading and trailing newlines", sub(HCOM, b"<COMMENT>\nHBR = 20.0 [m]\n"
                                                             b"</COMMENT>"), None),
    ("COMMENT with a tab-only line", sub(HCOM, b"<COMMENT>a\n\t\nb</COMMENT>"), None),
    ("two HBR comments", sub(HCOM, b"<COMMENT>  HBR = 20.0 [m]  \n HBR=5 [m]</COMMENT>"), None),
    ("keyword with a child", sub(b"<TCA>2027-01-21T07:30:45.561000</TCA>",
                                 b"<TCA><X>1</X></TCA>"), None),
    ("keyword given twice", after(ORIG, ORIG), None),
    ("lower-case element with text", after(ORIG, b"<xy>text</xy>"), None),
    ("empty lower-case element", after(ORIG, b"<xy/>"), None),
    ("text, comment, text in a container", sub(b"<header>", b"<header>a<!--c-->b"), None),
    ("empty root element", DECL + b'<cdm id="CCSDS_CDM_VERS" version="1.0"></cdm>', None),
    ("root element not cdm", root(b'<cdmx id="CCSDS_CDM_VERS" version="1.0">').replace(
        b"</cdm>", b"</cdmx>"), None),
    ("decl with a tab after xml", decl(b'<?xml\tversion="1.0"?>\n'), None),
    ("decl with CRLF inside", decl(b'<?xml\r\nversion="1.0"\r\n?>\r\n'), None),
    ("decl single quotes with standalone", decl(b"<?xml version='1.0' encoding='utf-8' "
                                                b"standalone='no'?>\n"), None),
    ("decl standalone without encoding", decl(b'<?xml version="1.0" standalone="yes"?>\n'), None),
    ("decl directly followed by the root", decl(b'<?xml version="1.0"?>'), None),
    ("comment before the root, no decl", b"<!-- a -->\n" + BASE[len(DECL):], None),
    ("two comments between decl and root", decl(b'<?xml version="1.0"?><!--a--><!--b-->'), None),
    ("blanks, comment, CRLF after the root", BASE + b"\n \t<!--x-->\n\r\n", None),
    ("BOM without decl", b"\xef\xbb\xbf" + BASE[len(DECL):], None),
    ("end tag with a tab", BASE.replace(b"</header>", b"</header\t>"), TAKE),
    ("end tag with CRLF", BASE.replace(b"</header>", b"</header\r\n>"), TAKE),
    ("CRLF before />", sub(OBJN, b"<OBJECT_NAME\r\n/>"), None),
]

# well-formed (lxml reads them: a model or a CDM error), but outside the subset: handed back
OUTSIDE: list[tuple[str, bytes, str | None]] = [
    ("xml-stylesheet PI at byte 0", b'<?xml-stylesheet href="a"?>\n' + BASE[len(DECL):], BAIL),
    ("PI xmlfoo at byte 0", b"<?xmlfoo?>\n" + BASE[len(DECL):], BAIL),
    ("decl version 1.00", decl(b'<?xml version="1.00" encoding="UTF-8"?>\n'), BAIL),
    ("&amp; in text", sub(OBJN, b"<OBJECT_NAME>RMM&amp;EO-3</OBJECT_NAME>"), BAIL),
    ("&lt; in text", sub(OBJN, b"<OBJECT_NAME>RMM&lt;EO-3</OBJECT_NAME>"), BAIL),
    ("character reference in text", sub(OBJN, b"<OBJECT_NAME>RMM&#45;EO&#x2D;3</OBJECT_NAME>"),
     BAIL),
    ("character reference in attribute", md(b'<MISS_DISTANCE units="&#107;m">'), BAIL),
    ("&quot; in attribute", sub(UD, b'<USER_DEFINED parameter="A&quot;B">H</USER_DEFINED>', V2),
     BAIL),
    ("& in a comment", after(ORIG, b"<!-- a & b -->"), BAIL),
    ("CDATA section", sub(OBJN, b"<OBJECT_NAME><![CDATA[RMM-EO-3]]></OBJECT_NAME>"), BAIL),
    ("CDATA with markup", sub(OBJN, b"<OBJECT_NAME><![CDATA[R<M>&]]></OBJECT_NAME>"), BAIL),
    ("empty CDATA", sub(OBJN, b"<OBJECT_NAME>RMM-EO-3<![CDATA[]]></OBJECT_NAME>"), BAIL),
    ("PI between elements", after(ORIG, b"<?pi some data?>"), BAIL),
    ("PI inside text", sub(OBJN, b"<OBJECT_NAME>RMM<?pi?>-EO-3</OBJECT_NAME>"), BAIL),
    ("xml-stylesheet PI", after(DECL, b'<?xml-stylesheet href="s.xsl" type="text/xsl"?>\n'),
     BAIL),
    ("PI after the root", BASE + b"<?pi x?>", BAIL),
    ("decl version 1.1", decl(b'<?xml version="1.1" encoding="UTF-8"?>\n'), BAIL),
    ("decl encoding latin1", decl(b'<?xml version="1.0" encoding="latin1"?>\n'), BAIL),
    ("decl encoding ISO-8859-1", decl(b'<?xml version="1.0" encoding="ISO-8859-1"?>\n'), BAIL),
    ("decl encoding utf8", decl(b'<?xml version="1.0" encoding="utf8"?>\n'), BAIL),
    ("decl encoding US-ASCII", decl(b'<?xml version="1.0" encoding="US-ASCII"?>\n'), BAIL),
    ("prefixed element names", sub(b"<header>", b'<c:header xmlns:c="urn:x">').replace(
        b"</header>", b"</c:header>"), BAIL),
    ("prefixed root", root(b'<c:cdm xmlns:c="urn:x" id="CCSDS_CDM_VERS" version="1.0">'
                           ).replace(b"</cdm>", b"</c:cdm>"), BAIL),
    ("xml: prefixed element", after(ORIG, b"<xml:X>1</xml:X>"), BAIL),
    ("lone CR in text", sub(OBJN, b"<OBJECT_NAME>RMM\rEO-3</OBJECT_NAME>"), BAIL),
    ("lone CR between elements", sub(ORIG + b"\n", ORIG + b"\r"), BAIL),
    ("CR CR LF between elements", sub(ORIG + b"\n", ORIG + b"\r\r\n"), BAIL),
    ("lone CR inside a tag, warning line", md(b'<MISS_DISTANCE\runits="km">'), BAIL),
    ("LF CR", sub(ORIG + b"\n", ORIG + b"\n\r"), BAIL),
    ("CR at the end of the file", BASE + b"\r", BAIL),
    ("CR-only line ends", BASE.replace(b"\n", b"\r"), BAIL),
    ("DEL character in text", sub(OBJN, b"<OBJECT_NAME>RMM\x7fEO-3</OBJECT_NAME>"), BAIL),
    ("second BOM", b"\xef\xbb\xbf\xef\xbb\xbf" + BASE, BAIL),
]

# UTF-8 text: outside the subset of the brief (printable ASCII) but read by the scanner (its
# commit: "plain XML CDMs (UTF-8, ...)"); Python's str.strip() and splitlines() know Unicode
# blank space and line breaks (NBSP, U+2003, U+3000, NEL, U+2028/9), the reference walk uses them
def _u(s: str) -> bytes:
    return s.encode("utf-8")


def on(text: bytes) -> bytes:
    """OBJECT_NAME written `text`, and a unit warning further on."""
    return sub(OBJN, b"<OBJECT_NAME>" + text + b"</OBJECT_NAME>", md(b'<MISS_DISTANCE units="km">'))


def com(text: bytes) -> bytes:
    return sub(HCOM, b"<COMMENT>" + text + b"</COMMENT>", md(b'<MISS_DISTANCE units="km">'))


UTF8: list[tuple[str, bytes, str | None]] = [
    ("non-ASCII in a comment", after(ORIG, _u("<!-- Zoë -->")), None),
    ("NBSP inside text", on(_u("RMM\u00a0EO-3")), None),
    ("NBSP and em space around text", on(_u("\u00a0RMM-EO-3\u2003")), None),
    ("ideographic space around text", on(_u("\u3000RMM-EO-3\u3000")), None),
    ("NEL around text", on(_u("\u0085RMM-EO-3\u0085")), None),
    ("LS and PS around text", on(_u("\u2028RMM-EO-3\u2029")), None),
    ("only NBSP", on(_u("\u00a0")), None),
    ("zero-width space (not blank)", on(_u("\u200bRMM\u200b")), None),
    ("U+FEFF inside text", on(_u("\ufeffRMM")), None),
    ("LS inside a value", on(_u("RMM\u2028EO")), None),
    ("comment with LS and LF", com(_u("a\u2028b\nc")), None),
    ("comment with NEL and LF", com(_u("a\u0085b\nc")), None),
    ("comment with PS and LF", com(_u("a\u2029b\nc")), None),
    ("comment with LS only", com(_u("a\u2028b")), None),
    ("comment lines with NBSP", com(_u("\u00a0a\u00a0\n\u00a0b\u00a0")), None),
    ("4-byte characters on two lines", com(_u("\U0001f600\n\U0001f600")), None),
    ("U+FFFD, C1 controls, U+10FFFF, noncharacters", on(_u("R\ufffdM\u0080M\u009f\U0010ffff"
                                                             "\ufdd0\U0001fffe")), None),
    ("NBSP around a number", sub(MD, _u('<MISS_DISTANCE units="m">\u00a070.351\u00a0'
                                        "</MISS_DISTANCE>")), None),
    ("Arabic-Indic digits", sub(MD, _u('<MISS_DISTANCE units="m">\u0667\u0660</MISS_DISTANCE>')),
     None),
    ("fullwidth digits in an integer", sub(b"<OBS_USED>1436</OBS_USED>",
                                           _u("<OBS_USED>\uff11436</OBS_USED>")), None),
    ("dotless i for YES", sub(b"<MANEUVERABLE>YES</MANEUVERABLE>",
                              _u("<MANEUVERABLE>\u0131</MANEUVERABLE>")), None),
    ("sharp s after a frame", sub(b"<REF_FRAME>GCRF</REF_FRAME>",
                                  _u("<REF_FRAME>GCRF\u00df</REF_FRAME>")), None),
    ("non-ASCII in an ignored attribute", md(_u('<MISS_DISTANCE x="é" units="km">')), None),
    ("micro sign in units", sub(MD, _u('<MISS_DISTANCE units="µm">70.351</MISS_DISTANCE>')),
     None),
    ("NBSP in units", md(_u('<MISS_DISTANCE units="\u00a0km\u00a0">')), None),
    ("NBSP in a user-defined name", sub(UD, _u('<USER_DEFINED parameter="\u00a0OPS_PRIORITY">'
                                               "HIGH</USER_DEFINED>"), V2), None),
    ("non-ASCII in a user-defined value", sub(UD, _u('<USER_DEFINED parameter="OPS">HIGHé'
                                                     "</USER_DEFINED>"), V2), None),
    # the root's version is decoded as ASCII by the scanner: a UnicodeDecodeError escaped
    ("NBSP around the version", root(_u('<cdm id="CCSDS_CDM_VERS" version="\u00a01.0\u00a0">')),
     None),
    ("non-ASCII version", root(_u('<cdm id="CCSDS_CDM_VERS" version="1.0é">')), None),
    ("NBSP in the id", root(_u('<cdm id="\u00a0CCSDS_CDM_VERS" version="1.0">')), None),
    ("non-ASCII in another root attribute", root(_u('<cdm x="é" id="CCSDS_CDM_VERS" '
                                                    'version="1.0">')), None),
    ("NBSP between elements", sub(ORIG, ORIG + _u("\u00a0")), None),
    ("BOM inside the document", sub(ORIG, ORIG + b"\xef\xbb\xbf"), None),
    ("non-ASCII element name", after(ORIG, _u("<Ünknown>1</Ünknown>")), None),
    ("non-ASCII inside a name", after(ORIG, _u("<Xé>1</Xé>")), None),
    ("non-ASCII attribute name", md(_u('<MISS_DISTANCE é="1" units="km">')), None),
]

# not well-formed, or a namespace error: lxml (or the DOCTYPE refusal) gives the error
BROKEN: list[tuple[str, bytes, str | None]] = [
    ("decl standalone YES", decl(b'<?xml version="1.0" standalone="YES"?>\n'), BAIL),
    ("decl ? > split", decl(b'<?xml version="1.0"? >\n'), BAIL),
    ("decl with junk after encoding", decl(b'<?xml version="1.0" encoding="UTF-8"x?>\n'), BAIL),
    ("-- in a comment before the root", decl(b'<?xml version="1.0"?>\n<!-- a -- b -->\n'), BAIL),
    ("---> closing a comment before the root", decl(b'<?xml version="1.0"?>\n<!-- a --->\n'),
     BAIL),
    ("unclosed comment before the root", decl(b'<?xml version="1.0"?>\n<!-- a \n'), BAIL),
    ("-- in a comment after the root", BASE + b"<!-- a -- b -->", BAIL),
    ("unclosed comment after the root", BASE + b"<!-- a ", BAIL),
    ("BOM after the decl", sub(DECL, DECL + b"\xef\xbb\xbf"), BAIL),
    ("root end tag without >", BASE.replace(b"</cdm>", b"</cdm"), BAIL),
    ("root end tag with a prefix", BASE.replace(b"</cdm>", b"</x:cdm>"), BAIL),
    ("root closed early", BASE.replace(b"</header>", b"</header></cdm>"), BAIL),
    # libxml2 parses every namespace name as a URI (RFC 3986) and rejects what does not parse
    ("namespace URI with a space", md(b'<MISS_DISTANCE xmlns:p="urn:a b" units="km">'), BAIL),
    ("namespace URI with a trailing space", md(b'<MISS_DISTANCE xmlns:p="urn:q " units="km">'),
     BAIL),
    ("namespace URI starting with !", md(b'<MISS_DISTANCE xmlns:p="!urn:q" units="km">'), BAIL),
    ("namespace URI with {", md(b'<MISS_DISTANCE xmlns:p="urn:{q}" units="km">'), BAIL),
    ("namespace URI with |", md(b'<MISS_DISTANCE xmlns="urn:a|b" units="km">'), BAIL),
    ("namespace URI with a backslash", md(b'<MISS_DISTANCE xmlns:p="urn:a\\b" units="km">'),
     BAIL),
    ("namespace URI with ^ and `", md(b'<MISS_DISTANCE xmlns:p="urn:a^b`" units="km">'), BAIL),
    ("namespace URI with a bad escape", md(b'<MISS_DISTANCE xmlns:p="urn:a%zz" units="km">'),
     BAIL),
    ("namespace URI with a lone %", md(b'<MISS_DISTANCE xmlns="%" units="km">'), BAIL),
    ("namespace URI with two #", md(b'<MISS_DISTANCE xmlns:p="a#b#c" units="km">'), BAIL),
    ("namespace URI with a bad port", md(b'<MISS_DISTANCE xmlns:p="http://x:port" units="km">'),
     BAIL),
    ("namespace URI with an unclosed [", md(b'<MISS_DISTANCE xmlns:p="http://[::1" '
                                            b'units="km">'), BAIL),
    ("namespace URI with > ", md(b'<MISS_DISTANCE xmlns:p="urn:>" units="km">'), BAIL),
    ("namespace URI ::", md(b'<MISS_DISTANCE xmlns="::" units="km">'), BAIL),
    ("namespace URI with an empty port", md(b'<MISS_DISTANCE xmlns:p="http://x:/a" units="km">'),
     BAIL),
    ("namespace URI ending in an empty port", md(b'<MISS_DISTANCE xmlns="http://x:" units="km">'),
     BAIL),
    ("namespace URI with a port past 2**31-1", md(b'<MISS_DISTANCE xmlns:p="http://x:2147483648" '
                                                  b'units="km">'), BAIL),
    ("namespace URI with a port of 11 digits", md(b'<MISS_DISTANCE xmlns="http://x:99999999999" '
                                                  b'units="km">'), BAIL),
    ("namespace URI non-ASCII", md(_u('<MISS_DISTANCE xmlns:p="urn:é" units="km">')), BAIL),
    ("prefix rebound to the URI of another prefix: duplicate",
     sub(b"<body>", b'<body xmlns:a="urn:v">', md(b'<MISS_DISTANCE xmlns:a="urn:u" '
                                                b'xmlns:b="urn:u" a:k="1" b:k="2" units="km">')),
     BAIL),
    ("overlong UTF-8", on(b"RMM\xc0\xafEO"), BAIL),
    ("overlong 3-byte UTF-8", on(b"RMM\xe0\x80\xafEO"), BAIL),
    ("UTF-8 surrogate", on(b"RMM\xed\xa0\x80EO"), BAIL),
    ("UTF-8 beyond U+10FFFF", on(b"RMM\xf4\x90\x80\x80EO"), BAIL),
    ("UTF-8 lead byte F5", on(b"RMM\xf5\x80\x80\x80EO"), BAIL),
    ("truncated UTF-8 sequence", on(b"RMM\xc3EO"), BAIL),
    ("truncated UTF-8 at the end of the file", BASE + b"\xc3", BAIL),
    ("lone UTF-8 continuation byte", on(b"RMM\x80EO"), BAIL),
    ("U+FFFE in text", on(_u("RMM\ufffeEO")), BAIL),
    ("U+FFFF in a comment", after(ORIG, _u("<!-- \uffff -->")), BAIL),
    ("surrogate in an attribute", md(b'<MISS_DISTANCE x="\xed\xb0\x80" units="km">'), BAIL),
    ("Latin-1 byte declared UTF-8", on(b"RMM\xe9EO"), BAIL),
    ("name starting with U+00B7", after(ORIG, _u("<\u00b7X>1</\u00b7X>")), BAIL),
    ("name starting with a combining mark", after(ORIG, _u("<\u0300X>1</\u0300X>")), BAIL),
    ("NBSP between attributes", md(_u('<MISS_DISTANCE\u00a0units="km">')), BAIL),
    ("end tag with an undeclared prefix", sub(ORIG, b"<ORIGINATOR>CSPOC</p:ORIGINATOR>"), BAIL),
    ("end tag with another prefix on the same URI",
     after(ORIG, b'<p:X xmlns:p="urn:u" xmlns:q="urn:u">1</q:X>'), BAIL),
    ("default namespace not a URI", md(b'<MISS_DISTANCE xmlns="a b" units="km">'), BAIL),
    ("decl encoding with a trailing blank", decl(b'<?xml version="1.0" encoding="UTF-8 "?>\n'),
     BAIL),
    ("BOM, then a newline before the decl", b"\xef\xbb\xbf\n" + BASE, BAIL),
    ("nesting to depth 258", nest(256), BAIL),
    ("deep nesting 300", nest(300), BAIL),
    ("name of 50001 chars (past the limit)", after(ORIG, b"<" + b"N" * 50_001 + b"/>"), BAIL),
    ("decl version 2.0", decl(b'<?xml version="2.0" encoding="UTF-8"?>\n'), BAIL),
    ("decl encoding UTF-16 on 8-bit bytes", decl(b'<?xml version="1.0" encoding="UTF-16"?>\n'),
     BAIL),
    ("xml:lang twice", sub(b"<header>", b'<header xml:lang="en" xml:lang="fr">'), BAIL),
    ("2000 attributes, last one duplicate", md(b"<MISS_DISTANCE" + attrs(2000)
                                               + b' a7="x" units="km">'), BAIL),
    ("xmlns:p blank", md(b'<MISS_DISTANCE xmlns:p=" " units="km">'), BAIL),
    ("mismatched end tag", sub(ORIG, b"<ORIGINATOR>CSPOC</ORIGINATOX>"), BAIL),
    ("end tag of other case", sub(ORIG, b"<ORIGINATOR>CSPOC</originator>"), BAIL),
    ("end tag prefix of the name", sub(ORIG, b"<ORIGINATOR>CSPOC</ORIGINATO>"), BAIL),
    ("end tag longer than the name", sub(ORIG, b"<ORIGINATOR>CSPOC</ORIGINATORS>"), BAIL),
    ("unclosed element", sub(ORIG, b"<ORIGINATOR>CSPOC"), BAIL),
    ("extra end tag", sub(b"</header>", b"</header></header>"), BAIL),
    ("stray end tag", after(ORIG, b"</X>"), BAIL),
    ("overlapping elements", after(ORIG, b"<A><B></A></B>"), BAIL),
    ("missing root end tag", BASE[:-len(b"</cdm>\n")], BAIL),
    ("truncated root end tag", BASE[:-len(b">\n")], BAIL),
    ("truncated in a start tag", BASE[:BASE.index(MD) + 10], BAIL),
    ("truncated in an attribute value", BASE[:BASE.index(MD) + 23], BAIL),
    ("truncated in a comment", after(ORIG, b"<!-- c -->")[:BASE.index(ORIG) + len(ORIG) + 6],
     BAIL),
    ("truncated after <", BASE[:BASE.index(MD) + 1], BAIL),
    ("unclosed comment", after(ORIG, b"<!-- never closed"), BAIL),
    ("unquoted attribute value", md(b"<MISS_DISTANCE units=km>"), BAIL),
    ("mismatched quotes", md(b"<MISS_DISTANCE units=\"km'>"), BAIL),
    ("mismatched quotes the other way", md(b"<MISS_DISTANCE units='km\">"), BAIL),
    ("unterminated attribute value", root(b'<cdm id="CCSDS_CDM_VERS" version="1.0>'), BAIL),
    ("< in attribute value", md(b'<MISS_DISTANCE units="k<m">'), BAIL),
    ("no whitespace between attributes", root(b'<cdm id="CCSDS_CDM_VERS"version="1.0">'),
     BAIL),
    ("no whitespace between single-quoted attributes", root(b"<cdm id='CCSDS_CDM_VERS'"
                                                            b"version='1.0'>"), BAIL),
    ("attribute without value", md(b"<MISS_DISTANCE units>"), BAIL),
    ("attribute with = but no value", md(b"<MISS_DISTANCE units=>"), BAIL),
    ("value without attribute name", md(b'<MISS_DISTANCE ="km">'), BAIL),
    ("two = in an attribute", md(b'<MISS_DISTANCE units=="km">'), BAIL),
    ("duplicate attribute", md(b'<MISS_DISTANCE units="km" units="km">'), BAIL),
    ("duplicate attribute, other values", md(b'<MISS_DISTANCE units="km" units="m">'), BAIL),
    ("duplicate version on root", root(b'<cdm id="CCSDS_CDM_VERS" version="1.0" '
                                       b'version="2.0">'), BAIL),
    ("duplicate prefix declaration", md(b'<MISS_DISTANCE xmlns:p="urn:a" xmlns:p="urn:b" '
                                        b'units="km">'), BAIL),
    ("duplicate default namespace", md(b'<MISS_DISTANCE xmlns="urn:a" xmlns="urn:a" '
                                       b'units="km">'), BAIL),
    ("duplicate namespaced attribute via two prefixes",
     md(b'<MISS_DISTANCE xmlns:a="urn:u" xmlns:b="urn:u" a:k="1" b:k="2" units="km">'), BAIL),
    ("duplicate namespaced attribute, prefix from an ancestor",
     sub(b"<body>", b'<body xmlns:a="urn:u">',
         md(b'<MISS_DISTANCE xmlns:b="urn:u" a:k="1" b:k="2" units="km">')), BAIL),
    ("duplicate prefixed attribute, one prefix", md(b'<MISS_DISTANCE xmlns:a="urn:u" a:k="1" '
                                                    b'a:k="2" units="km">'), BAIL),
    ("undeclared prefix on an element", sub(ORIG, b"<p:ORIGINATOR>CSPOC</p:ORIGINATOR>"), BAIL),
    ("undeclared prefix on an attribute", md(b'<MISS_DISTANCE p:units="km">'), BAIL),
    ("undeclared prefix on root attribute", root(b'<cdm p:x="1" id="CCSDS_CDM_VERS" '
                                                 b'version="1.0">'), BAIL),
    ("prefix declared on a sibling only", after(ORIG, b'<A xmlns:p="urn:p"/><B p:k="1"/>'),
     BAIL),
    ("prefix declared on a child only", after(ORIG, b'<A p:k="1"><B xmlns:p="urn:p"/></A>'),
     BAIL),
    ("prefix out of scope after its element", sub(
        b"</header>", b'</header><X xmlns:p="urn:p"></X>',
        md(b'<MISS_DISTANCE p:k="1" units="km">')), BAIL),
    ("upper-case XMLNS is not a declaration", md(b'<MISS_DISTANCE XMLNS:p="urn:p" p:k="1" '
                                                 b'units="km">'), BAIL),
    ("xmlns:p empty", md(b'<MISS_DISTANCE xmlns:p="" units="km">'), BAIL),
    ("prefix bound to the xml URI", md(b'<MISS_DISTANCE xmlns:p="%s" units="km">' % XML_NS),
     BAIL),
    ("prefix bound to the xmlns URI", md(b'<MISS_DISTANCE xmlns:p="%s" units="km">'
                                         % XMLNS_NS), BAIL),
    ("default namespace the xml URI", md(b'<MISS_DISTANCE xmlns="%s" units="km">' % XML_NS),
     BAIL),
    ("default namespace the xmlns URI", md(b'<MISS_DISTANCE xmlns="%s" units="km">'
                                           % XMLNS_NS), BAIL),
    ("xmlns:xml wrong URI", md(b'<MISS_DISTANCE xmlns:xml="urn:x" units="km">'), BAIL),
    ("xmlns:xmlns declared", md(b'<MISS_DISTANCE xmlns:xmlns="urn:x" units="km">'), BAIL),
    ("xmlns:xmlns the xmlns URI", md(b'<MISS_DISTANCE xmlns:xmlns="%s" units="km">'
                                     % XMLNS_NS), BAIL),
    ("xmlns: with empty prefix", md(b'<MISS_DISTANCE xmlns:="urn:x" units="km">'), BAIL),
    ("xmlns prefix on an element", after(ORIG, b"<xmlns:X>1</xmlns:X>"), BAIL),
    ("bad prefix name", md(b'<MISS_DISTANCE xmlns:1p="urn:x" units="km">'), BAIL),
    ("prefix with a colon", md(b'<MISS_DISTANCE xmlns:p:q="urn:x" units="km">'), BAIL),
    ("name starts with a digit", after(ORIG, b"<1X>1</1X>"), BAIL),
    ("name starts with -", after(ORIG, b"<-X>1</-X>"), BAIL),
    ("name starts with .", after(ORIG, b"<.X>1</.X>"), BAIL),
    ("attribute name starts with a digit", md(b'<MISS_DISTANCE 1a="x" units="km">'), BAIL),
    ("attribute name starts with -", md(b'<MISS_DISTANCE -a="x" units="km">'), BAIL),
    ("element name with two colons", after(ORIG, b'<a:b:c xmlns:a="urn:a">1</a:b:c>'), BAIL),
    ("element name with a trailing colon", after(ORIG, b"<X:>1</X:>"), BAIL),
    ("element name with a leading colon", after(ORIG, b"<:X>1</:X>"), BAIL),
    ("attribute name with two colons", md(b'<MISS_DISTANCE xmlns:a="urn:a" a:b:c="1" '
                                          b'units="km">'), BAIL),
    ("attribute name with a trailing colon", md(b'<MISS_DISTANCE k:="1" units="km">'), BAIL),
    ("attribute name with a leading colon", md(b'<MISS_DISTANCE :k="1" units="km">'), BAIL),
    ("$ in a name", after(ORIG, b"<X$Y>1</X$Y>"), BAIL),
    ("! in a name", after(ORIG, b"<X!>1</X!>"), BAIL),
    ("empty element name", after(ORIG, b"<>1</>"), BAIL),
    ("space after <", sub(ORIG, b"< ORIGINATOR>CSPOC</ORIGINATOR>"), BAIL),
    ("space after </", sub(ORIG, b"<ORIGINATOR>CSPOC</ ORIGINATOR>"), BAIL),
    ("space inside />", sub(OBJN, b"<OBJECT_NAME/ >"), BAIL),
    ("attribute on an end tag", sub(ORIG, b'<ORIGINATOR>CSPOC</ORIGINATOR x="1">'), BAIL),
    ("self-closing end tag", sub(ORIG, b"<ORIGINATOR>CSPOC</ORIGINATOR/>"), BAIL),
    ("> missing on a start tag", sub(ORIG, b"<ORIGINATOR CSPOC</ORIGINATOR>"), BAIL),
    ("<< in text", sub(ORIG, b"<ORIGINATOR>CS<<POC</ORIGINATOR>"), BAIL),
    ("< in text", sub(ORIG, b"<ORIGINATOR>CS < POC</ORIGINATOR>"), BAIL),
    ("]]> in text", sub(OBJN, b"<OBJECT_NAME>RMM]]>EO-3</OBJECT_NAME>"), BAIL),
    ("]]]> in text", sub(OBJN, b"<OBJECT_NAME>RMM]]]>EO-3</OBJECT_NAME>"), BAIL),
    ("]]> in blank text between elements", after(ORIG, b"\n ]]> \n"), BAIL),
    ("-- inside a comment", after(ORIG, b"<!-- a -- b -->"), BAIL),
    ("<!--->", after(ORIG, b"<!--->"), BAIL),
    ("<!-->", after(ORIG, b"<!-->"), BAIL),
    ("comment ending --->", after(ORIG, b"<!-- a --->"), BAIL),
    ("<!- not a comment", after(ORIG, b"<!- a ->"), BAIL),
    ("comment inside a start tag", md(b'<MISS_DISTANCE <!-- c --> units="km">'), BAIL),
    ("unclosed CDATA", sub(OBJN, b"<OBJECT_NAME><![CDATA[RMM</OBJECT_NAME>"), BAIL),
    ("text after the root", BASE + b"x", BAIL),
    ("second element after the root", BASE + b'<cdm version="1.0"/>', BAIL),
    ("end tag after the root", BASE + b"</cdm>", BAIL),
    ("]]> after the root", BASE + b"]]>", BAIL),
    ("text before the root", sub(ROOT_TAG, b"x" + ROOT_TAG), BAIL),
    ("element before the root", sub(ROOT_TAG, b"<a/>" + ROOT_TAG), BAIL),
    ("only the declaration", DECL, BAIL),
    ("only a comment", DECL + b"<!-- c -->\n", BAIL),
    ("decl without version", decl(b'<?xml encoding="UTF-8"?>\n'), BAIL),
    ("decl empty", decl(b"<?xml?>\n"), BAIL),
    ("decl standalone maybe", decl(b'<?xml version="1.0" encoding="UTF-8" standalone="maybe"'
                                   b"?>\n"), BAIL),
    ("decl attributes out of order", decl(b'<?xml version="1.0" standalone="yes" '
                                          b'encoding="UTF-8"?>\n'), BAIL),
    ("decl no space between pseudo-attributes", decl(b'<?xml version="1.0"encoding="UTF-8"?>\n'),
     BAIL),
    ("decl unknown pseudo-attribute", decl(b'<?xml version="1.0" foo="bar"?>\n'), BAIL),
    ("decl empty encoding", decl(b'<?xml version="1.0" encoding=""?>\n'), BAIL),
    ("decl unquoted version", decl(b"<?xml version=1.0?>\n"), BAIL),
    ("decl mismatched quotes", decl(b"<?xml version=\"1.0'?>\n"), BAIL),
    ("decl not closed", decl(b'<?xml version="1.0" encoding="UTF-8">\n'), BAIL),
    ("decl twice", DECL + BASE, BAIL),
    ("decl not at byte 0 (after a newline)", b"\n" + BASE, BAIL),
    ("decl after blanks", b"  \t" + BASE, BAIL),
    ("decl after a comment", b"<!-- c -->" + BASE, BAIL),
    ("upper-case XML decl", decl(b'<?XML version="1.0" encoding="UTF-8"?>\n'), BAIL),
    ("decl with no space after xml", decl(b'<?xmlversion="1.0"?>\n'), BAIL),
    ("DOCTYPE", after(DECL, b"<!DOCTYPE cdm>\n"), BAIL),
    ("DOCTYPE with internal subset", after(DECL, b'<!DOCTYPE cdm [<!ENTITY e "x">]>\n'), BAIL),
    ("lower-case doctype", after(DECL, b"<!doctype cdm>\n"), BAIL),
    ("DOCTYPE inside a comment (refused by the pre-check)", after(ORIG, b"<!-- <!DOCTYPE -->"),
     BAIL),
    ("ENTITY inside a comment (refused by the pre-check)", after(ORIG, b"<!-- <!ENTITY x -->"),
     BAIL),
    ("<!ELEMENT between elements", after(ORIG, b"<!ELEMENT x ANY>"), BAIL),
    ("& alone in text", sub(OBJN, b"<OBJECT_NAME>RMM & EO-3</OBJECT_NAME>"), BAIL),
    ("undefined entity", sub(OBJN, b"<OBJECT_NAME>RMM&foo;EO-3</OBJECT_NAME>"), BAIL),
    ("& alone in attribute", md(b'<MISS_DISTANCE units="k&m">'), BAIL),
    ("bad character reference", sub(OBJN, b"<OBJECT_NAME>&#0;</OBJECT_NAME>"), BAIL),
    ("control character in text", sub(OBJN, b"<OBJECT_NAME>RMM\x01EO-3</OBJECT_NAME>"), BAIL),
    ("form feed between elements", sub(ORIG, ORIG + b"\x0c"), BAIL),
    ("control character in a tag", md(b'<MISS_DISTANCE\x0bunits="km">'), BAIL),
    ("invalid UTF-8 byte", sub(OBJN, b"<OBJECT_NAME>RMM\xffEO-3</OBJECT_NAME>"), BAIL),
]

CASES = VALID + UTF8 + OUTSIDE + BROKEN
assert len({c[0] for c in CASES}) == len(CASES)

# valid and inside the subset the brief states, but the scanner hands them back (allowed: lxml
# then reads them; listed here so that a reader of the tests knows they are not exercised)
HANDED_BACK = ("comment with < and >", "comment with ]]>", "]]> in attribute value",
               "newlines in an ignored attribute: line", "crlf in an ignored attribute: line")
assert all(any(c[0] == n and c[2] is None for c in CASES) for n in HANDED_BACK)


# documents of 9-11 MB (built on demand, one at a time): libxml2's limits without huge_tree are
# 10,000,000 bytes per text node (blank runs between elements included), per comment, and for its
# input buffer (a long attribute value or a long blank run inside a tag)
M10 = 10_000_000
BIG: list[tuple[str, object, str | None]] = [
    ("text node of 10,000,000 chars", lambda: sub(HCOM, b"<COMMENT>" + b"t" * M10
                                                  + b"</COMMENT>"), None),
    ("comment of 10,000,000 chars", lambda: after(ORIG, b"<!--" + b"c" * M10 + b"-->"), None),
    ("attribute value of 9,000,000 chars", lambda: md(b'<MISS_DISTANCE x="' + b"v" * 9_000_000
                                                      + b'" units="km">'), None),
    ("text node of 10,000,001 chars", lambda: sub(HCOM, b"<COMMENT>" + b"t" * (M10 + 1)
                                                  + b"</COMMENT>"), BAIL),
    ("blank-only text node of 11,000,000 chars", lambda: sub(HCOM, b"<COMMENT>" + b" " * 11_000_000
                                                             + b"</COMMENT>"), BAIL),
    ("11,000,000 blanks between elements", lambda: after(ORIG, b" " * 11_000_000), BAIL),
    ("11,000,000 blanks after the root", lambda: BASE + b" " * 11_000_000, BAIL),
    ("comment of 10,000,001 chars", lambda: after(ORIG, b"<!--" + b"c" * (M10 + 1) + b"-->"),
     BAIL),
    ("comment of 11,000,000 chars before the root",
     lambda: sub(ROOT_TAG, b"<!--" + b"c" * 11_000_000 + b"-->" + ROOT_TAG), BAIL),
    ("attribute value of 10,500,000 chars", lambda: md(b'<MISS_DISTANCE x="' + b"v" * 10_500_000
                                                       + b'" units="km">'), BAIL),
    ("namespace URI of 11,000,000 chars", lambda: md(b'<MISS_DISTANCE xmlns:p="urn:'
                                                     + b"x" * 11_000_000 + b'" units="km">'),
     BAIL),
    ("11,000,000 blanks inside a start tag", lambda: md(b"<MISS_DISTANCE" + b" " * 11_000_000
                                                        + b'units="km">'), BAIL),
    ("11,000,000 blanks in an end tag", lambda: sub(ORIG, b"<ORIGINATOR>CSPOC</ORIGINATOR"
                                                    + b" " * 11_000_000 + b">"), BAIL),
    ("11,000,000 blanks in the declaration", lambda: decl(b'<?xml version="1.0"'
                                                          + b" " * 11_000_000
                                                          + b'encoding="UTF-8"?>\n'), BAIL),
]
assert not {c[0] for c in BIG} & {c[0] for c in CASES}

# --- the hypothesis test's building blocks ---------------------------------------------------

SPACES = [b" ", b"  ", b"\t", b"\n", b"\n  ", b" \t\n "]
DECLS = [b"", DECL, b'<?xml version="1.0" encoding="utf-8"?>\n',
         b'<?xml version="1.0" encoding="UTF-8" standalone="yes"?>\n',
         b'<?xml version="1.0" encoding="UTF-8" standalone="no"?>']
# (no "<" or ">" in them: the scanner hands such comments back, which is allowed)
COMMENTS = [b"<!-- c -->", b"<!---->", b"<!-- a - b -->", b"<!--\nmulti\nline\n-->"]
# extra attributes inside the subset (ignored by the reader, or changing only namespaces)
EXTRA_ATTRS = [b'x="1"', b"x='a>b'", b'xmlns:q="urn:q" q:x="1"', b'xmlns="urn:x"', b'x=""']
SNIPPETS = [b"<", b">", b"&", b'"', b"'", b"=", b"/", b"!", b"?", b":", b"-", b"--", b"<!--",
            b"-->", b"]]>", b"<![CDATA[", b"<?", b"?>", b"</", b"/>", b"\r", b"\n", b"\t", b" ",
            b'xmlns:p="urn:p" ', b'xmlns:q="urn:p" ', b"p:", b'p:k="1" ', b'q:k="2" ',
            b'xmlns=""', b'xmlns:p=""', b"<!DOCTYPE x>", b"&amp;", b"&#65;", b"<a>", b"</a>",
            b"<X/>", b'a="1"', b' a="1"', b"1", b".", b"\x7f", b"\x01", "é".encode(), b"xml",
            b"<?xml version='1.0'?>", b"<!-- c -->", b'units="km" ', b"\r\n"]


def reformat(rnd: random.Random, tree, km: bool) -> tuple[bytes, bool]:
    """The CDM in `tree` (an lxml root read from to_xml output) written again with random valid
    formatting inside the scanner's subset: whitespace inside tags and around '=', quote styles,
    self-closing empty elements, comments between elements, CRLF, the XML declaration on/off,
    extra ignored attributes and namespace declarations;
    with km=True, one units="m" becomes a km value (a warning that carries its line).
    Returns (bytes, whether a km value was written)."""
    out = [rnd.choice(DECLS)]
    state = {"km": km}

    def ws(p=0.3) -> bytes:
        return rnd.choice(SPACES) if rnd.random() < p else b""

    def write(el, depth):
        tag = el.tag.encode()
        out.append(b"<" + tag)
        text = (el.text or "").encode()
        for name, value in el.attrib.items():
            value = value.encode()
            if state["km"] is True and name == "units" and value == b"m":
                value, state["km"] = b"km", "done"
                text = repr(float(text) / 1000).encode()
            q = rnd.choice((b'"', b"'"))
            out.append(rnd.choice(SPACES[:4]) + name.encode() + ws() + b"=" + ws() + q + value
                       + q)
        if rnd.random() < 0.05:
            out.append(rnd.choice(SPACES[:4]) + rnd.choice(EXTRA_ATTRS))
        out.append(ws())
        if not len(el) and not text.strip() and rnd.random() < 0.5:
            out.append(b"/>")
            return
        out.append(b">" + text)
        for child in el:
            out.append(b"\n" + b"  " * (depth + 1))
            if rnd.random() < 0.1:
                out.append(rnd.choice(COMMENTS) + ws(0.5))
            write(child, depth + 1)
        if len(el):
            out.append(b"\n" + b"  " * depth)
        out.append(b"</" + tag + ws(0.1) + b">")

    write(tree, 0)
    out.append(b"\n")
    data = b"".join(out)
    if rnd.random() < 0.3:
        data = data.replace(b"\n", b"\r\n")
    return data, state["km"] == "done"


def corrupt(rnd: random.Random, data: bytes) -> bytes:
    """One or two local changes from the XML-special alphabet: an insertion, a deletion, a
    swapped byte or a truncation."""
    b = bytearray(data)
    for _ in range(rnd.randint(1, 2)):
        i = rnd.randrange(len(b) + 1)
        op = rnd.randrange(6)
        if op <= 2:
            b[i:i] = rnd.choice(SNIPPETS)
        elif op == 3:
            del b[i:i + rnd.randint(1, 4)]
        elif op == 4 and i < len(b):
            b[i] = rnd.choice(b"<>&\"'=/!?:- \t\r\nxX1")
        else:
            del b[i:]
    return bytes(b)
