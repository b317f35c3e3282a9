"""The evaluation's command-line subcommands (``vlmplan winrate | ablate | baselines``): argument
checking before any work, then the sweeps of :mod:`.winrate`, :mod:`.ablate`, :mod:`.baselines`."""

from __future__ import annotations

from pathlib import Path

from ..errors import ConfigError


def _sweep(args):
    from .sweep import SweepConfig

    if args.address and args.executor != "ray":
        raise ConfigError("--address is for --executor ray")
    return SweepConfig(executor=args.executor, workers=args.workers, address=args.address, progress=True)


def _config(args) -> dict:
    from ..fileio import read_mapping_file

    cfg = dict(read_mapping_file(args.config, ConfigError, "config") or {}) if args.config else {}
    if args.samples is not None:
        cfg["roadmap"] = {**cfg.get("roadmap", {}), "n_samples": int(args.samples)}
    from ..plan_config import PlanConfig

    PlanConfig.from_dict(cfg)  # one clear error before any work
    return cfg


def _check_common(args) -> None:
    from ..vlm import make_vlm

    for v in args.vlm:  # a typo in a ground-truth judge's spec fails here, before any work
        if v.partition(":")[0] in ("oracle", "sim"):
            make_vlm(v)
    for s in args.scene:
        if ("/" in s or "." in Path(s).name) and not Path(s).exists():
            raise ConfigError(f"scene file not found: {s}")
    if getattr(args, "task", None) and not Path(args.task).exists():
        raise ConfigError(f"task file not found: {args.task}")
    if getattr(args, "requests", None) is not None and args.requests < 1:
        raise ConfigError(f"--requests must be >= 1, got {args.requests}")


def winrate_command(args) -> int:
    from .winrate import winrate

    _check_common(args)
    if args.samples < 1:
        raise ConfigError(f"--samples must be >= 1, got {args.samples}")
    res = winrate(args.vlm, args.scene, args.out, n_samples=args.samples, seed=args.seed,
                  render_size=args.render_size, extraction=args.extraction, cache=args.cache, sweep=_sweep(args))
    print((Path(args.out) / "winrate.md").read_text())
    print(f"wrote {args.out}/winrate.json, winrate.csv, winrate.md")
    return 0 if all(not e.get("failed") for e in res.values()) else 1


def _plan_sweep(args, name: str) -> int:
    from . import ablate, baselines

    _check_common(args)
    if len(args.vlm) != 1:
        raise ConfigError(f"{name} takes one --vlm")
    seeds = list(range(args.seeds))
    kw = dict(seeds=seeds, task_file=args.task, n_requests=args.requests, config=_config(args),
              segmenter=args.segmenter, cache=args.cache, sweep=_sweep(args))
    if name == "ablate":
        variants = [v.strip() for v in args.variants.split(",") if v.strip()]
        ablate.check_variants(variants)
        rep = ablate.ablate(args.scene, args.vlm[0], args.out, variants=variants, **kw)
    else:
        methods = [v.strip() for v in args.methods.split(",") if v.strip()]
        rep = baselines.baselines(args.scene, args.vlm[0], args.out, methods=methods, **kw)
    table = "ablation" if name == "ablate" else "baselines"
    print((Path(args.out) / f"{table}.md").read_text())
    print(f"{rep.ran} run(s) now, {rep.skipped} already finished, {rep.failed} failed; wrote {args.out}/{table}.csv, "
          f"{table}.md, {table}.png, runs/")
    return 0 if rep.failed == 0 else 1


def ablate_command(args) -> int:
    return _plan_sweep(args, "ablate")


def baselines_command(args) -> int:
    return _plan_sweep(args, "baselines")


COMMANDS = {"winrate": winrate_command, "ablate": ablate_command, "baselines": baselines_command}
