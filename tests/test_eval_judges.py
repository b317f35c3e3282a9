"""Judging the Table I protocol: the oracle scores 100%, win rates are counted as documented, and the
simulated judges measure Table I on our scenes."""

from __future__ import annotations

import numpy as np
import pytest

from vlmplan.eval import ProtocolConfig, average_win_rates, judge_protocol, judge_protocol_many, sample_protocol
from vlmplan.eval import seconds_per_call, win_rates
from vlmplan.experiments.calibrate_sim import answers_from_items, fit_scale
from vlmplan.scenes import load_builtin
from vlmplan.vlm import make_vlm
from vlmplan.vlm.base import Judgement
from vlmplan.vlm.simulated import TABLE_I, TABLE_RELATIONS

SCENES = ("lab", "harbor", "stadium")
SMALL = ProtocolConfig(render_size=32)
CALIBRATED = ("gpt-4o", "gpt-4o-mini", "qwen2.5-vl-7b")
JUDGE_SEEDS = range(12)


@pytest.fixture(scope="module")
def protocols():
    """The default protocol (35 samplings per relation, seed 0) of three built-in scenes, at 32 px."""
    return {name: sample_protocol(load_builtin(name), 35, seed=0, config=SMALL) for name in SCENES}


@pytest.fixture(scope="module")
def answers(protocols):
    """scene -> spec -> [judgements per judge seed], each view rendered once."""
    specs = [("oracle", 0)] + [(f"sim:{m}", s) for m in (*CALIBRATED, "p=0.9") for s in JUDGE_SEEDS]
    out = {}
    for name, items in protocols.items():
        vlms = [make_vlm(spec, seed=s) if spec != "oracle" else make_vlm(spec) for spec, s in specs]
        res = judge_protocol_many(items, load_builtin(name), vlms, progress=False)
        out[name] = {}
        for (spec, _), judged in zip(specs, res):
            out[name].setdefault(spec, []).append(judged)
    return out


def test_the_oracle_scores_100_percent(protocols, answers):
    for name, items in protocols.items():
        rates = win_rates(items, answers[name]["oracle"][0])
        assert set(rates) == set(TABLE_RELATIONS)
        for rel, r in rates.items():
            assert r["rate"] == 1.0 and r["visible_rate"] == 1.0 and r["n"] == 35, (name, rel, r)
            assert r["tpr"] == 1.0 and r["tnr"] == 1.0 and abs(r["positives"] - r["negatives"]) == 1


def test_simulated_judges_measure_table_I(protocols, answers):
    """On the protocol of three scenes (105 samplings per relation), for each calibrated model and
    relation, with r the Table I rate and se = sqrt(r (1 - r) / 105) its binomial standard error:

    * the expected rate (the mean over scenes of the mean of 1 - p over the items, p the judge's
      error probability) is within 3 se of r: it is a mean of 105 values in [0, 1], so its spread
      around the population's (which the calibration set to r over the eight scenes) is at most
      se; the scene mix (3 of the 8) adds a little, well inside it;
    * the measured rate (averaged over scenes and over 12 judge seeds) is within 3 of
      sqrt(se**2 + sd**2 / 12) of r, sd the spread of the rate over the seeds: the field's
      errors are coherent within an object's length scale, so for inside (a few objects, each
      a couple of length scales across) the seeds, not the samplings, are the independent draws.
    """
    for model in (*CALIBRATED, "p=0.9"):
        spec = f"sim:{model}"
        judge = make_vlm(spec)
        for rel in TABLE_RELATIONS:
            target = TABLE_I[model][rel] / 100 if model in TABLE_I else 0.9
            se = np.sqrt(target * (1 - target) / (35 * len(SCENES)))
            expected = np.mean([1 - np.mean([judge.probabilities(load_builtin(n).object(it.object), rel, it.point,
                                                                 sum(it.view_pixels), (32, 32), it.pixels).relation
                                             for it in protocols[n] if it.relation == rel]) for n in SCENES])
            assert abs(expected - target) <= 3 * se, (spec, rel, expected, target)
            per_seed = [average_win_rates([win_rates(protocols[n], answers[n][spec][k]) for n in SCENES])[rel]["rate"]
                        for k in range(len(JUDGE_SEEDS))]
            tol = 3 * np.sqrt(se**2 + np.var(per_seed, ddof=1) / len(per_seed))
            assert abs(np.mean(per_seed) - target) <= tol, (spec, rel, np.mean(per_seed), target, tol)


def test_simulated_judges_err_more_than_the_better_models(protocols, answers):
    """Averaged over relations, scenes and seeds: gpt-4o > gpt-4o-mini > qwen2.5-vl-7b (Table I's order)."""
    def overall(model):
        return np.mean([win_rates(protocols[n], a)[rel]["rate"] for n in SCENES
                        for a in answers[n][f"sim:{model}"] for rel in TABLE_RELATIONS])
    assert overall("gpt-4o") > overall("gpt-4o-mini") > overall("qwen2.5-vl-7b")


def test_judge_protocol_asks_one_poi_per_call_and_matches_the_calibration(protocols):
    """judge_protocol renders the six views and asks per POI; the calibration's item-level answers
    (no rendering) are the same answers."""
    items = protocols["lab"][:24]
    lab = load_builtin("lab")
    sim = make_vlm("sim:qwen2.5-vl-7b", seed=3)
    judged = judge_protocol(items, lab, sim, progress=False)
    assert sim.usage.calls == len(items) and len(judged) == len(items)
    again = answers_from_items(items, lab, make_vlm("sim:qwen2.5-vl-7b", seed=3))
    assert [(j.visible, j.relation_ok) for j in judged] == [(j.visible, j.relation_ok) for j in again]
    assert seconds_per_call(sim) > 0
    assert np.isnan(seconds_per_call(make_vlm("oracle")))


def test_items_are_judged_with_their_own_scene(protocols):
    with pytest.raises(ValueError, match="scene 'lab'.*'harbor'"):
        judge_protocol(protocols["lab"][:2], load_builtin("harbor"), make_vlm("oracle"), progress=False)


def test_win_rates_count_relation_answers_and_visibility_apart(protocols):
    items = [it for it in protocols["lab"] if it.relation == "over"][:10]
    # a judge that gets every relation right but says nothing is visible: rate 1, visibility poor
    blind = [Judgement(it.object, False, it.label) for it in items]
    r = win_rates(items, blind)["over"]
    assert r["rate"] == 1.0 and r["correct"] == 10 and r["visible_rate"] == np.mean([not it.visible for it in items])
    # one that always says "yes": right on the positives only
    yes = [Judgement(it.object, True, True) for it in items]
    r = win_rates(items, yes)["over"]
    assert r["tpr"] == 1.0 and r["tnr"] == 0.0 and r["rate"] == pytest.approx(np.mean([it.label for it in items]))
    with pytest.raises(ValueError, match="10 items but 9 answers"):
        win_rates(items, yes[:9])


def test_average_win_rates_weights_scenes_equally():
    a = {"over": {"n": 10, "correct": 10, "rate": 1.0, "visible_rate": 1.0}}
    b = {"over": {"n": 30, "correct": 15, "rate": 0.5, "visible_rate": 0.5},
         "inside": {"n": 4, "correct": 1, "rate": 0.25, "visible_rate": 1.0}}
    avg = average_win_rates([a, b])
    assert avg["over"]["rate"] == 0.75 and avg["over"]["n"] == 40 and avg["over"]["scenes"] == 2
    assert avg["inside"]["rate"] == 0.25 and avg["inside"]["scenes"] == 1


def test_fit_scale_solves_for_the_expected_error():
    h = {"a": np.array([1.0, 1.0]), "b": np.array([2.0, 2.0])}
    k = fit_scale(h, 0.15, cap=0.9)  # mean over scenes of k h = 1.5 k
    assert k == pytest.approx(0.1, rel=1e-6)
    assert fit_scale({"a": np.array([1.0, 10.0])}, 0.5, cap=0.9) == pytest.approx(0.1, rel=1e-6)  # 0.1 + 0.9 capped
