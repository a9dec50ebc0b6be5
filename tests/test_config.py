"""config/default.toml against the model defaults, and one-line errors naming the key."""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest

from rmm.config import Settings, load_config
from rmm.errors import ConfigError

ROOT = Path(__file__).parents[1]
DEFAULT_TOML = ROOT / "config" / "default.toml"


def _keys(d: dict, prefix: str = "") -> set[str]:
    out = set()
    for k, v in d.items():
        key = f"{prefix}{k}"
        out.add(key)
        if isinstance(v, dict):
            out |= _keys(v, key + ".")
    return out


def test_default_toml_is_exactly_the_model_defaults():
    assert load_config(DEFAULT_TOML) == Settings()


def test_default_toml_documents_every_key():
    # every model key appears in the file (and so is documented there), and nothing else
    file_keys = _keys(tomllib.loads(DEFAULT_TOML.read_text()))
    model = Settings().model_dump(by_alias=True, exclude_none=True)  # None: commented out in the file
    model["risk"].pop("levels")
    file = tomllib.loads(DEFAULT_TOML.read_text())
    file["risk"].pop("levels")
    assert _keys(model) == _keys(file)
    assert "risk.levels" in file_keys


@pytest.mark.parametrize("text, key", [
    ("[risk]\nalrt_pc = 1e-5\n", "risk.alrt_pc: unknown key"),
    ("[risk]\nalert_pc = 2.0\n", "risk.alert_pc:"),
    ("[risk]\nalert_pc = 'high'\n", "risk.alert_pc:"),
    ("[riskk]\nalert_pc = 1e-5\n", "riskk: unknown key"),
    ("[assess]\nmin_relative_speed_mps = 0\n", "assess.min_relative_speed_mps:"),
    ("[[risk.levels]]\nname = 'RED'\nmin_pc = 7\n", "risk.levels[0].min_pc:"),
    ("[[risk.levels]]\nname = 'A'\nmin_pc = 0.0\n[[risk.levels]]\nname = 'B'\nmin_pc = 1e-4\n",
     "risk.levels: levels must be listed highest first"),
    ("[[risk.levels]]\nname = 'A'\nmin_pc = 1e-4\n", "risk.levels: the last level must have"),
    ("[[risk.levels]]\nmin_pc = 0.0\n", "risk.levels[0].name: missing key"),
    ("[risk\n", "not valid TOML"),
])
def test_bad_config_is_one_line_naming_the_key(tmp_path, text, key):
    p = tmp_path / "bad.toml"
    p.write_text(text)
    with pytest.raises(ConfigError) as info:
        load_config(p)
    msg = info.value.one_line()
    assert "\n" not in msg
    assert msg.startswith(str(p))
    assert key in msg


def test_missing_config_file(tmp_path):
    with pytest.raises(ConfigError, match="not found"):
        load_config(tmp_path / "nope.toml")


def test_partial_config_keeps_other_defaults(tmp_path):
    p = tmp_path / "c.toml"
    p.write_text("[risk]\nalert_pc = 1e-4\n")
    s = load_config(p)
    assert s.risk.alert_pc == 1e-4
    assert s.risk.levels == Settings().risk.levels
    assert s.assess == Settings().assess


@pytest.mark.parametrize("pc, level", [
    (0.5, "RED"), (1e-4, "RED"), (9.99e-5, "YELLOW"), (1e-5, "YELLOW"), (9e-6, "GREEN"),
    (0.0, "GREEN"), (None, None),
])
def test_risk_level_boundaries(pc, level):
    assert Settings().risk.level_for(pc) == level
