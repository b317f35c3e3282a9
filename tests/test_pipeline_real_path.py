"""The real-judge path on maps without annotations: GLB, OBJ and a point cloud planned through the
``openai:`` backend against a scripted server (vlmplan.testing.OracleServer, answering from a
labelling of an annotated twin: a stand-in for a VLM, not one) with the vlm-box segmenter, and with
tiny random GroundingDINO + SAM models. Plans are graded outside the planner, with the twin."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest
import trimesh

sys.path.insert(0, str(Path(__file__).parent))
from plan_scene import SMALL, build_yard  # noqa: E402

import vlmplan as vp
from vlmplan.errors import NoCandidates
from vlmplan.relations import Box, relation_holds
from vlmplan.scenes import load_scene, save_scene
from vlmplan.testing import OracleServer

TASK = vp.Task((vp.POI("crate", "over"), vp.POI("tower", "around")), (vp.POI("van", "in_front"),))
CONFIG = vp.PlanConfig.from_dict(SMALL)
YARD = build_yard()
SIDECAR = {"up": "z", "units": "m", "flight_bounds": YARD.flight_bounds.tolist()}
ANNOTATED = {"crate": {"bounds": YARD.object("crate").bounds.tolist(), "front": [1, 0, 0]},
             "tower": {"bounds": YARD.object("tower").bounds.tolist()},
             "van": {"bounds": YARD.object("van").bounds.tolist(), "front": [0, 1, 0]}}


def _write(path: Path, objects) -> Path:
    path.with_name(path.stem + ".scene.json").write_text(json.dumps({**SIDECAR, "objects": objects}))
    return path


def _glb(tmp):
    glb = save_scene(YARD, tmp / "yard.glb")
    return _write(glb, {}), None


def _obj(tmp):
    mesh = trimesh.Trimesh(YARD.vertices, YARD.faces, process=False)
    path = tmp / "yard.obj"
    mesh.export(path)
    return _write(path, {}), None


def _points(tmp):
    """A point cloud of the yard's surfaces: the scan and its twin are the same voxelised file, the
    twin with an annotated sidecar naming the objects by their boxes."""
    pts, _ = trimesh.sample.sample_surface_even(trimesh.Trimesh(YARD.vertices, YARD.faces, process=False), 60000,
                                                seed=0)
    scan = tmp / "yard.xyz"
    np.savetxt(scan, pts, fmt="%.4f")
    twin_path = tmp / "twin" / "yard.xyz"
    twin_path.parent.mkdir()
    np.savetxt(twin_path, pts, fmt="%.4f")
    return _write(scan, {}), _write(twin_path, ANNOTATED)


def _grade(plan, twin):
    for i, poi in enumerate(plan.task.pois):
        obj = twin.object(poi.name)
        p, d = plan.visit_positions[i], plan.visit_directions[i]
        assert relation_holds(p[None], Box.of(obj), poi.relation)[0], (poi, p)
        c = obj.center - p
        assert np.degrees(np.arccos(c @ d / np.linalg.norm(c))) <= 25.0, poi


@pytest.mark.parametrize("make", [_glb, _obj, _points], ids=["glb", "obj", "point_cloud"])
def test_unannotated_map_plans_with_a_real_judge(make, tmp_path):
    path, twin_path = make(tmp_path)
    scan = load_scene(path)
    assert not scan.objects
    twin = load_scene(twin_path) if twin_path else YARD
    with pytest.raises(vp.VlmplanError, match="annotated objects"):
        vp.plan(scan, task=TASK, vlm="openai:x", base_url="http://127.0.0.1:9/v1", api_key="k", segmenter="ground-truth",
                progress=False)
    with OracleServer(twin) as server, server.watching():
        plan = vp.plan(scan, task=TASK, vlm="openai:oracle-stand-in", base_url=server.base_url, api_key="k",
                       segmenter="vlm-box", config=CONFIG, cache=False, progress=False)
        assert server.unknown_images == 0
    assert plan.segmenter == "vlm-box" and plan.metrics["poi_coverage"] is None
    # the stand-in is a model of unknown accuracy (0.8 assumed): a visit may be marked, nothing else
    assert all(w.startswith("low confidence") and "eager pass" in w for w in plan.warnings), plan.warnings
    assert plan.trajopt.certified
    _grade(plan, twin)


@pytest.mark.usefixtures("torch_one_thread")
def test_tiny_groundedsam_runs_the_real_path(tmp_path):
    """Random GroundingDINO + SAM weights say nothing about the yard; the point is that a plan with
    them runs end to end, masks and targets come from SAM (or, where SAM's mask has no depth, the
    camera falls back to the judged view with a warning), and plan.json says which segmenter ran.
    The saliency threshold is lowered to 0 because random weights predict low IoUs."""
    pytest.importorskip("torch")
    pytest.importorskip("transformers")
    try:
        from tests.tiny_models import make_tiny_grounding_dino, make_tiny_sam
    except ImportError:
        from tiny_models import make_tiny_grounding_dino, make_tiny_sam
    from vlmplan.segment.groundedsam import GroundedSAMSegmenter

    dino, sam = make_tiny_grounding_dino(tmp_path / "gd"), make_tiny_sam(tmp_path / "sam")
    seg = GroundedSAMSegmenter(dino, sam, box_threshold=0.0, text_threshold=0.0, device="cpu")
    path, _ = _glb(tmp_path)
    scan = load_scene(path)
    import dataclasses

    cfg = dataclasses.replace(CONFIG, perceive=dataclasses.replace(CONFIG.perceive, saliency_threshold=0.0, gate=False, lazy=False),
                              refine_rounds=0, smooth=dataclasses.replace(CONFIG.smooth, smooth=False))
    task = vp.Task((), (vp.POI("crate", "over"),))
    with OracleServer(YARD) as server, server.watching():
        # seed 1: a roadmap node over the crate (seed 0 had one only while the distance field ignored
        # the ground below its grid, letting nodes 1.0 m above it pass for twice the 0.58 m margin)
        plan = vp.plan(scan, task=task, vlm="openai:oracle-stand-in", base_url=server.base_url, api_key="k",
                       segmenter=seg, config=cfg, cache=False, progress=False, seed=1)
    assert plan.segmenter == "groundedsam"
    assert plan.trajopt.certified and len(plan.targets) == 1
    data = vp.load_plan(plan.save(tmp_path / "out", html=False, figures=False))
    assert data["segmenter"] == "groundedsam" and data["vlm"]["segmenter"] == "groundedsam"


@pytest.fixture(scope="module")
def tiny_groundedsam(tmp_path_factory):
    pytest.importorskip("torch")
    pytest.importorskip("transformers")
    try:
        from tests.tiny_models import make_tiny_grounding_dino, make_tiny_sam
    except ImportError:
        from tiny_models import make_tiny_grounding_dino, make_tiny_sam
    tmp = tmp_path_factory.mktemp("tiny_gsam")
    return (make_tiny_grounding_dino(tmp / "gd"), make_tiny_sam(tmp / "sam"),
            make_tiny_sam(tmp / "sam_all", whole_image=True))


DEFAULT_PATH = {"roadmap": {"n_samples": 30, "spacing_frac": 0.2}, "perceive": {"render_size": 48}}
"""The default configuration (gated, lazy, refinement, the evidence model, the 0.5 saliency
threshold, the flown check) on a small roadmap: tiny models are slow per view."""


@pytest.mark.usefixtures("torch_one_thread")
def test_tiny_groundedsam_on_the_default_path_refuses_what_it_never_sees(tiny_groundedsam, tmp_path):
    """Random weights at the default thresholds find nothing above the saliency threshold in any
    view: with the segmenter first (gating), no node is a prospect, refinement has nowhere to look,
    and the plan stops with NoCandidates before the judge is asked once."""
    from vlmplan.segment.groundedsam import GroundedSAMSegmenter

    dino, sam, _ = tiny_groundedsam
    seg = GroundedSAMSegmenter(dino, sam, device="cpu")
    cfg = vp.PlanConfig.from_dict(DEFAULT_PATH)
    assert cfg.perceive.gate and cfg.perceive.lazy and cfg.refine_rounds > 0 and cfg.perceive.saliency_threshold == 0.5
    scan = load_scene(_glb(tmp_path)[0])
    with OracleServer(YARD) as server, server.watching():
        with pytest.raises(NoCandidates, match="'crate'"):
            vp.plan(scan, task=vp.Task((vp.POI("crate", "over"),)), vlm="openai:oracle-stand-in",
                    base_url=server.base_url, api_key="k", segmenter=seg, config=cfg, cache=False, progress=False)
        assert server.requests == []


@pytest.mark.usefixtures("torch_one_thread")
def test_tiny_groundedsam_on_the_default_path_plans_and_marks_an_absent_poi(tiny_groundedsam, tmp_path):
    """A SAM that answers every box with the whole image (saliency 1 everywhere): every node is a
    prospect of every POI, so the judge decides. The tower is planned around the tower (graded with
    the twin); the helicopter, in no view, gets a 'no' wherever it is asked: after three evidence
    budgets of noes the plan goes ahead with its most confident viewpoint, marked low-confidence and
    warned that the judge never said yes, rather than asking at every node."""
    from vlmplan.segment.groundedsam import GroundedSAMSegmenter
    from vlmplan.verify import CLOSE_AFTER

    dino, _, sam_all = tiny_groundedsam
    seg = GroundedSAMSegmenter(dino, sam_all, box_threshold=0.0, text_threshold=0.0, device="cpu")
    cfg = vp.PlanConfig.from_dict(DEFAULT_PATH)
    scan = load_scene(_glb(tmp_path)[0])
    task = vp.Task((vp.POI("tower", "around"),), (vp.POI("helicopter"),))
    with OracleServer(YARD) as server, server.watching():
        plan = vp.plan(scan, task=task, vlm="openai:oracle-stand-in", base_url=server.base_url, api_key="k",
                       segmenter=seg, config=cfg, cache=False, progress=False)
        assert server.unknown_images == 0
    assert plan.segmenter == "groundedsam" and plan.perception.extra["lazy"]
    assert plan.perception.extra["prospects"] == [plan.roadmap.n, plan.roadmap.n]  # salient everywhere
    answers = plan.perception.extra["answers_per_poi"]
    budget = cfg.perceive.evidence_budget
    # three budgets of noes, plus half a budget more after each flown 'no'
    assert CLOSE_AFTER * budget <= answers[1] <= CLOSE_AFTER * budget + cfg.flown_replans * (budget // 2)
    visits = {v["poi"]: v for v in plan.to_dict()["visits"]}
    assert visits["helicopter"]["low_confidence"] and visits["helicopter"]["flown_check"] is False
    assert any("'helicopter'" in w and "said no there too" in w for w in plan.warnings)
    assert visits["tower"]["flown_check"] is True
    tower = YARD.object("tower")
    assert relation_holds(plan.visit_positions[0][None], Box.of(tower), "around")[0]
    assert plan.trajopt.certified
