"""The pair hard-body radius of a CDM and where it came from.

HBR precedence (the first that applies):
  1. `hbr_override` (the CLI's `--hbr`), source "cli";
  2. CDM 2.0 `HBR` of the objects (per object): the pair HBR is their sum; when only one object
     gives it, the other object's config default radius is added, source "cdm_hbr";
  3. a CARA-style `COMMENT HBR = … [m]` (`Cdm.comment_hbr`, already the pair HBR), "cdm_comment";
  4. the config defaults `risk.primary_radius_m + risk.secondary_radius_m`, source "config".
"""

from __future__ import annotations

import math
from typing import Any

from rmm.config import RiskSettings
from rmm.errors import ConfigError


def _get(obj: Any, name: str, default: Any = None) -> Any:
    return getattr(obj, name, default) if obj is not None else default


def resolve_hbr(cdm: Any, risk: RiskSettings, hbr_override: float | None = None
                ) -> tuple[float, str]:
    """The pair hard-body radius [m] and where it came from (the module docstring's precedence)."""
    if hbr_override is not None:
        if not (math.isfinite(hbr_override) and hbr_override >= 0):
            raise ConfigError(f"--hbr: must be a finite radius >= 0 m, got {hbr_override}")
        return float(hbr_override), "cli"
    h1 = _get(cdm.object1.data, "hbr")
    h2 = _get(cdm.object2.data, "hbr")
    h1 = h1 if h1 is not None and math.isfinite(h1) and h1 >= 0 else None
    h2 = h2 if h2 is not None and math.isfinite(h2) and h2 >= 0 else None
    if h1 is not None or h2 is not None:
        r1 = h1 if h1 is not None else risk.primary_radius_m
        r2 = h2 if h2 is not None else risk.secondary_radius_m
        return float(r1 + r2), "cdm_hbr"
    hc = _get(cdm, "comment_hbr")
    if hc is not None and math.isfinite(hc) and hc >= 0:
        return float(hc), "cdm_comment"
    return float(risk.primary_radius_m + risk.secondary_radius_m), "config"
