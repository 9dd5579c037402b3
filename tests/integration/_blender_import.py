"""Run by the bpy virtualenv's Python (tests/integration/test_blender.py), not by pytest.

    python _blender_import.py RIG.glb OUT.npz FRAME_STEP

Imports the GLB into an empty Blender scene (headless) and writes: the armature's bone names,
the skinned mesh's vertex-group names, the action's frame range, the mesh's rest vertices and
its evaluated (armature-deformed) vertices at every FRAME_STEP-th frame of the action, all in
glTF's coordinates (Blender's importer turns glTF's +Y up into +Z up: undone here).
"""

import sys

import bpy
import numpy as np

glb, out, step = sys.argv[1], sys.argv[2], int(sys.argv[3])
bpy.ops.wm.read_factory_settings(use_empty=True)
scene = bpy.context.scene
scene.render.fps = 30
bpy.ops.import_scene.gltf(filepath=glb)
armatures = [o for o in scene.objects if o.type == "ARMATURE"]
skinned = [
    o for o in scene.objects if o.type == "MESH" and any(m.type == "ARMATURE" for m in o.modifiers)
]
assert len(armatures) == 1 and len(skinned) == 1, (armatures, skinned)
arm, obj = armatures[0], skinned[0]
actions = list(bpy.data.actions)
start, end = actions[0].frame_range if actions else (0.0, 0.0)
# Blender Z-up world -> glTF Y-up: (x, y, z)_blender = (x, -z, y)_gltf
to_gltf = np.array([[1.0, 0, 0], [0, 0, 1.0], [0, -1.0, 0]])


def world(vertices, matrix):
    co = np.empty(len(vertices) * 3)
    vertices.foreach_get("co", co)
    co = co.reshape(-1, 3)
    m = np.array(matrix)
    return (co @ m[:3, :3].T + m[:3, 3]) @ to_gltf.T


rest = world(obj.data.vertices, obj.matrix_world)
frames = np.arange(round(start), round(end) + 1, step)
posed = []
for f in frames:
    scene.frame_set(int(f))
    dg = bpy.context.evaluated_depsgraph_get()
    ev = obj.evaluated_get(dg)
    posed.append(world(ev.data.vertices, ev.matrix_world))
np.savez(
    out,
    bones=np.array([b.name for b in arm.data.bones]),
    groups=np.array([g.name for g in obj.vertex_groups]),
    n_actions=len(actions),
    frame_range=np.array([start, end]),
    frames=frames,
    rest=rest,
    posed=np.array(posed),
)
