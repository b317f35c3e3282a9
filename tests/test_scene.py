"""Scene loading: round trips through GLB / OBJ / point clouds, sidecars, frames, units, bad input."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import trimesh
from conftest import BLUE, GREEN, RED, YELLOW, build_toy_scene

from vlmplan import scenes
from vlmplan.errors import SceneError, UnknownObject, UnknownScene, VlmplanError
from vlmplan.scenes import SceneBuilder, load_scene, save_scene

# ---------------------------------------------------------------------------------------------
# helpers


def texture_colour_at(scene, point) -> np.ndarray:
    """Colour of the textured face containing ``point``, looked up independently of the renderer."""
    tri = scene.vertices[scene.faces]
    textured = np.flatnonzero(scene.face_texture >= 0)
    bary = trimesh.triangles.points_to_barycentric(tri[textured], np.repeat([point], len(textured), 0))
    inside = np.all(bary >= -1e-9, axis=1)
    on_plane = np.abs(np.einsum("ij,ij->i", trimesh.triangles.normals(tri[textured])[0],
                                point - tri[textured, 0])) < 1e-6
    k = np.flatnonzero(inside & on_plane)
    assert len(k), f"no textured face contains {point}"
    f = textured[k[0]]
    uv = bary[k[0]] @ scene.face_uv[f]
    img = scene.textures[scene.face_texture[f]]
    h, w = img.shape[:2]
    return img[min(int(uv[1] * h), h - 1), min(int(uv[0] * w), w - 1)]


def write_obj(path: Path, parts: dict[str, trimesh.Trimesh], keyword: str = "o") -> Path:
    lines, offset = [], 0
    for name, m in parts.items():
        lines.append(f"{keyword} {name}")
        lines += [f"v {x!r} {y!r} {z!r}" for x, y, z in np.asarray(m.vertices, float).tolist()]
        lines += [f"f {a + 1 + offset} {b + 1 + offset} {c + 1 + offset}" for a, b, c in m.faces]
        offset += len(m.vertices)
    path.write_text("\n".join(lines) + "\n")
    return path


def box_at(lo, hi) -> trimesh.Trimesh:
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    m = trimesh.creation.box(hi - lo)
    m.apply_translation((lo + hi) / 2)
    return m


def box_surface_points(lo, hi, step: float) -> np.ndarray:
    """Points on a regular grid over the six faces of the box [lo, hi]."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    axes = [np.linspace(lo[i], hi[i], int(round((hi[i] - lo[i]) / step)) + 1) for i in range(3)]
    g = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
    on = np.any(np.isclose(g, lo) | np.isclose(g, hi), axis=1)
    return g[on]


def sidecar(path: Path, data: dict) -> None:
    path.with_name(path.stem + ".scene.json").write_text(json.dumps(data))


# ---------------------------------------------------------------------------------------------
# (a) GLB with named nodes + sidecar


@pytest.fixture(scope="module")
def glb_round_trip(tmp_path_factory, toy_scene):
    path = save_scene(toy_scene, tmp_path_factory.mktemp("glb") / "toy.glb")
    return toy_scene, load_scene(path), path


def test_glb_round_trip_keeps_objects_and_annotations(glb_round_trip):
    a, b, path = glb_round_trip
    assert path.with_name("toy.scene.json").exists()
    assert b.object_names == a.object_names
    assert b.n_faces == a.n_faces
    assert np.allclose(b.bounds, a.bounds, atol=1e-6)
    assert b.requests == a.requests and b.medium == a.medium and b.description == a.description
    for oa in a.objects:
        ob = b.object(oa.name)
        assert ob.aliases == oa.aliases
        assert len(ob.face_ids) == len(oa.face_ids)
        assert np.allclose(ob.bounds, oa.bounds, atol=1e-6)
        if oa.front is None:
            assert ob.front is None
        else:
            assert np.allclose(ob.front, oa.front)
        # the object's faces are the same triangles (as sets of corner positions)
        key = lambda s, o: np.sort(np.round(s.vertices[s.faces[o.face_ids]], 5).reshape(len(o.face_ids), -1), 0)
        assert np.allclose(key(a, oa), key(b, ob), atol=1e-5)


def test_glb_round_trip_keeps_solidity_and_colours(glb_round_trip):
    a, b, _ = glb_round_trip
    for s in (a, b):
        solid = s.part_solid[s.face_part]
        assert solid[s.object("boat").face_ids].all() and solid[s.object("buoy").face_ids].all()
        assert not solid[s.object("sign").face_ids].any()
        assert not solid[s.face_object < 0].any()  # the ground plane
    assert np.all(b.face_rgb[b.object("boat").face_ids] == (200, 30, 30))
    assert np.all(b.face_rgb[b.object("buoy").face_ids] == (220, 200, 40))


def test_glb_round_trip_keeps_texture_and_uv(glb_round_trip):
    a, b, _ = glb_round_trip
    assert b.face_texture is not None and len(b.textures) == 1
    assert np.array_equal(b.textures[0], a.textures[0])
    assert np.all(b.face_texture[b.object("sign").face_ids] >= 0)
    assert np.all(b.face_texture[b.object("boat").face_ids] < 0)
    # the sign spans x in [-1, 1], z in [0.5, 2.5] at y = -2 with u along x and v up (v = 0 bottom)
    for (u, v), colour in {(0.25, 0.25): RED, (0.75, 0.25): BLUE, (0.25, 0.75): GREEN,
                           (0.75, 0.75): YELLOW}.items():
        p = np.array([-1.0 + 2.0 * u, -2.0, 0.5 + 2.0 * v])
        assert tuple(texture_colour_at(a, p)) == colour
        assert tuple(texture_colour_at(b, p)) == colour


def test_save_scene_refuses_other_suffixes(toy_scene, tmp_path):
    with pytest.raises(SceneError, match="glb"):
        save_scene(toy_scene, tmp_path / "toy.obj")


def test_glb_without_sidecar_is_y_up_and_every_node_is_an_object(tmp_path):
    sc = trimesh.Scene()
    sc.add_geometry(box_at((0, 0, 0), (1, 3, 1)), node_name="tower", geom_name="tower_geom")
    sc.add_geometry(box_at((2, 0, 0), (3, 1, 1)), node_name="shed", geom_name="shed_geom")
    path = tmp_path / "plain.glb"
    sc.export(path)
    s = load_scene(path)
    assert set(s.object_names) == {"tower", "shed"}
    assert np.allclose(s.object("tower").size, (1, 1, 3), atol=1e-6)  # glTF y-up became z-up


# ---------------------------------------------------------------------------------------------
# (b) OBJ with groups


@pytest.mark.parametrize("keyword", ["o", "g"])
def test_obj_groups_become_objects(tmp_path, keyword):
    boat, pier = box_at((0, 0, 0), (2, 1, 1)), box_at((5, -1, 0), (6, 3, 0.5))
    path = write_obj(tmp_path / "harbour.obj", {"boat": boat, "pier": pier}, keyword)
    s = load_scene(path)
    assert set(s.object_names) == {"boat", "pier"}
    assert s.n_faces == 24
    assert len(s.object("boat").face_ids) == 12 and len(s.object("pier").face_ids) == 12
    assert np.allclose(s.object("boat").bounds, [[0, 0, 0], [2, 1, 1]])
    assert np.allclose(s.object("pier").bounds, [[5, -1, 0], [6, 3, 0.5]])
    assert s.part_solid[s.face_part].all()  # two closed boxes


def test_obj_sidecar_annotates_groups(tmp_path):
    path = write_obj(tmp_path / "harbour.obj", {"boat": box_at((0, 0, 0), (2, 1, 1)),
                                                 "pier": box_at((5, -1, 0), (6, 3, 0.5))})
    sidecar(path, {"objects": {"boat": {"aliases": ["fishing boat"], "front": [0, 2, 0]}}})
    s = load_scene(path)
    assert s.object_names == ("boat",)  # only what the sidecar names
    assert s.object("fishing boat").name == "boat"
    assert np.allclose(s.object("boat").front, (0, 1, 0))  # normalised
    assert (s.face_object < 0).sum() == 12  # the pier is scenery


# ---------------------------------------------------------------------------------------------
# (c) point clouds


BOX_LO, BOX_HI = np.array([0.0, 0.0, 0.0]), np.array([4.0, 2.0, 1.0])


@pytest.mark.parametrize("suffix", [".xyz", ".npy"])
def test_point_cloud_voxelised_to_box(tmp_path, suffix):
    pts = box_surface_points(BOX_LO, BOX_HI, 0.05)
    path = tmp_path / f"cloud{suffix}"
    if suffix == ".npy":
        np.save(path, pts)
    else:
        np.savetxt(path, pts)
    sidecar(path, {"objects": {"left end": {"bounds": [[-0.5, -0.5, -0.5], [1.0, 2.5, 1.5]]}}})
    s = load_scene(path)
    pitch = 0.1  # twice the grid spacing (the loader's default)
    assert np.all(np.abs(s.bounds - [BOX_LO, BOX_HI]) <= pitch + 1e-9), s.bounds
    assert s.part_solid is not None and s.n_faces > 100
    # every point lies on or inside the voxel surface: near a triangle, or enclosed
    d = trimesh.proximity.closest_point(s.mesh, pts[::7])[1]
    assert d.max() <= np.sqrt(3) * pitch
    obj = s.object("left end")
    assert len(obj.face_ids) > 0
    centroids = s.vertices[s.faces[obj.face_ids]].mean(1)
    assert centroids[:, 0].max() <= 1.0 and (s.face_object < 0).any()  # only the left end is the object


def test_point_cloud_with_colours(tmp_path):
    pts = box_surface_points(BOX_LO, BOX_HI, 0.1)
    rgb = np.where(pts[:, :1] < 2.0, [[255, 0, 0]], [[0, 0, 255]])
    path = tmp_path / "coloured.xyz"
    np.savetxt(path, np.hstack([pts, rgb]))
    s = load_scene(path)
    c = s.vertices[s.faces].mean(1)
    left, right = s.face_rgb[c[:, 0] < 1.5], s.face_rgb[c[:, 0] > 2.5]
    assert np.all(left[:, 0] > 200) and np.all(left[:, 2] < 50)
    assert np.all(right[:, 2] > 200) and np.all(right[:, 0] < 50)


# ---------------------------------------------------------------------------------------------
# frames and units


def test_y_up_sidecar_rotates_to_z_up(tmp_path):
    path = write_obj(tmp_path / "tower.obj", {"tower": box_at((0, 0, 0), (1, 3, 2))})
    sidecar(path, {"up": "y", "objects": {"tower": {"front": [0, 0, 1]}}})
    s = load_scene(path)
    t = s.object("tower")
    assert np.allclose(t.size, (1, 2, 3))  # tall along y became tall along z
    assert np.allclose(t.bounds[:, 2], (0, 3))  # up stays up (not mirrored below z = 0)
    # the file's +z (glTF "forward") side is now -y; front turns with the geometry
    assert np.allclose(t.bounds[:, 1], (-2, 0))
    assert np.allclose(t.front, (0, -1, 0))
    assert s.mesh.volume > 0  # a rotation, not a reflection: outward normals stay outward


def test_sidecar_bounds_are_in_the_file_frame(tmp_path):
    # y-up file, two boxes; the sidecar box (file coordinates) selects the one at file z in [4, 5]
    parts = {"a": box_at((0, 0, 0), (1, 1, 1)), "b": box_at((0, 0, 4), (1, 1, 5))}
    path = write_obj(tmp_path / "two.obj", parts)
    sidecar(path, {"up": "y", "units": "cm",
                   "objects": {"far box": {"bounds": [[-0.5, -0.5, 3.5], [1.5, 1.5, 5.5]]}}})
    s = load_scene(path)
    o = s.object("far box")
    assert len(o.face_ids) == 12
    c = s.vertices[s.faces[o.face_ids]].mean(1)
    assert np.all((c[:, 1] > -0.055) & (c[:, 1] < -0.035))  # file z 4..5 cm -> world y -0.05..-0.04 m


def test_units_cm_scale_to_metres(tmp_path):
    path = write_obj(tmp_path / "crate.obj", {"crate": box_at((0, 0, 0), (100, 50, 200))})
    sidecar(path, {"units": "cm", "objects": {"crate": {}}})
    s = load_scene(path)
    assert np.allclose(s.object("crate").size, (1.0, 0.5, 2.0))
    assert np.allclose(s.bounds, [[0, 0, 0], [1.0, 0.5, 2.0]])


def test_point_cloud_units_and_up(tmp_path):
    pts = box_surface_points((0, 0, 0), (100, 300, 100), 5.0)  # cm, tall along y
    path = tmp_path / "tower.npy"
    np.save(path, pts)
    sidecar(path, {"up": "y", "units": "cm",
                   "objects": {"top": {"bounds": [[-10, 250, -10], [110, 310, 110]], "front": [0, 0, 1]}}})
    s = load_scene(path)
    size = s.bounds[1] - s.bounds[0]
    assert np.allclose(size, (1.0, 1.0, 3.0), atol=0.11)
    top = s.object("top")
    assert s.vertices[s.faces[top.face_ids]].mean(1)[:, 2].min() > 2.4  # the top of the tower
    assert np.allclose(top.front, (0, -1, 0))


# ---------------------------------------------------------------------------------------------
# bad input: every mistake is a VlmplanError with a useful message


def test_missing_file(tmp_path):
    with pytest.raises(SceneError, match="not found") as e:
        load_scene(tmp_path / "nowhere.glb")
    assert "nowhere.glb" in str(e.value)


def test_unknown_format_lists_formats(tmp_path):
    p = tmp_path / "scene.fbx"
    p.write_text("whatever")
    with pytest.raises(SceneError) as e:
        load_scene(p)
    msg = str(e.value)
    assert ".fbx" in msg and all(s in msg for s in (".glb", ".obj", ".ply", ".xyz", ".npy"))


def test_unknown_builtin_lists_builtins():
    with pytest.raises(UnknownScene) as e:
        load_scene("atlantis")
    assert "atlantis" in str(e.value)
    assert all(n in str(e.value) for n in scenes.scene_names())
    assert isinstance(e.value, VlmplanError)


PLY_EMPTY = ("ply\nformat ascii 1.0\nelement vertex 0\nproperty float x\nproperty float y\n"
             "property float z\nelement face 0\nproperty list uchar int vertex_indices\nend_header\n")


@pytest.mark.filterwarnings("ignore:loadtxt")
@pytest.mark.parametrize("name,text", [
    ("empty.obj", ""),
    ("only_vertices.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\n"),
    ("empty.ply", PLY_EMPTY),
    ("empty.stl", ""),
    ("empty.glb", ""),
    ("empty.xyz", ""),
], ids=lambda x: x if x.startswith("empty") or x.startswith("only") else "")
def test_empty_input(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text)
    with pytest.raises(SceneError, match="no triangles|empty|cannot read|must be"):
        load_scene(p)


@pytest.mark.parametrize("name,text", [
    ("nan.obj", "v nan 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 0\nf 2 4 3\nf 1 2 3\n"),
    ("inf.obj", "v 0 0 0\nv 1 0 0\nv 0 1 0\nv 1 1 inf\nf 1 2 3\nf 2 4 3\n"),
    ("nan.ply", "ply\nformat ascii 1.0\nelement vertex 3\nproperty float x\nproperty float y\n"
                "property float z\nelement face 1\nproperty list uchar int vertex_indices\nend_header\n"
                "nan 0 0\n1 0 0\n0 1 0\n3 0 1 2\n"),
    ("nan.xyz", "0 0 0\n1 0 0\nnan 1 0\n"),
], ids=lambda x: x if len(x) < 12 else "")
def test_non_finite_vertices(tmp_path, name, text):
    p = tmp_path / name
    p.write_text(text)
    with pytest.raises(SceneError, match="non-finite"):
        load_scene(p)


def test_non_finite_vertices_in_builder():
    m = trimesh.creation.box()
    v = m.vertices.copy()
    v[0, 2] = np.inf
    with pytest.raises(SceneError, match="non-finite"):
        SceneBuilder("bad").add(trimesh.Trimesh(v, m.faces, process=False)).build()


def test_sidecar_naming_missing_object_lists_the_real_ones(tmp_path):
    path = write_obj(tmp_path / "harbour.obj", {"boat": box_at((0, 0, 0), (1, 1, 1)),
                                                 "pier": box_at((3, 0, 0), (4, 1, 1))})
    sidecar(path, {"objects": {"lighthouse": {}}})
    with pytest.raises(UnknownObject) as e:
        load_scene(path)
    msg = str(e.value)
    assert "lighthouse" in msg and "boat" in msg and "pier" in msg
    assert isinstance(e.value, VlmplanError)


def test_bad_sidecar_json(tmp_path):
    path = write_obj(tmp_path / "a.obj", {"a": box_at((0, 0, 0), (1, 1, 1))})
    path.with_name("a.scene.json").write_text('{"up": "z", "objects": {')
    with pytest.raises(SceneError, match="not valid JSON"):
        load_scene(path)


def test_unknown_sidecar_key_names_valid_keys(tmp_path):
    path = write_obj(tmp_path / "a.obj", {"a": box_at((0, 0, 0), (1, 1, 1))})
    sidecar(path, {"up": "z", "unit": "cm"})
    with pytest.raises(SceneError) as e:
        load_scene(path)
    assert "unit" in str(e.value) and "units" in str(e.value) and "objects" in str(e.value)


@pytest.mark.parametrize("data,word", [({"up": "w"}, "up"), ({"units": "furlong"}, "units"),
                                       (["z"], "object"), ({"objects": ["a"]}, "objects")])
def test_bad_sidecar_values(tmp_path, data, word):
    path = write_obj(tmp_path / "a.obj", {"a": box_at((0, 0, 0), (1, 1, 1))})
    sidecar(path, data)
    with pytest.raises(SceneError, match=word):
        load_scene(path)


def test_explicit_sidecar_path(tmp_path):
    path = write_obj(tmp_path / "a.obj", {"a": box_at((0, 0, 0), (1, 1, 1))})
    other = tmp_path / "notes.json"
    other.write_text(json.dumps({"units": "mm", "objects": {"a": {"aliases": ["cube"]}}}))
    s = load_scene(path, sidecar=other)
    assert np.allclose(s.object("cube").size, 0.001)


# ---------------------------------------------------------------------------------------------
# degenerate and duplicate faces


def test_degenerate_and_duplicate_faces_dropped_with_warning():
    box = trimesh.creation.box()
    extra_v = np.vstack([box.vertices, [[5, 0, 0], [6, 0, 0], [7, 0, 0]]])  # collinear
    faces = np.vstack([box.faces, box.faces[3], box.faces[5][[1, 2, 0]], [[8, 9, 10]], [[0, 0, 1]]])
    b = SceneBuilder("dirty")
    b.add(trimesh.Trimesh(extra_v, faces, process=False), color=(10, 20, 30), object="crate")
    b.add(trimesh.creation.box(transform=trimesh.transformations.translation_matrix((3, 0, 0))),
          color=(200, 0, 0), object="other")
    with pytest.warns(UserWarning, match="dropped 4"):
        s = b.build()
    assert s.n_faces == 24
    assert len(s.object("crate").face_ids) == 12 and len(s.object("other").face_ids) == 12
    # per-face arrays stay aligned after dropping
    assert np.all(s.face_rgb[s.object("other").face_ids] == (200, 0, 0))
    assert np.all(s.face_rgb[s.object("crate").face_ids] == (10, 20, 30))
    assert len(np.unique(np.sort(s.faces, 1), axis=0)) == s.n_faces


def test_degenerate_faces_in_a_file(tmp_path):
    text = ("o tri\nv 0 0 0\nv 1 0 0\nv 0 1 0\nv 2 0 0\nv 1 1 0\n"
            "f 1 2 3\nf 2 3 1\nf 1 2 4\nf 2 5 3\n")  # a rotated duplicate, a collinear triangle
    p = tmp_path / "dirty.obj"
    p.write_text(text)
    with pytest.warns(UserWarning, match="dropped 2"):
        s = load_scene(p)
    assert s.n_faces == 2


def test_all_faces_degenerate_is_an_error():
    v = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0.0]])
    with pytest.warns(UserWarning), pytest.raises(SceneError, match="empty"):
        SceneBuilder("flat").add(trimesh.Trimesh(v, [[0, 1, 2]], process=False)).build()


# ---------------------------------------------------------------------------------------------
# finding objects by name


def test_object_by_alias_and_case(toy_scene):
    boat = toy_scene.object("boat")
    assert toy_scene.object("BOAT") is boat
    assert toy_scene.object("dinghy") is boat  # alias given as "Dinghy"
    assert toy_scene.object("  Dinghy ") is boat
    assert toy_scene.object("Billboard").name == "sign"
    assert np.array_equal(boat.face_ids, np.flatnonzero(toy_scene.face_object == boat.index))


def test_unknown_object_lists_objects(toy_scene):
    with pytest.raises(UnknownObject) as e:
        toy_scene.object("submarine")
    assert all(n in str(e.value) for n in ("submarine", "boat", "buoy", "sign"))


def test_find_object_phrases():
    b = SceneBuilder("phrases")
    b.add(box_at((0, 0, 0), (1, 1, 1)), object="boat")
    b.add(box_at((3, 0, 0), (3.2, 0.2, 4)), object="flag pole")
    b.add(box_at((3.2, 0, 3), (4.2, 0.05, 4)), object="flag")
    s = b.build()
    assert s.find_object("the red boat").name == "boat"
    assert s.find_object("Fly over the BOAT please").name == "boat"
    assert s.find_object("the flag").name == "flag"
    assert s.find_object("the top of the flag pole").name == "flag pole"  # longest name wins
    assert s.find_object("the boathouse") is None  # whole words only
    assert s.find_object("lighthouse") is None


def test_builder_rejects_annotation_of_missing_object():
    b = SceneBuilder("x").add(box_at((0, 0, 0), (1, 1, 1)), object="crate")
    b.annotate("barrel", aliases=("keg",))
    with pytest.raises(UnknownObject, match="crate"):
        b.build()


def test_builder_rejects_bad_front_and_texture_without_uv():
    b = SceneBuilder("x").add(box_at((0, 0, 0), (1, 1, 1)), object="crate").annotate("crate", front=(0, 0, 0))
    with pytest.raises(SceneError, match="front"):
        b.build()
    with pytest.raises(SceneError, match="uv"):
        SceneBuilder("y").add(box_at((0, 0, 0), (1, 1, 1)), texture=np.zeros((2, 2, 3), np.uint8))
    with pytest.raises(SceneError, match="no parts"):
        SceneBuilder("z").build()


def test_toy_scene_is_rebuilt_identically():
    a, b = build_toy_scene(), build_toy_scene()
    assert np.array_equal(a.vertices, b.vertices) and np.array_equal(a.faces, b.faces)


# ---------------------------------------------------------------------------------------------
# built-in scenes


@pytest.mark.parametrize("name", scenes.scene_names())
def test_builtin_scene_loads(name):
    entry = scenes.scene_entry(name)
    if entry.data_file and not (scenes.data_dir() / entry.data_file).exists():
        pytest.skip(f"data file {scenes.data_dir() / entry.data_file} does not exist yet")
    try:
        s = load_scene(name)
    except ModuleNotFoundError as e:
        if entry.builder and e.name == f"vlmplan.scenes.{entry.builder}":
            pytest.skip(f"builder module vlmplan.scenes.{entry.builder} does not exist yet")
        raise
    assert s.name == name
    assert s.n_faces > 0 and np.isfinite(s.vertices).all()
    assert len(s.objects) > 0
    lo, hi = s.bounds
    tol = 1e-6 * s.diagonal
    for o in s.objects:
        assert len(o.face_ids) > 0, o.name
        assert np.array_equal(o.face_ids, np.flatnonzero(s.face_object == o.index)), o.name
        assert np.isfinite(o.bounds).all() and np.all(o.bounds[1] >= o.bounds[0]), o.name
        assert np.all(o.bounds[0] >= lo - tol) and np.all(o.bounds[1] <= hi + tol), o.name
    assert len(set(s.object_names)) == len(s.objects)
    if s.face_texture is not None:
        assert s.face_texture.max() < len(s.textures)



def test_sidecar_flight_bounds_and_water_level_follow_up_axis_and_units(tmp_path):
    import json

    import trimesh as tm

    from vlmplan.scenes import load_scene

    box = tm.creation.box((100.0, 300.0, 50.0))  # in cm, y up: 3 m tall
    path = tmp_path / "tall.ply"
    box.export(path)
    (tmp_path / "tall.scene.json").write_text(json.dumps({
        "up": "y", "units": "cm", "water_level": 20.0,
        "flight_bounds": [[-200, -100, -300], [200, 400, 300]]}))
    s = load_scene(path)
    assert s.bounds[1, 2] - s.bounds[0, 2] == pytest.approx(3.0)
    assert s.water_level == pytest.approx(0.2)
    # y in [-100, 400] cm becomes z in [-1, 4] m; z in [-300, 300] cm becomes y in [-3, 3] m
    np.testing.assert_allclose(s.flight_bounds, [[-2, -3, -1], [2, 3, 4]])
