"""The self-contained meshcat page of a notebook output: :class:`StaticScene` (no server needed)."""

from __future__ import annotations

import html as _html
from pathlib import Path

DEFAULT_HEIGHT = 480
"""Pixels: the height of an embedded scene."""


class StaticScene:
    """A self-contained meshcat page shown inline: ``_repr_html_`` is an iframe holding the page
    in ``srcdoc`` (escaped), so the saved notebook carries it. (No ``sandbox`` attribute: in a
    sandboxed frame the viewer's ``fetch`` of its inlined ``data:`` commands fails and the scene
    stays empty.)"""

    def __init__(self, page: str, height: int = DEFAULT_HEIGHT, title: str = "vlmplan 3-D scene"):
        if "<html" not in page.lower():
            raise ValueError("StaticScene needs a whole HTML page (meshcat's static_html())")
        self.page = page
        """The HTML page (meshcat viewer and scene data inlined)."""
        self.height = int(height)
        self.title = title

    @property
    def size_bytes(self) -> int:
        return len(self.page.encode())

    def iframe(self) -> str:
        """The ``<iframe srcdoc=...>`` element (the page escaped for an attribute)."""
        return (f'<iframe srcdoc="{_html.escape(self.page, quote=True)}" title="{_html.escape(self.title)}" '
                f'width="100%" height="{self.height}" style="border: 1px solid #ddd; box-sizing: border-box"></iframe>')

    def _repr_html_(self) -> str:
        return self.iframe()

    def __repr__(self) -> str:
        return f"<StaticScene {self.title!r}: {self.size_bytes / 1e6:.1f} MB self-contained meshcat page>"

    def save(self, path) -> Path:
        """Write the page as a standalone .html file (opens offline in a browser)."""
        path = Path(path)
        path.write_text(self.page)
        return path
