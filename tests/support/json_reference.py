"""The straightforward JSON form of an assessment, for tests of `Assessment.to_json` and of what
`rmm batch` writes: `dataclasses.asdict`, then every container turned into plain lists/dicts,
numpy values into Python ones and NaN/±inf into None."""

from __future__ import annotations

import math

import numpy as np


def reference(x):
    """The plain recursive conversion of an `asdict` result."""
    if isinstance(x, dict):
        return {k: reference(v) for k, v in x.items()}
    if isinstance(x, list | tuple):
        return [reference(v) for v in x]
    if isinstance(x, np.ndarray):
        return reference(x.tolist())
    if isinstance(x, np.generic):
        x = x.item()
    if isinstance(x, float) and not math.isfinite(x):
        return None
    return x
