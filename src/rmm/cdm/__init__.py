"""CCSDS Conjunction Data Messages: read (KVN or XML), validate, write.

    read_cdm(path, *, lenient=False, max_bytes=10_000_000) -> ReadResult
    parse_cdm(data: bytes, *, name="<input>", lenient=False) -> ReadResult
    ReadResult.cdm (Cdm), ReadResult.warnings (list of "FILE:LINE: KEY: text")
    to_kvn(cdm) -> str, to_xml(cdm) -> str

Both encodings go through one token stream and one builder (rmm.cdm.builder), so they share every
rule and message. Every failure is a CdmError "FILE:LINE: KEYWORD: what is wrong".
"""

from __future__ import annotations

import errno
import os
import stat
from dataclasses import dataclass, field

from rmm.cdm.builder import build
from rmm.cdm.kvn import lex_kvn
from rmm.cdm.model import Cdm, Data, Header, Metadata, ObjectSegment, Relative
from rmm.cdm.write import to_kvn, to_xml
from rmm.errors import CdmError

__all__ = ["read_cdm", "parse_cdm", "ReadResult", "Cdm", "Header", "Relative", "ObjectSegment",
           "Metadata", "Data", "to_kvn", "to_xml", "CdmError"]

_BOM = b"\xef\xbb\xbf"


@dataclass
class ReadResult:
    cdm: Cdm
    warnings: list[str] = field(default_factory=list)
    format: str = "kvn"   # "kvn" or "xml": the encoding that was read


def parse_cdm(data: bytes, *, name: str = "<input>", lenient: bool = False) -> ReadResult:
    """Parse a CDM given as bytes (KVN or XML, detected from the first character)."""
    if isinstance(data, str):
        data = data.encode("utf-8")
    elif not isinstance(data, bytes):
        data = bytes(data)  # bytearray, memoryview
    if data[:3] == _BOM:
        data = data[3:]
    head = data.lstrip()[:1]
    if not head:
        raise CdmError("empty file" if not data else "file has only blank space", file=name,
                       line=1, key="FILE")
    nul = data.find(b"\x00")
    if nul >= 0:
        raise CdmError("binary data (NUL byte), not a CDM", file=name,
                       line=data.count(b"\n", 0, nul) + 1, key="FILE")
    warnings: list[str] = []
    if head == b"<":
        from rmm.cdm.xml import read_xml

        return ReadResult(read_xml(data, name, lenient, warnings), warnings, "xml")
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError as exc:
        raise CdmError(f"not UTF-8 text (byte 0x{data[exc.start]:02x}), not a CDM", file=name,
                       line=data.count(b"\n", 0, exc.start) + 1, key="FILE") from None
    tokens = lex_kvn(text, name)
    return ReadResult(build(tokens, name=name, lenient=lenient, warnings=warnings, xml=False),
                      warnings, "kvn")


def _read_bytes(path, name: str, max_bytes: int) -> bytes:
    """The bytes of the file at `path`, at most max_bytes + 1 of them. os.open / os.read: for a
    small file a third of the cost of open() and its buffered reader. An int is taken as an open
    file descriptor, which is closed at the end (as open(fd) would)."""
    fd = path if isinstance(path, int) else os.open(path, os.O_RDONLY | os.O_CLOEXEC)
    try:
        st = os.fstat(fd)
        if stat.S_ISDIR(st.st_mode):
            raise IsADirectoryError(errno.EISDIR, os.strerror(errno.EISDIR), name)
        size = st.st_size
        if size > max_bytes:
            raise CdmError(f"file is {size} bytes, over the {max_bytes}-byte limit; refused",
                           file=name, key="FILE")
        # read what fstat says (+1 to see growth): reading max_bytes would allocate max_bytes
        data = os.read(fd, size + 1)
        if len(data) == size and stat.S_ISREG(st.st_mode):
            return data  # a regular file at its end (a short read happens only at the end)
        data = _read_more(fd, data, size + 1)
        if len(data) > size:
            data = _read_more(fd, data, max_bytes + 1)
        return data
    finally:
        os.close(fd)


def _read_more(fd: int, data: bytes, upto: int) -> bytes:
    """`data` and what follows from fd, until the end of the file or `upto` bytes in all."""
    parts = [data]
    n = len(data)
    while n < upto:
        more = os.read(fd, upto - n)
        if not more:
            break
        parts.append(more)
        n += len(more)
    return b"".join(parts)


def read_cdm(path, *, lenient: bool = False, max_bytes: int = 10_000_000) -> ReadResult:
    """Read and validate the CDM file at `path`; files over `max_bytes` are refused unread."""
    name = str(path)
    try:
        data = _read_bytes(path, name, max_bytes)
    except CdmError:
        raise
    except IsADirectoryError:
        raise CdmError("is a directory, not a CDM file", file=name, key="FILE") from None
    except FileNotFoundError:
        raise CdmError("no such file", file=name, key="FILE") from None
    except OSError as exc:
        raise CdmError(f"cannot read: {exc.strerror or exc}", file=name, key="FILE") from None
    if len(data) > max_bytes:
        raise CdmError(f"file is over the {max_bytes}-byte limit; refused", file=name, key="FILE")
    return parse_cdm(data, name=name, lenient=lenient)

