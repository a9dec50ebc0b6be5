# cython: language_level=3
"""Compiled KVN reader (see rmm.cdm.accel). parse_kvn returns None when the pure-Python reader
must decide (it then reads the file itself)."""


def parse_kvn(bytes data, str name, bint lenient, list warnings):
    return None
