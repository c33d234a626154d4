"""PF-Net's losses and the paper's two directed errors, on torch tensors.

Distances are squared Euclidean, averaged per point (design.md section 4), in whatever frame
the points are given (the model's normalised frame during training).
"""

from __future__ import annotations

import numpy as np
import torch
from torch.nn import functional as F

from completion.consistency import FREE_MARGIN, Rays

LAMBDA_C = 0.95  # weight of the completion loss (the official wtl2)
LAMBDA_A = 0.05  # weight of the adversarial loss; lambda_c + lambda_a = 1


def directed(source: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """(b,) mean over source points of the squared distance to their nearest target point.
    source (b, n, 3), target (b, m, 3). directed(pred, gt) is Pred->GT, directed(gt, pred) GT->Pred."""
    return torch.cdist(source, target).pow(2).amin(dim=2).mean(dim=1)


def chamfer(a: torch.Tensor, b: torch.Tensor) -> torch.Tensor:
    """(b,) symmetric Chamfer distance: directed both ways, added."""
    return directed(a, b) + directed(b, a)


def alpha(epoch: int, epochs: int) -> float:
    """The official alpha schedule (0.01 before epoch 30 of 201, 0.05 before 80, then 0.1),
    its boundaries kept as shares of the run so that shorter runs follow the same shape."""
    share = epoch / max(1, epochs)
    return 0.01 if share < 30 / 201 else 0.05 if share < 80 / 201 else 0.1


def completion_loss(
    predicted: tuple[torch.Tensor, torch.Tensor, torch.Tensor],
    truth: tuple[torch.Tensor, torch.Tensor, torch.Tensor],
    a: float,
) -> torch.Tensor:
    """Equation 1: CD(detail, Y_gt) + a CD(primary, Y'_gt) + 2a CD(secondary, Y''_gt), batch mean.
    predicted and truth: (primary, secondary, detail) point sets."""
    primary, secondary, detail = predicted
    gt_primary, gt_secondary, gt_detail = truth
    return (
        chamfer(detail, gt_detail)
        + a * chamfer(primary, gt_primary)
        + 2 * a * chamfer(secondary, gt_secondary)
    ).mean()


def adversarial_loss(logits: torch.Tensor, real: bool) -> torch.Tensor:
    """Binary cross-entropy of discriminator logits against all-real or all-fake labels."""
    return F.binary_cross_entropy_with_logits(logits, torch.full_like(logits, 1.0 if real else 0.0))


def box_loss(predicted: torch.Tensor, lo: torch.Tensor, hi: torch.Tensor) -> torch.Tensor:
    """(b,) the mean over points of the squared distance by which predicted points (b, k, 3)
    lie outside the true vehicle's box (lo, hi: (b, 3) corners), the model's frame. Zero
    anywhere inside: it says nothing of where in the car a point goes, only that a footprint
    fitted to the prediction reaches no farther than the car (PF-Net's guesses spill 0.3-0.5 m
    past it where the scan leaves room, docs/history/training.md)."""
    outside = F.relu(lo[:, None, :] - predicted) + F.relu(predicted - hi[:, None, :])
    return outside.pow(2).sum(dim=2).mean(dim=1)


def extent_loss(
    predicted: torch.Tensor, partial: torch.Tensor, lo: torch.Tensor, hi: torch.Tensor, short: float = 1.0
) -> torch.Tensor:
    """(b,) the squared error of the footprint's extent that partial + prediction spans: for each
    end along x and y, (the farthest point of predicted (b, k, 3) and partial (b, n, 3) along
    it - the true box's end)^2, summed over the four ends; lo, hi (b, 3) the true box's
    corners, all in the model's frame. Unlike box_loss it also pays for an end left short: a
    planner fits its box to partial + prediction, and errs either way. Only the farthest point
    of each end gets a gradient, and none where the partial itself reaches farther (it cannot
    be changed). An end left short of the true one costs `short` times its squared error: a
    footprint too small says a colliding path is clear, one too large only that a clear one is
    not (with 1 the fine-tuned model's footprints came out right on average and false-safe
    where they were not, docs/history/training.md)."""
    union = torch.cat([predicted[..., :2], partial[..., :2]], dim=1)
    beyond = torch.cat([union.amax(dim=1) - hi[:, :2], lo[:, :2] - union.amin(dim=1)], dim=1)
    return torch.where(beyond < 0, short, 1.0).mul(beyond.pow(2)).sum(dim=1)


def scan_loss(
    predicted: torch.Tensor,
    partial: torch.Tensor,
    sensor: torch.Tensor,
    ground: torch.Tensor,
    scale: torch.Tensor,
) -> torch.Tensor:
    """(b,) how far the predicted points lie where the scan says there is nothing, the training
    side of completion.consistency: the mean over points of the squared depth below the ground,
    plus that of the squared distance by which the rays around a point (`Rays.surrounding_range`
    of the partial's points, its rays) went on past it, less FREE_MARGIN. Zero on the true
    surface, and for whatever the scan cannot contradict.

    predicted (b, k, 3) and partial (b, n, 3) points, sensor (b, 3) (a NaN row: not known, no
    free-space term), ground (b,) heights, all in the model's frame; scale (b,) metres per
    model unit (for the margin)."""
    below = F.relu(ground[:, None] - predicted[..., 2]).pow(2).mean(dim=1)
    points, hits, origins = (
        t.detach().cpu().numpy().astype(np.float64) for t in (predicted, partial, sensor)
    )
    passing = np.full(points.shape[:2], -np.inf)
    for i in np.flatnonzero(np.isfinite(origins).all(axis=1)):
        passing[i] = Rays.of(hits[i], origins[i]).surrounding_range(points[i])
    passing = torch.from_numpy(passing).to(predicted)
    origin = torch.nan_to_num(sensor)[:, None, :]
    through = passing - FREE_MARGIN / scale[:, None] - (predicted - origin).norm(dim=2)
    return below + F.relu(through).pow(2).mean(dim=1)
