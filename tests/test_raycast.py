"""The ray engines (vlmplan.raycast): the registry, the Open3D fallback, and Open3D against embree
(first hits, all hits) and against exact point-triangle distances. Open3D's checks skip, saying
why, when it does not import here."""

from __future__ import annotations

import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest
from conftest import build_toy_scene

from vlmplan import raycast
from vlmplan.experiments.mesh_check import mesh_distance, mesh_index
from vlmplan.errors import SceneError

ROOT = Path(__file__).resolve().parents[1]
SCENE = build_toy_scene()
HAS_OPEN3D = raycast.engine_available("open3d")
needs_open3d = pytest.mark.skipif(not HAS_OPEN3D, reason=f"open3d does not import here ({raycast._open3d_failure}); "
                                                          "pip install 'vlmplan[open3d]'")


def exact_distance(points: np.ndarray, vertices: np.ndarray, faces: np.ndarray) -> np.ndarray:
    """Exact float64 point-triangle distances by vlmplan.experiments.mesh_check (numpy and a k-d
    tree: independent of every ray engine and of trimesh's rtree search)."""
    return mesh_distance(points, mesh_index(vertices, faces, n_big=8))


def random_rays(n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    rng = np.random.default_rng(seed)
    lo, hi = SCENE.bounds
    o = lo - 1.0 + rng.random((n, 3)) * (hi - lo + 2.0)
    d = rng.normal(size=(n, 3)) * rng.uniform(0.2, 5.0, (n, 1))  # not unit: t is in units of |d|
    return o, d


def near_surface_points(n: int, seed: int, offset: float = 0.3) -> np.ndarray:
    rng = np.random.default_rng(seed)
    tri = SCENE.vertices[SCENE.faces[rng.integers(0, SCENE.n_faces, n)]]
    bc = rng.random((n, 2))
    bc[bc.sum(1) > 1] = 1 - bc[bc.sum(1) > 1]
    on = tri[:, 0] + bc[:, :1] * (tri[:, 1] - tri[:, 0]) + bc[:, 1:] * (tri[:, 2] - tri[:, 0])
    return on + rng.uniform(-offset, offset, (n, 3))


# ---------------------------------------------------------------------------------------------
# the registry


def test_unknown_engine_names_the_valid_ones():
    with pytest.raises(SceneError, match="unknown ray engine 'optix'; valid: auto, embree, open3d"):
        raycast.resolve_engine("optix")
    with pytest.raises(SceneError, match="valid: embree, open3d"):
        raycast.engine_available("auto")


def test_auto_is_the_first_available_and_the_environment_picks(monkeypatch):
    monkeypatch.delenv(raycast.ENV_VAR, raising=False)
    assert raycast.resolve_engine() == raycast.available_engines()[0]
    assert raycast.available_engines() == [n for n in raycast.AUTO_ORDER if raycast.engine_available(n)]
    assert "embree" in raycast.available_engines()
    monkeypatch.setenv(raycast.ENV_VAR, "embree")
    assert raycast.resolve_engine() == "embree"
    assert raycast.make_engine(None, SCENE.vertices, SCENE.faces).name == "embree"
    assert raycast.resolve_engine("auto") == raycast.available_engines()[0]  # an explicit name wins


def test_open3d_that_will_not_load_falls_back_to_embree_with_one_note(monkeypatch, tmp_path):
    # a broken install: the package is there, its shared library is not (as without libusb-1.0-0)
    fake = tmp_path / "open3d"
    fake.mkdir()
    (fake / "__init__.py").write_text("raise OSError('libusb-1.0.so.0: cannot open shared object file')\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delitem(sys.modules, "open3d", raising=False)
    monkeypatch.setattr(raycast, "_open3d_failure", None)
    monkeypatch.setattr(raycast, "_noted", False)
    monkeypatch.delenv(raycast.ENV_VAR, raising=False)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert raycast.resolve_engine("auto") == "embree"
        assert raycast.resolve_engine("auto") == "embree"
    notes = [w for w in caught if issubclass(w.category, RuntimeWarning)]
    assert len(notes) == 1 and "libusb" in str(notes[0].message) and "embree" in str(notes[0].message)
    assert not raycast.engine_available("open3d")
    with pytest.raises(SceneError, match="libusb.*use 'embree'"):
        raycast.make_engine("open3d", SCENE.vertices, SCENE.faces)


def test_open3d_missing_is_not_worth_a_note(monkeypatch, tmp_path):
    monkeypatch.delitem(sys.modules, "open3d", raising=False)
    monkeypatch.setattr(sys, "path", [p for p in sys.path if not (Path(p) / "open3d").exists()])
    monkeypatch.setattr(raycast, "_open3d_failure", None)
    monkeypatch.setattr(raycast, "_noted", False)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert raycast.resolve_engine("auto") == "embree"


def test_geometry_and_render_do_not_import_open3d_until_an_engine_is_made():
    code = ("import sys, vlmplan.geometry, vlmplan.render, vlmplan.raycast as r\n"
            "a = 'open3d' in sys.modules\n"
            "r.resolve_engine('embree'); b = 'open3d' in sys.modules\n"
            "print(a, b)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, check=True,
                         cwd=ROOT, env={"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"})
    assert out.stdout.split() == ["False", "False"]


@needs_open3d
def test_open3d_is_imported_without_its_web_visualiser_unless_asked():
    """Inside Jupyter a bare 'import open3d' starts a WebRTC visualiser and prints a banner into the
    notebook; the engine never needs it, so it is switched off, but a user's own setting stands."""
    code = ("import os, vlmplan.raycast as r\n"
            "r._import_open3d(); print(os.environ.get('OPEN3D_DISABLE_WEB_VISUALIZER'))\n")
    env = {"PYTHONPATH": str(ROOT), "PATH": "/usr/bin:/bin"}
    run = lambda e: subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120,  # noqa: E731
                                   check=True, cwd=ROOT, env=e).stdout.split()[-1]
    assert run(env) == "true"
    assert run({**env, "OPEN3D_DISABLE_WEB_VISUALIZER": "false"}) == "false"


# ---------------------------------------------------------------------------------------------
# Open3D against embree and exact distances


@needs_open3d
def test_engines_agree_on_first_hits():
    o, d = random_rays(20_000, 1)
    emb = raycast.make_engine("embree", SCENE.vertices, SCENE.faces).first_hit(o, d, barycentric=True)
    o3d = raycast.make_engine("open3d", SCENE.vertices, SCENE.faces).first_hit(o, d, barycentric=True)
    assert np.array_equal(emb.face < 0, o3d.face < 0) or np.mean((emb.face < 0) == (o3d.face < 0)) >= 0.999
    same = (emb.face == o3d.face) & (emb.face >= 0)
    assert np.mean(emb.face == o3d.face) >= 0.999
    np.testing.assert_allclose(o3d.t[same], emb.t[same], rtol=1e-5, atol=1e-5)
    assert np.all(np.isinf(o3d.t[o3d.face < 0]))
    np.testing.assert_allclose(o3d.uv[same], emb.uv[same], atol=1e-4)  # the same (u, v) convention


@needs_open3d
def test_engines_agree_on_all_hits():
    o, d = random_rays(5000, 2)
    hits = {}
    for name in ("embree", "open3d"):
        ray, face = raycast.make_engine(name, SCENE.vertices, SCENE.faces).all_hits(o, d)
        hits[name] = [sorted(face[ray == i].tolist()) for i in range(len(o))]
    agree = np.mean([a == b for a, b in zip(hits["embree"], hits["open3d"])])
    assert agree >= 0.999, agree
    assert sum(len(h) > 1 for h in hits["open3d"]) > 50  # rays that cross the scene more than once


@needs_open3d
def test_open3d_distance_is_within_its_tolerance_of_exact():
    eng = raycast.make_engine("open3d", SCENE.vertices, SCENE.faces)
    pts = np.concatenate([random_rays(3000, 3)[0], near_surface_points(3000, 4), near_surface_points(500, 5, 1e-3)])
    exact = exact_distance(pts, SCENE.vertices, SCENE.faces)
    d = eng.distance(pts)
    tol = eng.distance_tolerance(pts, d)
    err = np.abs(d - exact)
    assert np.all(err <= tol), np.max(err / tol)
    assert np.max(err / tol) < 0.05  # the tolerance has ample headroom over the measured error
    # far from the scene (a sky point 1 km up) the tolerance grows with the distance
    far = np.array([[0.0, 0.0, 1000.0]])
    assert abs(eng.distance(far)[0] - exact_distance(far, SCENE.vertices, SCENE.faces)[0]) <= \
        eng.distance_tolerance(far, eng.distance(far))[0]


@needs_open3d
def test_empty_queries():
    eng = raycast.make_engine("open3d", SCENE.vertices, SCENE.faces)
    h = eng.first_hit(np.zeros((0, 3)), np.zeros((0, 3)), barycentric=True)
    assert h.face.shape == (0,) and h.t.shape == (0,) and h.uv.shape == (0, 2)
    assert eng.distance(np.zeros((0, 3))).shape == (0,)
    assert [a.shape for a in eng.all_hits(np.zeros((0, 3)), np.zeros((0, 3)))] == [(0,), (0,)]


def test_embree_has_no_distance_queries():
    eng = raycast.make_engine("embree", SCENE.vertices, SCENE.faces)
    assert not eng.supports_distance
    with pytest.raises(SceneError, match="no distance queries"):
        eng.distance(np.zeros((1, 3)))
