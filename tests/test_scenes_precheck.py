"""Scene files looked at before loading (vlmplan.scenes.precheck), and the odd inputs that are
accepted on purpose (docs/errors.md): inverted normals, non-manifold edges, open meshes."""

from __future__ import annotations

import struct

import numpy as np
import pytest
import trimesh

from vlmplan.errors import SceneError
from vlmplan.geometry import collider
from vlmplan.scenes import load_scene
from vlmplan.scenes.precheck import max_triangles, precheck_file


def _box(tmp_path, name="box.obj", mesh=None):
    mesh = mesh if mesh is not None else trimesh.creation.box((2, 2, 2))
    path = tmp_path / name
    mesh.export(path)
    return path


def test_inverted_normals_plan_as_the_same_solid(tmp_path):
    inv = trimesh.creation.box((2, 2, 2))
    inv.invert()
    scene = load_scene(_box(tmp_path, mesh=inv))
    assert scene.part_solid.all()
    col = collider(scene)
    assert col.inside(np.array([[0.0, 0, 0], [0.5, 0.5, 0.5]])).all()
    assert not col.inside(np.array([[1.5, 0, 0]])).any()


def test_an_open_mesh_is_a_thin_surface(tmp_path):
    box = trimesh.creation.box((2, 2, 2))
    box.update_faces(np.arange(len(box.faces)) != 0)  # one triangle missing: open
    scene = load_scene(_box(tmp_path, mesh=box))
    assert not scene.part_solid.any()
    assert not collider(scene).inside(np.array([[0.0, 0, 0]])).any()  # no inside to be in


def test_a_non_manifold_edge_loads(tmp_path):
    box = trimesh.creation.box((2, 2, 2))
    fin = trimesh.Trimesh([[1, 1, 1], [1, -1, 1], [3, 0, 1]], [[0, 1, 2]])  # a third face on one box edge
    both = trimesh.util.concatenate([box, fin])
    scene = load_scene(_box(tmp_path, mesh=both))
    assert scene.n_faces == 13


def test_the_triangle_limit_is_read_from_the_header(tmp_path, monkeypatch):
    p = tmp_path / "big.stl"
    with p.open("wb") as f:
        f.write(b"\0" * 80 + struct.pack("<I", 2000))
        f.truncate(84 + 50 * 2000)
    monkeypatch.setenv("VLMPLAN_MAX_TRIANGLES", "1000")
    assert max_triangles() == 1000
    with pytest.raises(SceneError, match="holds 2,000 triangles; vlmplan loads at most 1,000"):
        precheck_file(p)
    monkeypatch.setenv("VLMPLAN_MAX_TRIANGLES", "lots")
    with pytest.raises(SceneError, match="VLMPLAN_MAX_TRIANGLES must be a whole number"):
        max_triangles()


@pytest.mark.parametrize("name", ["box.glb", "box.obj", "box.ply", "box.stl", "box.off"])
def test_good_files_pass_the_precheck_and_load(tmp_path, name):
    path = _box(tmp_path, name)
    precheck_file(path)
    assert load_scene(path).n_faces == 12
