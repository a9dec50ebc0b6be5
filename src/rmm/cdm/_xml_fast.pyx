# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True
"""Compiled XML reader: the checked lxml tree -> Cdm, without tokens or the Python builder loop.

    read_tree(root, first, name, lenient, warnings) -> Cdm | None

It walks the libxml2 tree as rmm.cdm._xmlwalk does, and hands each keyword element to the
compiled KVN reader's keyword store (rmm.cdm._kvn_fast.Reader.on_key: Builder.run's inline rules
in C, arrays as C doubles, the models built in C), so XML and KVN share that code as they share
the Python builder. Comments, containers and everything else go where Builder.run sends them
(the pending comments, Builder.complain, Builder.key through Reader.key_token), on the same
Builder object. Values with a byte outside printable ASCII (non-ASCII text, a line break) go to
the reference path (Builder.key) as Python strings.

None (and a CdmError, which rmm.cdm.xml.read_xml catches) means: the Python reader decides, from
the tokens, so errors and their wording are always the Python reader's.

_kvn_fast.pyx has no .pxd to cimport its Reader from, so its source is included here (compiled
into this module too); _xmlwalk.pyx likewise, for the walk's helpers. The tests compare this
reader with the Python one (tests/test_cdm_xml_compiled.py).
"""

include "_kvn_fast.pyx"
include "_xmlwalk.pyx"

from rmm.cdm.builder import CONTAINERS


cdef inline bint _plain_ascii(const char* s, Py_ssize_t n) noexcept nogil:
    """Printable ASCII or tab only: what Reader.on_key's store may take as it is."""
    cdef Py_ssize_t i
    cdef unsigned char c
    for i in range(n):
        c = <unsigned char>s[i]
        if (c < 0x20 and c != 9) or c >= 0x7f:
            return False
    return True


cdef inline Span _span_stripped(const char* s):
    """The text s without the ASCII blanks str.strip() removes at its ends."""
    cdef Span out
    cdef Py_ssize_t a
    cdef Py_ssize_t n = _blank_ends(s, &a)   # _xmlwalk.pyx
    out.s = s + a
    out.n = n - a
    return out


cdef int _keyword(Reader r, xmlNode* el, const char* cname, int line) except -1:
    """A keyword element with a plain value: straight to the keyword store; otherwise its token
    to Builder.key. Returns BAIL when the Python reader must decide."""
    cdef Line ln
    cdef xmlNode* c = el.children
    cdef xmlAttr* a = el.properties
    cdef xmlNode* v
    cdef bint plain = True
    ln.key.s = cname
    ln.key.n = strlen(cname)
    ln.lineno = line
    ln.has_unit = 0
    plain = _plain_ascii(ln.key.s, ln.key.n)
    if c is NULL or not _is_text(c):
        ln.value.s = cname + ln.key.n   # "" (no text)
        ln.value.n = 0
    elif c.next is not NULL and _is_text(c.next):
        return BAIL   # several text nodes (not made by this parser)
    else:
        ln.value = _span_stripped(<const char*>c.content)
        plain = plain and _plain_ascii(ln.value.s, ln.value.n)
    while a is not NULL:  # units="...": the attribute without namespace
        if a.ns is NULL and strcmp(<const char*>a.name, "units") == 0:
            v = a.children
            ln.has_unit = 1
            if v is NULL:
                ln.unit.s = cname + ln.key.n
                ln.unit.n = 0
            elif v.next is NULL and _is_text(v):
                ln.unit.s = <const char*>v.content
                ln.unit.n = strlen(ln.unit.s)
                plain = plain and _plain_ascii(ln.unit.s, ln.unit.n)
            else:
                return BAIL
            break
        a = a.next
    if plain:
        return r.on_key(&ln)
    # non-ASCII or a control character: the token the Python walk makes, to Builder.key
    tag = _cached(cname)
    unit = _attr(el, "units")
    return r.key_token(tag, _text(el), unit, line, ENTRY_INDEX.get(tag, -1))


cdef object _element(Reader r, object b, xmlNode* c, const char* cname, long line,
                     object hint):
    """Any other element: a container, a COMMENT, a keyword element with children, USER_DEFINED
    (what rmm.cdm.xml._walk_py makes of it, then what Builder.run does with that token). Returns
    the comment hint in force after it; raises _Bail when the Python reader must decide."""
    tag = _cached(cname)
    if _is_container(cname, tag):
        h = _HINT_OF.get(tag)
        if h is not None:
            hint = h
        if tag not in CONTAINERS:
            b.complain(line, tag, "unexpected element with child elements")
    elif strcmp(cname, "COMMENT") == 0:
        text_ = _text(c)
        if "\n" in text_:  # one comment per line, as KVN can only hold
            for part in text_.splitlines():
                r.pending.append((part.strip(), hint))
        else:
            r.pending.append((text_, hint))
    elif _has_child_element(c) and not _text(c):
        # a keyword-like element with children: Builder.run's SECTION_START test
        if tag not in CONTAINERS:
            b.complain(line, tag, "unexpected element with child elements")
    elif strcmp(cname, "USER_DEFINED") == 0:
        param = _attr(c, "parameter")
        param = param.strip() if param else ""
        if r.key_token("USER_DEFINED_" + param, _text(c), None, line, -1) == BAIL:
            raise _Bail()
    elif _keyword(r, c, cname, line) == BAIL:
        raise _Bail()
    return hint


def read_tree(cetree._Element root, tuple first, str name, bint lenient, list warnings):
    """The Cdm of the checked tree under `root` (`first`: the version token lex_xml starts
    with), or None when the Python reader must decide."""
    cdef xmlNode* top = root._c_node
    cdef xmlNode* c = top.children
    cdef const char* cname
    cdef unsigned char first_byte
    cdef long line
    b = Builder(name, lenient, warnings, True)
    r = Reader(b)
    hint = None
    if r.key_token(first[1], first[2], first[3], first[4], -1) == BAIL:
        return None
    try:
        while c is not NULL:
            if c.type == tree.XML_ELEMENT_NODE:
                cname = <const char*>c.name
                line = c.line
                if line <= 0 or line >= 65535:
                    return None
                first_byte = <unsigned char>cname[0]
                if (first_byte < 128 and not 97 <= first_byte <= 122
                        and strcmp(cname, "COMMENT") != 0 and strcmp(cname, "USER_DEFINED") != 0
                        and not _has_child_element(c)):
                    # the common case, a keyword element holding only text: no Python name
                    if _keyword(r, c, cname, line) == BAIL:
                        return None
                else:
                    hint = _element(r, b, c, cname, line, hint)
                if c.children is not NULL:  # depth first: children, then siblings, then up
                    c = c.children
                    continue
            elif not _is_text(c):
                return None  # entity reference, comment, PI, XInclude marker: not ours
            while c.next is NULL:
                c = c.parent
                if c is top:
                    return r.finish()
            c = c.next
    except (_Bail, UnicodeDecodeError):
        return None
    return r.finish()


# the section a COMMENT belongs to, by the container it is in (rmm.cdm.xml._HINT)
_HINT_OF = {"header": "H", "relativeMetadataData": "R", "metadata": "M", "data": "D"}
