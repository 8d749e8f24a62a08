"""ARCHITECTURE.md, Layers: dependencies point down. The Trainer is handed its parts and imports no
Agent (not even for type checking); the learners know neither the trainer nor intrinsic motivation."""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[2] / "src" / "rlstudy"


def imports(path: Path) -> set[str]:
    """Every module a file imports, wherever the import stands (TYPE_CHECKING blocks, functions)."""
    out: set[str] = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom) and node.module:
            out.add(node.module)
            out.update(f"{node.module}.{a.name}" for a in node.names)  # from rlstudy import agent
    return out


@pytest.mark.parametrize(
    ("folder", "above"),
    [
        ("train", ("rlstudy.agent", "rlstudy.study", "rlstudy.cli")),
        ("algos", ("rlstudy.agent", "rlstudy.train", "rlstudy.intrinsic", "rlstudy.study", "rlstudy.cli")),
    ],
)
def test_a_layer_imports_nothing_above_it(folder: str, above: tuple[str, ...]) -> None:
    files = sorted((SRC / folder).glob("*.py"))
    assert files
    bad = {
        f"{f.name}: {m}"
        for f in files
        for m in imports(f)
        if any(m == a or m.startswith(f"{a}.") for a in above)
    }
    assert not bad, sorted(bad)
