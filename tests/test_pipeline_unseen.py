"""A scene the project never saw (tests/energy_site.py, written to a temp folder and loaded from
its GLB + sidecar) planned at the default configuration with the oracle judge: the performance
issue's budget of 60 judge calls holds, and every POI is visited in its relation, graded here with
hand-written geometry from the boxes the site was built with (not vlmplan.relations, not the
planner's metrics). Oracle answers are ground truth, not a VLM's."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parent))
from energy_site import BOXES, REQUESTS, write_energy_site  # noqa: E402

from vlmplan.pipeline import plan
from vlmplan.scenes import load_scene

MAX_CALLS = 60


def _sphere_range(lo, hi):
    """Farthest distance (m) from the box centre at which the bounding sphere subtends 15 degrees."""
    return 0.5 * np.linalg.norm(hi - lo) / np.sin(np.deg2rad(7.5))


def _in_front_plus_x(p, lo, hi):
    c = (lo + hi) / 2
    d = p - c
    return p[0] > hi[0] and d[0] / np.linalg.norm(d) >= np.cos(np.deg2rad(45)) and np.linalg.norm(d) <= _sphere_range(lo, hi)


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    return load_scene(str(write_energy_site(tmp_path_factory.mktemp("energy"))))


def test_the_unseen_site_is_not_a_builtin(site):
    from vlmplan.scenes import scene_names

    assert site.name not in scene_names() and site.requests == REQUESTS


def test_nacelle_from_the_front_within_the_call_budget(site):
    p = plan(site, REQUESTS[2], vlm="oracle", seed=0, progress=False)
    assert p.metrics["vlm"]["calls"] <= MAX_CALLS
    names = [q.name for q in p.task.pois]
    assert names == ["nacelle", "met mast"]
    lo, hi = BOXES["nacelle"]
    assert _in_front_plus_x(p.visit_positions[0], lo, hi), p.visit_positions[0]
    mast_c = np.array([-70.0, -40.0, 20.0])  # the mast's legs as built: 1 m across, 40 m tall
    mast_r = 0.5 * np.linalg.norm([1.3, 1.3, 40.0])
    d = np.linalg.norm(p.visit_positions[1] - mast_c)
    assert d <= mast_r / np.sin(np.deg2rad(7.5)) and not (abs(p.visit_positions[1][0] + 70) < 0.65 and
                                                          abs(p.visit_positions[1][1] + 40) < 0.65)
