"""One settings model, loaded from TOML (`config/default.toml` documents every key and default).

The defaults live here, in the models, so an installed `rmm` works without the repository's `config/`
folder; `--config FILE` overlays a TOML file on top of them. Unknown keys and bad values are a
`ConfigError` naming the file and the key.
"""

from __future__ import annotations

import tomllib
from pathlib import Path

from pydantic import BaseModel, ConfigDict, Field, ValidationError

from rmm.errors import ConfigError


class Section(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class CdmSettings(Section):
    max_file_bytes: int = Field(10_000_000, gt=0, description="files larger than this are refused")


class RiskLevel(Section):
    name: str
    min_pc: float = Field(ge=0.0, le=1.0)


class RiskSettings(Section):
    alert_pc: float = Field(
        1e-5, ge=0.0, le=1.0, description="Pc at or above which an event alerts"
    )
    levels: list[RiskLevel] = Field(
        default_factory=lambda: [
            RiskLevel(name="RED", min_pc=1e-4),
            RiskLevel(name="YELLOW", min_pc=1e-5),
            RiskLevel(name="GREEN", min_pc=0.0),
        ],
        description="risk levels, highest first; an event gets the first level whose min_pc <= Pc",
    )
    primary_radius_m: float = Field(5.0, ge=0.0, description="default radius of object 1")
    secondary_radius_m: float = Field(5.0, ge=0.0, description="default radius of object 2")


class BatchSettings(Section):
    event_tca_tolerance_s: float = Field(
        300.0, gt=0.0, description="CDMs of the same pair with TCAs this close are one event"
    )


class Settings(Section):
    cdm: CdmSettings = CdmSettings()
    risk: RiskSettings = RiskSettings()
    batch: BatchSettings = BatchSettings()


def load_config(path: Path | str | None = None) -> Settings:
    """The defaults, overlaid with the TOML file at `path` when given."""
    if path is None:
        return Settings()
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ConfigError(f"{path}: config file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"{path}: cannot read config file: {exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML: {exc}") from None
    try:
        return Settings.model_validate(data)
    except ValidationError as exc:
        err = exc.errors()[0]
        key = ".".join(str(p) for p in err["loc"])
        raise ConfigError(f"{path}: {key}: {err['msg']}") from None
