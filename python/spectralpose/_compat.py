"""Deprecated import paths of the flat 0.2 layout, kept working for one release.

No file remains at an old path: a meta-path finder maps each old module name to its new home
and hands back the *same* module object (so ``isinstance`` and pickles keep working), with a
:class:`DeprecationWarning` naming the new path. :func:`deprecated_attributes` does the same for
names a package used to re-export from a module that now lives in a later layer.
"""

from __future__ import annotations

import importlib
import importlib.abc
import importlib.machinery
import sys
import warnings
from collections.abc import Callable, Sequence
from types import ModuleType

__all__ = ["MOVED_MODULES", "deprecated_attributes", "install"]

#: Old module path -> new module path (the 0.2 flat layout -> the layered one).
MOVED_MODULES: dict[str, str] = {
    "spectralpose.spectrum": "spectralpose.spectral.spectrum",
    "spectralpose.dna": "spectralpose.spectral.dna",
    "spectralpose.embedding": "spectralpose.spectral.embedding",
    "spectralpose.correspondence": "spectralpose.pose.correspondence",
    "spectralpose.analysis": "spectralpose.pose.analysis",
    "spectralpose.curvature": "spectralpose.pose.curvature",
    "spectralpose.rigidity": "spectralpose.pose.rigidity",
    "spectralpose.joints": "spectralpose.skeleton.joints",
    "spectralpose.render": "spectralpose.viz.render",
    "spectralpose.report": "spectralpose.viz.report",
    "spectralpose.skeleton.draw": "spectralpose.viz.draw",
}


def _warn(old: str, new: str, stacklevel: int) -> None:
    warnings.warn(
        f"{old} is deprecated and will be removed in the next release; use {new}",
        DeprecationWarning,
        stacklevel=stacklevel + 1,  # + this helper's own frame
    )


class _AliasLoader(importlib.abc.Loader):
    """Imports the new module and puts that very object in ``sys.modules`` under the old name."""

    def __init__(self, new: str) -> None:
        self.new = new

    def create_module(self, spec: importlib.machinery.ModuleSpec) -> ModuleType | None:
        return None  # a throw-away placeholder; exec_module replaces it in sys.modules

    def exec_module(self, module: ModuleType) -> None:
        old = module.__name__
        # stacklevel 2: warnings skips the import system's frames, so this names the importer
        _warn(old, self.new, stacklevel=2)
        sys.modules[old] = importlib.import_module(self.new)


class _AliasFinder(importlib.abc.MetaPathFinder):
    def find_spec(
        self,
        fullname: str,
        path: Sequence[str] | None = None,
        target: ModuleType | None = None,
    ) -> importlib.machinery.ModuleSpec | None:
        new = MOVED_MODULES.get(fullname)
        if new is None:
            return None
        return importlib.machinery.ModuleSpec(fullname, _AliasLoader(new))


_FINDER = _AliasFinder()


def install() -> None:
    """Put the alias finder on :data:`sys.meta_path` (once)."""
    if _FINDER not in sys.meta_path:
        sys.meta_path.append(_FINDER)


def deprecated_attributes(package: str, names: dict[str, str]) -> Callable[[str], object]:
    """A module ``__getattr__`` for ``package``: ``names`` maps an old attribute to the module
    (absolute path) that now holds it; an old submodule name (a key of :data:`MOVED_MODULES`
    under ``package``) resolves to the moved module. Both warn once per access."""

    def __getattr__(name: str) -> object:
        full = f"{package}.{name}"
        if full in MOVED_MODULES:
            _warn(full, MOVED_MODULES[full], stacklevel=2)
            return importlib.import_module(MOVED_MODULES[full])
        if name in names:
            _warn(full, f"{names[name]}.{name}", stacklevel=2)
            return getattr(importlib.import_module(names[name]), name)
        raise AttributeError(f"module {package!r} has no attribute {name!r}")

    return __getattr__
