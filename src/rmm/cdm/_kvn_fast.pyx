# cython: language_level=3, boundscheck=False, wraparound=False, cdivision=True
"""Compiled KVN reader: bytes -> Cdm in one pass over the text (see rmm.cdm.accel).

    parse_kvn(data, name, lenient, warnings) -> Cdm | None

It scans the lines in C and stores the common keyword itself: a known keyword, in its section, seen
for the first time, in the standard unit (or none), with a plain value (a number, NaN where the
Python reader allows it, text, an enumeration value, a calendar or day-of-year time, an integer).
It also opens the sections in their usual order (CCSDS_CDM_VERS, the first relative keyword,
OBJECT = OBJECT1 / OBJECT2). Array values (state vector, covariances, relative vector) stay C
doubles until the numpy arrays are made, and the models are built as _Section.fast builds them.
Every other line goes to the Python reference path, Builder.key, on the same Builder object, so
warnings and lenient handling are the Python reader's own; a line with non-ASCII text is lexed by
lex_kvn itself.

It returns None, and the Python reader then reads the file from scratch, on anything the Python
lexer refuses (an ASCII control character, a line that is not `KEYWORD = value` or COMMENT), on a
duplicate keyword, and when a mandatory part is missing. A CdmError raised on the way also makes
rmm.cdm.parse_cdm rerun the Python reader, so errors are always the Python ones.

The rules are copies of rmm.cdm.kvn.lex_kvn, rmm.cdm.builder.Builder.run / .finish,
rmm.cdm.times.fast_time and rmm.cdm.model._Section.fast; change them together
(tests/test_cdm_compiled_against_python.py compares both readers).
"""

from cpython.buffer cimport PyBUF_C_CONTIGUOUS, PyBUF_WRITABLE, PyBuffer_Release, PyObject_GetBuffer
from cpython.datetime cimport datetime_new, import_datetime
from cpython.long cimport PyLong_FromLongLong
from cpython.object cimport PyObject
from libc.math cimport isfinite
from libc.string cimport memchr, memcmp, memcpy

from datetime import UTC

import numpy as np

from rmm.cdm.builder import _MANDATORY, FAST, Builder, comment_hbr
from rmm.cdm.kvn import lex_kvn
from rmm.cdm.keywords import COV_KEYS, EXTRA_ROWS, RELSV_KEYS, ROW_KEYS, SPECS, STATE_KEYS, XYZ_KEYS
from pydantic import BaseModel

from rmm.cdm.model import Cdm, Data, Header, Metadata, ObjectSegment, Relative

cdef extern from "Python.h":
    double PyOS_string_to_double(const char *s, char **endptr, PyObject *overflow) except? -1.0
    object PyUnicode_DecodeASCII(const char *s, Py_ssize_t size, const char *errors)

import_datetime()

cdef enum:
    MAXKW = 256      # keywords in the table (190 now)
    MAXARR = 80      # array keywords (78 now)
    NSLOT = 6        # sections: header, relative, OBJECT1 metadata, data, OBJECT2 metadata, data
    HASHSIZE = 1024  # open-addressing table keyword text -> entry
    BAIL = 1         # handlers return 0 (go on) or BAIL (let the Python reader decide)

# -- the keyword table, built from rmm.cdm.builder.FAST ---------------------------------------

cdef struct Entry:
    int code        # builder._fast_entry: 1 number, 2 number x factor, 3 array number,
                    # 4 array number x factor, 5 text, 6 enumeration, 7 time, 8 integer
    int part        # 0 H, 1 R, 2 M, 3 D
    int v2          # CDM 2.0 keyword (the reference path takes it in a 1.0 message)
    int nan_ok      # an optional number: NaN is allowed (stored as None)
    int aidx        # index among the array keywords, -1 for a scalar
    int unit_len    # length of the standard unit, -1 when the keyword has none
    char unit[24]
    double factor   # standard unit -> SI
    int name_len
    char name[48]

cdef Entry ENTRIES[MAXKW]
cdef int NENTRY = 0
cdef short HASHED[HASHSIZE]   # entry index + 1; 0 = empty
cdef list KW = []        # entry -> keyword (str), the same object for every file
cdef list ATTR = []      # entry -> model attribute (scalars) or keyword (arrays)
cdef list ENUM = []      # entry -> allowed values (frozenset) or None
cdef list ARRAY_KW = []  # array index -> keyword
PART_CODES = "HRMD"


cdef extern from *:
    """
    #include <stdint.h>
    #include <string.h>
    /* hash of a keyword: its length and its first and last 8 bytes (the bytes themselves for a
       shorter one), mixed by multiplications; entries with the same hash are told apart by
       comparing the text */
    static inline unsigned int rmm_text_hash(const char *s, Py_ssize_t n) {
        uint64_t a = 0, b = 0;
        if (n >= 8) {
            memcpy(&a, s, 8);
            memcpy(&b, s + n - 8, 8);
        } else {
            memcpy(&a, s, (size_t)n);
        }
        uint64_t h = (a * 0x9E3779B97F4A7C15ULL) ^ (b * 0xC2B2AE3D27D4EB4FULL) ^ (uint64_t)n;
        return (unsigned int)((h ^ (h >> 29)) * 0x94D049BB133111EBULL >> 32);
    }
    """
    unsigned int text_hash "rmm_text_hash"(const char *s, Py_ssize_t n)


cdef int find_entry(const char *s, Py_ssize_t n) noexcept:
    """The entry of keyword s[:n], or -1."""
    cdef unsigned int h
    cdef int e
    if n <= 0 or n >= 48:
        return -1
    h = text_hash(s, n) & (HASHSIZE - 1)
    while True:
        e = HASHED[h] - 1
        if e < 0:
            return -1
        if ENTRIES[e].name_len == n and memcmp(ENTRIES[e].name, s, n) == 0:
            return e
        h = (h + 1) & (HASHSIZE - 1)


def _build_table():
    global NENTRY
    cdef Entry *ent
    cdef unsigned int h
    arrays = [kw for kw, f in FAST.items() if f[0] in (3, 4)]
    assert len(FAST) <= MAXKW and len(arrays) <= MAXARR
    for kw, (code, part, attr, unit, factor, nan_ok, allowed) in FAST.items():
        name = kw.encode()
        ent = &ENTRIES[NENTRY]
        ent.code = code
        ent.part = PART_CODES.index(part)
        ent.v2 = SPECS[kw].v2
        ent.nan_ok = nan_ok
        ent.aidx = arrays.index(kw) if kw in arrays else -1
        ent.factor = factor
        ent.unit_len = -1
        if unit is not None:
            u = unit.encode()
            assert len(u) < 24
            ent.unit_len = len(u)
            memcpy(ent.unit, <const char *>u, len(u))
        assert len(name) < 48
        ent.name_len = len(name)
        memcpy(ent.name, <const char *>name, len(name))
        h = text_hash(name, len(name)) & (HASHSIZE - 1)
        while HASHED[h]:
            h = (h + 1) & (HASHSIZE - 1)
        HASHED[h] = NENTRY + 1
        KW.append(kw)
        ATTR.append(attr)
        ENUM.append(allowed)
        NENTRY += 1
    ARRAY_KW.extend(arrays)
    return {kw: i for i, kw in enumerate(arrays)}


ARRAY_INDEX = _build_table()
ENTRY_INDEX = {kw: i for i, kw in enumerate(KW)}
cdef list SPEC = [SPECS[kw] for kw in KW]   # entry -> keywords.Spec (for Builder.float_key)
cdef int OBJECT_ENTRY = ENTRY_INDEX["OBJECT"]   # seen again: the next segment, not a duplicate
# per section code: the entries of the mandatory keywords and their attributes
MANDATORY = {p: [(ENTRY_INDEX[s.keyword], s.attr) for s in specs] for p, specs in _MANDATORY.items()}
_ALL9 = COV_KEYS + ROW_KEYS["CDRG"] + ROW_KEYS["CSRP"] + ROW_KEYS["CTHR"]

cdef int STATE_A[6]
cdef int RELSV_A[6]
cdef int COV_A[21]
cdef int XYZ_A[21]
cdef int ALL9_A[45]
cdef int TRI_I[45]    # (row, column) of the k-th lower-triangle keyword
cdef int TRI_J[45]


def _build_indexes():
    tri = [(i, j) for i in range(9) for j in range(i + 1)]
    for k in range(6):
        STATE_A[k] = ARRAY_INDEX[STATE_KEYS[k]]
        RELSV_A[k] = ARRAY_INDEX[RELSV_KEYS[k]]
    for k in range(21):
        COV_A[k] = ARRAY_INDEX[COV_KEYS[k]]
        XYZ_A[k] = ARRAY_INDEX[XYZ_KEYS[k]]
    for k in range(45):
        ALL9_A[k] = ARRAY_INDEX[_ALL9[k]]
        TRI_I[k], TRI_J[k] = tri[k]
    # the extra rows are the keys 21.. of _ALL9, row by row, in EXTRA_ROWS order
    starts, k = [], 21
    for row in EXTRA_ROWS:
        starts.append((row, k, k + len(ROW_KEYS[row])))
        k += len(ROW_KEYS[row])
    return starts


EXTRA_ROW_RANGES = _build_indexes()   # [(row name, first key, end)] in _ALL9
_empty = np.empty
MISSING = object()   # an array partly given (an error: the Python reader reports it)

# -- lexing ------------------------------------------------------------------------------------


cdef extern from *:
    """
    /* 0: an ASCII control character (not tab, CR, LF) or DEL, which the Python lexer refuses;
       1: printable ASCII, tab, CR and LF only; 2: also bytes >= 0x80 (UTF-8: those lines are
       lexed by lex_kvn). Plain C so that gcc vectorises the loop (16+ bytes a step). */
    static int rmm_text_kind(const unsigned char *s, Py_ssize_t n) {
        unsigned char bad = 0, high = 0;
        for (Py_ssize_t i = 0; i < n; i++) {
            unsigned char c = s[i];
            bad |= (unsigned char)(((c < 0x20) & (c != 9) & (c != 10) & (c != 13)) | (c == 0x7f));
            high |= c;
        }
        return bad ? 0 : (high & 0x80) ? 2 : 1;
    }
    """
    int text_kind "rmm_text_kind"(const unsigned char *s, Py_ssize_t n)


cdef bint has_high(const char *s, const char *e) noexcept:
    while s < e:
        if <unsigned char>s[0] & 0x80:
            return True
        s += 1
    return False


cdef inline bint blank(char c) noexcept:
    return c == b' ' or c == b'\t'


cdef struct Span:
    const char *s
    Py_ssize_t n


cdef extern from *:
    """
    #include <stdint.h>
    #include <string.h>
    /* 1 when the 8 bytes before e are all spaces (the padding of aligned KVN columns) */
    static inline int rmm_eight_spaces_before(const char *e) {
        uint64_t w;
        memcpy(&w, e - 8, 8);
        return w == 0x2020202020202020ULL;
    }
    """
    bint eight_spaces_before "rmm_eight_spaces_before"(const char *e)


cdef inline Span strip(const char *s, const char *e) noexcept:
    """s..e without leading and trailing blanks (str.strip on this text)."""
    cdef Span out
    while s < e and blank(s[0]):
        s += 1
    while e - s >= 8 and eight_spaces_before(e):
        e -= 8
    while e > s and blank(e[-1]):
        e -= 1
    out.s = s
    out.n = e - s
    return out


cdef inline bint is_comment(Span k) noexcept:
    """`COMMENT` alone or followed by a blank (lex_kvn's test)."""
    return k.n >= 7 and memcmp(k.s, b"COMMENT", 7) == 0 and (k.n == 7 or blank(k.s[7]))


cdef struct Line:
    Span key
    Span value
    Span unit        # inside the brackets
    int has_unit     # 0 none, 1 `[unit]`, 2 unterminated `[...` (unit holds the text after [)
    int lineno


cdef inline str text(Span t):
    return PyUnicode_DecodeASCII(t.s, t.n, NULL)


# -- values --------------------------------------------------------------------------------------


cdef double POW10[23]   # 1e0 .. 1e22, each exact in a double
POW10[:] = [1e0, 1e1, 1e2, 1e3, 1e4, 1e5, 1e6, 1e7, 1e8, 1e9, 1e10, 1e11, 1e12, 1e13, 1e14, 1e15,
            1e16, 1e17, 1e18, 1e19, 1e20, 1e21, 1e22]


cdef int number(Span t, double *out):
    """1: a plain decimal number `[+-]digits[.digits][e[+-]digits]` (float() reads those, and
    this gives its value), 2: NaN in any case, 0: anything else.

    When the digits form a mantissa below 2**53 and the power of ten is at most 22,
    the value is one exact division or multiplication, so correctly rounded, as
    float() is (Clinger's fast path, which float() takes too); otherwise float()'s own
    conversion, PyOS_string_to_double, decides."""
    cdef const char *s = t.s
    cdef Py_ssize_t n = t.n, i = 0, digits = 0
    cdef unsigned long long w = 0   # the significant digits
    cdef int kept = 0, frac = 0, e = 0, esign = 1, q, d
    cdef bint minus = False, exact = True
    cdef char *end
    if i < n and (s[i] == b'+' or s[i] == b'-'):
        minus = s[i] == b'-'
        i += 1
    while i < n and b'0' <= s[i] <= b'9':
        d = s[i] - 48
        if w or d:
            if kept < 19:
                w = w * 10 + d
                kept += 1
            else:
                exact = False
        i += 1
        digits += 1
    if i < n and s[i] == b'.':
        i += 1
        while i < n and b'0' <= s[i] <= b'9':
            d = s[i] - 48
            if w or d:
                if kept < 19:
                    w = w * 10 + d
                    kept += 1
                else:
                    exact = False
            frac += 1
            i += 1
            digits += 1
    if digits and i < n and (s[i] == b'e' or s[i] == b'E'):
        i += 1
        if i < n and (s[i] == b'+' or s[i] == b'-'):
            esign = -1 if s[i] == b'-' else 1
            i += 1
        if not (i < n and b'0' <= s[i] <= b'9'):
            return 0
        while i < n and b'0' <= s[i] <= b'9':
            if e < 100000:
                e = e * 10 + (s[i] - 48)
            i += 1
    if digits == 0 or i != n:
        i = 1 if n == 4 and (s[0] == b'+' or s[0] == b'-') else 0
        if n - i == 3 and (s[i] | 32) == b'n' and (s[i + 1] | 32) == b'a' and (s[i + 2] | 32) == b'n':
            return 2
        return 0
    q = esign * e - frac
    if exact and w == 0:
        out[0] = -0.0 if minus else 0.0
        return 1
    while exact and q < -22 and w % 10 == 0:   # 1.000000000000000e-12 is 1e-12
        w //= 10
        q += 1
    if exact and w < 9007199254740992ULL and -22 <= q <= 22:
        out[0] = <double>w * POW10[q] if q >= 0 else <double>w / POW10[-q]
        if minus:
            out[0] = -out[0]
        return 1
    out[0] = PyOS_string_to_double(s, &end, NULL)  # the conversion float() uses
    return 1 if end == s + n else 0


cdef int MONTH_DAYS[12]
MONTH_DAYS[:] = [31, 28, 31, 30, 31, 30, 31, 31, 30, 31, 30, 31]


cdef inline int two(const char *s) noexcept:
    return (s[0] - 48) * 10 + (s[1] - 48)


cdef bint digits_at(const char *s, int start, int end) noexcept:
    cdef int i
    for i in range(start, end):
        if not (b'0' <= s[i] <= b'9'):
            return False
    return True


cdef inline bint leap_year(int year) noexcept:
    return year % 4 == 0 and (year % 100 != 0 or year % 400 == 0)


cdef object plain_time(Span t):
    """times.fast_time in C: the calendar or day-of-year form as a UTC datetime, or None."""
    cdef Py_ssize_t n = t.n
    if n and t.s[n - 1] == b'Z':
        n -= 1
    if n >= 19 and t.s[10] == b'T':
        return calendar_time(t.s, n)
    if n >= 17 and t.s[8] == b'T':
        return day_of_year_time(t.s, n)
    return None


cdef int fraction(const char *s, int start, int n) noexcept:
    """Microseconds of the digits s[start:n] (at most 6, padded with zeros)."""
    cdef int micro = 0, i
    for i in range(start, start + 6):
        micro = micro * 10 + (s[i] - 48 if i < n else 0)
    return micro


cdef object day_of_year_time(const char *s, int n):
    """`YYYY-DDDThh:mm:ss[.f{1,6}]` (CARA's form; times._fast_doy), or None."""
    cdef int year, doy, hour, minute, second, month = 0
    if not (n == 17 or 19 <= n <= 24 and s[17] == b'.'):
        return None
    if s[4] != b'-' or s[11] != b':' or s[14] != b':':
        return None
    if not (digits_at(s, 0, 4) and digits_at(s, 5, 8) and digits_at(s, 9, 11)
            and digits_at(s, 12, 14) and digits_at(s, 15, 17) and digits_at(s, 18, n)):
        return None
    year = two(s) * 100 + two(s + 2)
    doy = (s[5] - 48) * 100 + two(s + 6)
    hour, minute, second = two(s + 9), two(s + 12), two(s + 15)
    if year < 1 or not 1 <= doy <= 365 + leap_year(year) or hour > 23 or minute > 59 or second > 59:
        return None
    while doy > month_days(year, month + 1):
        doy -= month_days(year, month + 1)
        month += 1
    return datetime_new(year, month + 1, doy, hour, minute, second, fraction(s, 18, n), UTC)


cdef inline int month_days(int year, int month) noexcept:
    return 29 if month == 2 and leap_year(year) else MONTH_DAYS[month - 1]


cdef object calendar_time(const char *s, int n):
    """`YYYY-MM-DDThh:mm:ss[.f{1,6}]` (datetime.fromisoformat's reading), or None."""
    cdef int year, month, day, hour, minute, second
    if not (n == 19 or 21 <= n <= 26 and s[19] == b'.'):
        return None
    if s[4] != b'-' or s[7] != b'-' or s[10] != b'T' or s[13] != b':' or s[16] != b':':
        return None
    if not (digits_at(s, 0, 4) and digits_at(s, 5, 7) and digits_at(s, 8, 10)
            and digits_at(s, 11, 13) and digits_at(s, 14, 16) and digits_at(s, 17, 19)
            and digits_at(s, 20, n)):
        return None
    year = two(s) * 100 + two(s + 2)
    month, day, hour, minute, second = two(s + 5), two(s + 8), two(s + 11), two(s + 14), two(s + 17)
    if year < 1 or not 1 <= month <= 12 or hour > 23 or minute > 59 or second > 59:
        return None
    if not 1 <= day <= month_days(year, month):
        return None
    return datetime_new(year, month, day, hour, minute, second, fraction(s, 20, n), UTC)


cdef object plain_int(Span t):
    """[+-]digits (at most 18) as an int, or None."""
    cdef const char *s = t.s
    cdef Py_ssize_t i = 0, n = t.n
    cdef long long v = 0
    cdef bint minus = False
    if n and (s[0] == b'+' or s[0] == b'-'):
        minus = s[0] == b'-'
        i = 1
    if n - i < 1 or n - i > 18:
        return None
    while i < n:
        if not (b'0' <= s[i] <= b'9'):
            return None
        v = v * 10 + (s[i] - 48)
        i += 1
    return PyLong_FromLongLong(-v if minus else v)


cdef object upper_text(Span t):
    """The value in capitals (ASCII), or None when it has a tab (not isprintable())."""
    cdef bytearray buf = bytearray(t.n)
    cdef char *b = buf
    cdef Py_ssize_t i
    cdef char c
    for i in range(t.n):
        c = t.s[i]
        if c == b'\t':
            return None
        b[i] = c - 32 if b'a' <= c <= b'z' else c
    return PyUnicode_DecodeASCII(b, t.n, NULL)


# -- numpy arrays filled from C doubles ----------------------------------------------------------


cdef object array_of(const double *values, object shape, Py_ssize_t n):
    cdef Py_buffer view
    a = _empty(shape)
    PyObject_GetBuffer(a, &view, PyBUF_WRITABLE | PyBUF_C_CONTIGUOUS)
    memcpy(view.buf, values, n * sizeof(double))
    PyBuffer_Release(&view)
    return a


# -- sections and models ---------------------------------------------------------------------------


cdef class Part:
    """builder._Part with C fields: the same attributes, so Builder.key and Builder.finish use
    it like their own; cheaper to make."""
    cdef public str code, label
    cdef public dict vals, arr, raw, seen
    cdef public set nan
    cdef public list comment
    cdef public int line


cdef Part new_part(str code, str label, int line):
    """A new section, as builder._Part(code, label, line)."""
    cdef Part part = Part.__new__(Part)
    part.code = code
    part.label = label
    part.vals = {}
    part.arr = {}
    part.raw = {}
    part.nan = set()
    part.seen = {}
    part.comment = []
    part.line = line
    return part


# -- models ----------------------------------------------------------------------------------------


cdef extern from *:
    """
    /* object.__new__(cls) without the call machinery: what object_new does for a class
       that is not abstract */
    static PyObject *rmm_alloc(PyObject *cls) {
        return ((PyTypeObject *)cls)->tp_alloc((PyTypeObject *)cls, 0);
    }
    /* descr.__set__(obj, value) for a slot descriptor */
    static int rmm_set_slot(PyObject *descr, PyObject *obj, PyObject *value) {
        return Py_TYPE(descr)->tp_descr_set(descr, obj, value);
    }
    """
    object alloc "rmm_alloc"(object cls)
    int set_slot "rmm_set_slot"(object descr, object obj, object value) except -1
    int PyObject_GenericSetDict(object obj, object value, void *context) except -1


DEFAULTS = {m: m._defaults for m in (Cdm, Header, Relative, ObjectSegment, Metadata, Data)}
# the slots pydantic keeps beside __dict__ (model.py sets them through the same descriptors)
FIELDS_SET = BaseModel.__dict__["__pydantic_fields_set__"]
EXTRA = BaseModel.__dict__["__pydantic_extra__"]
PRIVATE = BaseModel.__dict__["__pydantic_private__"]


cdef object model(object cls, dict values, dict raw, nan):
    """_Section.fast (rmm.cdm.model) compiled: the model from values the builder validated. The
    same steps: a new object, __dict__ = defaults updated with the values, the slots set through
    their descriptors (pydantic's __setattr__ is bypassed there too)."""
    obj = alloc(cls)
    d = (<dict>DEFAULTS[cls]).copy()
    d.update(values)
    PyObject_GenericSetDict(obj, d, NULL)
    set_slot(FIELDS_SET, obj, set(values))
    set_slot(EXTRA, obj, None)
    set_slot(PRIVATE, obj, {"_raw": raw or {}, "_nan": nan})
    return obj


cdef bint may_name_hbr(list comments):
    """False when no comment starts with HBR in any case (comment_hbr would return None); True
    also when one starts with a non-ASCII character (comment_hbr decides)."""
    cdef unsigned int a, b, c
    for t in comments:
        if len(<str>t) < 3:
            continue
        a = <Py_UCS4>(<str>t)[0]
        b = <Py_UCS4>(<str>t)[1]
        c = <Py_UCS4>(<str>t)[2]
        if a > 127 or b > 127 or c > 127:
            return True
        if (a | 32) == 104 and (b | 32) == 98 and (c | 32) == 114:   # h b r
            return True
    return False


cdef object hbr_of(list first, list second):
    """comment_hbr(first + second), without the call when no comment can name an HBR."""
    if may_name_hbr(first) or may_name_hbr(second):
        return comment_hbr(first + second)
    return None


# -- the reader ----------------------------------------------------------------------------------


cdef class Reader:
    """One file: the Python Builder (sections, comments, the reference path) plus C state:
    which keywords each section has and the array values."""

    cdef object b
    cdef char seen[NSLOT][MAXKW]       # 1: the section has the keyword
    cdef double arr[NSLOT][MAXARR]     # array values stored here (not in part.arr)
    cdef char have[NSLOT][MAXARR]
    cdef list parts                    # current section per code H R M D (Builder.cur), or None
    cdef list vals, raws, nans         # their .vals / .raw / .nan
    cdef int slot[4]                   # their index in seen / arr
    cdef bint v1                       # CCSDS_CDM_VERS = 1.0: 2.0 keywords take the reference path
    cdef object last                   # Builder.last: the section of the last keyword
    cdef list pending                  # Builder.pending: comments waiting for their section
    cdef object cur                    # the Builder.cur that parts was read from

    def __init__(self, builder):
        self.b = builder
        self.refresh()

    cdef void refresh(self):
        """Read the Builder's state after its reference path ran."""
        b = self.b
        self.refresh_parts()
        self.v1 = b.version == "1.0"
        self.last = b.last
        self.pending = b.pending

    cdef void refresh_parts(self):
        """The current sections (Builder.cur) and their slots."""
        cdef int i
        b = self.b
        cur = b.cur
        if cur is self.cur:
            return   # Builder.key stayed in the same section
        self.cur = cur
        nseg = len(b.segments)
        self.parts = [cur.get("H"), cur.get("R"), cur.get("M"), cur.get("D")]
        self.vals = [None, None, None, None]
        self.raws = [None, None, None, None]
        self.nans = [None, None, None, None]
        for i in range(4):
            part = self.parts[i]
            if part is not None:
                self.vals[i] = part.vals
                self.raws[i] = part.raw
                self.nans[i] = part.nan
        self.slot[0], self.slot[1], self.slot[2], self.slot[3] = 0, 1, 2 * nseg, 2 * nseg + 1

    # -- one line ------------------------------------------------------------------------------
    cdef int on_line(self, const char *s, const char *e, int lineno) except -1:
        cdef Line ln
        cdef Span whole
        cdef const char *eq = <const char *>memchr(s, b'=', e - s)
        cdef const char *lb
        cdef const char *ue
        ln.lineno = lineno
        if eq == NULL:
            whole = strip(s, e)
            if whole.n == 0:
                return 0
            if not is_comment(whole):
                return BAIL   # not KVN: the Python lexer reports it
            return self.on_comment(whole)
        ln.key = strip(s, eq)
        if is_comment(ln.key):
            return self.on_comment(strip(s, e))
        lb = <const char *>memchr(eq + 1, b'[', e - eq - 1)
        if lb == NULL:
            ln.value = strip(eq + 1, e)
            ln.has_unit = 0
        else:
            ln.value = strip(eq + 1, lb)
            ue = e
            while ue > lb + 1 and blank(ue[-1]):
                ue -= 1
            if ue > lb + 1 and ue[-1] == b']':
                ln.unit = strip(lb + 1, ue - 1)
                ln.has_unit = 1
            else:
                ln.unit = strip(lb + 1, e)
                ln.has_unit = 2
        return self.on_key(&ln)

    cdef int on_comment(self, Span whole) except -1:
        self.pending.append((text(strip(whole.s + 7, whole.s + whole.n)), None))
        return 0

    cdef int on_key(self, Line *ln) except -1:
        cdef int e = find_entry(ln.key.s, ln.key.n)
        cdef Entry *ent
        cdef int p
        if e < 0:
            if ln.key.n == 14 and memcmp(ln.key.s, b"CCSDS_CDM_VERS", 14) == 0 and self.version(ln):
                return 0
            return self.reference(ln, -1)
        ent = &ENTRIES[e]
        p = ent.part
        if self.v1 and ent.v2:
            return self.reference(ln, e)
        if ln.has_unit and (ln.has_unit == 2 or ln.unit.n != ent.unit_len
                            or memcmp(ln.unit.s, ent.unit, ln.unit.n) != 0):
            return self.other_unit(ln, e, ent, p)
        if e == OBJECT_ENTRY:
            if not self.new_segment(ln):
                return self.reference(ln, e)
        elif self.parts[p] is None and not (p == 1 and self.new_relative(ln.lineno)):
            return self.reference(ln, e)
        part = self.parts[p]
        if self.seen[self.slot[p]][e]:
            return self.reference(ln, e)   # a duplicate: Builder.key reports it
        if self.pending:
            self.flush_for_key(e, part)
        if not self.store(ent, e, p, ln.value):
            return self.reference(ln, e)
        self.seen[self.slot[p]][e] = 1
        self.last = part
        return 0

    cdef int other_unit(self, Line *ln, int e, Entry *ent, int p) except -1:
        """A number in another unit than the standard one (converted with a warning, or a
        warning or an error): Builder.float_key, the reference rules, called directly when what
        Builder.key checks before it holds (the section is current, the keyword new and not
        empty); anything else goes to Builder.key."""
        part = self.parts[p]
        if ent.code > 4 or part is None or self.seen[self.slot[p]][e] or ln.value.n == 0:
            return self.reference(ln, e)
        if self.pending:
            self.flush_for_key(e, part)
        unit = text(ln.unit) if ln.has_unit == 1 else "[" + text(ln.unit)
        self.b.float_key(SPEC[e], part, KW[e], text(ln.value), unit, ln.lineno)
        self.seen[self.slot[p]][e] = 1
        self.last = part
        return 0

    cdef int flush_for_key(self, int e, part) except -1:
        """Builder.flush_for_key for KVN comments (no section hint): the pending comments go to
        `part`, the section of keyword entry e, or before OBJECT to the section before."""
        target = part
        if e == OBJECT_ENTRY and self.last is not None:
            target = self.last
        comments = target.comment
        for text_, hint in self.pending:
            if hint is not None:   # not from KVN: the Python method decides
                self.b.last = self.last
                self.b.flush_for_key(KW[e], part)
                self.pending = self.b.pending
                return 0
        for text_, _hint in self.pending:
            comments.append(text_)
        self.pending = []
        self.b.pending = self.pending
        return 0

    cdef bint version(self, Line *ln) except -1:
        """`CCSDS_CDM_VERS = 1.0 | 2.0` first: Builder.other_key's usual case (the unit, if any,
        is ignored there too). It opens the header and gives it the comments before."""
        b = self.b
        if b.version is not None or b.header is not None or ln.value.n != 3:
            return False
        value = text(ln.value)
        if value != "1.0" and value != "2.0":
            return False
        b.version = value
        b.header = header = new_part("H", "header", ln.lineno)
        b.cur = {"H": header}
        if self.pending:  # Builder.flush: the comments before go to the header
            header.comment.extend([text for text, _hint in self.pending])
            b.pending = []
        b.last = header
        self.refresh()
        return True

    cdef bint new_relative(self, int lineno) except -1:
        """The first relative keyword right after the header: Builder.part_for's new section."""
        b = self.b
        if self.parts[0] is None or b.relative is not None or b.segments:
            return False
        b.relative = new_part("R", "relative metadata/data", lineno)
        b.cur = {"R": b.relative}
        self.refresh_parts()
        return True

    cdef bint new_segment(self, Line *ln) except -1:
        """`OBJECT = OBJECT1` / `OBJECT2` in its place (Builder.new_segment's usual case)."""
        cdef int n = len(self.b.segments)
        if self.b.version is None:
            return False   # Builder.key: CCSDS_CDM_VERS must come first
        if not (ln.value.n == 7 and memcmp(ln.value.s, b"OBJECT", 6) == 0
                and ln.value.s[6] - 48 == n + 1):   # OBJECT1 first, then OBJECT2
            return False
        which = "OBJECT1" if n == 0 else "OBJECT2"
        meta = new_part("M", which + " metadata", ln.lineno)
        data = new_part("D", which + " data", ln.lineno)
        self.b.segments.append((meta, data))
        self.b.cur = {"M": meta, "D": data}
        self.refresh_parts()
        return True

    cdef bint store(self, Entry *ent, int e, int p, Span value) except -1:
        """Store a plain value of keyword entry e in section p (Builder.run's inline rules);
        False when the reference path must look at it."""
        cdef double v
        cdef int code = ent.code, kind
        cdef int slot = self.slot[p]
        if code <= 4:
            kind = number(value, &v)
            if kind == 1 and isfinite(v):
                if code == 3:
                    self.arr[slot][ent.aidx] = v
                    self.have[slot][ent.aidx] = 1
                elif code == 1:
                    (<dict>self.vals[p])[ATTR[e]] = v
                else:
                    (<dict>self.raws[p])[KW[e]] = text(value)
                    v *= ent.factor
                    if code == 4:
                        self.arr[slot][ent.aidx] = v
                        self.have[slot][ent.aidx] = 1
                    else:
                        (<dict>self.vals[p])[ATTR[e]] = v
                return True
            if kind == 2 and ent.nan_ok:
                (<set>self.nans[p]).add(KW[e])
                return True
            return False
        if code == 5:
            if value.n == 0:
                return False
            (<dict>self.vals[p])[ATTR[e]] = text(value)
            return True
        if code == 7:
            t = plain_time(value)
            if t is None:
                return False
            (<dict>self.vals[p])[ATTR[e]] = t
            return True
        if code == 6:
            up = upper_text(value)
            if up is None or up not in <frozenset>ENUM[e]:
                return False
            (<dict>self.vals[p])[ATTR[e]] = text(value)
            return True
        if value.n == 3 and memcmp(value.s, b"NaN", 3) == 0:
            (<set>self.nans[p]).add(KW[e])
            return True
        i = plain_int(value)
        if i is None:
            return False
        (<dict>self.vals[p])[ATTR[e]] = i
        return True

    cdef int reference(self, Line *ln, int e) except -1:
        """Hand the line to Builder.key (errors, warnings, section changes, rare forms)."""
        kw = KW[e] if e >= 0 else text(ln.key)
        if ln.has_unit == 0:
            unit = None
        elif ln.has_unit == 1:
            unit = text(ln.unit)
        else:
            unit = "[" + text(ln.unit)
        return self.key_token(kw, text(ln.value), unit, ln.lineno, e)

    cdef int key_token(self, str kw, str value, unit, int lineno, int e) except -1:
        """Builder.key on a token, keeping the C record of the keywords seen."""
        cdef int p = ENTRIES[e].part if e >= 0 else -1
        if (p >= 0 and e != OBJECT_ENTRY and self.parts[p] is not None
                and self.seen[self.slot[p]][e]):
            return BAIL   # a duplicate (an error) of a keyword Builder.key has not seen
        self.b.last = self.last
        self.b.key(kw, value, unit, lineno)
        self.refresh()
        if p >= 0:
            self.seen[self.slot[p]][e] = 1
        return 0

    cdef int utf8_line(self, const char *s, const char *e, int lineno) except -1:
        """A line with non-ASCII text: lex_kvn itself reads it (same tokens by construction),
        and every key goes to Builder.key."""
        try:
            line = s[:e - s].decode("utf-8")
        except UnicodeDecodeError:
            return BAIL   # the Python reader reports it
        for kind, kw, value, unit, _ in lex_kvn(line, ""):
            if kind == 1:
                self.pending.append((value, unit))
            elif self.key_token(kw, value, unit, lineno, ENTRY_INDEX.get(kw, -1)) == BAIL:
                return BAIL
        return 0

    # -- the end: Builder.finish with the arrays from C ------------------------------------------
    cdef bint array_value(self, int slot, int a, dict pyarr, double *out):
        """Array value `a` of section `slot`: stored here, or by the reference path (part.arr)."""
        if self.have[slot][a]:
            out[0] = self.arr[slot][a]
            return True
        if pyarr:
            x = pyarr.get(ARRAY_KW[a])
            if x is not None:
                out[0] = x
                return True
        return False

    cdef bint mandatory_present(self, part, int slot, str code):
        vals = part.vals
        for e, attr in MANDATORY[code]:
            if not self.seen[slot][e] and attr not in vals:
                return False
        return True

    cdef object vector(self, int slot, dict pyarr, const int *idx):
        """A 3-vector, None when none of it is given, MISSING when it is partly given."""
        cdef double v[3]
        cdef int k, n = 0
        for k in range(3):
            n += self.array_value(slot, idx[k], pyarr, &v[k])
        if n == 0:
            return None
        if n < 3:
            return MISSING
        return array_of(v, 3, 3)

    cdef object matrix(self, int slot, dict pyarr, const int *idx, bint required):
        """A symmetric 6x6 from its 21 lower-triangle keywords; None when none is given and
        it is not required, MISSING when some are missing."""
        cdef double v[21]
        cdef double m[36]
        cdef int k, n = 0
        for k in range(21):
            n += self.array_value(slot, idx[k], pyarr, &v[k])
        if n == 0 and not required:
            return None
        if n < 21:
            return MISSING
        for k in range(21):
            m[TRI_I[k] * 6 + TRI_J[k]] = v[k]
            m[TRI_J[k] * 6 + TRI_I[k]] = v[k]
        return array_of(m, (6, 6), 36)

    cdef object finish(self):
        """The Cdm, or None when something is missing (the Python reader then says what)."""
        b = self.b
        b.last = self.last
        b.flush(self.last)
        if b.version is None or b.relative is None or len(b.segments) < 2:
            return None
        header, rel = b.header, b.relative
        if not (self.mandatory_present(header, 0, "H") and self.mandatory_present(rel, 1, "R")):
            return None
        rvals = rel.vals
        rvals["comment"] = rel.comment
        pos = self.vector(1, rel.arr, RELSV_A)
        vel = self.vector(1, rel.arr, RELSV_A + 3)
        if pos is MISSING or vel is MISSING:
            return None
        rvals["relative_position_rtn"] = pos
        rvals["relative_velocity_rtn"] = vel
        relative = model(Relative, rvals, rel.raw, frozenset(rel.nan))
        hvals = header.vals
        hvals["version"] = b.version
        hvals["comment"] = header.comment
        segs = []
        rel_hbr = hbr_of(rel.comment, [])
        for i in range(2):
            seg = self.segment(i, rel_hbr)
            if seg is None:
                return None
            segs.append(seg)
        return model(Cdm, {"header": model(Header, hvals, header.raw, frozenset(header.nan)),
                           "relative": relative, "object1": segs[0], "object2": segs[1]},
                     None, frozenset())

    cdef object segment(self, int i, rel_hbr):
        """Builder.segment for OBJECT1 (i = 0) or OBJECT2, or None when something is missing."""
        cdef int ms = 2 + 2 * i, ds = 3 + 2 * i, k
        cdef double state[6]
        cdef double m9[81]
        cdef double v
        cdef bint got
        cdef int given
        meta, data = self.b.segments[i]
        if not (self.mandatory_present(meta, ms, "M") and self.mandatory_present(data, ds, "D")):
            return None
        pyarr = data.arr
        for k in range(6):
            if not self.array_value(ds, STATE_A[k], pyarr, &state[k]):
                return None
        dvals = data.vals
        dvals["state"] = array_of(state, 6, 6)
        dvals["comment"] = data.comment
        cov = self.matrix(ds, pyarr, COV_A, self.b.version == "1.0")
        if cov is MISSING:
            return None
        dvals["covariance_rtn"] = cov
        rows = []
        for row, first, end in EXTRA_ROW_RANGES:
            given = 0
            for k in range(first, end):
                given += self.array_value(ds, ALL9_A[k], pyarr, &v)
            if given and given < end - first:
                return None   # a row partly given
            if given:
                rows.append(row)
        if rows:
            if cov is None:
                return None
            for k in range(45):
                got = self.array_value(ds, ALL9_A[k], pyarr, &v)
                if not got:
                    v = 0.0
                m9[TRI_I[k] * 9 + TRI_J[k]] = v
                m9[TRI_J[k] * 9 + TRI_I[k]] = v
            dvals["covariance_rtn_9x9"] = array_of(m9, (9, 9), 81)
            dvals["covariance_extra_rows"] = tuple(rows)
        alt = (meta.vals.get("alt_cov_type") or "").upper()
        xyz = self.matrix(ds, pyarr, XYZ_A, alt == "XYZ")
        if xyz is MISSING:
            return None
        dvals["covariance_xyz"] = xyz
        if self.b.user_defined[i]:
            dvals["user_defined"] = self.b.user_defined[i]
        own = hbr_of(meta.comment, data.comment)
        dvals["comment_hbr"] = own if own is not None else rel_hbr
        mvals = meta.vals
        mvals["comment"] = meta.comment
        return model(ObjectSegment, {
            "metadata": model(Metadata, mvals, meta.raw, frozenset(meta.nan)),
            "data": model(Data, dvals, data.raw, frozenset(data.nan)),
        }, None, frozenset())


def parse_kvn(bytes data, name, bint lenient, list warnings):
    """The Cdm of KVN `data` (BOM already removed), or None: then the Python reader decides.
    Warnings (lenient forms, converted units) are appended to `warnings`; a CdmError may be
    raised (the caller then reruns the Python reader, whose error is the reference)."""
    cdef const char *s = data
    cdef const char *end = s + len(data)
    cdef const char *e
    cdef int lineno = 0
    cdef bint cr
    cdef int kind = text_kind(<const unsigned char *>s, len(data))
    if kind == 0:
        return None
    cr = memchr(s, b'\r', len(data)) != NULL
    r = Reader(Builder(name, lenient, warnings, False))
    while s < end:
        lineno += 1
        if cr:
            e = s
            while e < end and e[0] != b'\n' and e[0] != b'\r':
                e += 1
        else:
            e = <const char *>memchr(s, b'\n', end - s)
            if e == NULL:
                e = end
        if kind == 2 and has_high(s, e):
            if r.utf8_line(s, e, lineno) == BAIL:
                return None
        elif r.on_line(s, e, lineno) == BAIL:
            return None
        if cr and e + 1 < end and e[0] == b'\r' and e[1] == b'\n':
            e += 1
        s = e + 1
    return r.finish()
