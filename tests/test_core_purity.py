"""The mathematics imports no I/O: no socket, clock, file, logger, rerun, MuJoCo or Pinocchio."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

CORE = Path(__file__).resolve().parent.parent / "hgcli" / "core"
FORBIDDEN = {
    "socket",
    "time",
    "logging",
    "rerun",
    "mujoco",
    "pinocchio",
    "io",
    "os",
    "pathlib",
    "subprocess",
    "threading",
    "open",
}


@pytest.mark.parametrize("path", sorted(CORE.glob("*.py")), ids=lambda p: p.name)
def test_core_module_is_pure(path: Path) -> None:
    tree = ast.parse(path.read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [a.name.split(".")[0] for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            names = [(node.module or "").split(".")[0]]
        elif isinstance(node, ast.Call) and isinstance(node.func, ast.Name):
            names = [node.func.id] if node.func.id == "open" else []
        else:
            continue
        bad = FORBIDDEN.intersection(names)
        assert not bad, f"{path.name} uses {bad}"
