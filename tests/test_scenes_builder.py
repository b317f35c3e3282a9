"""SceneBuilder and make_scene: validation, degenerate and duplicate faces, annotations, determinism."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from conftest import build_toy_scene
from scene_files import box_at

from vlmplan.errors import SceneError, UnknownObject
from vlmplan.scenes import SceneBuilder


def test_non_finite_vertices_in_builder():
    m = trimesh.creation.box()
    v = m.vertices.copy()
    v[0, 2] = np.inf
    with pytest.raises(SceneError, match="non-finite"):
        SceneBuilder("bad").add(trimesh.Trimesh(v, m.faces, process=False)).build()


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


def test_all_faces_degenerate_is_an_error():
    v = np.array([[0, 0, 0], [1, 0, 0], [2, 0, 0.0]])
    with pytest.warns(UserWarning), pytest.raises(SceneError, match="empty"):
        SceneBuilder("flat").add(trimesh.Trimesh(v, [[0, 1, 2]], process=False)).build()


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
