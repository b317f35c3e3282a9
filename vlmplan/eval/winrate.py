"""The Table I sweep: spatial-relation win rate per judge, on the protocol of
:mod:`vlmplan.eval.protocol`, plus the POI-extraction check (paper IV-E).

One run per scene and judge (resumable like every sweep): ``n_samples`` labelled samplings per
relation (balanced yes/no; the paper's 35), each asked one POI per call as the paper asks, then
the rates per relation (``correct / n``, relation answers against the paper IV-A labels). The
table's figure is the mean over scenes of the per-scene rates (``average_win_rates``), as the
paper averages over its environments. ``Time`` is our seconds per judge call (cache hits are
not calls); the paper's Time column is the total inference time of one planning run, so the two
are not the same quantity. With ``extraction`` > 0 each run also grades the judge's ``extract``
on that many generated requests of the scene.

Outputs: ``winrate.json`` (``{backend: {relation: {n, correct, rate}, seconds_per_call,
extraction, per_scene}}``), ``winrate.csv`` (one row per backend, scene and relation, and the
means) and ``winrate.md`` (Table I's layout, the paper's rows beside ours).
"""

from __future__ import annotations

import csv
import io
import json
import time
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..atomic import write_text
from ..vlm.simulated import TABLE_I, TABLE_RELATIONS
from .ablate import cached_scene, judge_for, scene_label
from .extraction import extraction_check
from .judges import average_win_rates, judge_protocol, seconds_per_call, win_rates
from .protocol import ProtocolConfig, sample_protocol
from .requests import generate_requests
from .sweep import RunResult, RunSpec, SweepConfig, run_sweep

HEADERS = {"over": "Over", "inside": "Inside", "in_front": "In Front", "around": "Around"}
PAPER_TIME_S = {"gpt-4o": 96, "gpt-4o+sft": 96, "gpt-4o-mini": 91, "gpt-4o-mini+sft": 91,
                "qwen2.5-vl-7b": 101, "qwen2.5-vl-7b+sft": 101}


def paper_model(spec: str) -> str | None:
    """The Table I row a judge spec stands for (``sim:gpt-4o``, ``openai:gpt-4o`` -> gpt-4o), or None."""
    name = spec.partition(":")[2].lower().rsplit("/", 1)[-1]
    name = name.replace("-instruct", "")
    return name if name in TABLE_I else None


def run_winrate(spec: RunSpec) -> RunResult:
    """One scene and one judge: protocol rates, seconds per call, extraction."""
    t0 = time.perf_counter()
    scene = cached_scene(spec.scene)
    cfg = spec.config
    items = sample_protocol(scene, int(cfg.get("n_samples", 35)), seed=spec.seed,
                            config=ProtocolConfig(render_size=int(cfg.get("render_size", 256))))
    vlm = judge_for(spec)
    answers = judge_protocol(items, scene, vlm, progress=False)
    rates = win_rates(items, answers)
    spc = seconds_per_call(vlm)
    n_ext = int(cfg.get("extraction", 0))
    ext = extraction_check(scene, vlm, generate_requests(scene, n_ext, spec.seed)) if n_ext else None
    return RunResult({"rates": rates, "seconds_per_call": spc, "extraction": ext,
                      "seconds": round(time.perf_counter() - t0, 3)})


def winrate(vlms: Sequence[str], scenes: Sequence[str], out: str | Path, n_samples: int = 35, seed: int = 0,
            render_size: int = 256, extraction: int = 20, cache: str | None = None,
            sweep: SweepConfig = SweepConfig()) -> dict:
    """Run (or resume) the Table I sweep under ``out`` and write its files; returns winrate.json's content."""
    cfg = {"n_samples": int(n_samples), "render_size": int(render_size), "extraction": int(extraction)}
    specs = [RunSpec(s, scene_label(s), "protocol", v, int(seed), v, config=cfg, cache=cache)
             for v in vlms for s in scenes]
    report = run_sweep(specs, run_winrate, out, sweep, desc="winrate")
    result = aggregate(report.rows, vlms)
    out = Path(out)
    write_text(out / "winrate.json", json.dumps(result, indent=1))  # each complete or absent
    write_text(out / "winrate.csv", to_csv(result))
    write_text(out / "winrate.md", to_markdown(result, n_samples, [scene_label(s) for s in scenes]))
    return result


def aggregate(rows: Sequence[dict], vlms: Sequence[str]) -> dict:
    """Per backend: the mean over scenes per relation, seconds per call, extraction totals."""
    out = {}
    for v in vlms:
        mine = [r for r in rows if r["vlm"] == v and r.get("status") == "ok"]
        per_scene = {r["scene"]: r["rates"] for r in mine}
        mean = average_win_rates(list(per_scene.values()))
        entry = {rel: {"n": mean[rel]["n"], "correct": mean[rel]["correct"], "rate": mean[rel]["rate"]}
                 for rel in TABLE_RELATIONS if rel in mean}
        spc = [r["seconds_per_call"] for r in mine if r.get("seconds_per_call") is not None
               and np.isfinite(r["seconds_per_call"])]
        entry["seconds_per_call"] = float(np.mean(spc)) if spc else float("nan")
        ext = [r["extraction"] for r in mine if r.get("extraction")]
        if ext:
            n, c = sum(e["n"] for e in ext), sum(e["correct"] for e in ext)
            entry["extraction"] = {"n": n, "correct": c, "rate": c / n if n else float("nan")}
        entry["per_scene"] = {s: {rel: {k: r[k] for k in ("n", "correct", "rate")} for rel, r in rates.items()}
                              for s, rates in per_scene.items()}
        entry["failed"] = [f"{r['scene']}: {r.get('error', '')}" for r in rows if r["vlm"] == v
                           and r.get("status") != "ok"]
        out[v] = entry
    return out


def to_csv(result: dict) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["backend", "scene", "relation", "n", "correct", "rate", "seconds_per_call"])
    for v, e in result.items():
        for s, rates in e["per_scene"].items():
            for rel, r in rates.items():
                w.writerow([v, s, rel, r["n"], r["correct"], f"{r['rate']:.6g}", ""])
        for rel in TABLE_RELATIONS:
            if rel in e:
                w.writerow([v, "mean", rel, e[rel]["n"], e[rel]["correct"], f"{e[rel]['rate']:.6g}",
                            f"{e['seconds_per_call']:.6g}"])
    return buf.getvalue()


def _pct(x) -> str:
    return "–" if x is None or not np.isfinite(x) else f"{100 * x:.2f}"


def to_markdown(result: dict, n_samples: int, scenes: Sequence[str]) -> str:
    """Table I's layout: ours (mean over scenes, %) with the paper's row under each judge it
    stands for, then the whole paper table."""
    head = "| Model | Time (s) | " + " | ".join(HEADERS[r] for r in TABLE_RELATIONS) + " | extraction |"
    lines = [f"## Table I: spatial-relation win rate (%), {n_samples} samplings per relation and scene, "
             f"mean over {len(scenes)} scene(s): {', '.join(scenes)}", "",
             "Ours: Time = seconds per judge call. Paper: Time = total inference seconds of a planning run.", "",
             head, "|---|---|" + "---|" * (len(TABLE_RELATIONS) + 1)]
    for v, e in result.items():
        ext = e.get("extraction")
        ext_s = f"{_pct(ext['rate'])} ({ext['correct']}/{ext['n']})" if ext else "–"
        t = e["seconds_per_call"]
        lines.append(f"| `{v}` (ours) | {t:.3g} | " if np.isfinite(t) else f"| `{v}` (ours) | – | ")
        lines[-1] += " | ".join(_pct(e[r]["rate"]) if r in e else "–" for r in TABLE_RELATIONS) + f" | {ext_s} |"
        m = paper_model(v)
        if m:
            lines.append(f"| {m} (paper) | {PAPER_TIME_S[m]} | " +
                         " | ".join(f"{TABLE_I[m][r]:.2f}" for r in TABLE_RELATIONS) + " | 100 |")
    lines += ["", "The paper's Table I (GPT-4o, GPT-4o-mini, Qwen2.5-VL-7B, each + SFT):", "", head,
              "|---|---|" + "---|" * (len(TABLE_RELATIONS) + 1)]
    for m, row in TABLE_I.items():
        lines.append(f"| {m} | {PAPER_TIME_S[m]} | " + " | ".join(f"{row[r]:.2f}" for r in TABLE_RELATIONS) +
                     " | 100 |")
    notes = [v for v in result if v == "oracle" or v.startswith("sim:")]
    if notes:
        lines += ["", f"{', '.join(f'`{v}`' for v in notes)}: ground truth (sim: with errors calibrated to Table I "
                  "on this protocol), not a real VLM; the oracle scores 100% by definition."]
    for v, e in result.items():
        for f in e.get("failed", []):
            lines.append(f"- failed `{v}` {f}")
    return "\n".join(lines) + "\n"
