"""XML lexer (lxml): bytes -> the same tokens as the KVN lexer.

Safe settings: no entity resolution, no DTD loading, no network, no huge trees; any DOCTYPE or
ENTITY declaration is refused before parsing (entity bombs, external entities, external DTDs). The
line of a token is the element's sourceline. `<USER_DEFINED parameter="NAME">` becomes
USER_DEFINED_NAME; the root `<cdm version="1.0">` becomes CCSDS_CDM_VERS. Elements are read flat,
in document order: a container (lower-case name) gives a SECTION_START token, and a COMMENT token
carries, in its unit field, the code of the section holding it (H, R, M, D) for the builder.

Speed: the parser drops blank text nodes (the indentation between elements); the walk takes the
common case (a keyword element without namespace) first.
"""

from __future__ import annotations

import threading

from rmm.cdm.builder import build
from rmm.cdm.keywords import SPECS
from rmm.errors import CdmError

_local_state = threading.local()  # one parser per thread: an lxml parser is not thread-safe


def _get_parser():
    parser = getattr(_local_state, "parser", None)
    if parser is None:
        from lxml import etree

        parser = etree.XMLParser(resolve_entities=False, load_dtd=False, no_network=True,
                                 huge_tree=False, dtd_validation=False, remove_comments=True,
                                 remove_pis=True, collect_ids=False, remove_blank_text=True)
        _local_state.parser = parser
    return parser


def _line_of(data: bytes, offset: int) -> int:
    return data.count(b"\n", 0, offset) + 1


def _refuse_declarations(data: bytes, name: str) -> None:
    # fast pre-check: a declaration starts "<!" and "!" is rare in a CDM, so look for "!" with
    # memchr (finding a two-byte needle whose first byte, "<", is everywhere is 20x slower)
    at = data.find(b"!")
    while at >= 0:
        if data[at - 1:at] == b"<" and data[at + 1:at + 2] in (b"D", b"E"):
            break  # a candidate: the exact scan below decides and words the message
        at = data.find(b"!", at + 1)
    else:
        return
    for marker, what in ((b"<!DOCTYPE", "DOCTYPE"), (b"<!ENTITY", "ENTITY")):
        at = data.find(marker)
        if at >= 0:
            raise CdmError(f"{what} declarations are not allowed in a CDM (refused: entity "
                           f"expansion and external DTDs/entities are unsafe)", file=name,
                           line=_line_of(data, at), key=what)


def _local(tag: str) -> str:
    return tag.rpartition("}")[2] if tag[:1] == "{" else tag


def _parse(data: bytes, name: str):
    """The checked root element of `data`, and the first token (the version)."""
    from lxml import etree

    _refuse_declarations(data, name)
    try:
        root = etree.fromstring(data, _get_parser())
    except etree.XMLSyntaxError as exc:
        line = exc.lineno or (exc.position[0] if exc.position else 1)
        msg = str(exc.msg or exc).split("\n")[0]
        raise CdmError(f"not well-formed XML: {msg}", file=name, line=line, key="XML") from None
    except (ValueError, etree.LxmlError) as exc:
        raise CdmError(f"not well-formed XML: {exc}", file=name, line=1, key="XML") from None
    if root.getroottree().docinfo.doctype:
        raise CdmError("DOCTYPE declarations are not allowed in a CDM", file=name, line=1,
                       key="DOCTYPE")
    tag = _local(root.tag)
    if tag != "cdm":
        raise CdmError(f"root element is <{tag}>, not <cdm>", file=name, line=root.sourceline,
                       key=tag)
    ident = root.get("id")
    if ident is not None and ident != "CCSDS_CDM_VERS":
        raise CdmError(f"id={ident!r}, expected id=\"CCSDS_CDM_VERS\"", file=name,
                       line=root.sourceline, key="cdm")
    version = root.get("version")
    if version is None:
        raise CdmError("missing version attribute on <cdm>", file=name, line=root.sourceline,
                       key="CCSDS_CDM_VERS")
    return root, (0, "CCSDS_CDM_VERS", version.strip(), None, root.sourceline)


def lex_xml(data: bytes, name: str = "<input>") -> list[tuple]:
    """The tokens of the CDM in `data`."""
    root, first = _parse(data, name)
    out: list[tuple] = [first]
    _walk_py(root, out)
    return out


def read_xml(data: bytes, name: str, lenient: bool, warnings: list[str]):
    """The Cdm of the XML CDM in `data` (rmm.cdm.parse_cdm's XML path): lxml's tree, walked into
    tokens, through the builder the KVN reader uses."""
    return build(lex_xml(data, name), name=name, lenient=lenient, warnings=warnings, xml=True)


def _walk_py(root, out: list) -> None:
    """Append the tokens of every element under `root`, in document order."""
    append = out.append
    hint = None
    leaf = _LEAF
    for el in root.iterdescendants():
        tag = el.tag
        if tag in leaf:  # the common case: a keyword element without namespace (as below)
            text = el.text
            text = text.strip() if text else ""
            if not text and len(el):
                append((2, tag, "", None, el.sourceline))
            else:
                append((0, tag, text, el.get("units"), el.sourceline))
            continue
        if tag[:1] == "{":
            tag = _local(tag)
        if tag[0].islower():  # a container (header, segment, stateVector, ...)
            h = _HINT.get(tag)
            if h is not None:
                hint = h
            append((2, tag, "", None, el.sourceline))
            continue
        text = el.text
        text = text.strip() if text else ""
        if tag == "COMMENT":
            if "\n" in text:  # one comment per line, as KVN can only hold
                for part in text.splitlines():
                    append((1, "COMMENT", part.strip(), hint, el.sourceline))
            else:
                append((1, "COMMENT", text, hint, el.sourceline))
        elif not text and len(el):
            append((2, tag, "", None, el.sourceline))  # a keyword element with children
        elif tag == "USER_DEFINED":
            param = (el.get("parameter") or "").strip()
            append((0, "USER_DEFINED_" + param, text, None, el.sourceline))
        else:
            append((0, tag, text, el.get("units"), el.sourceline))


def _leaf_tags() -> frozenset:
    return frozenset(kw for kw in SPECS if kw not in ("COMMENT", "USER_DEFINED")
                     and kw[:1].isupper())


_LEAF = _leaf_tags()  # keyword elements that take the plain path in lex_xml

# the section a COMMENT belongs to, by the container it is in
_HINT = {"header": "H", "relativeMetadataData": "R", "metadata": "M", "data": "D"}

