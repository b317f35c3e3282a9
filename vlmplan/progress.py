"""Progress bars, one switch for all of them: ``$VLMPLAN_PROGRESS``.

Every bar vlmplan draws comes from :func:`tqdm` here (a drop-in for ``tqdm.auto.tqdm``):

* ``auto`` (default): ``tqdm.auto``, a widget in Jupyter, text in a terminal;
* ``text``: plain text on stderr everywhere, updated at most every ``mininterval`` seconds (10 by
  default) and left on screen when done. A notebook executed with this setting (as vlmplan's
  notebooks set it) saves a readable final line instead of a widget that a viewer shows stuck
  at 0 %;
* ``off``: no bars.
"""

from __future__ import annotations

import os
import sys

MODES = ("auto", "text", "off")


def progress_mode() -> str:
    """The mode named by ``$VLMPLAN_PROGRESS`` (``auto`` when unset)."""
    mode = os.environ.get("VLMPLAN_PROGRESS", "auto").strip().lower() or "auto"
    if mode not in MODES:
        raise ValueError(f"VLMPLAN_PROGRESS={mode!r}; valid: {', '.join(MODES)}")
    return mode


def tqdm(*args, **kwargs):
    """A tqdm bar in the mode of :func:`progress_mode` (same arguments as ``tqdm.tqdm``)."""
    mode = progress_mode()
    if mode == "auto":
        from tqdm.auto import tqdm as bar

        return bar(*args, **kwargs)
    from tqdm.std import tqdm as bar

    if mode == "off":
        kwargs["disable"] = True
    else:
        kwargs.setdefault("file", sys.stderr)
        kwargs.setdefault("mininterval", 10.0)
        kwargs.setdefault("ncols", 100)
        kwargs["leave"] = True
    return bar(*args, **kwargs)
