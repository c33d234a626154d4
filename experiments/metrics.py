"""Completion errors: the paper's Pred->GT and GT->Pred, CD-L1 and F-score (KD-trees).

Pred->GT is the mean over predicted points of the squared distance to the nearest true
point of the missing region, GT->Pred the converse (the paper's definitions). They are given
in metres squared and in the paper's normalised units: both clouds scaled by the true
complete vehicle's radius (the largest distance from its bounding-box centre), so a vehicle
fills the unit sphere. CD-L1 is the mean of the two unsquared mean distances, metres; the
F-score at threshold t is the harmonic mean of precision (predicted points within t of the
truth) and recall (true points within t of the prediction), with t = 1% of the vehicle's length.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree


@dataclass(frozen=True)
class Errors:
    pred_gt: float  # normalised units (squared)
    gt_pred: float
    pred_gt_m2: float  # metres squared
    gt_pred_m2: float
    cd_l1_m: float
    fscore: float  # at 1% of the vehicle length


def nearest(source: np.ndarray, target: np.ndarray) -> np.ndarray:
    """(n,) distance from each source point to its nearest target point."""
    return cKDTree(target).query(source)[0]


def vehicle_radius(complete: np.ndarray) -> float:
    """The complete vehicle's largest distance from its bounding-box centre, metres."""
    centre = (complete.min(axis=0) + complete.max(axis=0)) / 2
    return float(np.linalg.norm(complete - centre, axis=1).max())


def errors(predicted: np.ndarray, missing: np.ndarray, complete: np.ndarray) -> Errors:
    """All errors of a predicted missing region (p, 3) against the true one (m, 3); complete
    (c, 3) is the whole true vehicle, for the normalisation and the F-score threshold. Metres."""
    if len(predicted) == 0 or len(missing) == 0:
        raise ValueError(f"need points on both sides, got {len(predicted)} predicted and {len(missing)} true")
    to_truth, to_prediction = nearest(predicted, missing), nearest(missing, predicted)
    radius2 = vehicle_radius(complete) ** 2
    threshold = 0.01 * float(np.ptp(complete[:, 0]))
    precision, recall = float((to_truth < threshold).mean()), float((to_prediction < threshold).mean())
    fscore = 2 * precision * recall / (precision + recall) if precision + recall > 0 else 0.0
    p2, g2 = float(np.mean(to_truth**2)), float(np.mean(to_prediction**2))
    return Errors(
        p2 / radius2, g2 / radius2, p2, g2, float((to_truth.mean() + to_prediction.mean()) / 2), fscore
    )
