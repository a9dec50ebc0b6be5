"""One settings model, loaded from TOML (`config/default.toml` documents every key and default).

The defaults live here, in the models, so an installed `rmm` works without the repository's
`config/` folder; `--config FILE` overlays a TOML file on top of them. Unknown keys and bad values
are a `ConfigError` naming the file and the key.
"""

from __future__ import annotations

import tomllib
from pathlib import Path
from typing import Any, Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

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
    hbr_shape: str = Field(
        "circle", pattern="^(circle|square|square-equal-area)$",
        description="hard body of the 2-D Pc: circle of radius HBR, square of side 2 HBR, or "
                    "square of side sqrt(pi) HBR (CARA's circle, square, squareEquArea)")

    @field_validator("levels")
    @classmethod
    def _levels_ordered(cls, levels: list[RiskLevel]) -> list[RiskLevel]:
        if not levels:
            raise ValueError("at least one level is needed")
        names = [lv.name for lv in levels]
        if len(set(names)) != len(names):
            raise ValueError(f"level names must be unique, got {names}")
        pcs = [lv.min_pc for lv in levels]
        if any(a <= b for a, b in zip(pcs, pcs[1:], strict=False)):
            raise ValueError(f"levels must be listed highest first (min_pc decreasing), got {pcs}")
        if pcs[-1] != 0.0:
            raise ValueError("the last level must have min_pc = 0 so that every Pc gets a level")
        return levels

    def level_for(self, pc: float | None) -> str | None:
        """The name of the first level whose min_pc <= pc (None when pc is None)."""
        if pc is None:
            return None
        for lv in self.levels:
            if lv.min_pc <= pc:
                return lv.name
        return self.levels[-1].name


class AssessSettings(Section):
    min_relative_speed_mps: float = Field(
        1e-6, gt=0.0, description="below this relative speed no 2-D Pc is computed")
    max_tca_shift_s: float = Field(
        1.0, gt=0.0, description="a TCA refinement larger than this is reported as a warning")
    max_pc_difference: float = Field(
        0.5, gt=0.0,
        description="relative difference from the CDM's reported Pc above which a warning is given")


class ReportSettings(Section):
    dpi: int = Field(100, ge=50, le=300, description="PNG resolution; figures are 10 inch wide")
    workers: int = Field(2, ge=1, le=16, description="processes rendering figures (1 = serial)")


TLS_PORTS = {"none": 25, "starttls": 587, "implicit": 465}  # the standard port of each mode


class SmtpSettings(Section):
    """Optional e-mail delivery of summary.eml. The password never lives in the file and never
    goes over a connection without TLS."""

    model_config = ConfigDict(extra="forbid", frozen=True, populate_by_name=True)

    host: str = Field("", description="SMTP server; empty = no delivery")
    port: int = Field(0, ge=0, lt=65536,
                      description="0 = the standard port of `tls` (none 25, starttls 587, implicit 465)")
    tls: Literal["starttls", "implicit", "none"] = Field(
        "none", description="starttls: upgrade a plain connection (RFC 3207); implicit: TLS from "
                            "the first byte (SMTPS, RFC 8314); none: no encryption")
    ca_file: str = Field("", description="PEM file of the CA certificates to trust instead of "
                                         "the system's (a private CA); '' = the system's")
    sender: str = Field("rmm <rmm@localhost>", alias="from", description="From: address")
    to: list[str] = Field(default_factory=list, description="recipients")
    username: str = Field("", description="log in as this user (needs password_env and TLS); "
                                          "empty = none")
    password_env: str = Field("", description="NAME of the environment variable holding the password")
    timeout_s: float = Field(15.0, gt=0)
    auto_send: bool = Field(False, description="send every written report without --send")

    @model_validator(mode="before")
    @classmethod
    def _starttls_alias(cls, data: Any) -> Any:
        """The boolean `starttls` of rmm 0.1 (deprecated): true is tls = "starttls" on port 25
        (its old default port) unless a port is given, false is tls = "none"."""
        if not isinstance(data, dict) or "starttls" not in data:
            return data
        data = dict(data)
        old = data.pop("starttls")
        if not isinstance(old, bool):
            raise ValueError(f"starttls (deprecated, use tls) must be true or false, got {old!r}")
        mode = "starttls" if old else "none"
        if "tls" in data and data["tls"] != mode:
            raise ValueError(f"starttls = {str(old).lower()} contradicts tls = {data['tls']!r} "
                             "(starttls is deprecated: keep only tls)")
        data["tls"] = mode
        if old and "port" not in data:
            data["port"] = 25
        return data

    @model_validator(mode="after")
    def _no_password_in_clear(self) -> SmtpSettings:
        if self.username and self.tls == "none":
            raise ValueError('username is set but tls = "none": the password would cross the '
                             'network in clear; set tls = "starttls" (port 587) or "implicit" '
                             '(port 465)')
        return self

    @property
    def server_port(self) -> int:
        """The port to connect to: `port`, else the standard port of the TLS mode."""
        return self.port or TLS_PORTS[self.tls]


class ManeuverSettings(Section):
    dv_min_mps: float = Field(-0.02, description="sweep Δv axis start [m/s] (- = against the direction)")
    dv_max_mps: float = Field(0.02, description="sweep Δv axis end [m/s], inclusive")
    dv_step_mps: float = Field(0.001, gt=0.0, description="sweep Δv axis step [m/s]")
    epoch_min_s: float = Field(0.0, ge=0.0, description="earliest offset before TCA [s] (0 = at TCA)")
    epoch_max_s: float = Field(21600.0, ge=0.0, description="latest offset before TCA [s] (TCA - 6 h)")
    epoch_step_s: float = Field(60.0, gt=0.0, description="epoch step [s]")
    direction: str = Field("intrack", pattern="^(intrack|radial|crosstrack)$",
                           description="burn direction of the sweep")
    options_mps: list[float] = Field(
        default_factory=lambda: [-0.02, -0.01, 0.01, 0.02],
        description="Δv options of the recommendations table (GSOC: ±1 and ±2 cm/s, Aida §3.3)")
    target_pc: float = Field(1e-6, gt=0.0, lt=1.0, description="Pc the sizing aims at")
    target_miss_m: float = Field(
        0.0, ge=0.0, description="when > 0, the sizing aims at this miss distance [m] instead of Pc")
    bplane_tolerance_m: float = Field(1.0, gt=0.0, description="B-plane error tolerance (Aida §3.4)")
    pc_floor: float = Field(
        1e-30, ge=0.0, lt=1e-6,
        description="grid Pc certified below this (upper bound) are reported as 0; 0 = integrate all")
    ground_track: bool = Field(False, description="report the ground-track error (McKinley eqs. 13-14)")
    gt_initial_error_m: float = Field(-3200.0, description="ground-track error at the node now [m]")
    gt_error_rate_mps: float = Field(-20.0 / 86400.0, description="ground-track error rate [m/s]")
    gt_ballistic_coefficient_m2_per_kg: float = Field(
        0.0223, ge=0.0, description="ballistic coefficient C_D·A/m [m²/kg]")
    gt_density_kg_m3: float = Field(1.84e-14, ge=0.0, description="mean atmospheric density [kg/m³]")


class FormationSettings(Section):
    partner: str = Field("", description="name of the formation partner (e.g. TanDEM-X); '' = none")
    partner_cdm: str = Field(
        "", description="the partner's CDM with the same secondary ('' = none; --partner overrides)")
    tca_tolerance_s: float = Field(
        60.0, gt=0.0,
        description="the partner CDM's TCA must be within this of the planned CDM's TCA [s]")


class BatchSettings(Section):
    event_tca_tolerance_s: float = Field(
        300.0, gt=0.0, description="CDMs of the same pair with TCAs this close are one event"
    )
    strict: bool = Field(False, description="refuse CDMs that bend the standard (as --strict)")
    lenient: bool | None = Field(
        None, description="deprecated: reading is lenient unless strict; an explicit false "
                          "(the former default) keeps the former strict reading")
    chunk_size: int = Field(
        128, ge=1, description="CDMs a batch worker assesses together (one array call per step)")

    @property
    def strict_reading(self) -> bool:
        """batch.strict, or the deprecated batch.lenient = false."""
        return self.strict or self.lenient is False


# keys of rmm 0.1's own indicators (rmm.risk.validity, removed): each is refused, naming what
# replaced it, rather than read with a meaning it no longer has
_REMOVED_VALIDITY = {
    "sigma_k": "the indicators are CARA's UsageViolationPc2D (gamma = 1e-16) and pc.nc3d finds "
               "its own window: no k-sigma setting is left",
    "npd_min_eig_ratio": "the NPD indicators are CARA's (a raw eigenvalue <= 0), without a setting",
    "extended_cutoff": "use validity.usage_extended (CARA's Extended, default 0.02)",
    "offset_cutoff": "use validity.usage_offset (CARA's Offset, default 0.01)",
    "inaccurate_log10_cutoff": "use validity.usage_inaccurate (CARA's Inaccurate, default 0.02)",
    "pc_floor": "use validity.disagreement_min_pc",
    "nc3d_rtol": "pc.nc3d is CARA's curvilinear Nc with CARA's own tolerances; the Cartesian "
                 "alternative (validity.nc3d_cartesian) keeps its defaults",
    "mc_max_rel_halfwidth": "a Monte Carlo now decides by its 95 % interval (README, 'Which Pc "
                            "is recommended')",
}


class ValiditySettings(Section):
    """The decision of `rmm assess` as NASA CARA's PcMultiStep (rmm.risk.multistep): CARA's
    usage-violation indicators of the 2-D Pc (rmm.risk.usage), then the curvilinear 3-D Nc where
    they fire (rmm.risk.nc3d) with its own indicators, then the Monte Carlo where the two disagree
    ([montecarlo]). Cut-offs are CARA's PcMultiStep defaults."""

    nc3d: bool = Field(True, description="compute the usage-violation indicators and, where they "
                                         "fire, the 3-D Nc (false: the 2-D Pc alone)")
    usage_extended: float = Field(
        0.02, gt=0.0, description="2-D Pc 'extended' fires above this (conjunction duration / "
                                  "shortest orbital period)")
    usage_offset: float = Field(
        0.01, gt=0.0, description="2-D Pc 'offset' fires above this (reach of the conjunction "
                                  "from TCA / shortest orbital period)")
    usage_inaccurate: float = Field(
        0.02, gt=0.0, description="2-D Pc 'inaccurate' fires above this (1 - exp(-|ln of the "
                                  "curvilinear / rectilinear Pc ratio|))")
    nc3d_extended: float = Field(
        0.5, gt=0.0, description="3-D Nc 'extended' fires above this ((TbConj - TaConj) / "
                                 "(T_B - T_A))")
    nc3d_offset: float = Field(
        0.75, gt=0.0, description="3-D Nc 'offset' fires above this (max(TaConj/T_A, TbConj/T_B))")
    nc3d_inaccurate: float = Field(
        0.01, gt=0.0, description="3-D Nc 'inaccurate' fires above this (max(0, (58.1 - "
                                  "AvgLebNumb) / 58.1))")
    nc3d_inaccurate_min_nc: float = Field(
        1e-15, ge=0.0, description="3-D 'inaccurate' is waived when Nc is below this")
    disagreement_factor: float = Field(
        100.0, gt=1.0, description="a Monte Carlo decides when the 3-D and 2-D values differ by "
                                   "more than this factor")
    disagreement_min_pc: float = Field(
        1e-10, ge=0.0, lt=1.0, description="... unless both are below this (negligible)")
    nc3d_cartesian: bool = Field(
        False, description="also compute pc.nc3d_cartesian (rmm 0.1's Cartesian 3-D Pc; for "
                           "comparison only, never recommended)")

    @model_validator(mode="before")
    @classmethod
    def _removed_keys(cls, data: Any) -> Any:
        if isinstance(data, dict):
            for key, why in _REMOVED_VALIDITY.items():
                if key in data:
                    raise ValueError(f"{key} was removed: {why}")
        return data


class MonteCarloSettings(Section):
    """The equinoctial two-body Monte Carlo (rmm.risk.montecarlo): run by `rmm assess` where the
    decision needs it (rmm.risk.multistep), for every event with --mc, or above auto_min_pc."""

    samples: int = Field(0, ge=0, description="sample pairs per run; 0 = sized for ~400 hits at "
                                              "the Pc to resolve (CARA's rule), up to max_samples")
    max_samples: int = Field(10_000_000, ge=1, description="cap of the sized sample count")
    sampling: Literal["equinoctial", "cartesian"] = Field(
        "equinoctial", description="sample in equinoctial elements (CARA) or Cartesian states "
                                   "(for comparison: wrong on long in-track uncertainties)")
    seed: int = Field(1, ge=0, description="random seed (fixed, so a re-run reproduces)")
    batch: int = Field(32_768, ge=1, description="sample pairs per batch (bounds memory)")
    workers: int = Field(0, ge=0, description="forked processes; 0 = min(CPU count, 4); one "
                                              "inside a batch worker or beside other threads")
    resolve: bool = Field(True, description="run it where the 2-D and 3-D values disagree "
                                            "(false: the larger value and a warning)")
    auto: bool = Field(False, description="run the Monte Carlo without --mc when Pc >= auto_min_pc")
    auto_min_pc: float = Field(1e-4, ge=0.0, le=1.0, description="Pc above which auto runs it")


class Settings(Section):
    cdm: CdmSettings = CdmSettings()
    risk: RiskSettings = RiskSettings()
    assess: AssessSettings = AssessSettings()
    maneuver: ManeuverSettings = ManeuverSettings()
    formation: FormationSettings = FormationSettings()
    validity: ValiditySettings = ValiditySettings()
    report: ReportSettings = ReportSettings()
    smtp: SmtpSettings = SmtpSettings()
    montecarlo: MonteCarloSettings = MonteCarloSettings()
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
    except IsADirectoryError:
        raise ConfigError(f"{path}: config file: is a directory, not a TOML file") from None
    except OSError as exc:
        raise ConfigError(f"{path}: cannot read config file: {exc.strerror or exc}") from None
    except UnicodeDecodeError as exc:
        raise ConfigError(f"{path}: cannot read config file: not UTF-8 text ({exc.reason} at "
                          f"byte {exc.start})") from None
    except tomllib.TOMLDecodeError as exc:
        raise ConfigError(f"{path}: not valid TOML: {exc}") from None
    try:
        return Settings.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(f"{path}: {_describe(exc)}") from None


def _describe(exc: ValidationError) -> str:
    """The first validation error as `key: reason`, e.g. `risk.levels[0].min_pc: ...`."""
    errors = exc.errors()
    err = errors[0]
    key = ""
    for part in err["loc"]:
        key += f"[{part}]" if isinstance(part, int) else (f".{part}" if key else str(part))
    if err["type"] == "extra_forbidden":
        reason = "unknown key"
    elif err["type"] == "missing":
        reason = "missing key"
    else:
        reason = err["msg"].removeprefix("Value error, ")
        if "input" in err and not isinstance(err["input"], dict | list):
            reason += f" (got {err['input']!r})"
    more = f" (and {len(errors) - 1} more problem(s))" if len(errors) > 1 else ""
    return f"{key or '<top level>'}: {reason}{more}"
