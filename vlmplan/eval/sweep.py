"""Sweeps: many independent runs, on a local process pool or on Ray, resumable.

A sweep is a list of :class:`RunSpec` (plain, picklable) and a module-level function
``fn(spec) -> RunResult`` (picklable by reference, so it runs in a worker process or on a Ray
node). The driver writes each run's result as it finishes, atomically, under
``out/runs/<spec.key>/`` (``result.json``, the table row, and ``plan.json`` when the run made
one); a rerun with the same ``out`` skips every run whose ``result.json`` says ``ok``, so a
killed sweep resumes where it stopped. A run the planner refuses with one line (NoCandidates, an
extraction it cannot make) is a result (``status: refused``, kept by a rerun: the tables count it);
a run that raises anything else is recorded with its one-line error (``status: failed``) and the
sweep goes on; failed runs are tried again by the next rerun.

Workers write nothing themselves: results travel back to the driver, so a Ray cluster needs no
shared disk. VLM replies of prompted backends are cached on disk by the backend (the
``cache`` directory of each spec, default ``$VLMPLAN_CACHE``) and reused by every run and worker
that can see that directory.
"""

from __future__ import annotations

import json
import os
import re
import tempfile
import traceback
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Literal

from ..errors import ConfigError

FINISHED = ("ok", "refused")
"""Row statuses a rerun keeps (a refusal is the planner's answer; a failure is tried again)."""

Executor = Literal["local", "ray"]
EXECUTORS = ("local", "ray")


@dataclass(frozen=True)
class RunSpec:
    """One run of a sweep: a scene, a request, a variant, a seed and a judge."""

    scene: str
    """Built-in scene name or mesh path (loaded by the worker)."""
    scene_label: str
    """Short name of the scene for directories and tables."""
    request_id: str
    """Short name of the request (``builtin-0``, ``task-<stem>``, ``gen-03``)."""
    variant: str
    """Ablation variant or baseline name."""
    seed: int
    """Roadmap / judge seed."""
    vlm: str
    """Judge spec (``oracle``, ``sim:gpt-4o``, ``openai:gpt-4o``, ...)."""
    request: str | None = None
    """The request text, or None with a task."""
    task: dict | None = None
    """A task (``Task.to_dict()``) given instead of a request, or None."""
    intended: dict | None = None
    """The task a generated request was written from (for the record), or None."""
    config: dict = field(default_factory=dict)
    """``PlanConfig.from_dict`` overrides of the base configuration."""
    segmenter: str | None = None
    """Segmenter spec, or None for the judge's default."""
    cache: str | None = None
    """Disk cache directory for prompted backends' replies (None: the backend's default)."""

    @property
    def key(self) -> str:
        """``<scene>/<request>/<variant>/<seed>``: the run's directory under ``out/runs``."""
        return "/".join((slug(self.scene_label), slug(self.request_id), slug(self.variant), str(self.seed)))

    def identity(self) -> dict:
        return asdict(self)


@dataclass
class RunResult:
    """What a run sends back: its table row and, when it made one, the plan file's content."""

    row: dict
    plan: dict | None = None


@dataclass(frozen=True)
class SweepConfig:
    """How a sweep runs."""

    executor: Executor = "local"
    """``local``: a process pool on this machine; ``ray``: Ray tasks."""
    workers: int = 1
    """Local worker processes (1: run in this process, one run at a time)."""
    address: str | None = None
    """Ray: the cluster to join (``auto``, ``ray://host:10001``); None starts a local instance
    (or uses the one this process already started)."""
    ray_cpus_per_run: float = 1.0
    """Ray: CPUs reserved per run."""
    progress: bool = True
    """A progress bar over runs."""

    def __post_init__(self):
        if self.executor not in EXECUTORS:
            raise ConfigError(f"unknown executor {self.executor!r}; valid: {', '.join(EXECUTORS)}")
        if int(self.workers) < 1:
            raise ConfigError(f"workers must be >= 1, got {self.workers}")


@dataclass
class SweepReport:
    """The outcome: every run's row (finished before or now), and counts."""

    rows: list[dict]
    ran: int
    skipped: int
    failed: int


def slug(text: str) -> str:
    """A file-name-safe short form of ``text``."""
    s = re.sub(r"[^A-Za-z0-9._+=-]+", "_", str(text)).strip("_")
    return s[:80] or "_"


def write_json_atomic(path: Path, data) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".tmp")
    with os.fdopen(fd, "w") as f:
        json.dump(data, f, indent=1, default=_json_default)
    os.replace(tmp, path)


def _json_default(x):
    try:
        import numpy as np

        if isinstance(x, np.ndarray):
            return x.tolist()
        if isinstance(x, (np.floating, np.integer, np.bool_)):
            return x.item()
    except ImportError:  # pragma: no cover
        pass
    return str(x)


def result_path(out: Path, spec: RunSpec) -> Path:
    return Path(out) / "runs" / spec.key / "result.json"


def finished_row(out: Path, spec: RunSpec) -> dict | None:
    """The row of a run already finished (planned or refused) under ``out``, else None."""
    try:
        row = json.loads(result_path(out, spec).read_text())
    except (FileNotFoundError, json.JSONDecodeError):
        return None
    return row if row.get("status") in FINISHED else None


def base_row(spec: RunSpec) -> dict:
    return {"scene": spec.scene_label, "request": spec.request_id, "variant": spec.variant, "seed": spec.seed,
            "vlm": spec.vlm}


def error_line(e: BaseException) -> str:
    """``Type: first line of the message``: an error as a row records it."""
    return f"{type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''}".strip()


def guarded(fn: Callable[[RunSpec], RunResult], spec: RunSpec) -> RunResult:
    """``fn(spec)``, with any error turned into a failed row carrying its one-line message."""
    try:
        res = fn(spec)
        res.row = {**base_row(spec), "status": "ok", "error": "", **res.row}  # "refused" rows say so themselves
        return res
    except Exception as e:  # noqa: BLE001: a failed run is recorded, the sweep goes on
        return RunResult({**base_row(spec), "status": "failed", "error": error_line(e),
                          "traceback": traceback.format_exc(limit=4)})


def _record(out: Path, spec: RunSpec, res: RunResult) -> dict:
    d = result_path(out, spec).parent
    if res.plan is not None:
        write_json_atomic(d / "plan.json", res.plan)
    write_json_atomic(d / "result.json", {**res.row, "spec": spec.identity()})
    return res.row


def run_sweep(specs: Sequence[RunSpec], fn: Callable[[RunSpec], RunResult], out: str | Path,
              config: SweepConfig = SweepConfig(), desc: str = "runs") -> SweepReport:
    """Run every spec not finished under ``out`` with ``fn``; rows in the order of ``specs``."""
    out = Path(out)
    keys = [s.key for s in specs]
    dup = sorted({k for k in keys if keys.count(k) > 1})
    if dup:
        raise ConfigError(f"two runs share the directory {dup[0]!r}; give requests distinct names")
    rows: dict[str, dict] = {}
    todo = []
    for s in specs:
        row = finished_row(out, s)
        if row is None:
            todo.append(s)
        else:
            rows[s.key] = row
    bar = _bar(len(specs), config.progress, desc)
    if bar is not None:
        bar.update(len(specs) - len(todo))
    failed = 0
    try:
        runner = {"local": _run_local, "ray": _run_ray}[config.executor]
        for spec, res in runner(todo, fn, config):
            rows[spec.key] = _record(out, spec, res)
            failed += res.row.get("status") not in FINISHED
            if bar is not None:
                bar.update(1)
                bar.set_postfix(failed=failed)
    finally:
        if bar is not None:
            bar.close()
    return SweepReport([rows[s.key] for s in specs if s.key in rows], len(todo), len(specs) - len(todo), failed)


def _run_local(todo, fn, config: SweepConfig):
    if config.workers == 1 or len(todo) <= 1:
        for spec in todo:
            yield spec, guarded(fn, spec)
        return
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor, as_completed
    from concurrent.futures.process import BrokenProcessPool

    pending = list(todo)
    for attempt in range(2):  # a pool whose worker died (killed, out of memory) is started once more
        with ProcessPoolExecutor(config.workers, mp_context=mp.get_context("spawn")) as pool:
            futures = {pool.submit(guarded, fn, s): s for s in pending}
            done = set()
            try:
                for f in as_completed(futures):
                    done.add(futures[f].key)
                    yield futures[f], f.result()
            except BrokenProcessPool:
                pending = [s for s in pending if s.key not in done]
                if attempt == 1:
                    for s in pending:
                        yield s, RunResult({**base_row(s), "status": "failed",
                                            "error": "BrokenProcessPool: a worker process died (rerun to retry)"})
                continue
        return


def _run_ray(todo, fn, config: SweepConfig):
    if not todo:
        return
    try:
        import ray
    except ImportError:
        raise ConfigError("--executor ray needs Ray: pip install 'vlmplan[ray]'") from None
    started = False
    if not ray.is_initialized():
        ray.init(address=config.address, include_dashboard=False, log_to_driver=False, ignore_reinit_error=True)
        started = True
    try:
        remote = ray.remote(num_cpus=config.ray_cpus_per_run, max_retries=1)(guarded)
        refs = {remote.remote(fn, s): s for s in todo}
        waiting = list(refs)
        while waiting:
            ready, waiting = ray.wait(waiting, num_returns=1)
            for r in ready:
                spec = refs[r]
                try:
                    res = ray.get(r)
                except Exception as e:  # noqa: BLE001: a worker that died is a failed run
                    res = RunResult({**base_row(spec), "status": "failed",
                                     "error": f"{type(e).__name__}: {str(e).splitlines()[0] if str(e) else ''}"})
                yield spec, res
    finally:
        if started:
            ray.shutdown()


def _bar(total: int, enabled: bool, desc: str):
    if not enabled or total == 0:
        return None
    from tqdm.auto import tqdm

    return tqdm(total=total, desc=desc)
