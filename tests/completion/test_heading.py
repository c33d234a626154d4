"""completion.heading: the caller's heading refined by the partial's fitted footprint."""

import math

import numpy as np
import pytest
from scipy.spatial import cKDTree

from completion import Completer, complete
from completion.consistency import ScanContext
from completion.heading import MAX_ALIGN, Turn, alignment
from experiments import real_cars
from experiments.real_cars import make_view


@pytest.fixture(scope="module")
def view():
    """A real mesh seen alone from its side and front (the sumo-data sedan), its frame exact."""
    return make_view("builtin:car-normal", "self-occluded", 10048, 0, caster="pybullet")


def _turned(v, degrees: float):
    """The view's partial and context turned by `degrees` about the car's middle: the frame a
    heading that many degrees off gives."""
    turn = Turn(math.radians(degrees), np.array([(v.lo[0] + v.hi[0]) / 2, (v.lo[1] + v.hi[1]) / 2, 0.0]))
    context = turn.context(ScanContext.of(v.sensor, 0.0, v.context, v.top_elevation))
    return turn, turn.forward(v.partial), context


def test_a_turn_and_its_way_back_leave_the_points_where_they_were():
    rng = np.random.default_rng(0)
    points = rng.normal(size=(50, 3))
    turn = Turn(0.3, np.array([1.0, -2.0, 5.0]))
    turned = turn.forward(points)
    np.testing.assert_allclose(turn.back(turned), points, atol=1e-12)
    np.testing.assert_array_equal(turned[:, 2], points[:, 2])  # about the vertical
    # distances from the centre's vertical are kept, directions turned counter-clockwise
    np.testing.assert_allclose(
        np.hypot(*(turned[:, :2] - [1.0, -2.0]).T), np.hypot(*(points[:, :2] - [1.0, -2.0]).T)
    )
    ahead = Turn(math.pi / 2, np.zeros(3)).forward(np.array([[1.0, 0.0, 0.0]]))
    np.testing.assert_allclose(ahead, [[0.0, 1.0, 0.0]], atol=1e-12)
    assert Turn(0.1, np.zeros(3)).context(None) is None


def test_alignment_finds_how_far_the_frame_is_turned(view):
    for degrees in (-4.0, 0.0, 3.0):
        _, partial, _ = _turned(view, degrees)
        # the fit's own error on this car seen alone is a few tenths of a degree
        assert math.degrees(alignment(partial).angle) == pytest.approx(-degrees, abs=0.6)
    _, partial, _ = _turned(view, 25.0)  # past MAX_ALIGN: a misfit, not a frame error
    assert math.degrees(MAX_ALIGN) < 25.0 and alignment(partial).angle == 0.0


def test_aligned_the_completion_holds_its_width_in_a_frame_a_few_degrees_off(view):
    completer = Completer.from_pretrained()

    def width_error(degrees: float, align: bool) -> float:
        turn, partial, context = _turned(view, degrees)
        result = completer.complete(
            partial,
            symmetric=True,
            sensor=context.sensor,
            ground=0.0,
            scan=context.scan,
            top_elevation=context.top_elevation,
            align=align,
        )
        assert result.completed.shape == (len(partial) + len(result.missing), 3)
        np.testing.assert_array_equal(result.completed[: len(partial)], partial)  # the caller's frame
        return real_cars.footprint_errors(turn.back(result.completed), view)[1]

    exact = width_error(0.0, False)
    # the mirror image of a side turned by 4 degrees lies 8 degrees off the far side: a
    # footprint tens of centimetres too wide, where aligned it stays within a few of the
    # exact frame's
    assert width_error(4.0, False) > exact + 0.08
    assert width_error(4.0, True) < exact + 0.03
    assert width_error(0.0, True) < exact + 0.03


def test_the_baselines_align_too(view):
    _, partial, _ = _turned(view, 4.0)
    turn = alignment(partial)
    result = complete(partial, method="mirror", align=True)
    # the mirror image in the aligned frame, turned back: the same points as mirroring the
    # aligned partial
    expected = turn.back(complete(turn.forward(partial), method="mirror").missing)
    np.testing.assert_allclose(result.missing, expected, atol=1e-9)


def test_a_batch_aligns_each_cloud_by_its_own_footprint(view):
    completer = Completer.from_pretrained()
    _, left, _ = _turned(view, 3.0)
    _, right, _ = _turned(view, -2.0)
    batch = completer.complete_batch([left, right], symmetric=True, align=True)
    for i, (cloud, result) in enumerate(zip((left, right), batch, strict=True)):
        alone = completer.complete(cloud, seed=i, symmetric=True, align=True)
        # the same points (a batched forward rounds differently, which may swap two equally
        # far points in the final farthest point sampling)
        assert cKDTree(alone.missing).query(result.missing)[0].max() < 1e-4
        assert cKDTree(result.missing).query(alone.missing)[0].max() < 1e-4
        np.testing.assert_array_equal(result.completed[: len(cloud)], cloud)
