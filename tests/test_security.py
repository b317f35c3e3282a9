"""Security: scene files cannot make vlmplan read outside their folder; caches, transcripts, tasks,
configs and point clouds are data (never unpickled or evaluated); the meshcat server listens on
loopback. (The API key canary, never in any file, log, transcript, error or plan, is
tests/test_cli.py::test_plan_against_an_openai_compatible_server and tests/test_kill_resume.py.)
"""

from __future__ import annotations

import ast
import json
import re
import socket
from pathlib import Path

import numpy as np
import pytest
import trimesh

from vlmplan.errors import SceneError
from vlmplan.scenes import load_scene
from vlmplan.scenes.files import _FolderResolver

PACKAGE = Path(__file__).resolve().parents[1] / "vlmplan"


def test_the_resolver_refuses_paths_outside_the_scene_folder(tmp_path):
    scene = tmp_path / "site" / "scene.obj"
    scene.parent.mkdir()
    scene.write_text("v 0 0 0\n")
    (tmp_path / "secret.png").write_bytes(b"not yours")
    (scene.parent / "tex.png").write_bytes(b"ok")
    r = _FolderResolver(scene)
    assert r.get("tex.png") == b"ok"
    for bad in ("../secret.png", str(tmp_path / "secret.png"), "sub/../../secret.png", "/etc/passwd"):
        with pytest.raises(SceneError, match="leaves the scene's folder"):
            r.get(bad)


def test_a_symlinked_texture_that_points_outside_is_refused(tmp_path):
    site = tmp_path / "site"
    site.mkdir()
    (tmp_path / "secret.png").write_bytes(b"x")
    (site / "tex.png").symlink_to(tmp_path / "secret.png")
    doc = {"asset": {"version": "2.0"}, "images": [{"uri": "tex.png"}], "scenes": [{"nodes": []}]}
    (site / "a.gltf").write_text(json.dumps(doc))
    with pytest.raises(SceneError, match="leaves the scene's folder"):
        load_scene(site / "a.gltf")


def test_textures_beside_the_scene_still_load(tmp_path):
    """Control: a textured OBJ with its .mtl and image in its own folder loads with the texture."""
    from PIL import Image

    m = trimesh.creation.box((2, 2, 2))
    uv = np.random.default_rng(0).random((len(m.vertices), 2))
    m.visual = trimesh.visual.TextureVisuals(uv=uv, image=Image.new("RGB", (4, 4), (200, 10, 10)))
    m.export(tmp_path / "box.obj")
    text = (tmp_path / "box.obj").read_text()
    assert "mtllib" in text
    scene = load_scene(tmp_path / "box.obj")
    assert len(scene.textures) == 1 and scene.textures[0].reshape(-1, 3)[0].tolist() == [200, 10, 10]


_UNSAFE = [
    (re.compile(r"\bpickle\.loads?\b|\bcloudpickle\b|\bdill\b|\bmarshal\.loads?\b"), "unpickling"),
    (re.compile(r"(?<![\w.])eval\(|(?<![\w.])exec\("), "evaluating"),
    (re.compile(r"yaml\.load\((?!.*Loader=yaml\.SafeLoader)"), "unsafe YAML"),
    (re.compile(r"allow_pickle\s*=\s*True"), "pickled numpy"),
    (re.compile(r"torch\.load\((?!.*weights_only=True)"), "torch.load without weights_only"),
]


def test_no_file_is_ever_unpickled_or_evaluated():
    """No module of vlmplan unpickles, evaluates, or loads YAML or numpy unsafely."""
    found = []
    for path in sorted(PACKAGE.rglob("*.py")):
        tree = ast.parse(path.read_text())
        code_lines = {n.lineno for n in ast.walk(tree) if isinstance(n, ast.expr) and not isinstance(n, ast.Constant)}
        for i, line in enumerate(path.read_text().splitlines(), 1):
            for rx, what in _UNSAFE:
                if rx.search(line) and i in code_lines:
                    found.append(f"{path.relative_to(PACKAGE)}:{i}: {what}: {line.strip()}")
    assert not found, "\n".join(found)


def test_the_check_above_would_see_an_unsafe_line():
    """Control for the scan: each pattern matches the line it is meant to catch."""
    lines = ["data = pickle.load(f)", "x = eval(text)", "yaml.load(text)", "np.load(p, allow_pickle=True)",
             "torch.load(path)"]
    assert all(rx.search(line) for (rx, _), line in zip(_UNSAFE, lines))
    assert not any(rx.search("yaml.safe_load(text)") or rx.search("model.eval()") for rx, _ in _UNSAFE)


def _listening(pid: int) -> list[str]:
    """Local addresses of the TCP sockets process ``pid`` listens on (Linux /proc)."""
    inodes = set()
    for fd in Path(f"/proc/{pid}/fd").iterdir():
        try:
            target = fd.readlink().as_posix()
        except OSError:
            continue
        if target.startswith("socket:["):
            inodes.add(target[8:-1])
    out = []
    for table, family in (("tcp", socket.AF_INET), ("tcp6", socket.AF_INET6)):
        path = Path(f"/proc/{pid}/net/{table}")
        if not path.exists():
            continue
        for row in path.read_text().splitlines()[1:]:
            cols = row.split()
            if cols[3] == "0A" and cols[9] in inodes:  # LISTEN
                addr = bytes.fromhex(cols[1].split(":")[0])
                if family == socket.AF_INET:
                    addr = addr[::-1]
                else:
                    addr = b"".join(addr[i:i + 4][::-1] for i in range(0, 16, 4))
                out.append(socket.inet_ntop(family, addr))
    return out


@pytest.mark.skipif(not Path("/proc/self/net/tcp").exists(), reason="needs Linux /proc")
def test_the_meshcat_server_listens_on_loopback_only():
    from vlmplan.viz.meshcat_scene import Viewer

    with Viewer() as v:
        proc = v.vis.window.server_proc
        assert "127.0.0.1" in v.url()
        import time

        for _ in range(50):  # the server binds its sockets as it starts
            addrs = _listening(proc.pid)
            if len(addrs) >= 2:
                break
            time.sleep(0.1)
        assert len(addrs) >= 2 and all(a in ("127.0.0.1", "::1") for a in addrs), addrs
