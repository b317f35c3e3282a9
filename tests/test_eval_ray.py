"""The Ray executor on a local instance (started once for the module): a tiny ablation and a
win-rate sweep give the same files as the local executor, and resume works the same way."""

from __future__ import annotations

import csv
import json
import sys
from pathlib import Path

import pytest

ray = pytest.importorskip("ray")

from vlmplan.eval.ablate import ablate  # noqa: E402
from vlmplan.eval.sweep import SweepConfig  # noqa: E402
from vlmplan.eval.winrate import winrate  # noqa: E402

sys.path.insert(0, str(Path(__file__).parent))
from plan_scene import write_yard  # noqa: E402

SMALL = {"roadmap": {"n_samples": 150, "spacing_frac": 0.09}, "perceive": {"render_size": 64}, "refine_rounds": 1}
RAY = SweepConfig(executor="ray", progress=False)


@pytest.fixture(scope="module")
def local_ray():
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


def test_ablate_on_ray_writes_rows_and_resumes(local_ray, tmp_path):
    glb, task, _ = write_yard(tmp_path)
    rep = ablate([str(glb)], "sim:gpt-4o", tmp_path / "out", variants=("full",), task_file=str(task),
                 config=SMALL, sweep=RAY)
    assert (rep.ran, rep.failed) == (1, 0)
    rows = list(csv.DictReader((tmp_path / "out/ablation.csv").open()))
    assert [(r["variant"], r["status"]) for r in rows] == [("full", "ok")]
    assert json.loads((tmp_path / "out/runs/yard/task-task/full/0/plan.json").read_text())["version"] == 1
    again = ablate([str(glb)], "sim:gpt-4o", tmp_path / "out", variants=("full",),
                   task_file=str(task), config=SMALL, sweep=RAY)
    assert (again.ran, again.skipped) == (0, 1)


def test_winrate_on_ray_oracle_is_perfect(local_ray, tmp_path):
    glb, _, _ = write_yard(tmp_path)
    res = winrate(["oracle"], [str(glb)], tmp_path / "wr", n_samples=4, render_size=64, extraction=3, sweep=RAY)
    assert all(res["oracle"][r]["rate"] == 1.0 for r in ("over", "in_front", "around"))
    assert (tmp_path / "wr/winrate.md").exists()
