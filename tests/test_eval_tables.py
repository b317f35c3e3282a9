"""Aggregation of sweep rows into the paper's tables, on hand-made rows."""

from __future__ import annotations

import csv
import io
import math

from vlmplan.eval.tables import TABLE_III, paper_ratios, ratios, summarize, to_csv, to_markdown


def _row(variant, seed, distance, steps, status="ok", **kw):
    return {"scene": "s", "request": "r", "variant": variant, "seed": seed, "vlm": "sim:gpt-4o", "status": status,
            "error": "" if status == "ok" else "Boom: no", "kappa": 0.5, "jerk": 1.0, "steps": steps,
            "distance": distance, "clip": None, **kw}


ROWS = [_row("ours", 0, 10.0, 4), _row("ours", 1, 20.0, 6), _row("prm-vlm", 0, 100.0, 40),
        _row("prm-vlm", 1, 300.0, 60), _row("prm-vlm", 2, None, None, status="failed")]


def test_summary_mean_sd_over_finished_runs():
    s = summarize(ROWS, ["ours", "prm-vlm"])
    assert s["ours"]["distance"] == {"mean": 15.0, "sd": math.sqrt(50.0), "n": 2}
    assert (s["prm-vlm"]["runs"], s["prm-vlm"]["ok"], s["prm-vlm"]["failed"]) == (3, 2, 1)
    assert s["prm-vlm"]["distance"]["mean"] == 200.0 and s["prm-vlm"]["distance"]["n"] == 2
    assert s["ours"]["clip"]["n"] == 0 and math.isnan(s["ours"]["clip"]["mean"])


def test_ratios_are_of_means_and_the_papers_are_its_own():
    r = ratios(summarize(ROWS, ["ours", "prm-vlm"]), "ours")
    assert r["prm-vlm"]["distance"] == 200.0 / 15.0 and r["prm-vlm"]["steps"] == 50.0 / 5.0
    assert r["ours"]["distance"] == 1.0
    p = paper_ratios(TABLE_III, "ours")
    assert round(p["prm-vlm"]["distance"], 2) == 18.06 and round(p["prm-vlm"]["steps"], 2) == 18.25


def test_csv_one_row_per_run_and_markdown_names_failures_and_paper_rows():
    rows = list(csv.DictReader(io.StringIO(to_csv(ROWS))))
    assert len(rows) == len(ROWS) and rows[-1]["status"] == "failed" and rows[-1]["error"] == "Boom: no"
    md = to_markdown(ROWS, "baselines", ["oracle-waypoints", "prm-vlm", "ours"], "sim:gpt-4o")
    assert "| prm-vlm | 2/3 |" in md and "PRM+VLM" in md and "47192.9" in md
    assert "Failed runs (1)" in md and "not a real VLM" in md
    assert "13.33 / 18.06" in md  # distance ratio to ours: ours / the paper's
