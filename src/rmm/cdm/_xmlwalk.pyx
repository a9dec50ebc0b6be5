# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True
"""Compiled walk of a parsed CDM tree: the libxml2 nodes under an lxml root -> tokens.

The same tokens as rmm.cdm.xml._walk_py (the pure-Python reference), made without a Python proxy
per element: node name, text, `units`/`parameter` attribute and line are read from the libxml2
structs that lxml exposes through its Cython declarations (lxml/includes/*.pxd). Nothing here
parses or resolves anything: lxml has already built the tree with the lexer's safe parser.

Each value is read exactly as lxml would give it (`.text` = the first run of text/CDATA children,
`.get(name)` = the attribute without namespace, `.sourceline` = the element's line). Anything this
walk does not reproduce exactly -- a node that is not an element, text or CDATA (an entity
reference, say), a line at or past libxml2's 65535 cap, a text or attribute value in several
nodes -- makes `walk` return False, and the caller uses the pure-Python walk for that document.
"""

from cpython.unicode cimport PyUnicode_AsUTF8, PyUnicode_DecodeUTF8
from libc.string cimport strcmp, strlen, strncmp

from lxml.includes cimport etreepublic as cetree
from lxml.includes cimport tree
from lxml.includes.tree cimport xmlAttr, xmlNode

cetree.import_lxml__etree()

cdef extern from "libxml/xmlversion.h":
    const char* LIBXML_DOTTED_VERSION

# the lxml and libxml2 this module was compiled against: rmm.cdm.xml uses the walk only under the
# same ones (the _Element and xmlNode layouts read below are not a promised ABI)
LXML_VERSION = cetree.LXML_VERSION_STRING.decode("ascii")
LIBXML_VERSION = LIBXML_DOTTED_VERSION.decode("ascii")


class _Bail(Exception):
    """Raised inside the walk when the pure-Python walk must take this document."""


# A direct-mapped cache of the short strings every CDM repeats (element names, units): the same
# str object each time, so no decoding, and its hash is already known to the builder's dicts. A
# slot holds a str and its UTF-8 bytes (which live as long as the str); a lookup hashes the C
# string (FNV-1a) and compares it with the slot's bytes, so a collision only costs a decode.
cdef enum:
    _SLOTS = 1024  # a power of two
    _LONGEST = 64  # longer strings are decoded each time, not kept
cdef list _slot_str = [None] * _SLOTS
cdef const char* _slot_utf8[_SLOTS]


cdef object _cached_n(const char* s, Py_ssize_t n):
    """str of the n UTF-8 bytes at s (no NUL among them), from the cache when it is there."""
    cdef unsigned int h = 2166136261u
    cdef Py_ssize_t i
    if n > _LONGEST:
        return PyUnicode_DecodeUTF8(s, n, NULL)
    for i in range(n):
        h = (h ^ <unsigned char>s[i]) * 16777619u
    h &= _SLOTS - 1
    cdef const char* known = _slot_utf8[h]
    if known is not NULL and strncmp(known, s, n) == 0 and known[n] == 0:
        return _slot_str[h]
    text = PyUnicode_DecodeUTF8(s, n, NULL)
    _slot_str[h] = text             # keeps the str (and so its UTF-8 bytes) alive ...
    _slot_utf8[h] = PyUnicode_AsUTF8(text)   # ... for as long as it is in the slot
    return text


cdef inline object _cached(const char* s):
    """str of the NUL-terminated UTF-8 string s, from the cache when it is there."""
    return _cached_n(s, strlen(s))


cdef inline bint _is_space(unsigned char c) noexcept nogil:
    # the ASCII characters str.strip() removes: \t \n \v \f \r \x1c-\x1f and space
    return c == 32 or 9 <= c <= 13 or 28 <= c <= 31


cdef inline Py_ssize_t _blank_ends(const char* s, Py_ssize_t n, Py_ssize_t* start) noexcept nogil:
    """s[*start:end] is the n bytes at s without the ASCII blanks str.strip() removes at its
    ends: returns end."""
    cdef Py_ssize_t a = 0
    while a < n and _is_space(<unsigned char>s[a]):
        a += 1
    while n > a and _is_space(<unsigned char>s[n - 1]):
        n -= 1
    start[0] = a
    return n


cdef object _stripped_n(const char* s, Py_ssize_t n):
    """str(s[:n]).strip() for UTF-8 bytes: ASCII blanks cut here, the rest by str.strip()."""
    cdef Py_ssize_t a
    n = _blank_ends(s, n, &a)
    text = PyUnicode_DecodeUTF8(s + a, n - a, NULL)
    if n > a and (<unsigned char>s[a] >= 128 or <unsigned char>s[n - 1] >= 128):
        text = text.strip()  # a non-ASCII end may be Unicode blank space (NBSP, ...)
    return text


cdef inline object _stripped(const char* s):
    return _stripped_n(s, strlen(s))


cdef inline bint _is_text(xmlNode* c) noexcept nogil:
    return c.type == tree.XML_TEXT_NODE or c.type == tree.XML_CDATA_SECTION_NODE


cdef object _text(xmlNode* el):
    """el.text stripped, or "" when it has none (lxml's _collectText: the leading run of text and
    CDATA children; this parser merges a run into one node, so a second one is handed back)."""
    cdef xmlNode* c = el.children
    if c is NULL or not _is_text(c):
        return ""
    if c.next is not NULL and _is_text(c.next):
        raise _Bail()
    return _stripped(<const char*>c.content)


cdef object _attr(xmlNode* el, const char* name):
    """el.get(name) for an attribute without namespace: its value, or None when absent."""
    cdef xmlAttr* a = el.properties
    cdef xmlNode* v
    while a is not NULL:
        if a.ns is NULL and strcmp(<const char*>a.name, name) == 0:
            v = a.children
            if v is NULL:
                return ""
            if v.next is NULL and _is_text(v):
                return _cached(<const char*>v.content)
            raise _Bail()  # a value in several nodes: lxml joins them; leave it to Python
        a = a.next
    return None


cdef bint _has_child_element(xmlNode* el) noexcept nogil:
    cdef xmlNode* c = el.children
    while c is not NULL:
        if c.type == tree.XML_ELEMENT_NODE:
            return True
        c = c.next
    return False


cdef inline bint _is_container(const char* cname, object tag):
    """tag[0].islower(): a container (header, segment, ...) rather than a keyword element."""
    cdef unsigned char first = <unsigned char>cname[0]
    if first < 128:
        return 97 <= first <= 122
    return tag[0].islower()


cdef inline object _emit(list out, xmlNode* el, dict hint_table, object hint):
    """Append the token(s) of element `el`; return the comment hint in force after it."""
    cdef const char* cname = <const char*>el.name
    cdef long line = el.line
    if line <= 0 or line >= 65535:
        raise _Bail()  # lxml reads such lines through xmlGetLineNo's fallbacks
    tag = _cached(cname)
    if _is_container(cname, tag):
        # a container (header, segment, stateVector, ...)
        h = hint_table.get(tag)
        if h is not None:
            hint = h
        out.append((2, tag, "", None, line))
        return hint
    text = _text(el)
    if strcmp(cname, "COMMENT") == 0:
        if "\n" in text:  # one comment per line, as KVN can only hold
            for part in text.splitlines():
                out.append((1, "COMMENT", part.strip(), hint, line))
        else:
            out.append((1, "COMMENT", text, hint, line))
    elif not text and _has_child_element(el):
        out.append((2, tag, "", None, line))  # a keyword element with children
    elif strcmp(cname, "USER_DEFINED") == 0:
        param = _attr(el, "parameter")
        param = param.strip() if param else ""
        out.append((0, "USER_DEFINED_" + param, text, None, line))
    else:
        out.append((0, tag, text, _attr(el, "units"), line))
    return hint


def walk(cetree._Element root, list out, dict hint_table):
    """Append to `out` the tokens of every element under `root`, in document order (as
    root.iter() after the root); return False (out then partly filled) when the document holds
    something only the pure-Python walk reproduces exactly."""
    cdef xmlNode* top = root._c_node
    cdef xmlNode* c = top.children
    cdef xmlNode* nxt
    hint = None
    try:
        while c is not NULL:
            if c.type == tree.XML_ELEMENT_NODE:
                hint = _emit(out, c, hint_table, hint)
                nxt = c.children  # depth first: children, then siblings, then up
                if nxt is not NULL:
                    c = nxt
                    continue
            elif not _is_text(c):
                return False  # entity reference, comment, PI, XInclude marker: not ours
            while c.next is NULL:
                c = c.parent
                if c is top:
                    return True
            c = c.next
    except (_Bail, UnicodeDecodeError):  # (libxml2 keeps its tree valid UTF-8: never seen)
        return False
    return True
