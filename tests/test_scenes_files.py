"""Reading mesh files: GLB nodes and OBJ groups become objects; missing, unknown, empty, non-finite
and degenerate input."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from scene_files import box_at, write_obj

from vlmplan.errors import SceneError
from vlmplan.scenes import load_scene


def test_glb_without_sidecar_is_y_up_and_every_node_is_an_object(tmp_path):
    sc = trimesh.Scene()
    sc.add_geometry(box_at((0, 0, 0), (1, 3, 1)), node_name="tower", geom_name="tower_geom")
    sc.add_geometry(box_at((2, 0, 0), (3, 1, 1)), node_name="shed", geom_name="shed_geom")
    path = tmp_path / "plain.glb"
    sc.export(path)
    s = load_scene(path)
    assert set(s.object_names) == {"tower", "shed"}
    assert np.allclose(s.object("tower").size, (1, 1, 3), atol=1e-6)  # glTF y-up became z-up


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


def test_degenerate_faces_in_a_file(tmp_path):
    text = ("o tri\nv 0 0 0\nv 1 0 0\nv 0 1 0\nv 2 0 0\nv 1 1 0\n"
            "f 1 2 3\nf 2 3 1\nf 1 2 4\nf 2 5 3\n")  # a rotated duplicate, a collinear triangle
    p = tmp_path / "dirty.obj"
    p.write_text(text)
    with pytest.warns(UserWarning, match="dropped 2"):
        s = load_scene(p)
    assert s.n_faces == 2
