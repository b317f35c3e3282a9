"""Shared fixtures: a small toy scene built with SceneBuilder, and the pieces it is made of."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh

from vlmplan.scene import Scene
from vlmplan.scenes import SceneBuilder

RED, BLUE, GREEN, YELLOW = (230, 20, 20), (20, 20, 230), (20, 200, 20), (230, 230, 20)


def quadrant_texture(size: int = 8) -> np.ndarray:
    """(size, size, 3) uint8 texture, stored with row 0 = v 0 (bottom).

    Bottom half (v < 0.5): left (u < 0.5) red, right blue. Top half: left green, right yellow.
    """
    img = np.empty((size, size, 3), np.uint8)
    h = size // 2
    img[:h, :h], img[:h, h:] = RED, BLUE
    img[h:, :h], img[h:, h:] = GREEN, YELLOW
    return img


def quad(corner, u_vec, v_vec) -> tuple[trimesh.Trimesh, np.ndarray]:
    """An open two-triangle quad ``corner + s u_vec + t v_vec`` (s, t in [0, 1]) and its (4, 2) uv.

    uv = (s, t): u runs along ``u_vec``, v along ``v_vec``; the normal is u_vec x v_vec.
    """
    c, u, v = (np.asarray(a, float) for a in (corner, u_vec, v_vec))
    verts = np.array([c, c + u, c + u + v, c + v])
    faces = np.array([[0, 1, 2], [0, 2, 3]])
    uv = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0], [0.0, 1.0]])
    return trimesh.Trimesh(verts, faces, process=False), uv


def build_toy_scene(medium: str = "air") -> Scene:
    """A box ('boat'), an icosphere ('buoy'), a thin textured open quad ('sign') and a ground plane.

    Coordinates are multiples of 0.25 (exact in float32) except the icosphere's.
    """
    b = SceneBuilder("toy")
    b.add(trimesh.creation.box((1.5, 1.0, 1.0), trimesh.transformations.translation_matrix((2.0, 0.0, 1.0))),
          color=(200, 30, 30), object="boat")
    sphere = trimesh.creation.icosphere(subdivisions=2, radius=0.5)
    sphere.apply_translation((-2.0, 1.5, 1.0))
    b.add(sphere, color=(220, 200, 40), object="buoy")
    # vertical sign in the plane y = -2, facing -y: u along +x, v along +z (v = 0 at the bottom)
    sign, uv = quad((-1.0, -2.0, 0.5), (2.0, 0.0, 0.0), (0.0, 0.0, 2.0))
    b.add(sign, object="sign", texture=quadrant_texture(), uv=uv)
    ground, _ = quad((-6.0, -6.0, 0.0), (12.0, 0.0, 0.0), (0.0, 12.0, 0.0))
    b.add(ground, color=(120, 140, 110))
    b.annotate("boat", aliases=("Dinghy",), front=(1, 0, 0))
    b.annotate("sign", aliases=("billboard",), front=(0, -1, 0))
    return b.build(requests=("fly around the boat",), medium=medium, description="toy test scene")


@pytest.fixture(scope="session")
def toy_scene() -> Scene:
    """The toy scene (session-scoped: treat it as read-only)."""
    return build_toy_scene()


@pytest.fixture(scope="module")
def torch_one_thread():
    """Tiny models run several times faster on one thread (and do not fight other test processes)."""
    import torch

    n = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(n)
