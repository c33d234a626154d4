"""completion.losses: the scan-consistency loss on real scans and on points placed by hand."""

import numpy as np
import pytest
import torch

from completion.consistency import FREE_MARGIN
from completion.data import make_examples, read_dataset
from completion.losses import box_loss, extent_loss, scan_loss
from completion.pfnet import PFNetConfig
from lidar.dataset import DatasetConfig, make_dataset

SENSOR = np.array([0.0, -10.0, 1.8])  # beside a car at the origin, looking along +y


@pytest.fixture(scope="module")
def scanned(tmp_path_factory):
    """Examples of real scans: pybullet rays on the library's cars, their sensors recorded."""
    folder = tmp_path_factory.mktemp("scans")
    make_dataset(
        DatasetConfig(samples=8, seed=3, shard_size=8, points=512, gt_points=2048), folder, workers=1
    )
    return make_examples(read_dataset(folder), PFNetConfig(width=0.0625), "cell_ifps")


def _loss(points, partial, sensor=SENSOR, ground=0.0, scale=1.0):
    as_batch = lambda a: torch.as_tensor(np.asarray(a, dtype=np.float32))[None]  # noqa: E731
    return scan_loss(
        as_batch(points), as_batch(partial), as_batch(sensor), as_batch([ground])[0], as_batch([scale])[0]
    )[0].item()


def _near_side(rng, n=3000):
    """The near side (y = -0.9) of a 4.4 x 1.8 x 1.5 m box car at the origin, as seen hits."""
    return np.column_stack([rng.uniform(-2.2, 2.2, n), np.full(n, -0.9), rng.uniform(0.3, 1.5, n)])


def test_the_true_hidden_surface_of_real_scans_costs_nothing(scanned):
    truth = scan_loss(
        scanned.truth[2], scanned.scales[0], scanned.sensor, scanned.ground, torch.tensor(scanned.scale)
    )
    assert torch.isfinite(scanned.sensor).all()
    # Not exactly zero: where a sparse sensor's rays graze a surface a true point can lie a
    # few mm past the margin (1.9e-5 on one of these eight, a coupe seen by a VLP-16), still
    # 50x below the 1e-3 that points moved 0.5 m off the surface cost, below.
    assert truth.max().item() < 1e-4
    # the partial's own points pushed towards the sensor by 0.5 m lie where their rays went on
    towards = scanned.sensor[:, None, :] - scanned.scales[0]
    towards = towards / towards.norm(dim=2, keepdim=True)
    moved = (
        scanned.scales[0] + towards * (0.5 / torch.tensor(scanned.scale, dtype=torch.float32))[:, None, None]
    )
    assert (
        scan_loss(
            moved[:, ::4], scanned.scales[0], scanned.sensor, scanned.ground, torch.tensor(scanned.scale)
        )
        > 1e-3
    ).all()


def test_points_in_front_of_the_seen_side_cost_their_squared_depth_past_the_margin():
    rng = np.random.default_rng(0)
    partial = _near_side(rng)
    far_side = np.column_stack([rng.uniform(-1.8, 1.8, 100), np.full(100, 0.9), rng.uniform(0.6, 1.2, 100)])
    assert _loss(far_side, partial) == 0.0
    # 1 m in front of the side, inside its silhouette: the rays around each went on by ~1 m
    in_front = far_side - (0.0, 2.8, 0.0)
    depth = 1.0 - FREE_MARGIN
    assert _loss(in_front, partial) == pytest.approx(depth**2, rel=0.1)
    # the same in another unit: the margin scales with it
    assert _loss(in_front / 2.5, partial / 2.5, SENSOR / 2.5, 0.0, 2.5) == pytest.approx(
        (depth / 2.5) ** 2, rel=0.1
    )
    # beside the car, where no ray of the partial passed: the scan says nothing
    beside = far_side + np.array([6.0, -2.8, 0.0])
    assert _loss(beside, partial) == 0.0


def test_points_below_the_ground_cost_their_squared_depth_and_an_unknown_sensor_only_that():
    rng = np.random.default_rng(1)
    partial = _near_side(rng)
    in_front = np.column_stack([rng.uniform(-1.8, 1.8, 100), np.full(100, -1.9), rng.uniform(0.6, 1.2, 100)])
    below = in_front * (1, 1, 0) - (0, 0, 0.2)
    unknown = np.full(3, np.nan)
    assert _loss(below, partial, unknown) == pytest.approx(0.04, rel=1e-5)
    assert _loss(in_front, partial, unknown) == 0.0
    assert _loss(in_front, partial) > 0.5


def test_the_loss_moves_points_out_of_free_space_and_above_the_ground():
    rng = np.random.default_rng(2)
    partial = torch.tensor(_near_side(rng), dtype=torch.float32)[None]
    start = np.column_stack([rng.uniform(-1.8, 1.8, 64), np.full(64, -1.9), rng.uniform(-0.3, 1.2, 64)])
    points = torch.tensor(start, dtype=torch.float32)[None].requires_grad_(True)
    sensor, ground, scale = torch.tensor(SENSOR, dtype=torch.float32)[None], torch.zeros(1), torch.ones(1)
    first = scan_loss(points, partial, sensor, ground, scale)
    first.sum().backward()
    assert torch.isfinite(points.grad).all() and points.grad.abs().sum() > 0
    with torch.no_grad():
        points -= 20.0 * points.grad
    assert scan_loss(points, partial, sensor, ground, scale).item() < 0.2 * first.item()


def test_the_box_loss_is_the_squared_distance_outside_the_box_and_pulls_points_in():
    lo, hi = torch.tensor([[-2.0, -1.0, 0.0]]), torch.tensor([[2.0, 1.0, 1.5]])
    inside = torch.tensor([[[0.0, 0.0, 0.5], [1.9, -0.9, 1.4], [-2.0, 1.0, 0.0]]])
    assert box_loss(inside, lo, hi).item() == 0.0  # anywhere inside, the faces included
    # 0.3 past the front, 0.2 beside and 0.1 below: (0.09 + 0.04 + 0.01) over the three points
    out = torch.tensor([[[2.3, 0.0, 0.5], [0.0, -1.2, 0.5], [0.0, 0.0, -0.1]]], requires_grad=True)
    loss = box_loss(out, lo, hi)
    assert loss.item() == pytest.approx(0.14 / 3, rel=1e-5)
    loss.sum().backward()
    # each point is pushed back towards the box along the axis it left it by
    np.testing.assert_allclose(
        out.grad[0].numpy(), [[0.2, 0, 0], [0, -0.4 / 3, 0], [0, 0, -0.2 / 3]], atol=1e-6
    )
    # one loss per sample of a batch
    both = box_loss(torch.cat([inside, out.detach()]), lo.repeat(2, 1), hi.repeat(2, 1))
    assert both.shape == (2,) and both[0].item() == 0.0


def test_the_extent_loss_is_the_footprint_ends_error_either_way_and_moves_only_the_farthest_points():
    lo, hi = torch.tensor([[-2.0, -1.0, 0.0]]), torch.tensor([[2.0, 1.0, 1.5]])
    # the partial spans the near side (y -1) from x -1.5 to 1.0; the prediction reaches x 2.3
    # (0.3 past the front), x -1.8 (0.2 short of the back) and y 0.9 (0.1 short of the far side)
    partial = torch.tensor([[[-1.5, -1.0, 0.5], [1.0, -1.0, 0.5], [0.0, -1.0, 1.0]]])
    predicted = torch.tensor(
        [[[2.3, 0.0, 0.5], [-1.8, 0.0, 0.5], [0.0, 0.9, 0.5], [0.0, 0.0, 5.0]]], requires_grad=True
    )
    loss = extent_loss(predicted, partial, lo, hi)
    assert loss.item() == pytest.approx(0.09 + 0.04 + 0.01, rel=1e-5)  # z (the 5.0) is not a footprint's
    loss.sum().backward()
    # descent pulls the front back and pushes the back and the far side out; nothing else moves
    np.testing.assert_allclose(
        predicted.grad[0].numpy(), [[0.6, 0, 0], [0.4, 0, 0], [0, -0.2, 0], [0, 0, 0]], atol=1e-6
    )
    # an end the partial reaches farther than the prediction costs the partial's error, and gives
    # the prediction no gradient
    inside = torch.tensor([[[0.0, 0.0, 0.5]]], requires_grad=True)
    whole = torch.tensor([[[-2.0, -1.0, 0.0], [2.1, 1.0, 1.0]]])
    assert extent_loss(inside, whole, lo, hi).item() == pytest.approx(0.01, rel=1e-5)
    extent_loss(inside, whole, lo, hi).sum().backward()
    assert inside.grad.abs().max().item() == 0.0
    # ends left short cost `short` times more: the back (0.2 short) and the far side (0.1)
    assert extent_loss(predicted.detach(), partial, lo, hi, short=4.0).item() == pytest.approx(
        0.09 + 4 * (0.04 + 0.01), rel=1e-5
    )
    # one loss per sample of a batch
    both = extent_loss(
        torch.cat([predicted.detach(), predicted.detach()]),
        partial.repeat(2, 1, 1),
        lo.repeat(2, 1),
        hi.repeat(2, 1),
    )
    assert both.shape == (2,)
