"""The package's layers: no module imports a private name from another package."""

import ast
from pathlib import Path

import spectralpose

PACKAGE = Path(spectralpose.__file__).parent


def _package_of(module: str) -> str:
    """``spectralpose.pose.analysis`` -> ``pose``; top-level modules are their own package."""
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ""


def _private_imports() -> list[str]:
    found = []
    for path in sorted(PACKAGE.rglob("*.py")):
        rel = path.relative_to(PACKAGE.parent).with_suffix("")
        module = ".".join(rel.parts[:-1] if rel.name == "__init__" else rel.parts)
        is_pkg = rel.name == "__init__"
        for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
            if not isinstance(node, ast.ImportFrom) or not node.level:
                continue
            base = module.split(".") if is_pkg else module.split(".")[:-1]
            base = base[: len(base) - node.level + 1]
            target = ".".join(base + ([node.module] if node.module else []))
            for alias in node.names:
                name = alias.name
                private = name.startswith("_") and not name.startswith("__")
                if private and _package_of(target) != _package_of(module):
                    found.append(f"{module}: from {target} import {name}")
    return found


#: Private modules of the leaf layer, imported by name across packages on purpose.
LEAF_MODULES = {"_files", "_arrays", "_native", "_igl", "_compat", "_core"}


def test_no_private_names_cross_packages() -> None:
    found = _private_imports()
    # the scan resolves relative imports: it sees the leaf modules' imports from other packages
    assert "spectralpose.spectral.spectrum: from spectralpose import _igl" in found
    assert "spectralpose.skeleton: from spectralpose import _compat" in found
    offenders = [f for f in found if f.split(" import ")[1] not in LEAF_MODULES]
    assert offenders == []
