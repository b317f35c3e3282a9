"""The command line: plan / export / scenes work; a user mistake is one line on stderr and a
non-zero exit, never a traceback."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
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
    (["bench", "route", "--seeds", "2"], "--seeds is for 'vlmplan bench robustness'"),
    (["bench", "robustness", "--vlm", "sim:nope"], "unknown VLM backend"),
    (["bench", "robustness", "--n", "3"], "not for 'vlmplan bench robustness'"),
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
                "--vlm", "openai:gpt-4o", "--base-url", server.base_url, "--segmenter", "ground-truth", env=env)
        calls = server.calls  # chat completions; the one GET /models before any work is free
        checked = [q for q in server.requests if q["method"] == "GET"]
    assert r.returncode == 0, r.stderr
    assert len(checked) == 1 and checked[0]["path"].endswith("/models")
    plan = json.loads((out / "plan.json").read_text())
    assert plan["vlm"]["backend"].startswith("openai:gpt-4o")
    # lazy verification (vlmplan.verify) asks only about the prospects the route visits
    assert 1 <= calls < plan["metrics"]["roadmap_nodes"] and plan["vlm"]["calls"] == calls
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
             "--vlm", f"replay:{out / 'transcript.jsonl'}", "--segmenter", "ground-truth", env=env)
    assert r2.returncode == 0, r2.stderr
    replayed = json.loads((out2 / "plan.json").read_text())
    assert replayed["waypoints"] == plan["waypoints"]


def test_summary_warns_about_answers_taken_as_no(tmp_path):
    from types import SimpleNamespace

    from vlmplan.cli import _summary
    from vlmplan.task import POI, Task

    def stub(unparsed):
        return SimpleNamespace(scene=SimpleNamespace(name="yard", n_faces=12), vlm=SimpleNamespace(spec="openai:gpt-4o"),
                               request="fly over the box", task=Task((POI("box", "over"),)), segmenter="vlm-box",
                               start=None, end=None, warnings=[],
                               metrics={"steps": 3, "vlm": {"backend": "openai:gpt-4o", "calls": 9,
                                                            "unparsed_answers": unparsed}})

    assert "never parsed" not in _summary(stub(0), tmp_path, 1.0)
    assert "warning: 2 answer(s) came from judge replies that never parsed" in _summary(stub(2), tmp_path, 1.0)


def _unannotated_copy(name: str, tmp_path):
    """A built-in scene written as GLB + a sidecar that annotates nothing (a scan, as a user has it)."""
    from vlmplan.scenes import load_scene, save_scene

    twin = load_scene(name)
    glb = save_scene(twin, tmp_path / f"{name}_scan.glb")
    side_path = glb.with_name(glb.stem + ".scene.json")
    side = json.loads(side_path.read_text())
    side["objects"], side["requests"] = {}, []
    side_path.write_text(json.dumps(side))
    return twin, glb


def test_unannotated_scan_plans_with_a_real_judge_and_the_vlm_box_segmenter(tmp_path, capsys):
    """The paper's main use: a mesh without annotations, a real judge (openai:, here against a scripted
    server that answers from a labelling of the scene's annotated twin: a stand-in for a VLM) and
    the vlm-box segmenter. Run in-process (cli.main) so the server's labelling sees the images."""
    from vlmplan.cli import main
    from vlmplan.relations import Box, relation_holds
    from vlmplan.scenes import load_scene
    from vlmplan.testing import OracleServer

    twin, glb = _unannotated_copy("lab", tmp_path)
    assert not load_scene(glb).objects
    out = tmp_path / "out"
    with OracleServer(twin) as server, server.watching():
        code = main(["plan", "--scene", str(glb), "--request", twin.requests[0], "--vlm", "openai:oracle-double",
                     "--base-url", server.base_url, "--segmenter", "vlm-box", "--no-cache", "--out", str(out)])
        assert server.unknown_images == 0
    assert code == 0
    printed = capsys.readouterr().out
    assert "segmenter vlm-box" in printed
    plan = json.loads((out / "plan.json").read_text())
    assert plan["segmenter"] == "vlm-box" and plan["vlm"]["segmenter"] == "vlm-box"
    assert plan["metrics"]["poi_coverage"] is None  # no annotations: nothing to grade against here
    for v in plan["visits"]:  # graded against the twin's annotations, outside the planner
        obj = twin.object(v["poi"])
        p, d = np.array(v["position"]), np.array(v["direction"])
        assert relation_holds(p[None], Box.of(obj), v["relation"])[0], v
        c = obj.center - p
        assert np.degrees(np.arccos(c @ d / np.linalg.norm(c))) <= 25.0, v


def test_ground_truth_segmenter_on_an_unannotated_scan_is_one_line(tmp_path):
    _, glb = _unannotated_copy("lab", tmp_path)
    r = run("plan", "--scene", str(glb), "--request", "look at the door", "--vlm", "openai:gpt-4o",
            "--base-url", "http://127.0.0.1:9/v1", "--segmenter", "ground-truth", "--out", str(tmp_path / "o"))
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert r.stderr.count("\n") == 1 and "ground-truth segmenter needs annotated objects" in r.stderr
    assert not (tmp_path / "o").exists()


def test_real_judge_without_a_segmenter_names_the_choices(tmp_path):
    glb, task, cfg = write_yard(tmp_path)
    env = {**__import__("os").environ, "HF_HUB_CACHE": str(tmp_path / "hub")}
    r = run("plan", "--scene", str(glb), "--task", str(task), "--vlm", "openai:gpt-4o", "--base-url",
            "http://127.0.0.1:9/v1", "--out", str(tmp_path / "o"), env=env)
    assert r.returncode == 2 and "Traceback" not in r.stderr
    assert all(s in r.stderr for s in ("groundedsam:DINO_DIR,SAM_DIR", "vlm-box", "ground-truth"))
