"""The compiled and the pure-Python CDM readers on the same bytes (a helper for the tests).

outcomes(data, lenient) reads `data` with both (rmm.cdm.parse_cdm, then again inside
accel.pure_python()), and same_xml_parse does so for XML (then inside pure_xml()); assert_same
checks they agree on everything a caller can see: the model (every field, numpy arrays by dtype,
shape, layout and value, the private raw texts and NaN keys, the set of fields given), the
warnings, the encoding, or the error text.
"""

from __future__ import annotations

import math
from contextlib import contextmanager

import numpy as np
import pytest
from pydantic import BaseModel

from rmm.cdm import accel, parse_cdm, to_kvn
from rmm.cdm import xml as X
from rmm.errors import CdmError


def outcome(data: bytes, lenient: bool, name: str = "f"):
    """('ok', cdm, warnings, format) or ('error', message, [], None)."""
    try:
        r = parse_cdm(data, name=name, lenient=lenient)
    except CdmError as exc:
        return ("error", str(exc), [], None)
    return ("ok", r.cdm, r.warnings, r.format)


def outcomes(data: bytes, lenient: bool, name: str = "f"):
    """(outcome with the compiled reader if built, outcome with the pure-Python reader)."""
    compiled = outcome(data, lenient, name)
    with accel.pure_python():
        pure = outcome(data, lenient, name)
    return compiled, pure


@contextmanager
def pure_xml():
    """parse_cdm's XML path without any compiled code: lxml, Python walk, Python builder (the
    scanner, the tree reader and the compiled walk turned off)."""
    names = ("_c_scan", "_c_walk", "_c_reader")
    saved = [getattr(X, n) for n in names]
    for n in names:
        setattr(X, n, None)
    try:
        yield
    finally:
        for n, v in zip(names, saved, strict=True):
            setattr(X, n, v)


def same_xml_parse(data: bytes, lenient: bool):
    """parse_cdm on its default path gives the outcome of the pure-XML path (model, every field,
    warnings, error text); returns that outcome."""
    try:
        got = outcome(data, lenient)
    except Exception as exc:  # only CdmError may leave parse_cdm for bad input
        pytest.fail(f"parse_cdm raised {type(exc).__name__}: {exc}")
    with pure_xml():
        ref = outcome(data, lenient)
    assert_same(got, ref)
    return ref


def assert_same(compiled, pure) -> None:
    assert compiled[0] == pure[0], (compiled[1], pure[1])
    assert compiled[2] == pure[2]  # warnings, in order
    assert compiled[3] == pure[3]
    if compiled[0] == "error":
        assert compiled[1] == pure[1]
    else:
        assert_same_model(compiled[1], pure[1])
        assert to_kvn(compiled[1]) == to_kvn(pure[1])


def assert_same_model(a, b, where: str = "cdm") -> None:
    assert type(a) is type(b), where
    assert a.__pydantic_fields_set__ == b.__pydantic_fields_set__, where
    assert a.__pydantic_private__ == b.__pydantic_private__, where  # _raw texts, _nan keys
    assert list(a.__dict__) == list(b.__dict__), where   # the same fields in the same order
    for name, x in a.__dict__.items():
        same_value(x, b.__dict__[name], f"{where}.{name}")


def same_value(x, y, where: str) -> None:
    if isinstance(x, BaseModel):
        assert_same_model(x, y, where)
    elif isinstance(x, np.ndarray):
        assert isinstance(y, np.ndarray), where
        assert (x.dtype, x.shape, x.flags.c_contiguous, x.flags.writeable) == \
            (y.dtype, y.shape, y.flags.c_contiguous, y.flags.writeable), where
        assert np.array_equal(x, y), where
        assert np.array_equal(np.signbit(x), np.signbit(y)), where  # -0.0 is not 0.0
    else:
        assert type(x) is type(y), where
        if isinstance(x, float):
            assert x == y and math.copysign(1, x) == math.copysign(1, y), where
        else:
            assert x == y, where
            if hasattr(x, "tzinfo"):
                assert x.tzinfo == y.tzinfo, where
