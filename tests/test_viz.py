"""meshcat scenes: the static HTML is self-contained and draws in headless Chromium; the
server process is shut down on close; figures render."""

from __future__ import annotations

import numpy as np
import pytest

from vlmplan.prm import RoadmapConfig, build_roadmap
from vlmplan.viz.browser import chromium_path, screenshot
from vlmplan.viz.meshcat_scene import Viewer, _frustum_segments


@pytest.fixture(scope="module")
def scene_and_roadmap(toy_scene):
    return toy_scene, build_roadmap(toy_scene, RoadmapConfig(n_samples=150))


def test_viewer_closes_its_server(scene_and_roadmap):
    scene, roadmap = scene_and_roadmap
    v = Viewer()
    proc = v.vis.window.server_proc
    assert proc.poll() is None
    v.show_scene(scene)
    v.show_roadmap(roadmap)
    v.close()
    assert proc.poll() is not None


def _static_html(scene, roadmap) -> str:
    with Viewer() as v:
        v.show_scene(scene)
        v.show_roadmap(roadmap)
        return v.static_html()


def test_static_html_is_self_contained(scene_and_roadmap, tmp_path):
    html = _static_html(*scene_and_roadmap)
    assert "<script src=" not in html and 'href="http' not in html
    assert html.count("data:application/octet-binary;base64") >= 2  # the mesh and the roadmap


@pytest.mark.browser
@pytest.mark.skipif(chromium_path() is None, reason="Debian chromium not installed (.ci/run installs it)")
def test_static_html_draws_in_chromium(scene_and_roadmap, tmp_path):
    html = _static_html(*scene_and_roadmap)
    page = tmp_path / "scene.html"
    page.write_text(html)
    from PIL import Image

    img = np.asarray(Image.open(screenshot(page, tmp_path / "shot.png")).convert("RGB"))
    assert img.shape[0] > 100
    colours = len(np.unique(img.reshape(-1, 3), axis=0))
    assert colours > 50, f"screenshot looks blank ({colours} colours)"
    # an empty meshcat page is (almost) uniform; the scene adds non-background pixels
    bg = np.median(img.reshape(-1, 3), axis=0)
    assert (np.abs(img.astype(int) - bg).sum(axis=2) > 30).mean() > 0.01


def test_frustum_segments_point_along_the_direction():
    p = np.array([1.0, 2.0, 3.0])
    seg = _frustum_segments(p, np.array([0.0, 0.0, -1.0]), 2.0)
    assert seg.shape == (16, 3)
    far = seg[1::2][:4]
    assert np.allclose(far[:, 2], 1.0)  # corners at the far plane, 2 m below


# ---- cut-away drawings of indoor scenes ------------------------------------------------------

FLOOR, CEILING, CRATE = (30, 160, 40), (240, 20, 200), (20, 40, 220)


@pytest.fixture(scope="module")
def room():
    """A 6 x 4 x 3 m room: a green floor slab, a magenta ceiling slab, a blue crate on the floor."""
    import trimesh

    from vlmplan.scenes import SceneBuilder

    box = lambda ext, c: trimesh.creation.box(ext, trimesh.transformations.translation_matrix(c))  # noqa: E731
    b = SceneBuilder("room")
    b.add(box((6.0, 4.0, 0.1), (3.0, 2.0, -0.05)), color=FLOOR)
    b.add(box((6.0, 4.0, 0.1), (3.0, 2.0, 3.05)), color=CEILING)
    b.add(box((1.0, 1.0, 1.0), (3.0, 2.0, 0.5)), color=CRATE, object="crate")
    return b.build(description="a closed room for cut-away tests")


def test_a_room_is_indoor_and_its_ceiling_is_found(room, toy_scene):
    from vlmplan.viz.cutaway import auto_cutaway_z, ceiling_z, is_indoor, resolve_cutaway

    assert is_indoor(room)
    assert ceiling_z(room) == pytest.approx(3.0)
    z = auto_cutaway_z(room)
    assert 1.0 < z < 3.0
    assert resolve_cutaway(room, "auto") == pytest.approx(z)
    assert resolve_cutaway(room, None) is None and resolve_cutaway(room, 1.5) == 1.5
    # an open scene (no ceiling) is not cut
    assert not is_indoor(toy_scene) and resolve_cutaway(toy_scene, "auto") is None
    with pytest.raises(ValueError, match="cutaway_z"):
        resolve_cutaway(room, "ceiling")


def test_cutaway_scene_drops_the_ceiling_and_keeps_the_rest(room, toy_scene):
    from vlmplan.viz.cutaway import cutaway_scene

    cut = cutaway_scene(room)
    colours = {tuple(c) for c in cut.face_rgb}
    assert CEILING not in colours and FLOOR in colours and CRATE in colours
    assert cut.n_faces == room.n_faces - 12  # the ceiling slab's 12 triangles
    assert cutaway_scene(room) is cut  # cached
    assert cutaway_scene(room, None) is room and cutaway_scene(toy_scene) is toy_scene
    assert room.n_faces == 36  # the planner's scene is untouched


def test_top_view_of_a_room_shows_the_floor_not_the_ceiling(room):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from vlmplan.viz.figures import draw_top

    def centre_and_corner(cutaway_z):
        fig, ax = plt.subplots()
        draw_top(ax, room, pixels=120, cutaway_z=cutaway_z)
        img = ax.get_images()[0].get_array()
        plt.close(fig)
        h, w = img.shape[:2]
        return np.asarray(img[h // 2, w // 2], int), np.asarray(img[h // 10, w // 10], int)

    centre, corner = centre_and_corner("auto")
    assert np.argmax(centre) == 2 and np.argmax(corner) == 1  # blue crate in the middle, green floor
    centre, corner = centre_and_corner(None)
    assert centre[1] < 60 and corner[1] < 60  # magenta ceiling everywhere


# ---- scenes embedded in notebook outputs -----------------------------------------------------


def test_show_static_embeds_a_self_contained_page_and_stops_its_server(room, tmp_path, monkeypatch):
    import html

    from vlmplan.viz import meshcat_scene
    from vlmplan.viz.static import StaticScene, show_static

    made = []
    init = meshcat_scene.Viewer.__init__
    monkeypatch.setattr(meshcat_scene.Viewer, "__init__", lambda self, *a, **k: (init(self, *a, **k), made.append(self))[0])
    s = show_static(room, height=300)
    assert isinstance(s, StaticScene)
    assert len(made) == 1 and made[0].vis.window.server_proc.poll() is not None  # its server is shut down
    frame = s._repr_html_()
    assert frame.startswith('<iframe srcdoc="') and 'height="300"' in frame and "sandbox" not in frame
    page = html.unescape(frame.split('srcdoc="', 1)[1].split('" title=', 1)[0])
    assert page == s.page and "<script src=" not in page and 'href="http' not in page
    assert page.count("data:application/octet-binary;base64") >= 2
    assert '"' not in frame.split('srcdoc="', 1)[1].split('" title=', 1)[0]  # escaped for the attribute
    # the cut-away page lacks the ceiling; the uncut one is larger
    assert show_static(room, cutaway_z=None).size_bytes > s.size_bytes
    # from a saved page, and from a path
    path = s.save(tmp_path / "room.html")
    assert show_static(path).page == s.page and show_static(str(path)).page == s.page
    assert show_static(s.page).page == s.page
    assert "MB" in repr(s)
    with pytest.raises(TypeError, match="Plan, a Scene"):
        show_static(42)


def test_viewer_embed_is_what_it_shows_now(scene_and_roadmap):
    from vlmplan.viz.static import show_static

    scene, roadmap = scene_and_roadmap
    with Viewer() as v:
        v.show_scene(scene)
        bare = v.embed(height=200)
        v.show_roadmap(roadmap)
        v.show_points("extra/points", roadmap.nodes[:5], (1.0, 0.0, 0.0), 0.2)
        v.show_segments("extra/segments", roadmap.nodes[:3], roadmap.nodes[1:4])
        full = v.embed()
        assert show_static(v).page == full.page
    assert full.page.count("data:application/octet-binary") > bare.page.count("data:application/octet-binary")
    assert bare.height == 200


@pytest.mark.browser
@pytest.mark.skipif(chromium_path() is None, reason="Debian chromium not installed (.ci/run installs it)")
def test_embedded_scene_draws_in_chromium(room, tmp_path):
    """The iframe as a notebook's saved output carries it draws with no server running."""
    from PIL import Image

    from vlmplan.viz.static import show_static

    page = tmp_path / "notebook_output.html"
    page.write_text("<html><body>" + show_static(room, height=400)._repr_html_() + "</body></html>")
    img = np.asarray(Image.open(screenshot(page, tmp_path / "shot.png", size=(600, 460))).convert("RGB")).astype(int)
    frame = img[20:400, 20:580]
    green = (frame[..., 1] > frame[..., 0] + 40) & (frame[..., 1] > frame[..., 2] + 40)
    magenta = (frame[..., 0] > frame[..., 1] + 80) & (frame[..., 2] > frame[..., 1] + 80)
    assert green.mean() > 0.02, "the floor does not show: the embedded scene did not draw"
    assert magenta.mean() < 0.01, "the ceiling shows: the room was not cut away"

