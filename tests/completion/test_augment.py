"""completion.augment: stray returns added to training partials, and the partial the model
sees at inference."""

import numpy as np
import pytest

from completion.augment import (
    COMPANION_REACH,
    MAX_STRAYS,
    MIXED_REACH,
    SPRAY_REACH,
    as_inferred,
    training_strays,
)
from completion.data import make_examples, read_dataset
from completion.ground import ROAD_LAYER
from completion.pfnet import PFNetConfig
from completion.strays import STRAY_RADIUS
from completion.train import TrainConfig
from experiments.real_cars import make_view
from lidar.dataset import DatasetConfig, make_dataset


@pytest.fixture(scope="module")
def view():
    return make_view("builtin:car-normal", "self-occluded", 2048, 0, caster="pybullet")


def _nearest(points, of):
    return np.linalg.norm(points[:, None] - of[None], axis=2).min(axis=1)


def _kinds(strays, partial, sensor):
    """Per stray: "mixed" where it lies on the ray through one of the partial's returns, within
    MIXED_REACH beyond it; "spray" where a return lies within SPRAY_REACH's largest; else "" (a companion)."""
    rays = partial - sensor
    depth = np.linalg.norm(rays, axis=1)
    rays = rays / depth[:, None]
    kinds = []
    for s in strays:
        along = rays @ (s - sensor)
        off = np.linalg.norm((s - sensor)[None] - along[:, None] * rays, axis=1)
        beyond = along - depth
        # (nearer where the ray meets the road first)
        mixed = (off < 1e-6) & (beyond >= -1e-6) & (beyond <= MIXED_REACH[1] + 1e-6)
        gap = float(np.linalg.norm(partial - s, axis=1).min())
        kinds.append("mixed" if mixed.any() else "spray" if gap <= SPRAY_REACH[1] + 1e-6 else "")
    return np.array(kinds)


def test_strays_are_mixed_pixels_and_spray_a_few_in_pairs(view):
    partial = view.partial.astype(np.float64)
    counts, kinds = [], []
    for seed in range(30):
        strays = training_strays(partial, view.sensor, np.random.default_rng(seed))
        counts.append(len(strays))
        assert 1 <= len(strays) <= 2 * MAX_STRAYS and (strays[:, 2] >= 0).all()
        kind = _kinds(strays, partial, view.sensor)
        # what is neither lies beside another stray: a companion
        own = np.linalg.norm(strays[:, None] - strays[None], axis=2) + np.eye(len(strays)) * 1e9
        assert (own.min(axis=1)[kind == ""] <= COMPANION_REACH[1] + 1e-9).all()
        kinds.extend(kind)
    kinds = np.array(kinds)
    assert len(set(counts)) > 5
    assert 0.4 < np.mean(kinds == "mixed") < 0.8 and np.mean(kinds == "spray") > 0.05
    # the same stream, the same strays
    a = training_strays(partial, view.sensor, np.random.default_rng(7))
    np.testing.assert_array_equal(a, training_strays(partial, view.sensor, np.random.default_rng(7)))


def test_without_a_sensor_every_stray_is_spray(view):
    partial = view.partial.astype(np.float64)
    for seed in range(10):
        strays = training_strays(partial, np.full(3, np.nan), np.random.default_rng(seed))
        assert np.isfinite(strays).all()
        assert (_nearest(strays, partial) <= SPRAY_REACH[1] + COMPANION_REACH[1] + 1e-9).all()
        assert "mixed" not in _kinds(strays, partial, view.sensor)


def test_as_inferred_leaves_out_lone_returns_and_the_road_as_completion_does(view):
    car = view.partial.astype(np.float64)
    # a clean partial loses only its returns less than ROAD_LAYER above the ground z = 0, the
    # tyres' bottoms, as at inference
    np.testing.assert_array_equal(as_inferred(car, view.sensor), car[car[:, 2] >= ROAD_LAYER])
    lone = np.stack([view.hi + np.array([1.0, 0.0, -0.5]), view.lo - np.array([1.2, 0.8, -0.4])])
    road = np.random.default_rng(0).uniform(view.lo, view.hi, (300, 3))
    road[:, 2] = 0.01  # the road's returns beside and under the car
    got = as_inferred(np.concatenate([car, lone, road]), view.sensor)
    # with the road's layer go the car's own returns in it (the tyres' bottoms), as at inference
    above = car[car[:, 2] >= ROAD_LAYER]
    assert len(car) - 20 < len(above) < len(car)
    np.testing.assert_array_equal(got, above)
    assert (_nearest(lone, got) > STRAY_RADIUS).all()
    # without the sensor the same (the road's rule needs only the ground)
    np.testing.assert_array_equal(as_inferred(np.concatenate([car, lone, road]), np.full(3, np.nan)), above)


def test_examples_draw_strays_from_their_own_stream_and_the_rules_take_lone_ones_out(tmp_path):
    make_dataset(
        DatasetConfig(samples=8, seed=5, shard_size=8, points=512, gt_points=1024), tmp_path, workers=1
    )
    samples = read_dataset(tmp_path)
    config = PFNetConfig(width=0.03125)
    plain = make_examples(samples, config, "cell_ifps")
    zero = make_examples(samples, config, "cell_ifps", strays=0.0, inferred=False)
    for a, b in zip(plain.scales, zero.scales, strict=True):
        assert torch_equal(a, b)
    every = make_examples(samples, config, "cell_ifps", strays=1.0)
    changed = [not torch_equal(every.scales[0][i], plain.scales[0][i]) for i in range(len(plain))]
    assert all(changed)
    # the strays' own stream: the same seed, the same examples
    again = make_examples(samples, config, "cell_ifps", strays=1.0)
    assert torch_equal(again.scales[0], every.scales[0])

    # the rules take the lone strays back out: in metres, the largest scale lies nearer the partial
    def farthest(ex):
        return max(
            float(_nearest(ex.scales[0][i].numpy() * ex.scale[i] + ex.centre[i], samples["partial"][i]).max())
            for i in range(len(ex))
        )

    ruled = make_examples(samples, config, "cell_ifps", strays=1.0, inferred=True)
    assert farthest(plain) < 1e-5 and farthest(ruled) < farthest(every)
    assert farthest(every) > STRAY_RADIUS
    for share in (-0.1, 1.5):
        with pytest.raises(ValueError, match="share of partials given strays"):
            make_examples(samples, config, "cell_ifps", strays=share)
    for share in (-0.1, float("nan")):
        with pytest.raises(ValueError, match="strays must be a share from 0 to 1"):
            TrainConfig(data=tmp_path, out=tmp_path / "w.safetensors", strays=share)


def torch_equal(a, b) -> bool:
    return bool((a == b).all())
