"""The compiled XML walk (rmm.cdm._xmlwalk) against the pure-Python walk (rmm.cdm.xml._walk_py),
the reference: the same tokens, and so the same models, warnings and errors, for every XML input
we have (valid corpus, CARA samples converted to XML, bad corpus, crafted edge cases, mutated
bytes); and the fast parser settings against a plain lxml parse of the same bytes."""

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
from test_cdm_fuzz import mutate as fuzz_mutate

WALK = X._load_compiled_walk()
READER = X._load_compiled_reader()
needs_compiled = pytest.mark.skipif(WALK is None, reason="rmm.cdm._xmlwalk not built (pure "
                                    "Python install or RMM_PURE_PYTHON=1)")
needs_reader = pytest.mark.skipif(READER is None, reason="rmm.cdm._xml_fast not built (pure "
                                  "Python install or RMM_PURE_PYTHON=1)")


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


def lexed(data: bytes, compiled: bool):
    try:
        return "tokens", X.lex_xml(data, "f", compiled=compiled)
    except CdmError as exc:
        return "error", str(exc)


def test_corpus_is_all_there():
    assert len(CORPUS) >= 30 + (34 if SAMPLES.is_dir() else 0)


def test_both_compiled_modules_or_neither():
    """Both need Cython and lxml at build time: one without the other is a broken build (and
    would silently leave the XML reader slow)."""
    assert (WALK is None) == (READER is None)


@needs_compiled
@pytest.mark.parametrize("name, data, lenient", CORPUS, ids=[c[0] for c in CORPUS])
def test_corpus_same_tokens_models_errors(name, data, lenient):
    fast = lexed(data, True)
    assert fast == lexed(data, False)
    same_parse(data, lenient)
    if fast[0] == "tokens":
        assert WALK(X._parse(data, "f")[0], [], X._HINT) is True  # taken, not handed back


@needs_reader
@pytest.mark.parametrize("name, data, lenient", CORPUS, ids=[c[0] for c in CORPUS])
def test_corpus_valid_files_taken_by_compiled_reader(name, data, lenient):
    """Every valid CDM of the corpus is read by the compiled reader itself (not handed back)."""
    with pure_xml():
        if outcome(data, lenient)[0] == "error":
            pytest.skip("a bad file: the Python reader gives its error")
    root, first = X._parse(data, "f")
    assert READER(root, first, "f", lenient, []) is not None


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


@needs_compiled
@pytest.mark.parametrize("what, body", EDGE, ids=[e[0] for e in EDGE])
def test_edge_cases_same_tokens(what, body):
    data = document(body)
    fast = lexed(data, True)
    assert fast[0] == "tokens", fast
    assert fast == lexed(data, False)


def test_edge_case_values_as_lxml_gives_them():
    """A few of the edge cases spelled out (independent of either walk's code)."""
    toks = X.lex_xml(document(EDGE[5][1] + EDGE[6][1] + EDGE[4][1]))
    assert (0, "ORIGINATOR", "x\u00a0&<", None, 3) in toks     # NBSP stripped only at the ends
    assert (0, "X", "1", "km&", 3) in toks
    assert (0, "ORIGINATOR", "Zoë", None, 3) in toks
    assert (0, "ORIGINATOR", "A B C", None, 3) in toks


@needs_compiled
def test_other_encoding_same_tokens():
    """libxml2 holds the tree in UTF-8 whatever the document's encoding: a Latin-1 CDM."""
    data = ('<?xml version="1.0" encoding="ISO-8859-1"?>\n<cdm version="1.0">'
            '<ORIGINATOR>Zoé</ORIGINATOR><X units="µm">1</X></cdm>').encode("latin-1")
    fast = lexed(data, True)
    assert fast == lexed(data, False)
    assert fast[1][1:] == [(0, "ORIGINATOR", "Zoé", None, 2), (0, "X", "1", "µm", 2)]


@needs_compiled
def test_lines_past_libxml2_limit_handed_to_python():
    """libxml2 stores lines in 16 bits (65535 = "look elsewhere"): such a document goes to the
    Python walk, whose lxml sourceline handles it; the tokens still carry the true lines."""
    data = document(b"<X>1</X>" + b"\n" * 70_000 + b"<Y>2</Y>")
    root = X._parse(data, "f")[0]
    assert WALK(root, [], X._HINT) is False
    toks = X.lex_xml(data)
    assert toks == lexed(data, False)[1]
    assert toks[-1][1:] == ("Y", "2", None, 70_003)


@needs_compiled
def test_entity_reference_nodes_handed_to_python():
    """Entity references never reach the walk (DOCTYPE is refused), but a tree holding one, made
    here with a DOCTYPE-accepting parser, is handed back rather than read differently."""
    from lxml import etree

    parser = etree.XMLParser(resolve_entities=False, load_dtd=False, no_network=True)
    root = etree.fromstring(b'<!DOCTYPE cdm [<!ENTITY e "v">]><cdm version="1.0">'
                            b"<X>&e;</X></cdm>", parser)
    assert WALK(root, [], X._HINT) is False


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
        return lexed(data, False)
    finally:
        X._get_parser = saved


@pytest.mark.parametrize("name, data, lenient", CORPUS[::3], ids=[c[0] for c in CORPUS[::3]])
def test_fast_parser_against_plain_parser(name, data, lenient):
    """Dropping blank text nodes (remove_blank_text) changes no token."""
    assert lexed(data, False) == plain_tokens(data)


XML_SPECIAL = [b"<![CDATA[ x ]]>", b"&#160;", b"&#xA0;", b"&amp;", b"\xc2\xa0", b"\xe2\x80\x83",
               b'xmlns="urn:x" ', b'<n:A xmlns:n="urn:n">1</n:A>', b"<!-- c -->", b"<?p x?>",
               b" units=\"km\"", b"<COMMENT>a\nb</COMMENT>", b"<X/>", b"<a>", b"</a>", b"\n",
               b"  ", b"!", b"<!DOCTYPE x>", b"&e;", b"<", b">"]


def mutate(rnd: random.Random, data: bytes) -> bytes:
    b = bytearray(data)
    for _ in range(rnd.randint(1, 3)):
        i = rnd.randrange(len(b) + 1)
        op = rnd.randrange(4)
        if op == 0 and b:
            b[min(i, len(b) - 1)] ^= 1 << rnd.randrange(8)
        elif op == 1:
            del b[i:i + rnd.randint(1, 20)]
        else:
            b[i:i] = rnd.choice(XML_SPECIAL)
    return bytes(b)


@needs_compiled
@pytest.mark.parametrize("seed", range(4))
def test_mutated_inputs_same_outcome(seed):
    rnd = random.Random(seed)
    seeds = [d for _n, d, _l in CORPUS]
    for _ in range(400):
        data = mutate(rnd, rnd.choice(seeds))
        fast = lexed(data, True)
        assert fast == lexed(data, False)
        assert fast == plain_tokens(data)
        lenient = rnd.random() < 0.5
        same_parse(data, lenient)


@needs_compiled
def test_threads_same_tokens_and_models():
    """One parser per thread, and the walk's string cache shared by all: four threads lexing and
    reading the corpus at once get what one thread gets."""
    from concurrent.futures import ThreadPoolExecutor

    seeds = [(d, lenient) for _n, d, lenient in CORPUS]
    expected = [(lexed(d, True), outcome(d, lenient)) for d, lenient in seeds]

    def run(k):
        return [(lexed(d, True), outcome(d, lenient)) for d, lenient in seeds[k:] + seeds[:k]]

    with ThreadPoolExecutor(4) as pool:
        runs = list(pool.map(run, range(0, 40, 5)))
    for k, got in zip(range(0, 40, 5), runs, strict=True):
        for (tok_a, out_a), (tok_b, out_b) in zip(got, expected[k:] + expected[:k], strict=True):
            assert tok_a == tok_b
            assert_same(out_a, out_b)


@needs_compiled
def test_walk_not_used_under_another_lxml(monkeypatch):
    """The walk reads lxml's and libxml2's structs: built against another version, it is left
    unused (pure-Python walk) rather than trusted."""
    from rmm.cdm import _xmlwalk

    monkeypatch.setattr(_xmlwalk, "LXML_VERSION", "0.0.1")
    assert X._load_compiled_walk() is None
    assert X.lex_xml(CORPUS[0][1]) == lexed(CORPUS[0][1], False)[1]
    monkeypatch.undo()
    assert X._load_compiled_walk() is WALK


@needs_compiled
@settings(max_examples=300, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.sampled_from([d for _n, d, _l in CORPUS if not _n.startswith("xml_")]),
       st.integers(0, 10**9), st.binary(max_size=16))
def test_hypothesis_mutations_same_outcome(seed, where, junk):
    """The fuzz test's insertions (tests/test_cdm_fuzz.py) and its own mutations, compiled walk
    against Python walk."""
    i = where % (len(seed) + 1)
    for data in (seed[:i] + junk + seed[i:], seed[:i], fuzz_mutate(random.Random(where), seed)):
        assert lexed(data, True) == lexed(data, False)

