"""The oracle (ground truth from renders + boxes) and the simulated Table I judges."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
import trimesh

from vlmplan.errors import UnknownBackend, VlmError
from vlmplan.relations import relation_holds
from vlmplan.render import six_views
from vlmplan.scenes import SceneBuilder
from vlmplan.task import POI
from vlmplan.vlm import JudgeQuery, make_vlm
from vlmplan.vlm.oracle import OracleJudge, SimulatedJudge

# Paper Table I, win rate (%) for over, inside, in front, around (transcribed from the paper).
PAPER_TABLE_I = {
    "gpt-4o": (96.21, 91.07, 92.36, 94.58),
    "gpt-4o+sft": (97.84, 93.52, 94.91, 96.13),
    "gpt-4o-mini": (91.12, 87.03, 89.42, 92.87),
    "gpt-4o-mini+sft": (93.67, 89.94, 91.76, 94.25),
    "qwen2.5-vl-7b": (83.74, 78.66, 80.12, 84.91),
    "qwen2.5-vl-7b+sft": (88.45, 84.12, 85.73, 89.06),
    "p=0.9": (90.0, 90.0, 90.0, 90.0),
}
RELS = ("over", "inside", "in_front", "around")
N_JUDGEMENTS = 2500


def toy_scene():
    """A 2 m crate at the origin (front +x) and a 1 x 1 x 6 m mast at x = 6, on no ground."""
    b = SceneBuilder("toy")
    b.add(trimesh.creation.box((2, 2, 2)).apply_translation((0, 0, 1)), color=(200, 40, 40), object="crate")
    b.add(trimesh.creation.box((1, 1, 6)).apply_translation((6, 0, 3)), color=(40, 40, 200), object="mast")
    b.annotate("crate", front=(1, 0, 0))
    return b.build()


SCENE = toy_scene()


def fake_views(position, object_index, h=4, w=4):
    """A stand-in for the six views: truth() only reads the object-id buffers and the camera
    position, so one view with the object in 4 of its 16 pixels will do."""
    ids = np.full((h, w), -1, np.int32)
    ids[1:3, 1:3] = object_index
    return [SimpleNamespace(object_id=ids, camera=SimpleNamespace(position=np.asarray(position, float)))]


def positions(n, seed=0):
    """Viewpoints around the crate, some satisfying each relation and some not."""
    rng = np.random.default_rng(seed)
    return rng.uniform([-8, -8, -1], [8, 8, 8], size=(n, 3))


# ---- simulated win rates -------------------------------------------------------------------------

@pytest.fixture(scope="module")
def truths():
    """Oracle answers per relation for the same viewpoints (ground truth for the win rate)."""
    oracle = OracleJudge()
    crate = SCENE.object("crate")
    pts = positions(N_JUDGEMENTS)
    out = {}
    for rel in RELS:
        poi = POI("crate", rel)
        out[rel] = [oracle.truth(fake_views(p, crate.index), poi, SCENE).relation_ok for p in pts]
        # the oracle is the relation geometry: cross-check it against vlmplan.relations directly
        np.testing.assert_array_equal(out[rel], relation_holds(pts, crate, rel))
        assert 0.05 < np.mean(out[rel]) < 0.95 or rel == "inside"  # both answers occur
    return pts, out


@pytest.mark.parametrize("model", list(PAPER_TABLE_I))
def test_sim_win_rates_match_table_I(model, truths):
    pts, truth = truths
    sim = make_vlm(f"sim:{model}")
    crate = SCENE.object("crate")
    for rel, paper in zip(RELS, PAPER_TABLE_I[model]):
        poi = POI("crate", rel)
        wins = [sim.truth(fake_views(p, crate.index), poi, SCENE).relation_ok == t for p, t in zip(pts, truth[rel])]
        rate = 100.0 * np.mean(wins)
        assert abs(rate - paper) <= 2.0, f"{model} {rel}: realised {rate:.2f}% vs paper {paper}%"


@pytest.mark.parametrize("model", ["gpt-4o", "qwen2.5-vl-7b", "p=0.9"])
def test_sim_arbitrary_flips_visibility_at_the_mean_rate(model, truths):
    pts, _ = truths
    sim = make_vlm(f"sim:{model}")
    crate = SCENE.object("crate")
    poi = POI("crate", "arbitrary")
    ans = [sim.truth(fake_views(p, crate.index), poi, SCENE) for p in pts]
    assert all(a.relation_ok for a in ans)  # 'arbitrary' always holds; only visibility can be wrong
    rate = 100.0 * np.mean([a.visible for a in ans])  # the crate is visible in every fake view
    assert abs(rate - np.mean(PAPER_TABLE_I[model])) <= 2.0


def test_sim_never_changes_visibility_for_a_relation_poi(truths):
    pts, _ = truths
    sim = make_vlm("sim:qwen2.5-vl-7b")
    crate = SCENE.object("crate")
    assert all(sim.truth(fake_views(p, crate.index), POI("crate", "over"), SCENE).visible for p in pts[:300])
    assert not any(sim.truth(fake_views(p, -5), POI("crate", "over"), SCENE).visible for p in pts[:300])


def test_sim_is_reproducible_and_seeded():
    crate = SCENE.object("crate")
    pts = positions(1500, seed=3)
    poi = POI("crate", "around")

    def answers(judge):
        return np.array([judge.truth(fake_views(p, crate.index), poi, SCENE).relation_ok for p in pts])

    a = make_vlm("sim:qwen2.5-vl-7b")
    first = answers(a)
    np.testing.assert_array_equal(first, answers(a))  # same question, same answer
    np.testing.assert_array_equal(first, answers(make_vlm("sim:qwen2.5-vl-7b", seed=0)))  # across instances
    other = answers(make_vlm("sim:qwen2.5-vl-7b", seed=1))
    truth = relation_holds(pts, crate, "around")
    flips0, flips1 = first != truth, other != truth
    assert (flips0 != flips1).any()  # a different seed flips different questions
    # independent flips at rate q agree with probability (1-q)^2 + q^2, not 1
    q = 1 - 0.8491
    assert np.mean(flips0 == flips1) == pytest.approx((1 - q) ** 2 + q ** 2, abs=0.03)
    # and different models flip differently too
    assert (answers(make_vlm("sim:gpt-4o")) != first).any()


def test_sim_judge_reports_itself():
    sim = make_vlm("sim:gpt-4o-mini+sft", seed=7)
    assert isinstance(sim, SimulatedJudge) and sim.spec == "sim:gpt-4o-mini+sft" and sim.seed == 7
    (j,) = sim.judge(fake_views((5, 0, 1), SCENE.object("crate").index), [POI("crate", "over")], scene=SCENE)
    assert j.raw == "(sim:gpt-4o-mini+sft)"


@pytest.mark.parametrize("spec", ["sim:gpt-5", "sim:claude", "sim:", "sim:p=1.5", "sim:p=-0.1", "sim:p=abc"])
def test_unknown_sim_model(spec):
    with pytest.raises(UnknownBackend) as e:
        make_vlm(spec)
    msg = str(e.value)
    if spec.startswith("sim:p="):
        assert "p=" in msg
    elif spec != "sim:":
        for model in PAPER_TABLE_I:
            if model != "p=0.9":
                assert f"sim:{model}" in msg
        assert "sim:p=0.9" in msg


# ---- the oracle on real renders ------------------------------------------------------------------

def walled_scene():
    """A crate at the origin and, at x = -4, a 0.4 m thick wall (40 x 40 m) hiding it from x < -4."""
    b = SceneBuilder("walled")
    b.add(trimesh.creation.box((2, 2, 2)).apply_translation((0, 0, 1)), color=(200, 40, 40), object="crate")
    b.add(trimesh.creation.box((0.4, 40, 40)).apply_translation((-4, 0, 0)), color=(150, 150, 150), object="wall")
    return b.build()


WALLED = walled_scene()


def test_oracle_visibility_behind_a_wall():
    oracle = make_vlm("oracle")
    crate = POI("crate")
    hidden = six_views(WALLED, (-8.0, 0.0, 1.0), 48)
    plain = six_views(WALLED, (6.0, 0.0, 1.0), 48)
    (jh,) = oracle.judge(hidden, [crate], scene=WALLED)
    (jp,) = oracle.judge(plain, [crate], scene=WALLED)
    assert not jh.visible and not jh.yes
    assert jp.visible and jp.yes and jp.best_view == 1  # the crate is in the -X view from x = 6
    # the wall itself is visible from both sides
    assert all(j.visible for j in oracle.judge(hidden + [], [POI("wall")], scene=WALLED))
    assert all(j.visible for j in oracle.judge(plain, [POI("wall")], scene=WALLED))


def test_oracle_visibility_threshold():
    """A speck under min_pixels_frac of the view is not visible."""
    far = six_views(SCENE, (300.0, 0.0, 1.0), 32)  # the crate covers < 1 pixel of 1024
    near = six_views(SCENE, (6.0, 6.0, 1.0), 32)
    oracle = make_vlm("oracle")
    assert not oracle.judge(far, [POI("crate")], scene=SCENE)[0].visible
    assert oracle.judge(near, [POI("crate")], scene=SCENE)[0].visible


def test_oracle_relations_on_renders():
    oracle = make_vlm("oracle")
    above = six_views(SCENE, (0.0, 0.0, 5.0), 32)
    ahead = six_views(SCENE, (4.0, 0.0, 1.0), 32)
    over, front = POI("crate", "over"), POI("crate", "in_front")
    j_above = oracle.judge(above, [over, front], scene=SCENE)
    j_ahead = oracle.judge(ahead, [over, front], scene=SCENE)
    assert [j.relation_ok for j in j_above] == [True, False]
    assert [j.relation_ok for j in j_ahead] == [False, True]
    assert j_above[0].best_view == 5  # seen in the -Z view


def test_oracle_accounting_and_modes():
    oracle = make_vlm("oracle")
    views = six_views(SCENE, (4.0, 4.0, 2.0), 16)
    pois = [POI("crate"), POI("mast", "around")]
    oracle.judge(views, pois, scene=SCENE, mode="batched")
    assert oracle.usage.calls == 1
    oracle.judge(views, pois, scene=SCENE, mode="per_poi")
    assert oracle.usage.calls == 3
    out = oracle.judge_many([JudgeQuery(tuple(views), tuple(pois))] * 3, scene=SCENE)
    assert len(out) == 3 and all(len(o) == 2 for o in out) and oracle.usage.calls == 6


def test_oracle_needs_a_scene_with_objects():
    views = six_views(SCENE, (4.0, 4.0, 2.0), 16)
    with pytest.raises(VlmError, match="scene="):
        make_vlm("oracle").judge(views, [POI("crate")])
    b = SceneBuilder("bare")
    b.add(trimesh.creation.box((1, 1, 1)))
    bare = b.build()
    with pytest.raises(VlmError, match="no annotated objects"):
        make_vlm("oracle").judge(six_views(bare, (3, 0, 0), 16), [POI("crate")], scene=bare)
    # the oracle's own scene is used when none is passed
    assert OracleJudge(scene=SCENE).judge(views, [POI("crate")])[0].visible
