"""The token stream both lexers produce and the one builder consumes.

A token is a plain tuple laid out as `Token` (the lexers build bare tuples on the fast path; any
`Token` is also accepted by the builder):

    kind     KEY, COMMENT, SECTION_START or SECTION_END (the XML lexer emits a SECTION_START per
             container element; SECTION_END, which closes pending comments, is optional)
    keyword  KVN keyword / XML element name (USER_DEFINED parameters become USER_DEFINED_<NAME>);
             for SECTION_* the XML container name (header, segment, stateVector, ...)
    value    value text, stripped ("" for an empty element); comment text for COMMENT
    unit     unit text as written (`[m]` / `units="m"`), None when absent, "" when empty;
             for an XML COMMENT the code of the section holding it (H, R, M, D)
    line     1-based line number (XML: the element's sourceline)
"""

from __future__ import annotations

from typing import NamedTuple

KEY = 0
COMMENT = 1
SECTION_START = 2
SECTION_END = 3

KIND_NAMES = {KEY: "KEY", COMMENT: "COMMENT", SECTION_START: "SECTION_START",
              SECTION_END: "SECTION_END"}


class Token(NamedTuple):
    kind: int
    keyword: str
    value: str
    unit: str | None
    line: int
