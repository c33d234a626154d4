"""The paper's errors, CD-L1 and F-score, against brute force."""

import numpy as np
import pytest

from experiments.metrics import errors, nearest, vehicle_radius


def brute_nearest(a, b):
    return np.sqrt(((a[:, None] - b[None]) ** 2).sum(-1)).min(axis=1)


def test_kd_tree_errors_equal_brute_force():
    rng = np.random.default_rng(0)
    complete = rng.uniform((-2.2, -0.9, 0), (2.2, 0.9, 1.5), (800, 3))
    missing, predicted = complete[complete[:, 1] < 0], rng.normal(size=(300, 3)) * 0.5
    np.testing.assert_allclose(nearest(predicted, missing), brute_nearest(predicted, missing), rtol=1e-12)
    e = errors(predicted, missing, complete)
    to_truth, to_pred = brute_nearest(predicted, missing), brute_nearest(missing, predicted)
    centre = (complete.min(0) + complete.max(0)) / 2
    radius = np.sqrt(((complete - centre) ** 2).sum(1)).max()
    assert vehicle_radius(complete) == pytest.approx(radius)
    assert e.pred_gt_m2 == pytest.approx(np.mean(to_truth**2))
    assert e.gt_pred_m2 == pytest.approx(np.mean(to_pred**2))
    assert e.pred_gt == pytest.approx(np.mean(to_truth**2) / radius**2)
    assert e.cd_l1_m == pytest.approx((to_truth.mean() + to_pred.mean()) / 2)
    t = 0.01 * np.ptp(complete[:, 0])
    p, r = (to_truth < t).mean(), (to_pred < t).mean()
    assert e.fscore == pytest.approx(2 * p * r / (p + r) if p + r else 0.0)


def test_a_perfect_prediction_scores_zero_and_one():
    rng = np.random.default_rng(1)
    complete = rng.normal(size=(500, 3))
    e = errors(complete[:200], complete[:200], complete)
    assert (e.pred_gt, e.gt_pred, e.cd_l1_m, e.fscore) == (0.0, 0.0, 0.0, 1.0)
    with pytest.raises(ValueError, match="need points on both sides"):
        errors(np.zeros((0, 3)), complete, complete)
