"""Shared helpers of the maneuver tests (a plain module, not a conftest, to keep merges simple)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[2]
SKELETON = ROOT / "tests" / "data" / "cdm" / "skeleton_v1.kvn"
_STATE_KEYS = ("X", "Y", "Z", "X_DOT", "Y_DOT", "Z_DOT")


def write_cdm(path: Path, r1, v1, r2, v2, *, designator2: str | None = None) -> Path:
    """A KVN CDM (the skeleton test CDM, its covariances and HBR comment) with the given EME2000
    states [m, m/s] of object 1 and 2 at TCA."""
    states = {1: np.concatenate([r1, v1]) / 1000.0, 2: np.concatenate([r2, v2]) / 1000.0}
    obj = 0
    out = []
    for line in SKELETON.read_text().splitlines():
        key = line.split("=")[0].strip()
        if key == "OBJECT":
            obj = 1 if "OBJECT1" in line else 2
        elif obj and key in _STATE_KEYS:
            unit = "[km/s]" if key.endswith("_DOT") else "[km]"
            line = f"{key:<36}= {states[obj][_STATE_KEYS.index(key)]:.9f} {unit}"
        elif obj == 2 and key == "OBJECT_DESIGNATOR" and designator2:
            line = f"{key:<36}= {designator2}"
        out.append(line)
    path.write_text("\n".join(out) + "\n")
    return path
