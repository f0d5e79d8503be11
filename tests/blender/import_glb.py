"""Blender batch check of an exported GLB (Debian's Blender 3.4, with python3-numpy):

    blender -b --factory-startup --python tests/blender/import_glb.py -- FILE.glb

Debian's Blender 3.4 glTF importer uses ``np.bool``, which Debian's numpy 1.24 no
longer has; this script gives it back (``np.bool = np.bool_``) before importing.
Prints one line ``POVBALLOON {json}``: vertices, shape keys, the weight action's
interpolation and frame range, the scene's fps, cameras, material, and the
skin merged by position (manifold, signed volume).
"""

import json
import sys

import bmesh
import bpy
import numpy as np

if not hasattr(np, "bool"):
    np.bool = np.bool_

path = sys.argv[sys.argv.index("--") + 1]
bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.import_scene.gltf(filepath=path)
obj = [o for o in bpy.context.scene.objects if o.type == "MESH"][0]
keys = obj.data.shape_keys
action = keys.animation_data.action if keys and keys.animation_data else None
bm = bmesh.new()
bm.from_mesh(obj.data)
bmesh.ops.remove_doubles(bm, verts=bm.verts, dist=1e-6)
info = {
    "vertices": len(obj.data.vertices),
    "shape_keys": len(keys.key_blocks) if keys else 0,
    "interpolation": sorted({k.interpolation for fc in action.fcurves for k in fc.keyframe_points}) if action else [],
    "frame_range": list(action.frame_range) if action else None,
    "fps": bpy.context.scene.render.fps,
    "cameras": [o.name for o in bpy.context.scene.objects if o.type == "CAMERA"],
    "material": obj.active_material.name if obj.active_material else None,
    "merged_vertices": len(bm.verts),
    "manifold": all(e.is_manifold for e in bm.edges),
    "signed_volume": bm.calc_volume(signed=True),
}
print("POVBALLOON " + json.dumps(info))
