"""export-mesh to OBJ (+ MTL, skin picture) and glTF binary, read back by independent readers.

trimesh reads both files (watertight, vertex count, volume); the GLB's structure
is checked here by the glTF rules that matter (chunks, buffer views, accessor
bounds, min/max), from the raw bytes; the handedness tests press a finger from
the camera's side and print a text facing it (tests/fixtures/good/press_front.yaml).
"""

from __future__ import annotations

import json
import struct

import numpy as np
import pytest
import trimesh

from povballoon.cli import main
from povballoon.scene.build import FrameBuilder
from povballoon.output.interchange import gltf_from_pov
from povballoon.storyboard import load
from povballoon.look.textures import decal_image
from povballoon.look.appearance import decal_aspect

from conftest import FIXTURES

TINY = FIXTURES / "good" / "tiny.yaml"
PRESS = FIXTURES / "good" / "press_front.yaml"
TEXTURED = FIXTURES / "good" / "mission_example.yaml"


def export(tmp_path, spec, name, *args):
    out = tmp_path / name
    assert main(["export-mesh", str(spec), *args, "-o", str(out)]) == 0
    return out


def pov_mesh(spec, balloon, frame):
    return FrameBuilder(load(spec)).mesh(load(spec).balloon(balloon), frame)


def obj_rows(path, head):
    """The numbers of the OBJ's ``head`` lines (v, vn, vt), in file order."""
    return np.array([[float(x) for x in line.split()[1:]] for line in path.read_text().splitlines()
                     if line.startswith(head + " ")])


def signed_volume(vertices, faces):
    a, b, c = (vertices[faces[:, k]] for k in range(3))
    return np.einsum("ij,ij->i", a, np.cross(b, c)).sum() / 6.0


def merged(mesh: trimesh.Trimesh) -> trimesh.Trimesh:
    """One vertex per position: the uv seam and pole corners split vertices in both files."""
    mesh = mesh.copy()
    mesh.merge_vertices(merge_tex=True, merge_norm=True)
    return mesh


def only_geometry(scene_or_mesh) -> trimesh.Trimesh:
    if isinstance(scene_or_mesh, trimesh.Scene):
        (mesh,) = scene_or_mesh.geometry.values()
        return mesh
    return scene_or_mesh


# --- the GLB as bytes: the structural rules of glTF 2.0 ----------------------------------------

COMPONENTS = {5120: ("b", 1), 5121: ("B", 1), 5122: ("h", 2), 5123: ("H", 2), 5125: ("I", 4), 5126: ("f", 4)}
WIDTH = {"SCALAR": 1, "VEC2": 2, "VEC3": 3, "VEC4": 4}


def read_glb(path):
    """(json, bin bytes) of a GLB, checking its container: magic, version 2, lengths, chunk
    types, 4-byte aligned chunks."""
    data = path.read_bytes()
    magic, version, length = struct.unpack_from("<4sII", data, 0)
    assert (magic, version, length) == (b"glTF", 2, len(data))
    json_len, json_type = struct.unpack_from("<II", data, 12)
    assert json_type == 0x4E4F534A and json_len % 4 == 0
    doc = json.loads(data[20:20 + json_len])
    at = 20 + json_len
    bin_len, bin_type = struct.unpack_from("<II", data, at)
    assert bin_type == 0x004E4942 and bin_len % 4 == 0 and at + 8 + bin_len == len(data)
    return doc, data[at + 8:at + 8 + bin_len]


def accessor_array(doc, blob, index):
    """The accessor's values (count, k), checking it lies inside its buffer view, is
    aligned, and that its min/max are the data's."""
    acc = doc["accessors"][index]
    view = doc["bufferViews"][acc["bufferView"]]
    fmt, size = COMPONENTS[acc["componentType"]]
    k = WIDTH[acc["type"]]
    start = view.get("byteOffset", 0) + acc.get("byteOffset", 0)
    stride = view.get("byteStride", size * k)
    assert start % size == 0 and stride == size * k                 # tightly packed here
    assert acc.get("byteOffset", 0) + stride * (acc["count"] - 1) + size * k <= view["byteLength"]
    assert view.get("byteOffset", 0) + view["byteLength"] <= len(blob) == doc["buffers"][0]["byteLength"]
    values = np.frombuffer(blob, dtype="<" + fmt, count=acc["count"] * k, offset=start).reshape(-1, k)
    assert "min" in acc and "max" in acc, f"accessor {index} has no min/max"
    np.testing.assert_array_equal(values.min(axis=0), np.asarray(acc["min"], dtype=values.dtype))
    np.testing.assert_array_equal(values.max(axis=0), np.asarray(acc["max"], dtype=values.dtype))
    return values


def check_structure(path):
    """The glTF rules that matter for our files; returns (doc, blob)."""
    doc, blob = read_glb(path)
    assert doc["asset"]["version"] == "2.0"
    for view in doc["bufferViews"]:
        assert view["buffer"] == 0 and view.get("byteOffset", 0) % 4 == 0
    for i in range(len(doc["accessors"])):
        accessor_array(doc, blob, i)
    (mesh,) = doc["meshes"]
    (prim,) = mesh["primitives"]
    n = doc["accessors"][prim["attributes"]["POSITION"]]["count"]
    for name in ("NORMAL", "TEXCOORD_0"):
        assert doc["accessors"][prim["attributes"][name]]["count"] == n
    indices = accessor_array(doc, blob, prim["indices"])
    assert doc["bufferViews"][doc["accessors"][prim["indices"]]["bufferView"]]["target"] == 34963
    assert indices.max() < n and len(indices) % 3 == 0
    for target in prim.get("targets", []):
        assert set(target) == {"POSITION", "NORMAL"}
        assert all(doc["accessors"][a]["count"] == n for a in target.values())
    if "targets" in prim:
        assert len(mesh["weights"]) == len(prim["targets"])
    for anim in doc.get("animations", []):
        for sampler in anim["samplers"]:
            times = accessor_array(doc, blob, sampler["input"]).ravel()
            assert times[0] >= 0 and np.all(np.diff(times) > 0)
            out = accessor_array(doc, blob, sampler["output"])
            assert out.size == len(times) * len(prim["targets"])
    for image in doc.get("images", []):
        view = doc["bufferViews"][image["bufferView"]]
        start = view.get("byteOffset", 0)
        assert image["mimeType"] == "image/png" and blob[start:start + 8] == b"\x89PNG\r\n\x1a\n"
    return doc, blob


# --- OBJ -------------------------------------------------------------------------------


def test_obj_and_glb_read_by_trimesh_as_the_same_closed_skin(tmp_path):
    obj = export(tmp_path, TINY, "ball.obj", "--frame", "3", "--balloon", "ball")
    glb = export(tmp_path, TINY, "ball.glb", "--frame", "3", "--balloon", "ball")
    pov = pov_mesh(TINY, "ball", 3)
    expected = signed_volume(pov.vertices, pov.faces)
    assert expected > 0
    for path in (obj, glb):
        mesh = merged(only_geometry(trimesh.load(path)))
        assert len(mesh.vertices) == len(pov.vertices), path.name
        assert mesh.is_watertight and mesh.is_winding_consistent, path.name
        assert mesh.volume > 0, path.name
        assert mesh.volume == pytest.approx(expected, rel=1e-5), path.name
        # outward in the right-handed frame: trimesh's volume is signed by the winding
        assert signed_volume(mesh.vertices, mesh.faces) == pytest.approx(expected, rel=1e-5)


def test_obj_is_the_mirror_of_the_pov_mesh(tmp_path):
    obj = export(tmp_path, TINY, "ball.obj", "--frame", "2", "--balloon", "ball")
    mesh = trimesh.load(obj, process=False)
    pov = pov_mesh(TINY, "ball", 2)
    # the OBJ's positions are (x, y, -z) of POV-Ray's, vertex for vertex (6 decimals)
    v, vn = obj_rows(obj, "v"), obj_rows(obj, "vn")
    np.testing.assert_allclose(v, pov.vertices * [1, 1, -1], atol=1e-6)
    np.testing.assert_allclose(vn, pov.normals * [1, 1, -1], atol=1e-6)
    # normals point out of the right-handed skin: along the faces' numeric normals
    face_n = np.asarray(mesh.face_normals)
    vertex_n = np.asarray(mesh.vertex_normals)[mesh.faces].mean(axis=1)
    assert (np.einsum("ij,ij->i", face_n, vertex_n) > 0).all()


def test_mtl_material_and_relative_skin_picture(tmp_path):
    obj = export(tmp_path, TEXTURED, "red.obj", "--frame", "1", "--balloon", "red")
    assert obj.read_text().splitlines()[1] == "mtllib red.mtl"
    mtl = dict(line.split(" ", 1) for line in (tmp_path / "red.mtl").read_text().splitlines()
               if line and not line.startswith("#"))
    sb = load(TEXTURED)
    m = sb.balloon("red").material
    assert mtl["newmtl"] == "red" and mtl["map_Kd"] == "red_skin.png"
    assert mtl["Kd"] == "1 1 1"                                 # MTL multiplies map_Kd by Kd
    assert float(mtl["d"]) == pytest.approx(1 - (m.filter + m.transmit))
    assert float(mtl["Tr"]) == pytest.approx(m.filter + m.transmit)
    assert float(mtl["Ns"]) == m.phong_size and float(mtl["Ni"]) == m.ior
    # trimesh finds the picture by its relative name; it is the material's colour off the decal
    mesh = trimesh.load(obj, process=False)
    picture = np.asarray(mesh.visual.material.image.convert("RGB"))
    assert picture.shape == (1024, 2048, 3)
    corner = picture[5, 5] / 255.0
    np.testing.assert_allclose(corner, m.color, atol=1 / 255)


def test_plain_balloon_mtl_has_its_colour_and_no_picture(tmp_path):
    export(tmp_path, TINY, "ball.obj", "--frame", "1", "--balloon", "ball")
    mtl = (tmp_path / "ball.mtl").read_text()
    assert "Kd 0.9 0.1 0.1\n" in mtl and "map_Kd" not in mtl
    assert not (tmp_path / "ball_skin.png").exists()


# --- handedness --------------------------------------------------------------------------


def test_finger_from_the_camera_side_dents_plus_z(tmp_path):
    """The finger comes from -z in POV-Ray (the camera's side); in the export the dent is at +z."""
    before = export(tmp_path, PRESS, "before.obj", "--frame", "1", "--balloon", "ball")
    after = export(tmp_path, PRESS, "after.obj", "--frame", "4", "--balloon", "ball")
    glb = export(tmp_path, PRESS, "after.glb", "--frame", "4", "--balloon", "ball")
    v0, v1 = obj_rows(before, "v"), obj_rows(after, "v")
    moved = np.linalg.norm(v1 - v0, axis=1)
    dent = moved > 0.5 * moved.max()
    assert moved.max() > 0.2 and dent.sum() >= 3
    assert (v1[dent, 2] > 0.3).all()                      # at +z, toward the mirrored camera
    pov = pov_mesh(PRESS, "ball", 4).vertices
    assert (pov[dent, 2] < -0.3).all()                    # where POV-Ray has it: -z
    # the GLB holds the same dented skin
    g = merged(only_geometry(trimesh.load(glb)))
    front = g.vertices[g.vertices[:, 2] > 0]
    back = g.vertices[g.vertices[:, 2] < 0]
    assert front[:, 2].max() < -back[:, 2].min() - 0.05   # flattened in front, round behind


def _project(mesh, picture, uv, camera, look_at):
    """Ink of the front-facing skin seen by a right-handed pinhole camera (y up):
    screen points (k, 2) (x right, y up) and their picture colour (k, 3), sampled at
    60 points per front-facing triangle."""
    faces = np.asarray(mesh.faces)
    vertices = np.asarray(mesh.vertices)
    a, b, c = (vertices[faces[:, k]] for k in range(3))
    normal = np.cross(b - a, c - a)                        # outward, if the winding is right
    centre = (a + b + c) / 3.0
    front = np.einsum("ij,ij->i", normal, camera - centre) > 0
    rng = np.random.default_rng(3)
    w = rng.dirichlet([1, 1, 1], size=60)                 # (60, 3) barycentric
    f = faces[front]
    points = np.einsum("sk,mkd->msd", w, vertices[f]).reshape(-1, 3)
    tex = np.einsum("sk,mkd->msd", w, uv[f]).reshape(-1, 2)
    forward = (look_at - camera) / np.linalg.norm(look_at - camera)
    right = np.cross(forward, [0.0, 1.0, 0.0])
    right /= np.linalg.norm(right)
    up = np.cross(right, forward)
    d = points - camera
    depth = d @ forward
    screen = np.stack([d @ right / depth, d @ up / depth], axis=1)
    H, W = picture.shape[:2]
    px = np.clip((tex[:, 0] * W).astype(int), 0, W - 1)
    py = np.clip(((1.0 - tex[:, 1]) * H).astype(int), 0, H - 1)
    return screen, picture[py, px] / 255.0


def _ink_grid(screen, colour, box, shape):
    """Fraction of ink-coloured (yellow: red and green high, blue low) samples per cell."""
    (x0, x1), (y0, y1) = box
    ink = (colour[:, 0] > 0.6) & (colour[:, 1] > 0.6) & (colour[:, 2] < 0.5)
    gx = ((screen[:, 0] - x0) / (x1 - x0) * shape[1]).astype(int)
    gy = ((y1 - screen[:, 1]) / (y1 - y0) * shape[0]).astype(int)
    keep = (gx >= 0) & (gx < shape[1]) & (gy >= 0) & (gy < shape[0])
    hits = np.zeros(shape)
    total = np.zeros(shape)
    np.add.at(total, (gy[keep], gx[keep]), 1)
    np.add.at(hits, (gy[keep], gx[keep]), ink[keep])
    return hits / np.maximum(total, 1)


@pytest.mark.parametrize("suffix", [".obj", ".glb"])
def test_decal_reads_left_to_right_from_the_mirrored_camera(tmp_path, suffix):
    out = export(tmp_path, PRESS, "ball" + suffix, "--frame", "1", "--balloon", "ball")
    mesh = only_geometry(trimesh.load(out, process=False))
    material = mesh.visual.material
    image = getattr(material, "image", None) or material.baseColorTexture
    picture = np.asarray(image.convert("RGB"))
    sb = load(PRESS)
    camera = gltf_from_pov(np.array([sb.camera.location]))[0]     # (0, 1.1, +7)
    look_at = gltf_from_pov(np.array([sb.camera.look_at]))[0]
    screen, colour = _project(mesh, picture, np.asarray(mesh.visual.uv), camera, look_at)
    ink = (colour[:, 0] > 0.6) & (colour[:, 1] > 0.6) & (colour[:, 2] < 0.5)
    assert ink.sum() > 200, "the decal is not on the side facing the mirrored camera"
    lo, hi = screen[ink].min(axis=0), screen[ink].max(axis=0)
    shape = (16, 48)
    seen = _ink_grid(screen, colour, ((lo[0], hi[0]), (lo[1], hi[1])), shape)
    # the decal's own letters, cropped to their ink and brought to the same grid
    balloon = sb.balloon("ball")
    rest = FrameBuilder(sb).rest_surface(balloon)
    letters = np.asarray(decal_image(balloon.decal, decal_aspect(rest, balloon.decal.u, balloon.decal.v)))[..., 3]
    ys, xs = np.nonzero(letters > 128)
    crop = letters[ys.min():ys.max() + 1, xs.min():xs.max() + 1] / 255.0
    from PIL import Image
    truth = np.asarray(Image.fromarray((crop * 255).astype(np.uint8)).resize(shape[::-1], Image.BILINEAR)) / 255.0

    def corr(a, b):
        a, b = a - a.mean(), b - b.mean()
        return float((a * b).sum() / np.sqrt((a * a).sum() * (b * b).sum()))

    straight, mirrored = corr(seen, truth), corr(seen, truth[:, ::-1])
    assert straight > 0.6 and straight > mirrored + 0.2, (straight, mirrored)


# --- glTF --------------------------------------------------------------------------------


def test_glb_structure_and_material(tmp_path):
    glb = export(tmp_path, TEXTURED, "red.glb", "--frame", "1", "--balloon", "red")
    doc, _ = check_structure(glb)
    (material,) = doc["materials"]
    m = load(TEXTURED).balloon("red").material
    pbr = material["pbrMetallicRoughness"]
    assert pbr["metallicFactor"] == 0 and pbr["baseColorTexture"]["index"] == 0
    # roughness from phong_size n: sqrt(sqrt(2 / (n + 2)))
    assert pbr["roughnessFactor"] == pytest.approx((2 / (m.phong_size + 2)) ** 0.25, abs=1e-6)
    assert material["extensions"]["KHR_materials_transmission"]["transmissionFactor"] == pytest.approx(m.filter)
    assert doc["extensionsUsed"] == ["KHR_materials_transmission"] and material["doubleSided"] is True
    assert "animations" not in doc or not doc["animations"]


def test_glb_camera_is_the_mirrored_storyboard_camera(tmp_path):
    glb = export(tmp_path, PRESS, "ball.glb", "--frame", "1", "--balloon", "ball")
    doc, _ = read_glb(glb)
    (node,) = [n for n in doc["nodes"] if "camera" in n]
    assert node["translation"] == [0, 1.1, 7]
    from scipy.spatial.transform import Rotation
    looks = Rotation.from_quat(node["rotation"]).apply([0, 0, -1])     # a glTF camera looks down -z
    np.testing.assert_allclose(looks, [0, 0, -1], atol=1e-9)          # toward (0, 1.1, 0)
    persp = doc["cameras"][0]["perspective"]
    assert persp["aspectRatio"] == 1 and persp["yfov"] == pytest.approx(np.radians(30))


def test_all_frames_are_morph_targets_played_at_the_storyboard_fps(tmp_path, capsys):
    glb = export(tmp_path, PRESS, "ball.glb", "--all-frames", "--balloon", "ball")
    assert "4 frames, 0.5 s at 8 fps" in capsys.readouterr().out
    doc, blob = check_structure(glb)
    prim = doc["meshes"][0]["primitives"][0]
    base = accessor_array(doc, blob, prim["attributes"]["POSITION"])
    assert len(prim["targets"]) == 3
    (anim,) = doc["animations"]
    (sampler,) = anim["samplers"]
    assert sampler["interpolation"] == "STEP"
    assert anim["channels"][0]["target"] == {"node": 0, "path": "weights"}
    times = accessor_array(doc, blob, sampler["input"]).ravel()
    np.testing.assert_allclose(times, np.arange(5) / 8.0)              # lasts frames / fps = 0.5 s
    weights = accessor_array(doc, blob, sampler["output"]).reshape(len(times), 3)
    # the uv split of the file: which storyboard vertex each glTF vertex is
    pov1 = pov_mesh(PRESS, "ball", 1).vertices
    source = np.array([np.argmin(np.linalg.norm(pov1 * [1, 1, -1] - p, axis=1)) for p in base[::97]])
    for key, frame in enumerate([1, 2, 3, 4, 4]):
        shown = base + sum(w * accessor_array(doc, blob, t["POSITION"])
                           for w, t in zip(weights[key], prim["targets"]))
        expected = pov_mesh(PRESS, "ball", frame).vertices * [1, 1, -1]
        np.testing.assert_allclose(shown[::97], expected[source], atol=2e-6)


def test_all_frames_of_a_bursting_balloon_end_before_the_burst(tmp_path, capsys):
    spec = tmp_path / "b.yaml"
    spec.write_text(TINY.read_text().replace("frames: 3, fps: 12", "frames: 6, fps: 12").replace(
        "  - {balloon: ball, action: puff, frames: [1, 3], pressure: [0, 0.6], law: linear}",
        "  - {balloon: ball, action: burst, frame: 4}"), encoding="utf-8")
    glb = export(tmp_path, spec, "b.glb", "--all-frames", "--balloon", "ball")
    out = capsys.readouterr().out
    assert out == (f"wrote {glb} (3 frames, 0.25 s at 12 fps; balloon 'ball' bursts at frame 4 "
                   "(its burst track), so the animation ends at frame 3 (its shreds are not exported))\n")
    doc, blob = check_structure(glb)
    assert len(doc["meshes"][0]["primitives"][0]["targets"]) == 2
    times = accessor_array(doc, blob, doc["animations"][0]["samplers"][0]["input"]).ravel()
    assert times[-1] == pytest.approx(3 / 12)

    spec.write_text(spec.read_text().replace("frame: 4}", "frame: 1}"), encoding="utf-8")
    code = main(["export-mesh", str(spec), "--all-frames", "--balloon", "ball", "-o", str(tmp_path / "c.glb")])
    err = capsys.readouterr().err
    assert code == 2 and "bursts at frame 1 (its burst track): it has no intact frame to export" in err
    assert not (tmp_path / "c.glb").exists()


def test_export_is_deterministic(tmp_path):
    a = export(tmp_path, TEXTURED, "a.glb", "--all-frames", "--balloon", "red")
    b = export(tmp_path, TEXTURED, "b.glb", "--all-frames", "--balloon", "red")
    assert a.read_bytes() == b.read_bytes()
    c = export(tmp_path, TEXTURED, "c.obj", "--frame", "2", "--balloon", "red")
    d = export(tmp_path, TEXTURED, "d.obj", "--frame", "2", "--balloon", "red")
    assert c.read_text().replace("c.mtl", "") == d.read_text().replace("d.mtl", "")
    assert (tmp_path / "c_skin.png").read_bytes() == (tmp_path / "d_skin.png").read_bytes()


@pytest.mark.parametrize("args, message", [
    (["--frame", "1", "-o", "m.stl"], "-o: 'm.stl' is neither .obj nor .glb (expected FILE.obj or FILE.glb)"),
    (["--all-frames", "-o", "m.obj"], "--all-frames: an OBJ holds one frame (expected -o FILE.glb for the animation)"),
    (["--all-frames", "--frame", "2", "-o", "m.glb"],
     "--frame and --all-frames: give one of them (a frame, or the whole animation)"),
    (["-o", "m.glb"], "--frame: missing (expected --frame N, or --all-frames with -o FILE.glb)"),
])
def test_export_mesh_usage_errors(tmp_path, capsys, monkeypatch, args, message):
    monkeypatch.chdir(tmp_path)
    assert main(["export-mesh", str(TINY), "--balloon", "ball", *args]) == 2
    assert capsys.readouterr().err == f"povballoon: {message}\n"
    assert list(tmp_path.iterdir()) == []
