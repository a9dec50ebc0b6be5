"""KVN lexer: text -> tokens. One `KEYWORD = value [unit]` per line, `COMMENT text` lines, blank
lines.

Handles CRLF, a BOM (stripped by the caller), wide key columns, `KEY =value` without a space,
trailing blanks. A unit is a trailing `[...]`; an unterminated `[` is reported by the builder as a
bad unit.
"""

from __future__ import annotations

from rmm.errors import CdmError


def lex_kvn(text: str, name: str = "<input>") -> list[tuple]:
    out: list[tuple] = []
    append = out.append
    lineno = 0
    for raw in text.splitlines():
        lineno += 1
        line = raw.strip()
        if not line:
            continue
        if line[:7] == "COMMENT" and (len(line) == 7 or line[7] in " \t"):
            append((1, "COMMENT", line[8:].strip(), None, lineno))
            continue
        key, eq, rest = line.partition("=")
        if not eq:
            word = line.split()[0][:40]
            word = "".join(c if c.isprintable() else "?" for c in word)
            raise CdmError("line is not `KEYWORD = value [unit]`", file=name, line=lineno,
                           key=word)
        key = key.rstrip()
        if rest[-1:] == "]":
            value, _, unit = rest[:-1].rpartition("[")
            if not _:
                append((0, key, rest.strip(), None, lineno))
                continue
            append((0, key, value.strip(), unit.strip(), lineno))
        elif "[" in rest:
            value, _, unit = rest.partition("[")
            append((0, key, value.strip(), "[" + unit.strip(), lineno))
        else:
            append((0, key, rest.strip(), None, lineno))
    return out
