"""Bad configuration: one line naming the field or value."""

from __future__ import annotations

from pathlib import Path

import pytest

from hgcli import session
from hgcli.config import GuideConfig, ToolConfig, load, resolve
from hgcli.errors import ConfigError


def write(tmp_path: Path, text: str) -> Path:
    p = tmp_path / "x.toml"
    p.write_text(text)
    return p


def test_misspelt_field(tmp_path: Path) -> None:
    p = write(tmp_path, "[translation]\nthreshhold = 2.0\ndamping = 100.0\n")
    with pytest.raises(ConfigError) as info:
        load(GuideConfig, p)
    msg = str(info.value)
    assert "translation.threshhold: unknown field" in msg
    assert "\n" not in msg


def test_out_of_range_field(tmp_path: Path) -> None:
    p = write(tmp_path, "rate_hz = 1e6\n")
    with pytest.raises(ConfigError, match="rate_hz: Input should be less than or equal to 5000"):
        load(GuideConfig, p)


@pytest.mark.parametrize("mass", ["0.0", "-1.0", "nan"])
def test_tool_mass_must_be_positive(tmp_path: Path, mass: str) -> None:
    p = write(tmp_path, f"mass = {mass}\ncom = [0.0, 0.0, 0.05]\n")
    with pytest.raises(ConfigError, match="mass"):
        load(ToolConfig, p)


def test_unreadable_and_invalid_files(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="file not found"):
        load(ToolConfig, tmp_path / "none.toml")
    with pytest.raises(ConfigError, match="not valid TOML"):
        load(ToolConfig, write(tmp_path, "mass = = 1"))


def test_unknown_tool_name_lists_available() -> None:
    with pytest.raises(ConfigError, match="available: .*default"):
        resolve("tools", "no-such-tool")


def test_override_values_are_validated() -> None:
    with pytest.raises(
        ConfigError, match="mode: Input should be 'precision', 'exclusive' or 'free'"
    ):
        session.load_guide_config(None, {"mode": "turbo"})


def test_shipped_configs_validate() -> None:
    root = Path(__file__).resolve().parent.parent / "configs"
    for p in (root / "tools").glob("*.toml"):
        load(ToolConfig, p)
    for p in root.glob("guide*.toml"):
        load(GuideConfig, p)
