"""The `vlmplan` command: demo, plan, scenes, export, bench.

A user mistake prints one line on stderr and exits with status 2; it never shows a traceback.
"""

from __future__ import annotations

import argparse
import dataclasses
import sys
import time
from pathlib import Path

import numpy as np

from .errors import VlmplanError

DEMO_SCENE = "harbor"


def _parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="vlmplan", description="Language-guided inspection planning.")
    sub = p.add_subparsers(dest="command", required=True)

    d = sub.add_parser("demo", help="plan a built-in scene with the offline oracle judge")
    d.add_argument("--out", default="out/demo", help="output directory (default out/demo)")
    d.add_argument("--scene", default=DEMO_SCENE, help=f"built-in scene (default {DEMO_SCENE})")
    d.add_argument("--seed", type=int, default=0)

    pl = sub.add_parser("plan", help="plan an inspection flight")
    pl.add_argument("--scene", required=True, help="built-in scene name or a mesh / point-cloud path")
    g = pl.add_mutually_exclusive_group(required=True)
    g.add_argument("--request", help="the inspection request, in words")
    g.add_argument("--task", help="a task file (JSON or YAML) instead of a request")
    pl.add_argument("--vlm", default="oracle", help="backend spec: oracle, sim:gpt-4o, openai:gpt-4o, hf:PATH, replay:FILE")
    pl.add_argument("--base-url", help="OpenAI-compatible server URL (vLLM, Ollama, LM Studio)")
    pl.add_argument("--adapter", help="LoRA adapter directory for hf: backends")
    pl.add_argument("--vlm-opt", action="append", default=[], metavar="KEY=VALUE",
                    help="backend option, repeatable (e.g. dtype=bfloat16, concurrency=4, max_pixels=401408)")
    pl.add_argument("--segmenter", help="segmenter spec: ground-truth (annotated scenes), groundedsam[:DINO_DIR,SAM_DIR], "
                    "vlm-box (default: ground-truth for oracle/sim judges, groundedsam for real ones)")
    pl.add_argument("--on-parse-failure", choices=("no", "raise"), default=None,
                    help="a judge reply that never parses: count it as 'no' and go on (default) or stop")
    pl.add_argument("--one-viewpoint-per-poi", action="store_true",
                    help="give every POI its own viewpoint (by default a waypoint may serve several and the flight turns there)")
    pl.add_argument("--no-cache", action="store_true", help="do not cache VLM replies on disk")
    pl.add_argument("--out", default="out/plan", help="output directory (default out/plan)")
    pl.add_argument("--seed", type=int, default=0)
    pl.add_argument("--config", help="a PlanConfig file (JSON or YAML), e.g. {roadmap: {n_samples: 400}}")
    pl.add_argument("--ablation", default="full", help="full, no_smoothing, no_simplify_no_smoothing, "
                    "low_resolution, paper_mode")

    sub.add_parser("scenes", help="list the built-in scenes")

    e = sub.add_parser("export", help="export a plan for a flight stack")
    e.add_argument("plan", help="plan.json (or its directory)")
    e.add_argument("--format", required=True, help="qgc, tello, csv or json")
    e.add_argument("--out", help="output file (default beside the plan)")
    e.add_argument("--origin", help="lat,lon,alt of the local frame origin (qgc)")

    b = sub.add_parser("bench", help="benchmarks, printed as figures and ratios")
    b.add_argument("what", nargs="?", default="all", help="route, trajopt, render, all, builtins (every built-in "
                   "request planned with the oracle and graded per POI), calls, vlm or plan (docs/experiments.md)")
    b.add_argument("--scene", action="append", default=None, help="builtins: only these scenes (repeatable)")
    b.add_argument("--samples", type=int, default=None, help="builtins: roadmap samples (default 800)")
    b.add_argument("--out", default=None, help="builtins: also write the table as CSV here")
    return p


def main(argv: list[str] | None = None) -> int:
    args = _parser().parse_args(argv)
    try:
        return {"demo": _demo, "plan": _plan, "scenes": _scenes, "export": _export, "bench": _bench}[args.command](args)
    except VlmplanError as e:
        print(f"vlmplan: error: {e}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("vlmplan: interrupted (VLM replies so far are cached; rerun to resume)", file=sys.stderr)
        return 130


def _summary(plan, out: Path, seconds: float) -> str:
    from .viz.figures import format_metrics

    lines = [f"scene {plan.scene.name} ({plan.scene.n_faces:,} triangles); judge {plan.vlm.spec}; "
             f"segmenter {plan.segmenter}",
             f"request: {plan.request or '(task file)'}", f"task: {plan.task.describe()}", _ends(plan),
             "", format_metrics(plan.metrics), "",
             f"wrote {out}/plan.json, scene.html, plan.png, profiles.png, judge_heatmap.png, keyframes/ "
             f"in {seconds:.1f} s"]
    if plan.vlm.spec in ("oracle",) or plan.vlm.spec.startswith("sim:"):
        lines.append(f"note: answers came from the {plan.vlm.spec} judge (ground truth"
                     f"{' + simulated errors' if plan.vlm.spec.startswith('sim:') else ''}), not from a real VLM")
    for w in plan.warnings:
        lines.append(f"warning: {w}")
    unparsed = plan.metrics.get("vlm", {}).get("unparsed_answers", 0)
    if unparsed:
        lines.append(f"warning: {unparsed} answer(s) came from judge replies that never parsed and were taken "
                     "as 'no' (plan.json vlm.unparsed_answers; on_parse_failure='raise' stops instead)")
    return "\n".join(lines)


def _ends(plan) -> str:
    def one(p, what):
        if p is None:
            return f"free {what}"
        home = plan.scene.home is not None and np.allclose(p, plan.scene.home)
        return f"{what} at {'the scene home ' if home else ''}({', '.join(f'{x:g}' for x in np.round(p, 2))})"
    return f"flight: {one(plan.start, 'take-off')}, {one(plan.end, 'landing')}"


def _demo(args) -> int:
    from .pipeline import PlanConfig, plan
    from .scenes import load_scene

    t0 = time.perf_counter()
    scene = load_scene(args.scene)
    if not scene.requests:
        raise VlmplanError(f"scene {scene.name!r} has no example request")
    p = plan(scene, request=scene.requests[0], vlm="oracle", config=PlanConfig(), seed=args.seed)
    out = Path(args.out)
    p.save(out)
    print(_summary(p, out, time.perf_counter() - t0))
    return 0


def _plan(args) -> int:
    from .pipeline import PlanConfig, load_config, plan
    from .scenes import load_scene
    from .task import load_task
    from .vlm import make_vlm

    t0 = time.perf_counter()
    config = load_config(args.config) if args.config else PlanConfig()
    config = config.ablation(args.ablation)
    scene = load_scene(args.scene)
    opts = {}
    if args.base_url:
        if not args.vlm.startswith("openai:"):
            raise VlmplanError("--base-url is for openai: backends (e.g. --vlm openai:Qwen2.5-VL-7B-Instruct)")
        opts["base_url"] = args.base_url
    if args.adapter:
        if not args.vlm.startswith("hf:"):
            raise VlmplanError("--adapter is for hf: backends")
        opts["adapter"] = args.adapter
    if args.vlm.startswith("sim:"):
        opts["seed"] = args.seed
    if args.on_parse_failure:
        if args.vlm.partition(":")[0] not in ("openai", "hf", "replay"):
            raise VlmplanError("--on-parse-failure is for judges that reply in text (openai:, hf:, replay:)")
        opts["on_parse_failure"] = args.on_parse_failure
    if args.one_viewpoint_per_poi:
        config = dataclasses.replace(config, one_viewpoint_per_poi=True)
    for kv in args.vlm_opt:
        key, sep, value = kv.partition("=")
        if not sep or not key:
            raise VlmplanError(f"--vlm-opt takes KEY=VALUE, got {kv!r}")
        opts[key.strip()] = _literal(value.strip())
    vlm = make_vlm(args.vlm, cache=False if args.no_cache else None, **opts)
    task = load_task(args.task) if args.task else None
    p = plan(scene, request=args.request, task=task, vlm=vlm, config=config, seed=args.seed, segmenter=args.segmenter)
    out = Path(args.out)
    p.save(out)
    print(_summary(p, out, time.perf_counter() - t0))
    return 0


def _literal(value: str):
    """'4' -> 4, '0.5' -> 0.5, 'true' -> True, anything else stays a string."""
    low = value.lower()
    if low in ("true", "false"):
        return low == "true"
    for cast in (int, float):
        try:
            return cast(value)
        except ValueError:
            pass
    return value


def _scenes(args) -> int:
    from .scenes import load_scene, scene_entry, scene_names

    for name in scene_names():
        try:
            s = load_scene(name)
            print(f"{name:12s} {s.n_faces:>9,} triangles  {scene_entry(name).description}")
            print(f"{'':12s} objects: {', '.join(s.object_names)}")
        except VlmplanError as e:
            print(f"{name:12s} unavailable: {e}")
    return 0


def _export(args) -> int:
    from .errors import ExportError
    from .export import export_plan

    src = Path(args.plan)
    if src.is_dir():
        src = src / "plan.json"
    if not src.exists():
        raise ExportError(f"plan file not found: {src}")
    opts = {}
    if args.origin:
        if args.format != "qgc":
            raise ExportError("--origin is for --format qgc")
        opts["origin"] = args.origin
    path = export_plan(src, args.format, out=args.out, **opts)
    print(f"wrote {path}")
    return 0


def _bench(args) -> int:
    from .experiments import bench

    valid = ("route", "trajopt", "render", "all", "builtins", "calls", "vlm", "plan")
    if args.what not in valid:
        raise VlmplanError(f"unknown benchmark {args.what!r}; valid: {', '.join(valid)}")
    if args.what == "builtins":
        from .experiments import builtins
        from .scenes import scene_names

        for s in args.scene or ():
            if s not in scene_names():
                raise VlmplanError(f"unknown built-in scene {s!r}; valid: {', '.join(scene_names())}")
        if args.samples is not None and args.samples < 1:
            raise VlmplanError(f"--samples must be >= 1, got {args.samples}")
        rows = builtins.run_builtins(args.scene, args.samples)
        if args.out:
            Path(args.out).parent.mkdir(parents=True, exist_ok=True)
            Path(args.out).write_text(builtins.to_csv(rows))
        print(builtins.format_table(rows))
        return 0
    if args.what in ("calls", "vlm", "plan"):  # vlmplan.experiments.bench.run_named checks its own options
        print(bench.run_named(args.what, scenes=args.scene, n_samples=args.samples, out=args.out))
        return 0
    print(bench.run(args.what))
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
