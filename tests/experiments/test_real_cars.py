"""experiments.real_cars: real-mesh views and their scores."""

import numpy as np
import pytest
import trimesh

from experiments import real_cars
from scene.vehicles import load_vehicle_mesh


@pytest.fixture(scope="module")
def views():
    return {
        v: real_cars.make_view("builtin:car-normal", v, 2048, 0, caster="pybullet") for v in real_cars.VIEWS
    }


def test_views_are_the_same_for_the_same_arguments(views):
    again = real_cars.make_view("builtin:car-normal", "occluded", 2048, 0, caster="pybullet")
    np.testing.assert_array_equal(again.partial, views["occluded"].partial)
    np.testing.assert_array_equal(again.context, views["occluded"].context)


def test_an_occluded_view_is_hidden_at_least_as_asked(views):
    assert views["occluded"].occlusion >= real_cars.MIN_OCCLUDED
    v = views["self-occluded"]
    assert v.partial.shape == (2048, 3) and len(v.context) > 0
    assert np.linalg.norm(v.sensor[:2]) > 5.0  # 6-30 m away, in the car's frame


def test_a_heavier_occlusion_can_be_asked_for_and_a_hopeless_one_is_named():
    v = real_cars.make_view(
        "builtin:car-normal", "occluded", 2048, 0, caster="pybullet", min_occluded=0.8, tries=200
    )
    assert v.occlusion >= 0.8
    with pytest.raises(RuntimeError, match="no occluded view of 2048 points in 2 draws"):
        real_cars.make_view(
            "builtin:car-normal", "occluded", 2048, 0, caster="pybullet", min_occluded=0.99, tries=2
        )


def test_the_truth_scores_perfectly_and_a_shifted_copy_does_not(views):
    v = views["self-occluded"]
    perfect = real_cars.score(v.missing, v)
    assert perfect.pred_gt_cm2 == 0.0 and perfect.gt_pred_cm2 == 0.0 and perfect.outside == 0.0
    assert perfect.fscore == 1.0
    lifted = real_cars.score(v.missing + np.array([0.0, 0.0, 2.0]), v)  # all above the roof
    assert lifted.outside > 0.9 and lifted.pred_gt_cm2 > 100 and lifted.fscore < perfect.fscore


def test_an_unknown_view_is_named():
    with pytest.raises(ValueError, match="unknown view 'top'"):
        real_cars.make_view("builtin:car-normal", "top", 2048, 0)


def test_surface_inside_the_body_is_not_exterior(tmp_path):
    # a car-sized box holding a smaller one: no ray from outside reaches the inner box
    path = tmp_path / "boxes.obj"
    outer, inner = (
        trimesh.creation.box(extents=(4.0, 1.8, 1.5)),
        trimesh.creation.box(extents=(1.0, 0.6, 0.5)),
    )
    trimesh.util.concatenate([outer, inner]).export(path)
    mesh = load_vehicle_mesh(path)
    lo, hi = mesh.vertices.min(axis=0), mesh.vertices.max(axis=0)
    c = (lo + hi) / 2
    samples = np.array(
        [
            [c[0], c[1], hi[2]],  # the roof
            [hi[0], c[1], c[2]],  # the front
            [c[0], c[1], c[2] + 0.25],  # the inner box's top
            [c[0] + 0.5, c[1], c[2]],  # its front
        ]
    )
    for caster in ("pybullet", "embree"):
        seen = real_cars.seen_from_outside(mesh.mesh_id, samples, caster)
        assert seen.tolist() == [True, True, False, False]


def test_the_hidden_exterior_is_most_of_a_sumo_car_and_scores_the_truth_perfectly(views):
    v = views["self-occluded"]
    hidden_exterior = v.exterior[~v.visible].mean()
    assert 0.7 < hidden_exterior < 1.0  # the floor pan and the wheels' insides are not exterior
    assert v.exterior[v.visible].mean() > 0.99  # what the sensor saw, nearly all seen again
    perfect = real_cars.score(v.missing_exterior, v)
    assert perfect.gt_pred_exterior_cm2 == 0.0 and perfect.pred_gt_exterior_cm2 == 0.0
    assert perfect.gt_pred_cm2 > 0.0  # the rest of the hidden surface is not covered


def test_the_ideal_exterior_is_hidden_exterior_spread_out_and_scores_what_no_ray_reaches(views):
    v = views["self-occluded"]
    ideal = real_cars.ideal_exterior(v, 512)
    assert ideal.shape == (512, 3) and len(np.unique(ideal, axis=0)) == 512
    hidden = {tuple(p) for p in v.missing_exterior}
    assert all(tuple(p) in hidden for p in ideal)
    s = real_cars.score(ideal, v)
    assert s.pred_gt_exterior_cm2 == 0.0 and s.pred_gt_cm2 == 0.0  # every point on the truth
    # 512 spread points leave little of the exterior uncovered; the rest of the truth costs more
    assert 0.0 < s.gt_pred_exterior_cm2 < 100.0
    assert s.gt_pred_cm2 > s.gt_pred_exterior_cm2
    # spread by farthest points, they cover the exterior better than the first 512 samples do
    first = real_cars.score(v.missing_exterior[:512], v)
    assert s.gt_pred_exterior_cm2 < first.gt_pred_exterior_cm2
    few = real_cars.ideal_exterior(v, len(v.missing_exterior) + 7)  # all of them, repeated in turn
    np.testing.assert_array_equal(few[-7:], v.missing_exterior[:7])


def test_no_ideal_exterior_where_nothing_of_the_exterior_is_hidden(views):
    from dataclasses import replace

    v = views["self-occluded"]
    seen_whole = replace(v, visible=np.ones_like(v.visible))
    assert real_cars.ideal_exterior(seen_whole) is None


def test_the_control_group_is_cars_of_every_procedural_body_type():
    from scene.vehicle_types import BODY_TYPES
    from scene.vehicles import resolve_mesh

    ids = real_cars.procedural_mesh_ids(2)
    assert len(ids) == 2 * len(BODY_TYPES) == len(set(ids))
    assert {i.split(":")[1] for i in ids} == set(BODY_TYPES)
    assert ids[:1] == [f"procedural:{sorted(BODY_TYPES)[0]}:{real_cars.PROCEDURAL_SEED}"]
    mesh = resolve_mesh(ids[0])
    assert 2.5 < mesh.dims[0] < 6.5 and len(mesh.vertices) > 100  # the first body: a city car
    assert real_cars.procedural_mesh_ids(0) == []
    with pytest.raises(ValueError, match="per_body"):
        real_cars.procedural_mesh_ids(-1)
