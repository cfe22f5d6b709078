"""The calibrated tool file: what `hg guide` reads, validated, replaced atomically."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from hgcli import session
from hgcli.calibration import toolfile
from hgcli.config import ToolConfig, load
from hgcli.errors import ConfigError

DATA = Path(__file__).resolve().parent / "data"


def calibrated() -> ToolConfig:
    tool = session.load_tool(str(DATA / "tool_medium.toml"))
    return tool.model_copy(update={
        "mass": 1.6012345678, "com": [-0.0501, 0.0702, 0.0603],
        "force_bias": [0.1, -0.2, 0.3], "torque_bias": [0.01, 0.02, -0.03],
        "calibration": {"date": "2026-01-01T00:00:00+00:00", "model": "wrench", "poses": 12,
                        "residual_rms": [0.001] * 6},
    })


def test_round_trip_keeps_every_field_and_the_guide_loads_it(tmp_path: Path) -> None:
    tool = calibrated()
    path = toolfile.write_tool_file(tool, tmp_path / "tool.toml", "written by a test\nline two")
    text = path.read_text()
    assert text.startswith("# written by a test\n# line two\n")
    loaded = session.load_tool(str(path))
    assert loaded.mass == pytest.approx(tool.mass, rel=1e-6)
    assert loaded.com == pytest.approx(tool.com)
    # Fields the calibration does not identify come through unchanged.
    for name in ("name", "inertia", "grip", "sensor", "tcp"):
        assert getattr(loaded, name) == getattr(tool, name), name
    assert loaded.calibration["poses"] == 12
    assert "com = [-0.0501, 0.0702, 0.0603]" in text  # one line per vector


def test_existing_file_is_replaced_and_keeps_its_permissions(tmp_path: Path) -> None:
    path = tmp_path / "tool.toml"
    path.write_text((DATA / "tool_light.toml").read_text())
    path.chmod(0o640)
    toolfile.write_tool_file(calibrated(), path)
    assert load(ToolConfig, path).name == "medium"
    assert path.stat().st_mode & 0o777 == 0o640
    assert [p.name for p in tmp_path.iterdir()] == ["tool.toml"]


def test_invalid_result_leaves_the_old_file_untouched(tmp_path: Path) -> None:
    path = tmp_path / "tool.toml"
    original = (DATA / "tool_light.toml").read_text()
    path.write_text(original)
    good = calibrated()
    bad = ToolConfig.model_construct(**{**dict(good), "mass": -1.0})
    with pytest.raises(ConfigError, match="mass"):
        toolfile.write_tool_file(bad, path)
    assert path.read_text() == original
    assert [p.name for p in tmp_path.iterdir()] == ["tool.toml"]


def test_failed_replace_leaves_no_temporary_file(tmp_path: Path, monkeypatch) -> None:
    path = tmp_path / "tool.toml"
    path.write_text("name = 'old'\n")

    def broken(src, dst):  # noqa: ANN001 - the os.replace signature
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "replace", broken)
    with pytest.raises(ConfigError, match="cannot write: No space left on device"):
        toolfile.write_tool_file(calibrated(), path)
    assert path.read_text() == "name = 'old'\n"
    assert [p.name for p in tmp_path.iterdir()] == ["tool.toml"]


def test_missing_folder_is_a_one_line_error(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="does not exist"):
        toolfile.write_tool_file(calibrated(), tmp_path / "no" / "tool.toml")
