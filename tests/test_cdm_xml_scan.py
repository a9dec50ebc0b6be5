"""The strict XML scanner (rmm.cdm._xml_fast, `rmm.cdm.xml._c_scan`) against lxml, the reference:
parse_cdm on its default path (scanner first) gives the same model, warnings and error text as
the pure-lxml path (lxml parse, Python walk, Python builder), for crafted documents that each make
one local change to a valid CDM (every XML 1.0 / Namespaces well-formedness violation we could
think of in printable ASCII, things outside the scanner's subset, valid variations it must read
exactly as lxml does: quotes, blanks inside tags, comments, CRLF, multi-line tags and the lines
they give), for every fixture, and for random re-formattings and corruptions (hypothesis).
Besides the outcomes: valid documents inside the subset must be taken by the scanner (the fast
path is really exercised), documents outside it or not well-formed must be handed back to lxml.
The cases live in tests/xml_scan_cases.py; documents of 9-11 MB (libxml2's limits without
huge_tree) are built one at a time in test_big_document_same_outcome_as_lxml.
"""

import random

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from cdm_compare import assert_same, outcome, pure_xml
from cdm_compare import same_xml_parse as same_parse
from cdm_paths import BAD, DATA, ROOT, SAMPLES
from rmm.cdm import read_cdm, to_xml
from rmm.cdm import xml as X
from rmm.errors import CdmError
from xml_scan_cases import BAIL, BASE, BIG, BROKEN, CASES, OUTSIDE, TAKE, UTF8, V2, VALID, corrupt, reformat

_load = getattr(X, "_load_compiled_scan", None)
SCAN = _load() if _load is not None else None
pytestmark = pytest.mark.skipif(
    SCAN is None, reason="no strict XML scanner: rmm.cdm.xml._load_compiled_scan missing (older "
    "rmm) or it returned None (rmm.cdm._xml_fast not built: pure-Python install or "
    "RMM_PURE_PYTHON=1)")

def taken(data: bytes, lenient: bool = False) -> bool:
    """Whether the scanner reads `data` itself (None or a CdmError: handed back to lxml)."""
    if data[:3] == b"\xef\xbb\xbf":
        data = data[3:]  # parse_cdm strips one BOM before the XML reader sees the bytes
    try:
        return SCAN(data, "f", lenient, []) is not None
    except CdmError:
        return False
    except Exception as exc:
        pytest.fail(f"the scanner raised {type(exc).__name__}: {exc}")


def in_subset(data: bytes) -> bool:
    """The scanner's subset, roughly (used for the fixtures): UTF-8 text (the brief said printable
    ASCII; the scanner reads UTF-8) with no control character but tab/LF/CR, no '&', no lone CR,
    no CDATA/PI/DOCTYPE, no declaration past byte 0."""
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        return False
    if any(ord(c) < 32 and c not in "\t\n\r" for c in text) or b"&" in data:
        return False
    if data.replace(b"\r\n", b"").find(b"\r") >= 0 or b"<![CDATA[" in data or b"<!D" in data:
        return False
    return data.find(b"<?", 1) < 0


@pytest.mark.parametrize("lenient", [False, True], ids=["strict", "lenient"])
@pytest.mark.parametrize("what, data, expect", CASES, ids=[c[0] for c in CASES])
def test_crafted_case_same_outcome_as_lxml(what, data, expect, lenient):
    ref = same_parse(data, lenient)
    if expect == TAKE:
        assert ref[0] == "ok", ref[1]  # the case itself: a valid CDM
        assert taken(data, lenient), "a valid CDM inside the subset was handed back to lxml"
    elif expect == BAIL:
        assert not taken(data, lenient), "outside the subset / not well-formed, yet taken"


def test_crafted_cases_are_many_and_varied():
    assert len(CASES) >= 120
    kinds = {expect for _w, _d, expect in CASES}
    assert kinds == {TAKE, BAIL, None}


@pytest.mark.parametrize("lenient", [False, True], ids=["strict", "lenient"])
def test_cases_are_what_they_claim(lenient):
    """The case lists themselves, checked with lxml: the broken ones are rejected as XML (or
    refused for a declaration), the others are well-formed (a model, or a CDM-level error)."""
    def xml_error(msg):
        return ": XML: not well-formed XML" in msg or "declarations are not allowed" in msg

    with pure_xml():
        for what, data, _e in BROKEN:
            kind, msg = outcome(data, lenient)[:2]
            assert kind == "error" and xml_error(msg), (what, msg)
        for what, data, _e in VALID + UTF8 + OUTSIDE:
            kind, msg = outcome(data, lenient)[:2]
            assert kind == "ok" or not xml_error(msg), (what, msg)
    assert all(e == BAIL for _w, _d, e in OUTSIDE + BROKEN)


@pytest.mark.parametrize("what, make, expect", BIG, ids=[c[0] for c in BIG])
def test_big_document_same_outcome_as_lxml(what, make, expect):
    """libxml2's 10 MB limits (text node, comment, input buffer): the scanner must hand back what
    lxml refuses. One document at a time, strict mode only (the limits are lenient-blind)."""
    data = make()
    ref = same_parse(data, False)
    if expect == BAIL:
        assert ref[0] == "error" and ": XML: not well-formed XML" in ref[1], ref[1][:200]
        assert not taken(data), "past libxml2's limits, yet taken"


def test_line_numbers_are_those_of_the_closing_bracket():
    """libxml2's sourceline is the line of the start tag's '>' (spelled out here, not taken from
    either reader): the scanner must give that line in the unit warning."""
    data = next(d for w, d, _e in CASES if w == "multi-line start tag: line of '>'")
    line = data[:data.index(b'units="km"\n\n>')].count(b"\n") + 3
    r = outcome(data, False)
    assert r[0] == "ok" and r[2] and r[2][0].startswith(f"f:{line}: MISS_DISTANCE: unit [km]")
    assert taken(data)


def fixtures() -> list[tuple[str, bytes, bool]]:
    """Every valid XML input we have: XML files, and KVN files (and the CARA samples) through
    to_xml."""
    out = []
    for folder in (DATA, ROOT / "fixtures" / "cdm"):
        for p in sorted(folder.glob("*.xml")):
            out.append((p.name, p.read_bytes(), False))
        for p in sorted(folder.glob("*.kvn")):
            out.append((p.name + ".xml", to_xml(read_cdm(p).cdm).encode(), False))
    if SAMPLES.is_dir():
        for p in sorted(SAMPLES.glob("*.cdm")):
            out.append((p.name + ".xml", to_xml(read_cdm(p, lenient=True).cdm).encode(), True))
    return out


FIXTURES = fixtures()


@pytest.mark.parametrize("name, data, lenient", FIXTURES, ids=[f[0] for f in FIXTURES])
def test_fixture_same_outcome_and_taken(name, data, lenient):
    ref = same_parse(data, lenient)
    if ref[0] == "ok" and in_subset(data):
        assert taken(data, lenient), "a valid fixture inside the subset was handed back"
    elif not in_subset(data):
        assert not taken(data, lenient)


@pytest.mark.parametrize("path", sorted(BAD.glob("*.xml")), ids=lambda p: p.name)
def test_bad_corpus_same_error(path):
    same_parse(path.read_bytes(), True)
    same_parse(path.read_bytes(), False)


def test_most_fixtures_exercise_the_scanner():
    """The scanner is really used: nearly every converted fixture is inside its subset."""
    inside = [n for n, d, _l in FIXTURES if in_subset(d)]
    assert len(inside) >= 0.8 * len(FIXTURES)


def test_scanner_warnings_and_name():
    """Taken documents carry the file name given, and only the scanner's own warnings."""
    data = next(d for w, d, _e in CASES if w == "two warnings on two lines")
    warnings = ["left over"]
    got = outcome(data, False, name="dir/some file.xml")
    with pure_xml():
        assert_same(got, outcome(data, False, name="dir/some file.xml"))
    assert len(got[2]) == 2 and all(w.startswith("dir/some file.xml:") for w in got[2])
    assert SCAN(data, "dir/some file.xml", False, warnings) is not None
    assert warnings[1:] == got[2]


def _any_outcome(data: bytes):
    try:
        return outcome(data, False)
    except Exception as exc:  # reported by the case tests; here only sameness counts
        return ("exception", repr(exc), [], None)


def test_threads_same_outcomes():
    """The scanner keeps no state between calls: four threads reading the cases at once get what
    one thread gets."""
    from concurrent.futures import ThreadPoolExecutor

    docs = [d for _w, d, _e in CASES[::2] if len(d) < 1_000_000]
    expected = [_any_outcome(d) for d in docs]

    def run(k):
        return [_any_outcome(d) for d in docs[k:] + docs[:k]]

    with ThreadPoolExecutor(4) as pool:
        runs = list(pool.map(run, range(0, 40, 10)))
    for k, got in zip(range(0, 40, 10), runs, strict=True):
        for a, b in zip(got, expected[k:] + expected[:k], strict=True):
            if a[0] == "exception":
                assert a == b
            else:
                assert_same(a, b)


def _trees():
    from lxml import etree

    return [etree.fromstring(d, X._get_parser()) for d in (BASE, V2)
            + tuple(d for n, d, _l in FIXTURES[::4] if in_subset(d))]


TREES = _trees() if SCAN is not None else [None]


@settings(max_examples=500, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.sampled_from(range(len(TREES))), st.integers(0, 2**32), st.booleans(),
       st.booleans(), st.booleans())
def test_hypothesis_reformatted_and_corrupted(which, seed, km, broken, lenient):
    """Random valid formatting of a fixture (taken by the scanner and read as lxml reads it),
    and the same with one or two corruptions from an alphabet of XML-special snippets (read as
    lxml reads it, which is usually an error)."""
    rnd = random.Random(seed)
    data, warned = reformat(rnd, TREES[which], km)
    if not broken:
        ref = same_parse(data, lenient)
        assert ref[0] == "ok", ref[1]
        assert bool(ref[2]) >= warned
        assert taken(data, lenient)
        return
    same_parse(corrupt(rnd, data), lenient)


def with_root_attribute(attr: str, value: str) -> bytes:
    return BASE.replace(b"<cdm ", f'<cdm {attr}="{value}" '.encode(), 1)


def test_scanner_takes_the_usual_namespace_names():
    for value in ("http://www.w3.org/2001/XMLSchema-instance", "urn:ccsds:schema:ndmxml",
                  "https://sanaregistry.org:8080/r/ndmxml_unqualified", ""):
        data = with_root_attribute("xmlns", value)
        assert SCAN(data, "f", False, []) is not None, value
        same_parse(data, False)


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.sampled_from(["http://", "urn:", "", "h://a:12/", "x:", "1:", "a+b.c-d:", "a_b:"]),
       st.text(alphabet="ab:/.-_~@%?#[]!$'()*+,;= 1AZ09<\\^`{|}\té", max_size=20),
       st.sampled_from(["xmlns", "xmlns:q"]))
def test_namespace_names_read_as_lxml_reads_them(lead, rest, attr):
    """libxml2 refuses a namespace name that is not a URI reference: whatever the scanner takes
    (its plain-URI forms), lxml must take too, with the same model; the rest it hands back."""
    same_parse(with_root_attribute(attr, lead + rest), False)
