"""Point clouds: voxelised to a mesh, with colours, units and up axis from the sidecar."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from scene_files import box_surface_points, sidecar

from vlmplan.scenes import load_scene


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
