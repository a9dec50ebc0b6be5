"""rmm.api, the library's front door: its docstring's examples run as written (doctest, from the
repository root, where the example's fixture CDM is), and every name it lists is there."""

from __future__ import annotations

import doctest
from pathlib import Path

import rmm.api

ROOT = Path(__file__).resolve().parents[1]


def test_the_docstring_examples_run(monkeypatch):
    monkeypatch.chdir(ROOT)
    result = doctest.testmod(rmm.api, optionflags=doctest.NORMALIZE_WHITESPACE)
    assert result.attempted >= 8
    assert result.failed == 0


def test_every_public_name_is_there():
    assert sorted(rmm.api.__all__) == sorted(set(rmm.api.__all__))
    for name in rmm.api.__all__:
        assert getattr(rmm.api, name) is not None, name
