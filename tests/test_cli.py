"""The command line: plan / export / scenes work; a user mistake is one line on stderr and a
non-zero exit, never a traceback."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).parent))
from plan_scene import write_yard  # noqa: E402

VLMPLAN = [sys.executable, "-m", "vlmplan.cli"]


def run(*args, **kw):
    return subprocess.run([*VLMPLAN, *args], capture_output=True, text=True, timeout=600, **kw)


@pytest.fixture(scope="module")
def planned(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("cli")
    glb, task, cfg = write_yard(tmp)
    out = tmp / "out"
    r = run("plan", "--scene", str(glb), "--task", str(task), "--config", str(cfg), "--out", str(out))
    assert r.returncode == 0, r.stderr
    return r, out


def test_plan_command(planned):
    r, out = planned
    assert "oracle" in r.stdout and "not from a real VLM" in r.stdout
    assert json.loads((out / "plan.json").read_text())["version"] == 1


@pytest.mark.parametrize("fmt,suffix", [("qgc", ".plan"), ("tello", ".txt"), ("csv", ".csv")])
def test_export_command(planned, fmt, suffix, tmp_path):
    _, out = planned
    target = tmp_path / f"x{suffix}"
    extra = ["--origin", "47.397,8.545,488"] if fmt == "qgc" else []
    r = run("export", str(out / "plan.json"), "--format", fmt, "--out", str(target), *extra)
    assert r.returncode == 0, r.stderr
    assert target.exists() and target.stat().st_size > 50
    if fmt == "qgc":
        assert json.loads(target.read_text())["fileType"] == "Plan"


@pytest.mark.parametrize("args,needle", [
    (["plan", "--scene", "nowhere.glb", "--request", "fly over the boat"], "not found"),
    (["plan", "--scene", "atlantis", "--request", "fly over the boat"], "built-in scenes"),
    (["plan", "--scene", "harbor", "--request", "fly over the boat", "--vlm", "gpt5"], "available"),
    (["plan", "--scene", "harbor", "--request", "fly over the submarine"], "objects"),
    (["export", "missing.json", "--format", "qgc"], "not found"),
    (["bench", "everything"], "valid"),
])
def test_user_mistakes_are_one_line(args, needle):
    r = run(*args)
    assert r.returncode == 2
    assert "Traceback" not in r.stderr
    lines = [x for x in r.stderr.strip().splitlines() if x.startswith("vlmplan: error")]
    assert len(lines) == 1 and needle in lines[0], r.stderr


def test_scenes_command():
    r = run("scenes")
    assert r.returncode == 0
    for name in ("harbor", "lab", "fzk_haus", "city_block"):
        assert name in r.stdout


def test_help_everywhere():
    for sub in ([], ["plan"], ["demo"], ["export"], ["bench"], ["scenes"]):
        r = run(*sub, "--help")
        assert r.returncode == 0 and "usage" in r.stdout


def test_plan_against_an_openai_compatible_server(tmp_path):
    """`vlmplan plan --vlm openai:gpt-4o --base-url http://127.0.0.1:PORT/v1` end to end."""
    import os

    from vlmplan.testing import FakeOpenAIServer

    glb, task, cfg = write_yard(tmp_path)
    out = tmp_path / "out"
    key = "sk-test-DO-NOT-LEAK-1234567890"
    env = {**os.environ, "OPENAI_API_KEY": key, "VLMPLAN_CACHE": str(tmp_path / "cache")}
    with FakeOpenAIServer() as server:
        r = run("plan", "--scene", str(glb), "--task", str(task), "--config", str(cfg), "--out", str(out),
                "--vlm", "openai:gpt-4o", "--base-url", server.base_url, env=env)
        calls = len(server.requests)
    assert r.returncode == 0, r.stderr
    plan = json.loads((out / "plan.json").read_text())
    assert plan["vlm"]["backend"].startswith("openai:gpt-4o")
    assert calls >= plan["metrics"]["roadmap_nodes"] and plan["vlm"]["calls"] == calls
    assert plan["vlm"]["prompt_tokens"] > 0
    assert plan["vlm"]["retries"] == plan["vlm"]["api_retries"] == plan["vlm"]["unparsed_answers"] == 0
    # the key is never written anywhere nor printed
    for f in list(out.rglob("*")) + list((tmp_path / "cache").rglob("*")):
        if f.is_file():
            assert key.encode() not in f.read_bytes(), f
    assert key not in r.stdout and key not in r.stderr
    # a replay of the recorded transcript gives the same plan with no server at all
    out2 = tmp_path / "replayed"
    r2 = run("plan", "--scene", str(glb), "--task", str(task), "--config", str(cfg), "--out", str(out2),
             "--vlm", f"replay:{out / 'transcript.jsonl'}", env=env)
    assert r2.returncode == 0, r2.stderr
    replayed = json.loads((out2 / "plan.json").read_text())
    assert replayed["waypoints"] == plan["waypoints"]


def test_summary_warns_about_answers_taken_as_no(tmp_path):
    from types import SimpleNamespace

    from vlmplan.cli import _summary
    from vlmplan.task import POI, Task

    def stub(unparsed):
        return SimpleNamespace(scene=SimpleNamespace(name="yard", n_faces=12), vlm=SimpleNamespace(spec="openai:gpt-4o"),
                               request="fly over the box", task=Task((POI("box", "over"),)),
                               metrics={"steps": 3, "vlm": {"backend": "openai:gpt-4o", "calls": 9,
                                                            "unparsed_answers": unparsed}})

    assert "never parsed" not in _summary(stub(0), tmp_path, 1.0)
    assert "warning: 2 answer(s) came from judge replies that never parsed" in _summary(stub(2), tmp_path, 1.0)
