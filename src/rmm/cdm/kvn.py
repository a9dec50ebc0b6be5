"""KVN lexer: text -> tokens. One `KEYWORD = value [unit]` per line, `COMMENT text` lines, blank
lines.

Handles CRLF, a BOM (stripped by the caller), wide key columns, `KEY =value` without a space,
trailing blanks. A unit is a trailing `[...]`; an unterminated `[` is passed on as a unit starting
with `[`, which the builder reports. Control characters (other than tab and line ends) are refused.
"""

from __future__ import annotations

import re

from rmm.errors import CdmError

_CONTROL = re.compile(r"[\x00-\x08\x0b\x0c\x0e-\x1f\x7f\x85\u2028\u2029]")
_PLAIN = bytes(range(0x20, 0x7F)) + b"\t\n\r"


def lex_kvn(text: str, name: str = "<input>") -> list[tuple]:
    # plain ASCII text is checked with one bytes.translate (a regex over the text is much slower)
    if text.isascii() and not text.encode().translate(None, _PLAIN):
        bad = None
    else:
        bad = _CONTROL.search(text)
    if bad:
        raise CdmError(f"control character {ord(bad.group()):#04x} in the text, not a CDM",
                       file=name, line=text.count("\n", 0, bad.start()) + 1, key="FILE")
    out: list[tuple] = []
    append = out.append
    # after the control-character check the only line ends left are LF, CRLF and CR:
    # str.split("\n") is faster than splitlines() and equal to it when there is no CR
    lines = text.splitlines() if "\r" in text else text.split("\n")
    for lineno, raw in enumerate(lines, 1):
        key, eq, rest = raw.partition("=")
        if eq:
            key = key.strip()
            if key[:7] != "COMMENT" or len(key) > 7 and key[7] not in " \t":
                value, lb, unit = rest.partition("[")
                if not lb:
                    append((0, key, value.strip(), None, lineno))
                elif unit[-1:] == "]":  # the usual `[km]` with nothing after it
                    append((0, key, value.strip(), unit[:-1].strip(), lineno))
                else:
                    unit = unit.rstrip()
                    if unit[-1:] == "]":
                        append((0, key, value.strip(), unit[:-1].strip(), lineno))
                    else:
                        append((0, key, value.strip(), "[" + unit.strip(), lineno))
                continue
            append((1, "COMMENT", raw.strip()[7:].strip(), None, lineno))
            continue
        line = raw.strip()
        if not line:
            continue
        if line[:7] == "COMMENT" and (len(line) == 7 or line[7] in " \t"):
            append((1, "COMMENT", line[7:].strip(), None, lineno))
            continue
        word = "".join(c if c.isprintable() else "?" for c in line.split()[0][:40])
        raise CdmError("line is not `KEYWORD = value [unit]`", file=name, line=lineno, key=word)
    return out
