"""The sweep runner: results written per run, resume skips finished runs, failures are recorded
and the sweep goes on, a local process pool gives the same rows, and a killed `vlmplan ablate`
resumes without redoing finished runs."""

from __future__ import annotations

import csv
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from vlmplan.eval.sweep import RunResult, RunSpec, SweepConfig, run_sweep

sys.path.insert(0, str(Path(__file__).parent))
from plan_scene import write_yard  # noqa: E402

CALLS = Path(os.environ.get("TMPDIR", "/tmp")) / f"vlmplan-sweep-calls-{os.getpid()}"


def square(spec: RunSpec) -> RunResult:
    """A stand-in run: fails for seed 3, else a row and a plan; counts calls in a file."""
    with open(spec.config["calls"], "a") as f:
        f.write(f"{spec.seed}\n")
    if spec.seed == 3:
        raise ValueError("seed three is unlucky\nsecond line")
    return RunResult({"distance": float(spec.seed ** 2)}, {"version": 1, "seed": spec.seed})


def _specs(calls: Path, seeds=range(5)):
    return [RunSpec("lab", "lab", "r0", "full", s, "oracle", config={"calls": str(calls)}) for s in seeds]


def test_results_resume_and_failures(tmp_path):
    calls = tmp_path / "calls"
    rep = run_sweep(_specs(calls), square, tmp_path / "out", SweepConfig(progress=False))
    assert (rep.ran, rep.skipped, rep.failed) == (5, 0, 1)
    bad = json.loads((tmp_path / "out/runs/lab/r0/full/3/result.json").read_text())
    assert bad["status"] == "failed" and bad["error"] == "ValueError: seed three is unlucky"
    assert json.loads((tmp_path / "out/runs/lab/r0/full/2/plan.json").read_text())["seed"] == 2
    assert [r["distance"] for r in rep.rows if r["status"] == "ok"] == [0.0, 1.0, 4.0, 16.0]
    rep2 = run_sweep(_specs(calls), square, tmp_path / "out", SweepConfig(progress=False))
    assert (rep2.ran, rep2.skipped) == (1, 4)  # only the failed run is tried again
    assert calls.read_text().split() == ["0", "1", "2", "3", "4", "3"]


def refusing(spec: RunSpec) -> RunResult:
    """A stand-in run the planner refuses for seed 1 (a result with one line), else plans."""
    with open(spec.config["calls"], "a") as f:
        f.write(f"{spec.seed}\n")
    if spec.seed == 1:
        return RunResult({"status": "refused", "error": "NoCandidates: no roadmap node sees POI 'x'"})
    return RunResult({"distance": 1.0})


def test_a_refusal_is_a_result_that_a_rerun_keeps(tmp_path):
    calls = tmp_path / "calls"
    rep = run_sweep(_specs(calls, range(3)), refusing, tmp_path / "out", SweepConfig(progress=False))
    assert [r["status"] for r in rep.rows] == ["ok", "refused", "ok"] and rep.failed == 0
    assert rep.rows[1]["error"].startswith("NoCandidates")
    rep2 = run_sweep(_specs(calls, range(3)), refusing, tmp_path / "out", SweepConfig(progress=False))
    assert (rep2.ran, rep2.skipped) == (0, 3) and [r["status"] for r in rep2.rows] == ["ok", "refused", "ok"]
    assert calls.read_text().split() == ["0", "1", "2"]


def test_local_pool_gives_the_same_rows(tmp_path):
    calls = tmp_path / "calls"
    rep = run_sweep(_specs(calls, range(4)), square, tmp_path / "out", SweepConfig(workers=2, progress=False))
    assert [r["status"] for r in rep.rows] == ["ok", "ok", "ok", "failed"]
    assert [r.get("distance") for r in rep.rows[:3]] == [0.0, 1.0, 4.0]


def test_two_runs_in_one_directory_is_an_error(tmp_path):
    from vlmplan.errors import ConfigError

    with pytest.raises(ConfigError, match="share the directory"):
        run_sweep(_specs(tmp_path / "c", [1, 1]), square, tmp_path / "out", SweepConfig(progress=False))


def test_killed_ablate_resumes_without_redoing_finished_runs(tmp_path):
    glb, task, _ = write_yard(tmp_path)
    cfg = tmp_path / "small.json"
    cfg.write_text(json.dumps({"roadmap": {"n_samples": 150, "spacing_frac": 0.09}, "perceive": {"render_size": 64},
                               "refine_rounds": 1}))
    out = tmp_path / "abl"
    args = ["ablate", "--vlm", "sim:gpt-4o", "--scene", str(glb), "--task", str(task), "--config", str(cfg),
            "--variants", "full,no_smoothing,no_simplify_no_smoothing", "--out", str(out)]
    proc = subprocess.Popen([sys.executable, "-m", "vlmplan.cli", *args], stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, start_new_session=True)
    first = out / "runs/yard/task-task/full/0/result.json"
    deadline = time.monotonic() + 300
    while not first.exists() and proc.poll() is None and time.monotonic() < deadline:
        time.sleep(0.2)
    os.killpg(proc.pid, signal.SIGKILL)
    proc.wait()
    assert first.exists(), "the first run never finished"
    before = {p: p.stat().st_mtime_ns for p in out.glob("runs/**/result.json")}
    from vlmplan.cli import main

    assert main(args) == 0
    for p, t in before.items():
        assert p.stat().st_mtime_ns == t  # finished runs were not redone
    rows = list(csv.DictReader((out / "ablation.csv").open()))
    assert sorted(r["variant"] for r in rows) == ["full", "no_simplify_no_smoothing", "no_smoothing"]
    assert all(r["status"] == "ok" for r in rows)
