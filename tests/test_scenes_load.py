"""load_scene: a name that is neither a built-in nor a file lists the built-ins."""

from __future__ import annotations

import pytest

from vlmplan import scenes
from vlmplan.errors import UnknownScene, VlmplanError
from vlmplan.scenes import load_scene


def test_unknown_builtin_lists_builtins():
    with pytest.raises(UnknownScene) as e:
        load_scene("atlantis")
    assert "atlantis" in str(e.value)
    assert all(n in str(e.value) for n in scenes.scene_names())
    assert isinstance(e.value, VlmplanError)
