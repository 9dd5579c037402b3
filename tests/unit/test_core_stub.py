"""_core.pyi (the stub of the compiled module) names exactly what _core exports."""

from __future__ import annotations

import ast
from pathlib import Path

import spectralpose
from spectralpose import _core

STUB = Path(spectralpose.__file__).with_name("_core.pyi")


def _public(names) -> set[str]:
    return {n for n in names if not n.startswith("_")}


def test_stub_names_match_the_compiled_module() -> None:
    tree = ast.parse(STUB.read_text(encoding="utf-8"))
    top: dict[str, ast.AST] = {}
    for node in tree.body:
        if isinstance(node, ast.ClassDef | ast.FunctionDef):
            top[node.name] = node
        elif isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name):
            top[node.target.id] = node
    assert _public(top) == _public(dir(_core))
    for name, node in top.items():
        if isinstance(node, ast.ClassDef):
            members = {n.name for n in node.body if isinstance(n, ast.FunctionDef)}
            assert _public(members) == _public(dir(getattr(_core, name))), name
    assert (STUB.parent / "py.typed").is_file()
