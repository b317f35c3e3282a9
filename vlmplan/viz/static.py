"""3-D scenes that live in a notebook's saved output.

A live meshcat view (``Viewer.jupyter_cell()``) is an iframe pointing at a local server: once
the server stops (the next cell, the kernel's end, a notebook viewer) it is blank. A
:class:`StaticScene` holds meshcat's self-contained static page instead (viewer and data inlined,
about 1 MB plus the geometry) and shows it as ``<iframe srcdoc="...">``, so a rendered notebook,
nbconvert's HTML and a notebook viewer that runs scripts keep an interactive 3-D view without a
server or a kernel::

    from vlmplan.viz.static import show_static
    show_static(plan)                  # a Plan, a Scene, a Viewer, an HTML string or an .html file
    viewer.embed()                     # what a live Viewer shows now

Indoor scenes are drawn cut away (vlmplan.viz.cutaway). Large scenes: ``max_faces`` keeps the
largest faces (the page grows by about 100 bytes per face).
"""

from __future__ import annotations

import html as _html
from pathlib import Path

from .meshcat_scene import Viewer
from .static_page import DEFAULT_HEIGHT, StaticScene

"""Pixels: the height of an embedded scene."""


def show_static(obj, height: int = DEFAULT_HEIGHT, title: str | None = None, cutaway_z="auto",
                max_faces: int = 150_000, animate: bool = True) -> StaticScene:
    """A :class:`StaticScene` of ``obj``: a Plan (everything :meth:`Viewer.show_plan` draws), a
    Scene (its mesh), a :class:`~vlmplan.viz.meshcat_scene.Viewer` (what it shows now), an HTML
    page or the path of an .html file. A Plan or Scene is drawn by a temporary viewer whose
    server is shut down before this returns."""
    if isinstance(obj, Viewer):
        return StaticScene(obj.static_html(), height, title or "vlmplan 3-D scene")
    if isinstance(obj, Path) or (isinstance(obj, str) and "<" not in obj):
        path = Path(obj)
        return StaticScene(path.read_text(), height, title or path.name)
    if isinstance(obj, str):
        return StaticScene(obj, height, title or "vlmplan 3-D scene")
    with Viewer() as v:
        if hasattr(obj, "trajopt") and hasattr(obj, "scene"):  # a Plan
            v.show_plan(obj, animate=animate, cutaway_z=cutaway_z, max_faces=max_faces)
            name = f"{obj.scene.name}: plan"
        elif hasattr(obj, "faces") and hasattr(obj, "vertices"):  # a Scene
            v.show_scene(obj, max_faces=max_faces, cutaway_z=cutaway_z)
            name = f"{obj.name}: scene"
        else:
            raise TypeError(f"show_static takes a Plan, a Scene, a Viewer, an HTML page or a path, "
                            f"not {type(obj).__name__}")
        page = v.static_html()
    return StaticScene(page, height, title or name)
