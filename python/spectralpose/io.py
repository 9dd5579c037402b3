"""``spectralpose.io``: every file format the package reads or writes, in one namespace.

Mesh files come from :mod:`spectralpose.mesh.io` (the lowest layer, which knows nothing of
rigs); rig exports (glTF 2.0 binary, BVH) from :mod:`spectralpose.rig`. This facade sits above
both layers, so neither has to import the other.
"""

from .mesh.io import SUPPORTED_EXTENSIONS, load_mesh, save_mesh, save_polyline
from .rig import read_glb, save_bvh, save_gltf

__all__ = [
    "SUPPORTED_EXTENSIONS",
    "load_mesh",
    "read_glb",
    "save_bvh",
    "save_gltf",
    "save_mesh",
    "save_polyline",
]
