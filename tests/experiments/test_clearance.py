"""Footprints and clearances, against hand-computed geometry."""

import math

import numpy as np
import pytest

from experiments.clearance import PASS_GAPS, check, clearance, footprint, true_footprint


def test_clearance_of_a_band_beside_a_box():
    fp = true_footprint(0.0, 0.0, 0.0, 4.0, 2.0)
    origin = np.zeros(2)
    assert clearance(fp, origin, 0.0, 2.0, 1.8) == pytest.approx(0.1)  # band [1.1, 2.9] vs [-1, 1]
    assert clearance(fp, origin, 0.0, 1.5, 1.8) == pytest.approx(-0.4)  # band [0.6, 2.4]: overlap
    assert clearance(fp, origin, 0.0, -2.5, 1.8) == pytest.approx(0.6)  # on the right
    # the same box turned by 90 degrees is 4 m wide across a heading of 0
    turned = true_footprint(0.0, 0.0, math.pi / 2, 4.0, 2.0)
    assert clearance(turned, origin, 0.0, 3.0, 1.8) == pytest.approx(0.1)


def test_footprints_from_points_recover_the_box(box_surface):
    points = box_surface(4.6, 1.9, 1.5, yaw=0.4, x=10.0, y=-3.0)
    fp = footprint(points)
    assert (fp.length, fp.width) == pytest.approx((4.6, 1.9), abs=0.02)
    np.testing.assert_allclose(fp.centre, (10.0, -3.0), atol=0.02)


def test_the_truth_is_never_false_safe_and_a_half_seen_car_is(box_surface):
    truth = true_footprint(0.0, 0.0, 0.0, 4.6, 1.9)
    whole = box_surface(4.6, 1.9, 1.5)
    r = check(whole, truth, 0.0, 3.5, 1.8)
    assert r.false_safe == 0.0 and abs(r.length_error) < 0.02 and abs(r.width_error) < 0.02
    assert r.paths_colliding == 2 * sum(g < 0 for g in PASS_GAPS)
    near_half = whole[whole[:, 1] > 0.3]  # the left part only: the right side is unseen
    r = check(near_half, truth, 0.0, 3.5, 1.8)
    assert r.width_error < -0.5 and r.false_safe > 0.3
