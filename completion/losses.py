"""PF-Net's losses and the paper's two directed errors, on torch tensors.

Distances are squared Euclidean, averaged per point (design.md section 4), in whatever frame
the points are given (the model's normalised frame during training).
"""

from __future__ import annotations

import torch
from torch.nn import functional as F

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
