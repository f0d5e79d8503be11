"""Blender batch check of an exported OBJ (Debian's Blender 3.4):

    blender -b --factory-startup --python tests/blender/import_obj.py -- FILE.obj [OUT.png]

Imports FILE.obj with Blender's own OBJ importer (its defaults: OBJ -Z forward,
Y up, so OBJ (x, y, z) becomes Blender (x, -z, y)), prints one line
``POVBALLOON {json}`` with what Blender made of it, and with OUT.png renders it
with Cycles (CPU) from Blender's front (-Y), which is the mirrored storyboard
camera of tests/fixtures/good/press_front.yaml.
"""

import json
import sys

import bmesh
import bpy
from mathutils import Vector

argv = sys.argv[sys.argv.index("--") + 1:]
obj_path = argv[0]
out_png = argv[1] if len(argv) > 1 else None

bpy.ops.wm.read_factory_settings(use_empty=True)
bpy.ops.wm.obj_import(filepath=obj_path)
obj = [o for o in bpy.context.scene.objects if o.type == "MESH"][0]
mesh = obj.data
bm = bmesh.new()
bm.from_mesh(mesh)
bmesh.ops.remove_doubles(bm, verts=bm.verts, dist=1e-7)
manifold = all(e.is_manifold for e in bm.edges)
volume = bm.calc_volume(signed=True)
coords = [obj.matrix_world @ v.co for v in mesh.vertices]
material = obj.active_material
images = []
if material is not None and material.use_nodes:
    images = [n.image.name for n in material.node_tree.nodes if n.type == "TEX_IMAGE" and n.image]
bsdf = None
if material is not None and material.use_nodes:
    for n in material.node_tree.nodes:
        if n.type == "BSDF_PRINCIPLED":
            bsdf = {"alpha": n.inputs["Alpha"].default_value,
                    "roughness": n.inputs["Roughness"].default_value,
                    "base_color_linked": n.inputs["Base Color"].is_linked}
info = {
    "vertices": len(mesh.vertices), "faces": len(mesh.polygons),
    "manifold": manifold, "signed_volume": volume,
    "min": list(min(c[k] for c in coords) for k in range(3)),
    "max": list(max(c[k] for c in coords) for k in range(3)),
    "material": material.name if material else None, "images": images, "bsdf": bsdf,
}
print("POVBALLOON " + json.dumps(info))

if out_png:
    scene = bpy.context.scene
    scene.render.engine = "CYCLES"
    scene.cycles.device = "CPU"
    scene.cycles.samples = 16
    scene.cycles.use_denoising = False
    scene.render.resolution_x = scene.render.resolution_y = 160
    scene.render.filepath = out_png
    cam_data = bpy.data.cameras.new("cam")
    cam_data.angle = 0.5236                                   # 30 degrees, as the storyboard
    cam = bpy.data.objects.new("cam", cam_data)
    scene.collection.objects.link(cam)
    cam.location = (0.0, -7.0, 1.1)                           # OBJ (0, 1.1, 7): the mirrored camera
    cam.rotation_euler = (Vector((0.0, 1.0, 0.0))).to_track_quat("-Z", "Y").to_euler()
    scene.camera = cam
    sun = bpy.data.objects.new("sun", bpy.data.lights.new("sun", "SUN"))
    sun.data.energy = 4.0
    sun.rotation_euler = (0.9, -0.3, -0.4)
    scene.collection.objects.link(sun)
    world = bpy.data.worlds.new("w")
    world.color = (0.8, 0.78, 0.72)
    scene.world = world
    bpy.ops.render.render(write_still=True)
