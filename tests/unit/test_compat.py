"""The 0.2 module paths keep importing, for one release, with a DeprecationWarning."""

import importlib
import pickle
import sys

import pytest

import spectralpose
from spectralpose import _compat


def _forget(monkeypatch, old):
    """Undo an earlier import of the old path (the import system caches it twice)."""
    monkeypatch.delitem(sys.modules, old, raising=False)
    parent, _, leaf = old.rpartition(".")
    if leaf in vars(sys.modules[parent]):  # plain hasattr would call the warning __getattr__
        monkeypatch.delattr(sys.modules[parent], leaf)


@pytest.mark.parametrize(("old", "new"), sorted(_compat.MOVED_MODULES.items()))
def test_old_module_path_is_the_new_module_with_a_warning(old, new, monkeypatch):
    _forget(monkeypatch, old)
    with pytest.warns(DeprecationWarning, match=rf"{old} is deprecated.*use {new}") as rec:
        __import__(old)  # an import statement's own call (importlib.import_module adds a frame)
    module = sys.modules[old]
    assert module is importlib.import_module(new)
    assert module.__name__ == new and module.__spec__.name == new  # the real module, untouched
    assert rec[0].filename == __file__  # the warning names the importing line


def test_old_names_keep_their_classes_and_pickles(monkeypatch):
    _forget(monkeypatch, "spectralpose.analysis")
    with pytest.warns(DeprecationWarning, match="spectralpose.analysis is deprecated"):
        from spectralpose.analysis import AnalysisParameters as Old
    from spectralpose.pose.analysis import AnalysisParameters

    assert Old is AnalysisParameters
    assert isinstance(Old(), AnalysisParameters)
    # a pickle naming the old module (written by 0.2) loads into the new class
    blob = pickle.dumps(AnalysisParameters(k_smooth=7), protocol=0).replace(  # no lengths
        b"spectralpose.pose.analysis", b"spectralpose.analysis"
    )
    assert b"spectralpose.analysis" in blob
    with pytest.warns(DeprecationWarning):
        _forget(monkeypatch, "spectralpose.analysis")
        assert pickle.loads(blob) == AnalysisParameters(k_smooth=7)


def test_io_is_a_facade_not_an_alias():
    # README 0.2: sp.io.load_mesh(...) keeps working without a warning: spectralpose.io is the
    # public I/O namespace (mesh files + rig exports) above the mesh and rig layers
    import spectralpose.io as io
    from spectralpose.mesh import io as mesh_io

    assert io is not mesh_io and "spectralpose.io" not in _compat.MOVED_MODULES
    assert io.load_mesh is spectralpose.load_mesh is mesh_io.load_mesh
    assert io.save_gltf is spectralpose.save_gltf and io.save_bvh is spectralpose.save_bvh


def test_old_attribute_paths_warn(monkeypatch):
    from spectralpose import skeleton
    from spectralpose.viz.draw import draw_skeleton

    with pytest.warns(DeprecationWarning, match="use spectralpose.viz.draw.draw_skeleton"):
        assert skeleton.draw_skeleton is draw_skeleton


def test_unknown_names_still_raise():
    with pytest.raises(AttributeError, match="has no attribute 'nothing_here'"):
        _ = spectralpose.nothing_here
    with pytest.raises(ModuleNotFoundError):
        importlib.import_module("spectralpose.nothing_here")
