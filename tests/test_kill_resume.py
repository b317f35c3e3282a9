"""kill -9, then rerun: a plan killed 20 times at random points and a soak sweep killed 5 times re-pay
no call to a local OpenAI-compatible server, leave no half-written file, and end with the plan a
run that was never killed makes.

The runs are real processes, forked from a warm forkserver (tests/kill_helpers.py preloads the
heavy modules), killed with SIGKILL:

* at a random call: the server kills the client when the k-th new request arrives, before it
  answers (the request is never delivered, so asking it again pays nothing twice); judge calls
  go one at a time (``concurrency=1``), so every reply delivered before the kill has been cached;
* at a random time before the first call (loading, the roadmap, the first renders);
* at a random time while the plan's files are being saved.

"Paid" is a reply the server wrote out whole; re-paid is a prompt whose reply was delivered twice.
"""

from __future__ import annotations

import json
import multiprocessing as mp
import os
import signal
import sys
import threading
import time
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
import kill_helpers  # noqa: E402
from plan_scene import write_yard  # noqa: E402

from vlmplan.atomic import TMP_PREFIX  # noqa: E402
from vlmplan.testing import FakeOpenAIServer  # noqa: E402

KEY = "sk-canary-KILL-9-do-not-leak-0123456789"
KILLS = 20


class Killer:
    """The server's on_request hook: kills the armed child when its k-th chat request arrives."""

    def __init__(self):
        self.lock = threading.Lock()
        self.armed = threading.Event()
        self.pid = None
        self.kill_at = None
        self.count = 0
        self.killed = 0

    def arm(self, pid: int, kill_at: int | None) -> None:
        with self.lock:
            self.pid, self.kill_at, self.count = pid, kill_at, 0
        self.armed.set()

    def __call__(self, record: dict):
        self.armed.wait(30)
        with self.lock:
            self.count += 1
            hit = self.pid is not None and self.kill_at is not None and self.count == self.kill_at
            if hit:
                os.kill(self.pid, signal.SIGKILL)
                self.pid, self.killed = None, self.killed + 1
                record["killed"] = True
        return False if hit else None


@pytest.fixture(scope="module")
def ctx():
    c = mp.get_context("forkserver")
    c.set_forkserver_preload(["kill_helpers"])
    return c


@pytest.fixture(scope="module")
def server():
    killer = Killer()
    with FakeOpenAIServer(judge_rule=kill_helpers.judge_rule, on_request=killer) as s:
        s.killer = killer
        yield s


def _delivered(server) -> Counter:
    return Counter(kill_helpers.prompt_id(r) for r in server.requests if r.get("delivered")
                   and r["path"].endswith("/chat/completions"))


def _child(ctx, argv, env, log):
    p = ctx.Process(target=kill_helpers.run_cli, args=(argv, env, str(log)))
    p.start()
    return p


def _plan_argv(tmp: Path, url: str, out: Path) -> list[str]:
    glb, task, cfg = write_yard(tmp)
    cfg.write_text(json.dumps({"roadmap": {"n_samples": 100, "spacing_frac": 0.08},  # every node judged: many calls
                               "perceive": {"render_size": 32, "gate": False, "lazy": False},
                               "trajectory_samples": 100, "keyframe_size": [48, 32]}))
    return ["plan", "--scene", str(glb), "--task", str(task), "--config", str(cfg), "--vlm", "openai:gpt-4o",
            "--base-url", url, "--segmenter", "ground-truth", "--vlm-opt", "concurrency=1", "--seed", "7",
            "--out", str(out)]


def _plan_fields(out: Path) -> tuple:
    p = json.loads((out / "plan.json").read_text())
    return p["waypoints"], p["trajectory"]["bezier"], p["trajectory"]["position"], p["visits"]


def test_a_plan_killed_twenty_times_repays_nothing(ctx, server, tmp_path):
    rng = np.random.default_rng(15)
    env = {"OPENAI_API_KEY": KEY, "VLMPLAN_CACHE": str(tmp_path / "cache")}
    killer = server.killer

    # the plan a run that is never killed makes (its own cache), and how many calls it pays
    ref_out = tmp_path / "reference"
    argv = _plan_argv(tmp_path, server.base_url, ref_out)
    t0 = time.perf_counter()
    p = _child(ctx, argv, {**env, "VLMPLAN_CACHE": str(tmp_path / "ref-cache")}, tmp_path / "ref.log")
    killer.arm(p.pid, None)
    p.join(600)
    ref_seconds = time.perf_counter() - t0
    assert p.exitcode == 0, (tmp_path / "ref.log").read_text()
    n_calls = sum(_delivered(server).values())
    assert n_calls >= 40 and max(_delivered(server).values()) == 1
    server.requests.clear()

    out = tmp_path / "out"
    argv = _plan_argv(tmp_path, server.base_url, out)
    kinds = ["call"] * 14 + ["early"] * 3 + ["saving"] * 3
    first_call_s = []
    kills, attempts = Counter(), 0
    while sum(kills.values()) < KILLS and attempts < 60:
        kind = kinds[sum(kills.values())]
        remaining = n_calls - len(_delivered(server))
        attempts += 1
        log = tmp_path / f"run{attempts}.log"
        if kind == "call" and remaining < 2:
            kind = "saving"
        before = killer.killed
        t0 = time.perf_counter()
        if kind == "call":  # the k-th new request: spread the kills over the calls that are left
            left = max(1, kinds.count("call") - kills["call"])
            k = int(rng.integers(1, max(2, min(remaining, 2 * remaining // left)) + 1))
            p = _child(ctx, argv, env, log)
            killer.arm(p.pid, k)
            p.join(600)
            assert killer.killed == before + 1 and p.exitcode == -signal.SIGKILL, log.read_text()
        else:
            p = _child(ctx, argv, env, log)
            killer.arm(p.pid, None)
            if kind == "early":
                time.sleep(rng.uniform(0.05, max(0.1, min(first_call_s or [1.0]))))
            else:  # while saving: once the staging folder appears, a random moment later
                while p.is_alive() and not any(x.name.startswith(TMP_PREFIX) for x in out.glob("*")):
                    time.sleep(0.005)
                time.sleep(rng.uniform(0.0, 0.6))
            os.kill(p.pid, signal.SIGKILL)
            p.join(600)
            if p.exitcode != -signal.SIGKILL:  # it finished before the kill landed: not a kill
                continue
        first_call_s.append(time.perf_counter() - t0)
        kills[kind] += 1
        assert kill_helpers.incomplete_files(out) == [] if out.exists() else True  # complete files or none

    assert sum(kills.values()) == KILLS, kills
    p = _child(ctx, argv, env, tmp_path / "final.log")
    killer.arm(p.pid, None)
    p.join(600)
    assert p.exitcode == 0, (tmp_path / "final.log").read_text()

    paid = _delivered(server)
    repaid = sum(n - 1 for n in paid.values())
    print(f"\nkills {dict(kills)}; calls paid {sum(paid.values())} (clean run {n_calls}); re-paid {repaid}; "
          f"clean run {ref_seconds:.1f} s")
    assert repaid == 0
    assert sum(paid.values()) == n_calls  # exactly what a run that was never killed pays
    assert _plan_fields(out) == _plan_fields(ref_out)  # the same waypoints and trajectory
    assert kill_helpers.incomplete_files(out) == []
    for f in [*tmp_path.rglob("*")]:  # the key is in no file, log, transcript, cache entry or plan
        if f.is_file():
            assert KEY.encode() not in f.read_bytes(), f


def test_a_soak_sweep_killed_five_times_repays_nothing(ctx, server, tmp_path):
    rng = np.random.default_rng(5)
    server.requests.clear()
    out = tmp_path / "soak"
    env = {"OPENAI_API_KEY": KEY, "VLMPLAN_CACHE": str(tmp_path / "cache")}
    argv = ["bench", "soak", "--n", "3", "--scene", "lab", "--samples", "40", "--vlm", "openai:gpt-4o",
            "--base-url", server.base_url, "--segmenter", "ground-truth", "--vlm-opt", "concurrency=1",
            "--replan-every", "3", "--out", str(out)]
    killer = server.killer
    kills = attempts = 0
    while kills < 5 and attempts < 20:
        attempts += 1
        before = killer.killed
        p = _child(ctx, argv, env, tmp_path / f"soak{attempts}.log")
        killer.arm(p.pid, int(rng.integers(1, 4)))  # about 5 calls a plan here (gated, lazy judging)
        p.join(600)
        if p.exitcode == 0:
            break  # everything was done before the k-th call
        assert killer.killed == before + 1 and p.exitcode == -signal.SIGKILL
        kills += 1
        assert kill_helpers.incomplete_files(out) == [] if out.exists() else True
    assert kills == 5
    p = _child(ctx, argv, env, tmp_path / "soak-final.log")
    killer.arm(p.pid, None)
    p.join(600)
    log = (tmp_path / "soak-final.log").read_text()
    assert p.exitcode in (0, 1), log  # 1: a check failed (reported); a crash or an error would be 2 or 3
    assert "soak: 3 plans" in log and "crashed 0" in log
    assert sorted(x.name for x in out.glob("plan_*.json")) == [f"plan_{i:05d}.json" for i in range(3)]
    paid = _delivered(server)
    print(f"\nsoak kills {kills}; calls paid {sum(paid.values())}; re-paid {sum(n - 1 for n in paid.values())}")
    assert max(paid.values()) == 1  # no prompt paid twice
