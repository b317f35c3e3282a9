"""The Table I protocol sampler: balanced, labelled by vlmplan.relations, free, visible, seeded."""

from __future__ import annotations

import warnings
from collections import Counter

import numpy as np
import pytest
import trimesh

from vlmplan.errors import VlmplanError
from vlmplan.eval import ProtocolConfig, ProtocolItem, sample_protocol
from vlmplan.truth import visible_pixels
from vlmplan.geometry import collider, flight_region
from vlmplan.relations import Box, inspect_range, relation_defined, relation_holds
from vlmplan.render import six_views
from vlmplan.scenes import SceneBuilder
from vlmplan.scenes import load_builtin

RELS = ("over", "inside", "in_front", "around")
SMALL = ProtocolConfig(render_size=32)


@pytest.fixture(scope="module")
def lab():
    return load_builtin("lab")


@pytest.fixture(scope="module")
def lab_items(lab):
    return sample_protocol(lab, 35, seed=0, config=SMALL)


def test_balanced_per_relation(lab_items):
    """35 samplings per relation: 17 of one label and 18 of the other (the odd one a seeded coin)."""
    for rel in RELS:
        labels = [it.label for it in lab_items if it.relation == rel]
        assert len(labels) == 35
        assert abs(sum(labels) - (35 - sum(labels))) == 1
        assert [it.sampling for it in lab_items if it.relation == rel] == list(range(35))
    even = sample_protocol(load_builtin("lab"), 10, relations=("over",), seed=0, config=SMALL)
    assert sum(it.label for it in even) == 5 and len(even) == 10


def test_labels_are_the_relations_recomputed(lab, lab_items):
    for it in lab_items:
        obj = lab.object(it.object)
        assert relation_defined(Box.of(obj), it.relation)
        assert bool(relation_holds(it.point[None], obj, it.relation)[0]) == it.label
        assert isinstance(it, ProtocolItem) and it.scene == "lab" and it.render_size == 32


def test_viewpoints_are_free_and_in_the_flight_region(lab, lab_items):
    pts = np.array([it.position for it in lab_items])
    region = flight_region(lab)
    assert np.all((pts >= region[0]) & (pts <= region[1]))
    assert collider(lab).points_free(pts, 0.0).all()


def test_positives_are_visible_and_visibility_is_recorded(lab, lab_items):
    """Positives show their object in one of the six views; every item's pixel counts are those
    of the six views rendered again from its viewpoint."""
    threshold = SMALL.min_pixels_frac * 32 * 32
    assert all(it.visible for it in lab_items if it.label)
    for it in lab_items[::7]:
        pix = visible_pixels(six_views(lab, it.point, 32), lab.object(it.object).index)
        assert tuple(pix) == it.view_pixels
        assert it.visible == (pix.max() >= threshold)
    assert not all(it.visible for it in lab_items if not it.label)  # negatives need not be visible


def test_negatives_are_not_trivially_easy(lab, lab_items):
    """Half the negatives are near misses: e.g. 'over' negatives beside the footprint above the top,
    and 'in_front' negatives on the other sides or just outside the 45-degree cone."""
    for rel in RELS:
        neg = [it for it in lab_items if it.relation == rel and not it.label]
        sources = Counter(it.source for it in neg)
        assert sources["near_miss"] >= 4, (rel, sources)
        # random points within range are mostly 'around' positives in a room this size: the
        # sampler falls back to near misses there
        assert sources["random"] >= 4 or rel == "around", (rel, sources)
        # within a couple of inspection ranges of their object, not anywhere in the scene
        assert all(np.linalg.norm(it.point - lab.object(it.object).center) <= 1.3 * inspect_range(lab.object(it.object))
                   for it in neg)
    over_beside = [it for it in lab_items if it.relation == "over" and not it.label
                   and it.point[2] > lab.object(it.object).bounds[1, 2]
                   and np.linalg.norm(it.point - lab.object(it.object).center) <= inspect_range(lab.object(it.object))]
    assert over_beside  # above the top and close enough, but off the footprint
    behind = [it for it in lab_items if it.relation == "in_front" and not it.label
              and (it.point - lab.object(it.object).center) @ lab.object(it.object).front < 0]
    assert behind  # the other side


def test_only_objects_the_relation_is_defined_for(lab, lab_items):
    """in_front only for objects with a front; inside only for boxes a vehicle fits in (in the lab
    only the table, which has free space under it); each eligible object gets a fair share."""
    fronted = {o.name for o in lab.objects if o.front is not None}
    assert {it.object for it in lab_items if it.relation == "in_front"} <= fronted
    assert {it.object for it in lab_items if it.relation == "inside"} == {"table"}
    counts = Counter(it.object for it in lab_items if it.relation == "around")
    assert len(counts) >= 4 and max(counts.values()) - min(counts.values()) <= 2


def test_deterministic_under_its_seed(lab, lab_items):
    again = sample_protocol(lab, 35, seed=0, config=SMALL)
    assert again == lab_items
    other = sample_protocol(lab, 35, seed=1, config=SMALL)
    assert other != lab_items
    # asking for one relation gives the same items for it
    only = sample_protocol(lab, 35, relations=("in_front",), seed=0, config=SMALL)
    assert only == [it for it in lab_items if it.relation == "in_front"]


def crate_scene(front: bool = True):
    """A solid 2 m crate on a ground plane: nothing fits inside it."""
    b = SceneBuilder("crates")
    b.add(trimesh.creation.box((2, 2, 2)).apply_translation((0, 0, 1)), color=(200, 40, 40), object="crate")
    b.add(trimesh.creation.box((30, 30, 0.2)).apply_translation((0, 0, -0.1)), color=(90, 90, 90))
    if front:
        b.annotate("crate", front=(1, 0, 0))
    return b.build(flight_bounds=np.array([[-15.0, -15.0, 0.3], [15.0, 15.0, 12.0]]))


def test_relations_no_object_qualifies_for_are_left_out_with_a_warning():
    scene = crate_scene(front=False)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        items = sample_protocol(scene, 8, relations=("inside", "in_front", "over"), seed=0, config=SMALL)
    assert {it.relation for it in items} == {"over"} and len(items) == 8
    text = " ".join(str(w.message) for w in caught)
    assert "inside" in text and "in_front" in text and "no object qualifies" in text


def test_water_level_is_respected():
    """In air, viewpoints stay above scene.water_level, even where the flight region reaches below it."""
    b = SceneBuilder("pond")
    b.add(trimesh.creation.box((2, 2, 2)).apply_translation((0, 0, 1)), color=(200, 40, 40), object="crate")
    scene = b.build(flight_bounds=np.array([[-15.0, -15.0, -5.0], [15.0, 15.0, 12.0]]), water_level=0.5)
    items = sample_protocol(scene, 10, relations=("around",), seed=0, config=SMALL)
    assert len(items) == 10 and all(it.position[2] > 0.5 for it in items)


def test_errors():
    with pytest.raises(ValueError, match="valid: over, inside"):
        sample_protocol(crate_scene(), 4, relations=("beside",), config=SMALL)
    b = SceneBuilder("bare")
    b.add(trimesh.creation.box((1, 1, 1)))
    with pytest.raises(VlmplanError, match="no annotated objects"):
        sample_protocol(b.build(), 4)
