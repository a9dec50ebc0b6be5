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


class ReportSettings(Section):
    dpi: int = Field(100, ge=50, le=300, description="PNG resolution; figures are 10 inch wide")
    workers: int = Field(2, ge=1, le=16, description="processes rendering figures (1 = serial)")


class SmtpSettings(Section):
    """Optional e-mail delivery of summary.eml. The password never lives in the file."""

    model_config = ConfigDict(extra="forbid", frozen=True, populate_by_name=True)

    host: str | None = Field(None, description="SMTP server; unset = no delivery")
    port: int = Field(25, gt=0, lt=65536)
    starttls: bool = Field(False, description="upgrade the connection with STARTTLS")
    sender: str = Field("rmm <rmm@localhost>", alias="from", description="From: address")
    to: list[str] = Field(default_factory=list, description="recipients")
    username: str | None = Field(None, description="log in as this user (needs password_env)")
    password_env: str | None = Field(None, description="environment variable holding the password")
    timeout_s: float = Field(15.0, gt=0)
    auto_send: bool = Field(False, description="send every written report without --send")


class Settings(Section):
    cdm: CdmSettings = CdmSettings()
    risk: RiskSettings = RiskSettings()
    report: ReportSettings = ReportSettings()
    smtp: SmtpSettings = SmtpSettings()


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
