"""bench calls / vlm / plan: the mode switches, the tables and the concurrency choice (small
versions; the benchmarks themselves are commands, docs/experiments.md)."""

from __future__ import annotations

import pytest

from vlmplan.experiments.bench_calls import MODES, CallsRow, format_table, mode_config
from vlmplan.experiments.bench_vlm import VlmRow, _Timed, choose_concurrency
from vlmplan.experiments.bench_vlm import format_table as vlm_table
from vlmplan.pipeline import PlanConfig


def test_modes_switch_only_stage_one():
    base = PlanConfig()
    paper = mode_config(base, "paper").perceive
    assert (paper.mode, paper.gate, paper.lazy) == ("per_poi", False, False)
    assert base.ablation("paper_mode").perceive == paper
    lazy = mode_config(base, "lazy").perceive
    assert lazy.gate and lazy.verify and lazy.lazy and lazy == base.perceive  # the default
    gated = mode_config(base, "gated").perceive
    assert gated.gate and not gated.lazy
    assert mode_config(base, "batched").roadmap == base.roadmap
    with pytest.raises(ValueError, match="valid: paper, batched, gated, lazy"):
        mode_config(base, "fast")
    assert MODES == ("paper", "batched", "gated", "lazy")


def test_calls_table_puts_coverage_next_to_the_ratio():
    rows = [CallsRow("harbor", 0, "paper", 240, 1, 230, 9, 12, 90, 50.0, 1.0, 1.0, 1.0),
            CallsRow("harbor", 0, "lazy", 6, 1, 3, 2, 4, 3, 50.0, 1.0, 0.5, 1.0)]
    text = format_table(rows)
    assert "| lazy | 1 | 0 | 6.0 | 0.025 | 3.0 | 2.0 | 4.0 |" in text
    assert "| 1.000 | 0.500 |" in text  # a reduction that loses a relation shows
    assert "not a VLM" in text


def test_timed_counts_the_outermost_call_once(monkeypatch):
    import itertools

    from vlmplan.experiments import bench_vlm

    ticks = itertools.count()
    monkeypatch.setattr(bench_vlm.time, "perf_counter", lambda: float(next(ticks)))  # a fake clock

    class Judge:
        def judge_many(self, q):
            return q

        def judge(self, q):
            return self.judge_many(q)  # nested: judge -> judge_many

        def extract(self, t):
            return t

    j = Judge()
    clock = _Timed(j)
    j.judge(1)  # outer start 0, inner start 1 (its end is not read), outer end 2
    monkeypatch.undo()
    assert clock.seconds == 2.0  # the outer span only (counting the inner too would need more ticks)


def test_concurrency_choice_and_ratio():
    rows = [VlmRow("gated", "ground-truth", c, 100, 12, 0, s, 0.0, 1.0, 1.0)
            for c, s in ((1, 100.0), (8, 14.0), (16, 13.5))]
    assert choose_concurrency(rows) == 8
    assert rows[1].ratio(1.0) == pytest.approx(0.14)
    assert "| gated | ground-truth | 8 | 100 | 12 | 0 | 14.0 | 100.0 | 0.140 | 12.0 |" in vlm_table(rows, 1.0)
