"""The registry: every registered built-in scene loads, with valid objects, and matches its
committed reference within stated tolerances (tests/scene_reference.py), on any CPU."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from scene_reference import compare, load_reference, perturbed, reference_path

from vlmplan import scenes
from vlmplan.scenes import load_scene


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


# ---------------------------------------------------------------------------------------------
# references: every built-in scene against a small committed summary with stated tolerances
# (tests/scene_reference.py says why not a hash: another CPU's SIMD sin/cos/exp change last bits).
# A refactor of the loaders or builders must keep every scene within them; a deliberate change
# rewrites the reference with `python tests/scene_reference.py NAME`.


@pytest.mark.parametrize("name", scenes.scene_names())
def test_builtin_scene_matches_its_reference(name):
    assert not compare(load_scene(name), load_reference(name))


def test_the_check_tolerates_last_bits_and_catches_real_changes():
    """1e-9 relative on every vertex (far beyond another CPU's last bits) passes; a 1 mm move of
    one object, one face recoloured by 3 levels, or a face dropped does not."""
    scene = load_scene("harbor")
    ref = load_reference("harbor")
    assert not np.array_equal(perturbed(scene, 1e-9).vertices, scene.vertices)
    assert not compare(perturbed(scene, 1e-9), ref)
    moved = scene.vertices.copy()
    moved[np.unique(scene.faces[scene.object("boat").face_ids])] += [0.0, 0.0, 0.001]  # metres
    assert any("vertices" in w for w in compare(dataclasses.replace(scene, vertices=moved), ref))
    rgb = scene.face_rgb.copy()
    rgb[::max(1, len(rgb) // 256)] = np.clip(rgb[::max(1, len(rgb) // 256)].astype(int) + 3, 0, 255)
    assert any("face_rgb" in w for w in compare(dataclasses.replace(scene, face_rgb=rgb.astype(np.uint8)), ref))
    assert any("faces" in w for w in compare(dataclasses.replace(scene, faces=scene.faces[::-1].copy()), ref))


def test_references_stay_small():
    """The committed summaries are a few tens of kilobytes each, not copies of the scenes."""
    for name in scenes.scene_names():
        assert 1_000 < reference_path(name).stat().st_size < 120_000, name
