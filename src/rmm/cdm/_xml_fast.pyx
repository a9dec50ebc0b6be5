# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True
"""Compiled XML readers: the CDM's elements -> Cdm, without tokens or the Python builder loop.

    read_plain(data, name, lenient, warnings) -> Cdm | None    plain XML bytes, no lxml
    read_tree(root, first, name, lenient, warnings) -> Cdm | None    a checked lxml tree

Both describe each element in an `Elem` record (name, its first run of text, whether it has a
child element, its `units` and `parameter` attributes, its line) and hand it to `_on_elem`, which
sends a keyword element with a plain value to the compiled KVN reader's keyword store
(rmm.cdm._kvn_fast.Reader.on_key: Builder.run's inline rules in C, arrays as C doubles, the
models built in C), so XML and KVN share that code as they share the Python builder. Comments,
containers and everything else go where Builder.run sends them (the pending comments,
Builder.complain, Builder.key through Reader.key_token), on the same Builder object. Values with
a byte outside printable ASCII (non-ASCII text, a line break) go to the reference path
(Builder.key) as Python strings.

read_plain is a strict scanner for the XML that CDM senders write: UTF-8 (printable ASCII, tab,
LF and CRLF line ends, and valid UTF-8 of XML characters in text and values); no `&` at all (so
no entity or character reference), no DOCTYPE, CDATA section or processing instruction; an
optional `<?xml version="1.0" encoding="UTF-8"?>` declaration; XML comments; ASCII names,
unprefixed on elements; prefixed attributes only with declared prefixes; namespace names that
are plain URIs (`http://host/path`, `urn:a:b`). Inside that subset it checks every
well-formedness and namespace rule of XML 1.0 itself (names, quoting, matching end tags, unique
attributes, comment syntax, nothing after the root) and gives the element lines libxml2 gives
(the line of a start tag's closing `>`). Anything outside the subset, and anything it finds
wrong, it hands back: it never resolves anything, and lxml then parses the document with its
safe settings and words every error.

None (and a CdmError, which rmm.cdm.xml.read_xml catches) means: the next reader decides (lxml
and read_tree, then the Python reader, from the tokens), so errors and their wording are always
the Python reader's.

_kvn_fast.pyx has no .pxd to cimport its Reader from, so its source is included here (compiled
into this module too); _xmlwalk.pyx likewise, for the walk's helpers. The tests compare these
readers with the Python one (tests/test_cdm_xml_compiled.py, tests/test_cdm_xml_scan.py).
"""

include "_kvn_fast.pyx"
include "_xmlwalk.pyx"

from libc.string cimport strchr, strstr

cdef extern from "strings.h":
    int strncasecmp(const char* a, const char* b, size_t n) nogil

from rmm.cdm.builder import CONTAINERS


cdef struct Elem:
    Span name        # the element's local name
    Span text        # its first run of text, as the document gives it (n = 0: none)
    bint has_child   # it has a child element
    bint has_unit    # units="..." (without namespace) is given ...
    Span unit        # ... with this value
    bint has_param   # parameter="..." likewise
    Span param
    int line
    bint raw         # text is the document's bytes (read_plain): a CRLF is not yet a LF


cdef inline bint _same(Span a, Span b) noexcept nogil:
    return a.n == b.n and memcmp(a.s, b.s, a.n) == 0


cdef inline bint _equals(Span a, const char* text) noexcept nogil:
    cdef Py_ssize_t n = strlen(text)
    return a.n == n and memcmp(a.s, text, n) == 0


cdef inline bint _plain_ascii(const char* s, Py_ssize_t n) noexcept nogil:
    """Printable ASCII or tab only: what Reader.on_key's store may take as it is."""
    cdef Py_ssize_t i
    cdef unsigned char c
    for i in range(n):
        c = <unsigned char>s[i]
        if (c < 0x20 and c != 9) or c >= 0x7f:
            return False
    return True


cdef inline Span _span_stripped(Span t) noexcept nogil:
    """The text t without the ASCII blanks str.strip() removes at its ends."""
    cdef Span out
    cdef Py_ssize_t a
    cdef Py_ssize_t n = _blank_ends(t.s, t.n, &a)   # _xmlwalk.pyx
    out.s = t.s + a
    out.n = n - a
    return out


cdef object _text_of(Elem* e):
    """The element's text as lxml's `.text.strip()` gives it ("" when it has none): a CRLF in
    the document is a line feed in XML (read_plain hands back a document with a lone CR)."""
    text_ = _stripped_n(e.text.s, e.text.n)   # _xmlwalk.pyx
    if e.raw and "\r" in text_:
        text_ = text_.replace("\r\n", "\n")
    return text_


cdef int _keyword(Reader r, Elem* e) except -1:
    """A keyword element with a plain value: straight to the keyword store; otherwise its token
    to Builder.key. Returns BAIL when the Python reader must decide."""
    cdef Line ln
    ln.key = e.name
    ln.lineno = e.line
    ln.value = _span_stripped(e.text)
    ln.has_unit = 1 if e.has_unit else 0
    ln.unit = e.unit
    if (_plain_ascii(ln.key.s, ln.key.n) and _plain_ascii(ln.value.s, ln.value.n)
            and (not e.has_unit or _plain_ascii(e.unit.s, e.unit.n))):
        return r.on_key(&ln)
    # non-ASCII or a control character: the token the Python walk makes, to Builder.key
    tag = _cached_n(e.name.s, e.name.n)
    unit = _cached_n(e.unit.s, e.unit.n) if e.has_unit else None
    return r.key_token(tag, _text_of(e), unit, e.line, ENTRY_INDEX.get(tag, -1))


cdef object _element(Reader r, object b, Elem* e, object hint):
    """Any other element: a container, a COMMENT, a keyword element with children, USER_DEFINED
    (what rmm.cdm.xml._walk_py makes of it, then what Builder.run does with that token). Returns
    the comment hint in force after it; raises _Bail when the Python reader must decide."""
    tag = _cached_n(e.name.s, e.name.n)
    if _is_container(e.name.s, tag):
        h = _HINT_OF.get(tag)
        if h is not None:
            hint = h
        if tag not in CONTAINERS:
            b.complain(e.line, tag, "unexpected element with child elements")
    elif tag == "COMMENT":
        text_ = _text_of(e)
        if "\n" in text_:  # one comment per line, as KVN can only hold
            for part in text_.splitlines():
                r.pending.append((part.strip(), hint))
        else:
            r.pending.append((text_, hint))
    elif e.has_child and not _text_of(e):
        # a keyword-like element with children: Builder.run's SECTION_START test
        if tag not in CONTAINERS:
            b.complain(e.line, tag, "unexpected element with child elements")
    elif tag == "USER_DEFINED":
        param = _cached_n(e.param.s, e.param.n).strip() if e.has_param else ""
        if r.key_token("USER_DEFINED_" + param, _text_of(e), None, e.line, -1) == BAIL:
            raise _Bail()
    elif _keyword(r, e) == BAIL:
        raise _Bail()
    return hint


cdef object _on_elem(Reader r, object b, Elem* e, object hint):
    """One element, in document order: the comment hint in force after it."""
    cdef unsigned char first = <unsigned char>e.name.s[0]
    if (first < 128 and not 97 <= first <= 122 and not e.has_child
            and not _equals(e.name, "COMMENT") and not _equals(e.name, "USER_DEFINED")):
        # the common case, a keyword element holding only text: no Python name
        if _keyword(r, e) == BAIL:
            raise _Bail()
        return hint
    return _element(r, b, e, hint)


# -- read_tree: a checked lxml tree ----------------------------------------------------------------


cdef bint _elem_of_node(xmlNode* el, Elem* e) noexcept:
    """The record of a libxml2 element; False when the walk does not reproduce lxml's reading
    of it exactly (a text or attribute value in several nodes, a line past libxml2's cap)."""
    cdef xmlNode* c = el.children
    cdef xmlAttr* a = el.properties
    cdef xmlNode* v
    cdef Span* value
    cdef const char* aname
    e.name.s = <const char*>el.name
    e.name.n = strlen(e.name.s)
    e.line = el.line
    if e.line <= 0 or e.line >= 65535:
        return False  # lxml reads such lines through xmlGetLineNo's fallbacks
    e.text.s = e.name.s + e.name.n   # "" (no text)
    e.text.n = 0
    if c is not NULL and _is_text(c):
        if c.next is not NULL and _is_text(c.next):
            return False   # several text nodes (not made by this parser)
        e.text.s = <const char*>c.content
        e.text.n = strlen(e.text.s)
    e.has_child = _has_child_element(el)
    e.has_unit = e.has_param = e.raw = False
    while a is not NULL:  # the attributes without namespace
        aname = <const char*>a.name
        value = NULL
        if a.ns is NULL:
            if not e.has_unit and strcmp(aname, "units") == 0:
                e.has_unit = True
                value = &e.unit
            elif not e.has_param and strcmp(aname, "parameter") == 0:
                e.has_param = True
                value = &e.param
        if value is not NULL:
            v = a.children
            if v is NULL:
                value.s = e.name.s + e.name.n
                value.n = 0
            elif v.next is NULL and _is_text(v):
                value.s = <const char*>v.content
                value.n = strlen(value.s)
            else:
                return False   # a value in several nodes: lxml joins them
        a = a.next
    return True


def read_tree(cetree._Element root, tuple first, str name, bint lenient, list warnings):
    """The Cdm of the checked tree under `root` (`first`: the version token lex_xml starts
    with), or None when the Python reader must decide."""
    cdef xmlNode* top = root._c_node
    cdef xmlNode* c = top.children
    cdef Elem e
    b = Builder(name, lenient, warnings, True)
    r = Reader(b)
    hint = None
    if r.key_token(first[1], first[2], first[3], first[4], -1) == BAIL:
        return None
    try:
        while c is not NULL:
            if c.type == tree.XML_ELEMENT_NODE:
                if not _elem_of_node(c, &e):
                    return None
                hint = _on_elem(r, b, &e, hint)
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


# -- read_plain: the strict scanner ------------------------------------------------------------------

cdef enum:
    SCAN_DEPTH = 64    # open elements (libxml2 refuses 256 without huge_tree; a CDM has 6)
    SCAN_ATTRS = 24    # attributes on one element
    SCAN_NAME = 1000   # bytes in a name
    SCAN_NS = 16       # prefixes declared at once
    LINE_CAP = 65535   # libxml2's line numbers stop here (read_tree hands these back too)
    SCAN_BYTES = 1000000   # larger documents go to lxml, which knows libxml2's 10 MB limits on
                           # one text, comment, attribute or run of blanks (a CDM is ~10 kB)

cdef struct Scan:
    const char* p          # where the scan is (the document ends with the bytes object's NUL)
    int line               # the line of p
    int nattr              # the attributes of the last start tag: names and values
    Span attr_name[SCAN_ATTRS]
    Span attr_value[SCAN_ATTRS]
    int nns                # the namespace prefixes in scope, and the depth declaring each
    Span ns[SCAN_NS]
    int ns_depth[SCAN_NS]

# the two namespace names no xmlns attribute may bind (Namespaces in XML 1.0, section 3)
cdef const char* XML_NS = "http://www.w3.org/XML/1998/namespace"
cdef const char* XMLNS_NS = "http://www.w3.org/2000/xmlns/"


cdef bint _utf8_chars(const unsigned char* s, Py_ssize_t n) noexcept nogil:
    """s holds valid UTF-8 of XML characters only: no overlong form, surrogate, U+FFFE, U+FFFF
    or code point past U+10FFFF (XML 1.0 `Char`; the ASCII bytes are checked by the caller)."""
    cdef Py_ssize_t i = 0
    cdef unsigned char c, d
    cdef int k, more
    while i < n:
        c = s[i]
        if c < 0x80:
            i += 1
            continue
        d = s[i + 1]   # s[n] is the NUL ending the bytes: never a continuation byte
        if 0xC2 <= c <= 0xDF:
            more = 1
        elif 0xE0 <= c <= 0xEF:
            more = 2
            if (c == 0xE0 and d < 0xA0) or (c == 0xED and d > 0x9F):
                return False   # overlong, or a surrogate
            if c == 0xEF and d == 0xBF and s[i + 2] >= 0xBE:
                return False   # U+FFFE, U+FFFF (or a bad continuation, refused below)
        elif 0xF0 <= c <= 0xF4:
            more = 3
            if (c == 0xF0 and d < 0x90) or (c == 0xF4 and d > 0x8F):
                return False   # overlong, or past U+10FFFF
        else:
            return False
        for k in range(1, more + 1):
            if s[i + k] & 0xC0 != 0x80:
                return False
        i += more + 1
    return True


cdef bint _plain_document(const char* s, Py_ssize_t n) noexcept nogil:
    """Every ASCII byte printable, tab, LF or the CR of a CRLF, no `&`, no `]]>`, and the rest
    valid UTF-8 of XML characters."""
    cdef int high
    cdef const char* cr = <const char*>memchr(s, 13, n)
    if odd_bytes(s, n, &high) or (high and not _utf8_chars(<const unsigned char*>s, n)):
        return False
    if memchr(s, 93, n) != NULL and strstr(s, "]]>") != NULL:
        return False   # `]]>` is not allowed in text (and rare anywhere in a CDM)
    while cr != NULL:
        if cr[1] != 10:   # s[n] is the NUL ending the bytes
            return False
        cr = <const char*>memchr(cr + 2, 13, s + n - (cr + 2))
    return True


cdef extern from *:
    """
    /* 1 when a byte of s is a control character other than tab, LF, CR, or DEL, or `&`;
       *high = 1 when one is not ASCII. Branch-free, so the compiler vectorises it. */
    static int rmm_odd_bytes(const char *s, Py_ssize_t n, int *high) {
        const unsigned char *u = (const unsigned char *)s;
        unsigned char odd = 0, hi = 0;
        for (Py_ssize_t i = 0; i < n; i++) {
            unsigned char c = u[i];
            odd |= (unsigned char)((c < 0x20) & (c != 9) & (c != 10) & (c != 13));
            odd |= (unsigned char)((c == 0x7f) | (c == 38));
            hi |= c;
        }
        *high = hi >> 7;
        return odd;
    }
    /* the line feeds among the n bytes at s */
    static int rmm_line_feeds(const char *s, Py_ssize_t n) {
        int k = 0;
        for (Py_ssize_t i = 0; i < n; i++)
            k += s[i] == 10;
        return k;
    }
    """
    int odd_bytes "rmm_odd_bytes"(const char* s, Py_ssize_t n, int* high) noexcept nogil
    int line_feeds "rmm_line_feeds"(const char* s, Py_ssize_t n) noexcept nogil


cdef inline int _lines(const char* s, const char* e) noexcept nogil:
    """The line feeds from s to e."""
    return line_feeds(s, e - s)


cdef inline bint _is_space_char(char c) noexcept nogil:
    return c == 32 or c == 10 or c == 9 or c == 13   # XML's S


cdef inline bint _name_start(char c) noexcept nogil:
    return (65 <= c <= 90) or (97 <= c <= 122) or c == 95   # A-Z a-z _ (ASCII NameStartChar)


cdef inline bint _name_char(char c) noexcept nogil:
    return _name_start(c) or (48 <= c <= 57) or c == 45 or c == 46   # and 0-9 - .


cdef inline void _skip_space(Scan* S) noexcept nogil:
    while _is_space_char(S.p[0]):
        S.line += S.p[0] == 10
        S.p += 1


cdef inline bint _ncname(Scan* S, Span* out) noexcept nogil:
    """A name without colon at S.p (an NCName in ASCII)."""
    cdef const char* p = S.p
    if not _name_start(p[0]):
        return False
    p += 1
    while _name_char(p[0]):
        p += 1
    out.s = S.p
    out.n = p - S.p
    S.p = p
    return out.n <= SCAN_NAME


cdef bint _qname(Scan* S, Span* out, Py_ssize_t* colon) noexcept nogil:
    """An attribute name: an NCName, or prefix:local; colon: where the colon is, or -1."""
    cdef Span prefix, local
    if not _ncname(S, &prefix):
        return False
    colon[0] = -1
    out[0] = prefix
    if S.p[0] != 58:   # ':'
        return True
    S.p += 1
    if not _ncname(S, &local):
        return False
    colon[0] = prefix.n
    out.n = local.s + local.n - prefix.s
    return out.n <= SCAN_NAME


cdef bint _comment(Scan* S) noexcept nogil:
    """A comment at S.p (`<!--` seen): to its end. `--` may only end it; a `<` inside is handed
    back, as rmm.cdm.xml refuses `<!DOCTYPE` and `<!ENTITY` anywhere, comments included."""
    cdef const char* start = S.p + 4
    cdef const char* end = strstr(start, "--")
    if end == NULL or end[2] != 62:   # '>'
        return False
    if memchr(start, 60, end - start) != NULL:   # '<'
        return False
    S.line += _lines(start, end)
    S.p = end + 3
    return True


cdef bint _misc(Scan* S) noexcept nogil:
    """Blank space and comments (before or after the root element)."""
    while True:
        _skip_space(S)
        if S.p[0] == 60 and S.p[1] == 33 and S.p[2] == 45 and S.p[3] == 45:   # <!--
            if not _comment(S):
                return False
        else:
            return True


cdef bint _pseudo_attr(Scan* S, const char* name, Span* value) noexcept nogil:
    """S name Eq 'value' in the XML declaration."""
    cdef const char* start = S.p
    cdef char quote
    cdef const char* end
    _skip_space(S)
    if S.p == start or strncmp(S.p, name, strlen(name)) != 0:
        S.p = start
        return False
    S.p += strlen(name)
    _skip_space(S)
    if S.p[0] != 61:   # '='
        return False
    S.p += 1
    _skip_space(S)
    quote = S.p[0]
    if quote != 34 and quote != 39:
        return False
    end = <const char*>strchr(S.p + 1, quote)
    if end == NULL:
        return False
    value.s = S.p + 1
    value.n = end - value.s
    S.p = end + 1
    return True


cdef bint _xml_declaration(Scan* S) noexcept nogil:
    """`<?xml version="1.0" [encoding="UTF-8"] [standalone="yes|no"] ?>` at the start."""
    cdef Span v
    cdef const char* at
    S.p += 5
    if not _pseudo_attr(S, "version", &v) or not _equals(v, "1.0"):
        return False
    at = S.p
    if _pseudo_attr(S, "encoding", &v):
        if not (v.n == 5 and strncasecmp(v.s, "UTF-8", 5) == 0):
            return False
    elif S.p != at:
        return False   # "encoding" began but was not well formed
    at = S.p
    if _pseudo_attr(S, "standalone", &v):
        if not (_equals(v, "yes") or _equals(v, "no")):
            return False
    elif S.p != at:
        return False
    _skip_space(S)
    if S.p[0] != 63 or S.p[1] != 62:   # ?>
        return False
    S.p += 2
    return True


cdef inline bint _uri_char(char c) noexcept nogil:
    """A letter, digit or one of - . _ ~ : @ (characters any URI path segment may hold)."""
    return _name_char(c) or c == 126 or c == 58 or c == 64


cdef bint _plain_uri(Span v) noexcept nogil:
    """v is a namespace name libxml2 surely takes as a URI: scheme:path, or
    scheme://host[:port]path, the port of 1 to 9 digits, the host of letters, digits and - . _ ~, the path of those and
    : @ /. (libxml2 refuses a namespace name that is not a URI reference; anything fancier --
    %-escapes, queries, fragments, a user -- is handed back to it.)"""
    cdef Py_ssize_t i = 0, host
    if v.n == 0 or not (65 <= v.s[0] <= 90 or 97 <= v.s[0] <= 122):
        return False
    while i < v.n and (_name_char(v.s[i]) and v.s[i] != 95 or v.s[i] == 43):   # scheme
        i += 1
    if i == v.n or v.s[i] != 58:   # ':'
        return False
    i += 1
    if i + 1 < v.n and v.s[i] == 47 and v.s[i + 1] == 47:   # //host[:port]
        i += 2
        host = i
        while i < v.n and (_name_char(v.s[i]) or v.s[i] == 126):
            i += 1
        if i == host:
            return False
        if i < v.n and v.s[i] == 58:   # a port: 1 to 9 digits (libxml2 refuses an empty
            i += 1                      # one, and one past 2**31 - 1)
            host = i
            while i < v.n and 48 <= v.s[i] <= 57:
                i += 1
            if not 1 <= i - host <= 9:
                return False
        if i < v.n and v.s[i] != 47:
            return False
    while i < v.n and (_uri_char(v.s[i]) or v.s[i] == 47):
        i += 1
    return i == v.n


cdef bint _namespaces(Scan* S, int depth) noexcept nogil:
    """The namespace rules on the last start tag's attributes: its declarations (kept in scope
    until its end tag), then every prefixed attribute's prefix declared, and no two prefixed
    attributes with the same local name (one URI may have two prefixes: handed back)."""
    cdef int i, j
    cdef Span name, value, prefix
    for i in range(S.nattr):
        name = S.attr_name[i]
        value = S.attr_value[i]
        if _equals(name, "xmlns") or (name.n > 6 and memcmp(name.s, "xmlns:", 6) == 0):
            if _equals(value, XML_NS) or _equals(value, XMLNS_NS):
                return False
            if value.n and not _plain_uri(value):
                return False
            if name.n > 5:
                prefix.s = name.s + 6
                prefix.n = name.n - 6
                if value.n == 0 or _equals(prefix, "xml") or _equals(prefix, "xmlns"):
                    return False
                if S.nns == SCAN_NS:
                    return False
                S.ns[S.nns] = prefix
                S.ns_depth[S.nns] = depth
                S.nns += 1
    for i in range(S.nattr):
        name = S.attr_name[i]
        prefix.s = name.s
        prefix.n = 0
        while prefix.n < name.n and name.s[prefix.n] != 58:
            prefix.n += 1
        if prefix.n == name.n or _equals(prefix, "xmlns"):
            continue   # no prefix, or a declaration
        if _equals(prefix, "xml"):
            return False   # xml:lang and the like: handed back
        for j in range(S.nns - 1, -2, -1):
            if j < 0:
                return False   # the prefix is not declared
            if _same(S.ns[j], prefix):
                break
        for j in range(i + 1, S.nattr):
            if _same_local(name, prefix.n, S.attr_name[j]):
                return False
    return True


cdef inline bint _same_local(Span a, Py_ssize_t colon, Span b) noexcept nogil:
    """b is prefixed and has a's local name (a = prefix:local, colon = len(prefix))."""
    cdef Py_ssize_t k = 0
    while k < b.n and b.s[k] != 58:
        k += 1
    if k == b.n or (k == 5 and memcmp(b.s, "xmlns", 5) == 0):
        return False
    return a.n - colon == b.n - k and memcmp(a.s + colon, b.s + k, a.n - colon) == 0


cdef int _start_tag(Scan* S, Elem* e, int depth) noexcept nogil:
    """A start tag at S.p (`<` and a name start seen): its name, attributes and line into e and
    S. Returns 1 for <name ...>, 2 for <name .../>, 0 when it is handed back."""
    cdef const char* mark
    cdef char quote
    cdef const char* end
    cdef Py_ssize_t colon
    cdef int i, j, closing
    cdef Span name
    S.p += 1
    if not _ncname(S, &e.name) or S.p[0] == 58:
        return 0   # a prefixed element name: handed back
    S.nattr = 0
    while True:
        mark = S.p
        _skip_space(S)
        if S.p[0] == 62:   # '>'
            S.p += 1
            closing = 1
            break
        if S.p[0] == 47 and S.p[1] == 62:   # '/>'
            S.p += 2
            closing = 2
            break
        if S.p == mark or S.nattr == SCAN_ATTRS:
            return 0   # no blank space before an attribute, or too many
        if not _qname(S, &name, &colon):
            return 0
        _skip_space(S)
        if S.p[0] != 61:   # '='
            return 0
        S.p += 1
        _skip_space(S)
        quote = S.p[0]
        if quote != 34 and quote != 39:
            return 0
        end = <const char*>strchr(S.p + 1, quote)
        if end == NULL:
            return 0
        S.attr_value[S.nattr].s = S.p + 1
        S.attr_value[S.nattr].n = end - (S.p + 1)
        for i in range(S.attr_value[S.nattr].n):
            if <unsigned char>S.p[1 + i] < 32 or S.p[1 + i] == 60:
                return 0   # `<` (an error), or a tab or line end (XML makes it a space)
        S.attr_name[S.nattr] = name
        S.nattr += 1
        S.p = end + 1
    for i in range(S.nattr):
        for j in range(i + 1, S.nattr):
            if _same(S.attr_name[i], S.attr_name[j]):
                return 0   # an attribute given twice
    if not _namespaces(S, depth):
        return 0
    e.line = S.line   # libxml2's line of an element: where its start tag ends
    e.raw = True
    e.has_unit = e.has_param = False
    e.unit.s = e.param.s = e.name.s
    e.unit.n = e.param.n = 0
    for i in range(S.nattr):
        if not e.has_unit and _equals(S.attr_name[i], "units"):
            e.has_unit = True
            e.unit = S.attr_value[i]
        elif not e.has_param and _equals(S.attr_name[i], "parameter"):
            e.has_param = True
            e.param = S.attr_value[i]
    return closing


cdef bint _end_tag(Scan* S, Span open_name) noexcept nogil:
    """`</name S?>` at S.p, closing the element `open_name`."""
    cdef Span name
    S.p += 2
    if not _ncname(S, &name) or not _same(name, open_name):
        return False
    _skip_space(S)
    if S.p[0] != 62:
        return False
    S.p += 1
    return True


cdef bint _first_text(Scan* S, Elem* e) noexcept nogil:
    """After a start tag: the element's first run of text (comments before it skipped, as
    libxml2 drops the blank text before them), up to the `<` of a child or its end tag."""
    cdef const char* lt
    while True:
        lt = <const char*>strchr(S.p, 60)   # '<'
        if lt == NULL:
            return False
        e.text.s = S.p
        e.text.n = lt - S.p
        S.line += _lines(S.p, lt)
        S.p = lt
        if not (lt[1] == 33 and lt[2] == 45 and lt[3] == 45):   # not <!--
            break
        if _span_stripped(e.text).n:
            return False   # text, a comment, then perhaps more text: handed back
        if not _comment(S):
            return False
    e.has_child = _name_start(lt[1])
    return e.has_child or lt[1] == 47   # a child element or the end tag ('/')


def read_plain(bytes data, str name, bint lenient, list warnings):
    """The Cdm of the XML CDM `data` (BOM already removed) when it is plain XML of the subset
    above, or None: then lxml reads it."""
    cdef Scan S
    cdef Elem e
    cdef Elem root
    cdef Span open_names[SCAN_DEPTH]
    cdef Span ident, version
    cdef const char* s = data
    cdef const char* end = s + len(data)
    cdef const char* lt
    cdef int depth = 0, kind, i
    cdef bint has_id = False, has_version = False
    if len(data) > SCAN_BYTES or not _plain_document(s, len(data)):
        return None
    S.p = s
    S.line = 1
    S.nns = 0
    if strncmp(s, "<?xml", 5) == 0 and _is_space_char(s[5]):
        if not _xml_declaration(&S):
            return None
    if not _misc(&S) or S.p[0] != 60 or not _name_start(S.p[1]):
        return None
    if _start_tag(&S, &root, 0) != 1 or not _equals(root.name, "cdm"):
        return None
    for i in range(S.nattr):
        if _equals(S.attr_name[i], "id"):
            has_id, ident = True, S.attr_value[i]
        elif _equals(S.attr_name[i], "version"):
            has_version, version = True, S.attr_value[i]
    if not has_version or (has_id and not _equals(ident, "CCSDS_CDM_VERS")):
        return None   # rmm.cdm.xml._parse words these errors
    b = Builder(name, lenient, warnings, True)
    r = Reader(b)
    open_names[0] = root.name
    depth = 1
    hint = None
    try:
        # the version as rmm.cdm.xml._parse gives it: the attribute's str, .strip()ped
        if r.key_token("CCSDS_CDM_VERS", _stripped_n(version.s, version.n), None, root.line,
                       -1) == BAIL:
            return None
        while depth:
            lt = <const char*>strchr(S.p, 60)   # the text between elements is not read
            if lt == NULL:
                return None
            S.line += _lines(S.p, lt)
            S.p = lt
            if S.line >= LINE_CAP:
                return None
            if lt[1] == 47:   # '/'
                if not _end_tag(&S, open_names[depth - 1]):
                    return None
                depth -= 1
                while S.nns and S.ns_depth[S.nns - 1] == depth:
                    S.nns -= 1   # its namespace declarations go out of scope
            elif lt[1] == 33 and lt[2] == 45 and lt[3] == 45:   # <!--
                if not _comment(&S):
                    return None
            elif not _name_start(lt[1]) or depth == SCAN_DEPTH:
                return None   # <!DOCTYPE, <![CDATA[, <?pi, a bad name, too deep
            else:
                kind = _start_tag(&S, &e, depth)
                if kind == 0:
                    return None
                if kind == 2:   # <name/>
                    e.text.s = S.p
                    e.text.n = 0
                    e.has_child = False
                elif not _first_text(&S, &e):
                    return None
                hint = _on_elem(r, b, &e, hint)
                if kind == 1:
                    open_names[depth] = e.name
                    depth += 1
                else:
                    while S.nns and S.ns_depth[S.nns - 1] == depth:
                        S.nns -= 1   # <name xmlns:p="..."/>: out of scope at once
    except (_Bail, UnicodeDecodeError):
        return None
    if not _misc(&S) or S.p != end:
        return None   # something after the root element
    return r.finish()


# the section a COMMENT belongs to, by the container it is in (rmm.cdm.xml._HINT)
_HINT_OF = {"header": "H", "relativeMetadataData": "R", "metadata": "M", "data": "D"}
