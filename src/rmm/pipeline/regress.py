"""Regression check: assess every CDM under a folder and compare key results with a baseline JSON.

The baseline maps each CDM's path (relative to the fixtures folder, '/'-separated) to its key
results. Numbers compare with a relative tolerance (`rtol`, plus an absolute floor `atol` for
values near zero such as a TCA shift); everything else must be equal.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from pathlib import Path

from rmm.errors import RmmError
from rmm.pipeline.inbox import find_cdm_files

KEY_FIELDS = (
    "error",
    "pc.foster",
    "pc.chan",
    "pc.max",
    "pc.nc3d",
    "pc.recommended",
    "pc.recommended_method",
    "miss_distance_m",
    "tca_shift_s",
    "short_term_valid",
    "violations",
    "risk",
)


@dataclass
class Difference:
    file: str
    field: str
    baseline: object
    current: object


def key_results(result: dict) -> dict:
    """The fields compared by `rmm regress`, flattened (`pc.foster`), absent ones left out."""
    picked = {}
    for name in KEY_FIELDS:
        value, found = result, True
        for part in name.split("."):
            if isinstance(value, dict) and part in value:
                value = value[part]
            else:
                found = False
                break
        if found:
            picked[name] = value
    return picked


def collect(fixtures: Path, assess, warn=None) -> dict[str, dict]:
    """Key results of every CDM under `fixtures`, by relative path. `assess(path) -> dict`;
    `warn(line)` hears of entries skipped (not regular files, unreadable folders)."""
    fixtures = Path(fixtures)
    results = {}
    for path in find_cdm_files(fixtures, warn=warn, role="fixtures folder"):
        name = path.relative_to(fixtures).as_posix()
        picked = key_results(assess(path))
        if picked.get("error"):  # the message names the file as given: make it location-free
            picked["error"] = picked["error"].replace(str(path), name)
        results[name] = picked
    return results


def same(a, b, rtol: float, atol: float) -> bool:
    if isinstance(a, bool) or isinstance(b, bool) or a is None or b is None:
        return a == b
    if isinstance(a, int | float) and isinstance(b, int | float):
        if math.isnan(a) or math.isnan(b):
            return math.isnan(a) and math.isnan(b)
        return math.isclose(a, b, rel_tol=rtol, abs_tol=atol)
    return a == b


def compare(baseline: dict[str, dict], current: dict[str, dict], rtol: float,
            atol: float = 1e-12) -> list[Difference]:
    """Every difference beyond tolerance, including files added or removed."""
    diffs = []
    for file in sorted(set(baseline) | set(current)):
        if file not in current:
            diffs.append(Difference(file, "(file)", "present", "missing"))
            continue
        if file not in baseline:
            diffs.append(Difference(file, "(file)", "missing", "present"))
            continue
        old, new = baseline[file], current[file]
        for name in sorted(set(old) | set(new)):
            if not same(old.get(name), new.get(name), rtol, atol):
                diffs.append(Difference(file, name, old.get(name), new.get(name)))
    return diffs


def load_baseline(path: Path) -> dict[str, dict]:
    try:
        data = json.loads(Path(path).read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise RmmError(f"{path}: baseline: not found (create it with --update)") from None
    except OSError as exc:
        raise RmmError(f"{path}: baseline: cannot read it: {exc.strerror or exc}") from None
    except ValueError as exc:  # not UTF-8, not JSON
        raise RmmError(f"{path}: baseline: not JSON ({exc})") from None
    if not isinstance(data, dict) or not isinstance(data.get("results"), dict):
        raise RmmError(f"{path}: baseline: not an rmm regression baseline (no 'results' object)")
    return data["results"]


def baseline_text(results: dict[str, dict]) -> str:
    return json.dumps({"format": "rmm-regress-1", "results": results}, indent=2,
                      sort_keys=True) + "\n"
