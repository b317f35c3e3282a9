"""The ray-cast renderer against independent ray casting, projection, textures and the six views."""

from __future__ import annotations

import numpy as np
import pytest
import trimesh
from conftest import BLUE, GREEN, RED, YELLOW, build_toy_scene, quad, quadrant_texture

from vlmplan import raycast
from vlmplan.render import VIEW_NAMES, Camera, View, composite, render_view, render_many, six_views
from vlmplan.scenes import SceneBuilder

COLOURS = {"red": RED, "blue": BLUE, "green": GREEN, "yellow": YELLOW}


def colour_name(pixel) -> str:
    """The texture colour a shaded pixel is closest to in direction (shading scales brightness)."""
    p = np.asarray(pixel, float)
    p = p / np.linalg.norm(p)
    return max(COLOURS, key=lambda k: np.dot(p, np.asarray(COLOURS[k], float) / np.linalg.norm(COLOURS[k])))


def on_triangle(scene, face: int, point: np.ndarray) -> bool:
    tri = scene.vertices[scene.faces[face]][None]
    bary = trimesh.triangles.points_to_barycentric(tri, point[None])[0]
    n = trimesh.triangles.normals(tri)[0][0]
    return abs(np.dot(n, point - tri[0, 0])) < 1e-6 and bary.min() > -1e-6


# ---------------------------------------------------------------------------------------------
# buffers vs independent rays


@pytest.fixture(scope="module")
def toy_view(toy_scene):
    cam = Camera.look_at((6.0, -7.0, 4.0), (0.0, 0.0, 1.0), fov_y_deg=60.0, width=64, height=48)
    return render_view(toy_scene, cam)


@pytest.fixture(scope="module")
def exact_hits(toy_scene, toy_view):
    """Every pixel's ray cast by trimesh's pure-Python float64 intersector (not embree)."""
    cam = toy_view.camera
    H, W = cam.height, cam.width
    v, u = np.mgrid[0:H, 0:W]
    dirs = np.array([cam.pixel_ray(a + 0.5, b + 0.5) for a, b in zip(u.ravel(), v.ravel())])
    origins = np.broadcast_to(cam.position, dirs.shape)
    rt = trimesh.ray.ray_triangle.RayMeshIntersector(toy_scene.mesh)
    loc, ray, tri = rt.intersects_location(origins, dirs, multiple_hits=True)
    loc = np.reshape(loc, (-1, 3))
    face = np.full(H * W, -1)
    point = np.full((H * W, 3), np.nan)
    dist = np.linalg.norm(loc - cam.position, axis=1)
    for i in np.argsort(-dist):  # nearest hit written last
        face[ray[i]], point[ray[i]] = tri[i], loc[i]
    return u.ravel(), v.ravel(), face, point


def test_object_and_face_ids_match_independent_rays(toy_scene, toy_view, exact_hits):
    u, v, face, point = exact_hits
    got_face = toy_view.face_id[v, u]
    got_obj = toy_view.object_id[v, u]
    hit = face >= 0
    assert 0.3 < hit.mean() < 1.0  # the view holds both scene and sky
    assert np.array_equal(got_face >= 0, hit)
    same = got_face == face
    for i in np.flatnonzero(hit & ~same):  # only ties on a shared edge may differ
        assert on_triangle(toy_scene, got_face[i], point[i]), (u[i], v[i])
    assert same[hit].mean() > 0.98
    expected_obj = np.where(hit, toy_scene.face_object[np.maximum(face, 0)], -1)
    assert np.mean(got_obj == expected_obj) > 0.99
    assert np.array_equal(got_obj[hit], toy_scene.face_object[got_face[hit]])
    assert set(np.unique(got_obj)) == {-1, 0, 1, 2}  # ground, boat, buoy, sign all in view


def test_depth_is_camera_z_of_the_hit(toy_view, exact_hits):
    u, v, face, point = exact_hits
    cam = toy_view.camera
    hit = face >= 0
    z = (point[hit] - cam.position) @ cam.forward
    assert np.allclose(toy_view.depth[v[hit], u[hit]], z, rtol=1e-6, atol=1e-6)
    assert np.all(np.isinf(toy_view.depth[v[~hit], u[~hit]]))
    assert np.all(toy_view.face_id[v[~hit], u[~hit]] == -1)
    assert np.all(toy_view.object_id[v[~hit], u[~hit]] == -1)


def test_project_returns_the_pixel_a_hit_came_from(toy_view, exact_hits):
    u, v, face, point = exact_hits
    hit = face >= 0
    uv, z = toy_view.camera.project(point[hit])
    assert np.allclose(uv, np.stack([u[hit] + 0.5, v[hit] + 0.5], 1), atol=1e-6)
    assert np.allclose(z, toy_view.depth[v[hit], u[hit]], rtol=1e-6)


def test_camera_is_a_proper_rotation_and_looks_at_its_target():
    cam = Camera.look_at((1.0, 2.0, 3.0), (4.0, -2.0, 3.0), width=40, height=30)
    R = cam.T_world_cam[:3, :3]
    assert np.allclose(R.T @ R, np.eye(3)) and np.linalg.det(R) == pytest.approx(1.0)
    assert np.allclose(cam.forward, np.array([3.0, -4.0, 0.0]) / 5)
    uv, z = cam.project(np.array([[4.0, -2.0, 3.0], [4.0, -2.0, 4.0]]))
    assert np.allclose(uv[0], (20, 15)) and z[0] == pytest.approx(5.0)
    assert uv[1, 1] < 15  # world up is image up (smaller v)
    # K agrees with the vertical field of view
    top = cam.pixel_ray(20, 0)
    assert np.degrees(np.arccos(np.dot(top, cam.forward))) == pytest.approx(45.0)


def test_render_many_equals_single_renders(toy_scene):
    a = Camera.look_at((0.0, -5.0, 2.0), (0.0, 0.0, 1.0), width=24, height=16)
    b = Camera.look_at((5.0, 5.0, 3.0), (-2.0, 1.5, 1.0), fov_y_deg=40.0, width=10, height=30)
    many = render_many(toy_scene, [a, b], names=["a", "b"])
    for view, cam in zip(many, [a, b]):
        one = render_view(toy_scene, cam)
        assert view.rgb.shape == (cam.height, cam.width, 3)
        assert np.array_equal(view.face_id, one.face_id) and np.array_equal(view.rgb, one.rgb)
        assert np.array_equal(view.depth, one.depth)
    assert [v.name for v in many] == ["a", "b"]


# ---------------------------------------------------------------------------------------------
# textures


def wall_scene(texture: np.ndarray):
    """A textured quad in the plane x = 1 facing -x; u runs along -y, v along +z (v = 0 at the bottom)."""
    m, uv = quad((1.0, 2.0, -2.0), (0.0, -4.0, 0.0), (0.0, 0.0, 4.0))
    return SceneBuilder("wall").add(m, object="poster", texture=texture, uv=uv).build()


def wall_view(texture: np.ndarray, size: int = 40):
    # camera at the origin looking +x with z up: image right is -y (= +u), image up is +z (= +v)
    return render_view(wall_scene(texture), Camera.from_direction((0, 0, 0), (1, 0, 0), (0, 0, 1), 90.0, size, size))


def quadrants(view) -> dict[str, str]:
    h, w = view.rgb.shape[:2]
    q = {"top left": (h // 4, w // 4), "top right": (h // 4, 3 * w // 4),
         "bottom left": (3 * h // 4, w // 4), "bottom right": (3 * h // 4, 3 * w // 4)}
    return {k: colour_name(view.rgb[r, c]) for k, (r, c) in q.items()}


def test_texture_is_rendered_with_v0_at_the_bottom():
    view = wall_view(quadrant_texture())
    assert np.all(view.object_id == 0)  # the quad fills the view
    # stored rows 0.. (v < 0.5, bottom): red | blue; upper rows: green | yellow
    assert quadrants(view) == {"top left": "green", "top right": "yellow",
                               "bottom left": "red", "bottom right": "blue"}


def test_flipped_texture_flips_the_image():
    tex = quadrant_texture()
    left_right = wall_view(tex[:, ::-1].copy())
    assert quadrants(left_right) == {"top left": "yellow", "top right": "green",
                                     "bottom left": "blue", "bottom right": "red"}
    up_down = wall_view(tex[::-1].copy())
    assert quadrants(up_down) == {"top left": "red", "top right": "blue",
                                  "bottom left": "green", "bottom right": "yellow"}
    # the whole image mirrors exactly (the camera is centred on the quad)
    assert np.array_equal(wall_view(tex).rgb[:, ::-1], left_right.rgb)


def test_two_colour_texture_halves():
    tex = np.zeros((4, 8, 3), np.uint8)
    tex[:, :4], tex[:, 4:] = RED, BLUE
    view = wall_view(tex, size=32)
    names = np.array([[colour_name(p) for p in row] for row in view.rgb])
    assert np.all(names[:, :15] == "red") and np.all(names[:, 17:] == "blue")


def test_toy_sign_texture_reads_left_to_right(toy_scene):
    # the sign (y = -2, facing -y) seen from the front: u along +x is image right
    cam = Camera.from_direction((0.0, -3.0, 1.5), (0.0, 1.0, 0.0), (0, 0, 1), 90.0, 32, 32)
    view = render_view(toy_scene, cam)
    assert np.all(view.object_id[8:24, 8:24] == toy_scene.object("sign").index)
    assert quadrants(view) == {"top left": "green", "top right": "yellow",
                               "bottom left": "red", "bottom right": "blue"}


def test_untextured_faces_use_their_colour(toy_scene):
    cam = Camera.from_direction((2.0, -3.0, 1.0), (0.0, 1.0, 0.0), (0, 0, 1), 20.0, 16, 16)
    view = render_view(toy_scene, cam)
    assert np.all(view.object_id == toy_scene.object("boat").index)
    r, g, b = view.rgb.reshape(-1, 3).astype(float).T
    assert np.all(r > 3 * g) and np.all(r > 3 * b) and np.all(r > 100)


# ---------------------------------------------------------------------------------------------
# six views and the composite


DIRS = np.array([[1, 0, 0], [-1, 0, 0], [0, 1, 0], [0, -1, 0], [0, 0, 1], [0, 0, -1]], float)


@pytest.fixture(scope="module")
def six_box_scene():
    b = SceneBuilder("six")
    for name, d in zip(("px", "nx", "py", "ny", "pz", "nz"), DIRS):
        box = trimesh.creation.box((1, 1, 1), trimesh.transformations.translation_matrix(5 * d))
        b.add(box, color=(200, 200, 200), object=name)
    return b.build()


def test_six_views_order_and_directions(six_box_scene):
    views = six_views(six_box_scene, (0, 0, 0), size=48)
    assert [v.name for v in views] == list(VIEW_NAMES) == ["+X", "-X", "+Y", "-Y", "+Z", "-Z"]
    for i, view in enumerate(views):
        R = view.camera.T_world_cam[:3, :3]
        assert np.allclose(view.camera.forward, DIRS[i])
        assert np.linalg.det(R) == pytest.approx(1.0)  # not mirrored
        assert view.camera.fov_y_deg == 90.0 and view.rgb.shape == (48, 48, 3)
        seen = set(np.unique(view.object_id)) - {-1}
        assert seen == {i}, (view.name, seen)  # the box on +x is only in the +X view, etc.
        assert view.object_id[24, 24] == i
    for view in views[:4]:  # horizontal views keep world up as image up
        assert np.allclose(view.camera.T_world_cam[:3, 1], (0, 0, -1))


def test_six_views_cover_every_direction(six_box_scene):
    views = six_views(six_box_scene, (0.3, -0.2, 0.1), size=16)
    rng = np.random.default_rng(0)
    d = rng.normal(size=(200, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    for x in d:  # every direction projects into the view of its largest axis
        k = int(np.argmax(np.abs(x)))
        i = 2 * k + (x[k] < 0)
        uv, z = views[i].camera.project(views[i].camera.position + x[None])
        assert z[0] > 0 and np.all((uv >= 0) & (uv <= 16))


def test_composite_shape_gaps_and_labels(six_box_scene):
    size, gap = 64, 4
    views = six_views(six_box_scene, (0, 0, 0), size=size)
    plain = composite(views, label=False, gap=gap)
    assert plain.shape == (2 * size + gap, 3 * size + 2 * gap, 3) and plain.dtype == np.uint8
    for i, v in enumerate(views):
        r, c = divmod(i, 3)
        tile = plain[r * (size + gap):r * (size + gap) + size, c * (size + gap):c * (size + gap) + size]
        assert np.array_equal(tile, v.rgb), v.name
    assert np.all(plain[size:size + gap] == 255) and np.all(plain[:, size:size + gap] == 255)
    labelled = composite(views, label=True, gap=gap)
    for i, v in enumerate(views):
        r, c = divmod(i, 3)
        corner = labelled[r * (size + gap):r * (size + gap) + 12, c * (size + gap):c * (size + gap) + 20]
        assert v.rgb[:12, :20].min() > 60  # nothing dark there in the view itself
        assert (corner.max(axis=2) < 30).sum() > 50, v.name  # the dark label box
        assert (corner.min(axis=2) > 150).sum() > 5, v.name  # with light text on it
        # the rest of the tile is untouched
        tile = labelled[r * (size + gap):r * (size + gap) + size, c * (size + gap):c * (size + gap) + size]
        assert np.array_equal(tile[size // 2:], v.rgb[size // 2:])


def test_composite_of_four_views_is_two_by_two(six_box_scene):
    views = six_views(six_box_scene, (0, 0, 0), size=20)[:4]
    assert composite(views, gap=2).shape == (42, 42, 3)


# ---------------------------------------------------------------------------------------------
# media


def test_underwater_background_differs_from_sky():
    air, water = build_toy_scene("air"), build_toy_scene("water")
    up = Camera.from_direction((0.0, 0.0, 6.0), (0.0, 0.0, 1.0), (0, 1, 0), 90.0, 16, 16)
    va, vw = render_view(air, up), render_view(water, up)
    assert np.all(va.object_id == -1) and np.all(vw.object_id == -1)
    diff = np.abs(va.rgb.astype(int) - vw.rgb.astype(int)).mean()
    assert diff > 30
    sky = va.rgb.reshape(-1, 3).mean(0)
    assert sky[2] > sky[0] + 50  # a blue sky
    assert vw.rgb.mean() < va.rgb.mean()  # darker water
    # surfaces are hazed under water: the boat is less red
    cam = Camera.look_at((2.0, -6.0, 1.0), (2.0, 0.0, 1.0), width=16, height=16, fov_y_deg=10.0)
    ba, bw = render_view(air, cam).rgb.reshape(-1, 3).astype(float), render_view(water, cam).rgb.reshape(-1, 3).astype(float)
    assert (ba[:, 0] - ba[:, 2]).mean() > (bw[:, 0] - bw[:, 2]).mean() + 20


def test_long_labels_stay_on_their_dark_box():
    grey = np.full((128, 128, 3), 128, np.uint8)
    views = [View(grey, np.full((128, 128), np.inf), np.full((128, 128), -1, np.int32),
                  np.full((128, 128), -1), Camera(np.eye(4)), name)
             for name in ("+X", "northeast pagoda")]
    img = composite(views, gap=0)
    for i, tile in enumerate((img[:128], img[128:])):
        band = tile[:30].astype(int)
        text = np.argwhere(band.min(axis=2) > 200)
        box = np.argwhere(band.max(axis=2) < 30)
        assert len(text) > 5 and len(box) > 100, i
        assert text[:, 1].max() < box[:, 1].max(), i  # no text runs off the box onto the picture
        assert np.all(tile[40:] == 128)  # the rest of the tile is untouched


def test_colour_is_shaded_on_first_use_and_pickles(toy_scene, monkeypatch):
    import dataclasses
    import pickle

    from vlmplan import render

    calls = []
    real = render._shade_pixels
    monkeypatch.setattr(render, "_shade_pixels", lambda *a: calls.append(1) or real(*a))
    cams = [Camera.look_at((0.0, -5.0, 2.0), (0.0, 0.0, 1.0), width=24, height=16),
            Camera.look_at((5.0, 5.0, 3.0), (-2.0, 1.5, 1.0), width=10, height=30)]
    views = render_many(toy_scene, cams)
    assert calls == [] and (views[0].object_id >= 0).any()  # ids and depth without colour
    rgb = views[1].rgb
    assert calls == [1] and rgb.shape == (30, 10, 3) and rgb.dtype == np.uint8
    assert views[0].rgb.shape == (16, 24, 3) and calls == [1]  # one shading for the whole call
    again = pickle.loads(pickle.dumps(views[1]))
    assert type(again) is View and np.array_equal(again.rgb, rgb) and np.array_equal(again.face_id, views[1].face_id)
    swapped = dataclasses.replace(views[1], name="other")
    assert swapped.name == "other" and np.array_equal(swapped.rgb, rgb)


# ---------------------------------------------------------------------------------------------
# the two ray engines


@pytest.mark.skipif(not raycast.engine_available("open3d"),
                    reason=f"open3d does not import here ({raycast._open3d_failure}); pip install 'vlmplan[open3d]'")
@pytest.mark.parametrize("medium", ["air", "water"])
def test_open3d_renders_what_embree_renders(medium):
    """Six views of the toy scene (textured sign, solids, ground) from three places on each engine:
    the same face on >= 99.9% of pixels, and there the same depth, object id and colour."""
    scene = build_toy_scene(medium)
    n_pix = same = 0
    for pos in [(0.0, -3.5, 1.2), (4.0, 2.0, 2.5), (-1.5, 1.0, 0.8)]:
        for a, b in zip(six_views(scene, pos, 48, engine="embree"), six_views(scene, pos, 48, engine="open3d")):
            assert a.name == b.name and a.rgb.shape == b.rgb.shape
            eq = a.face_id == b.face_id
            n_pix += eq.size
            same += eq.sum()
            assert np.array_equal(a.object_id[eq], b.object_id[eq])
            np.testing.assert_allclose(b.depth[eq], a.depth[eq], rtol=1e-5, atol=1e-5)
            # colours: equal up to a texel boundary hit by the float32 barycentrics
            diff = np.abs(a.rgb.astype(int) - b.rgb.astype(int)).max(axis=2)
            assert np.mean(diff[eq] <= 1) >= 0.999
    assert same / n_pix >= 0.999, same / n_pix
