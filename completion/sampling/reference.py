"""The paper's baseline sampler: PF-Net's own farthest point sampling, re-implemented.

This reproduces the official PF-Net ``farthest_point_sample``: a Python loop of torch
operations over a (b, n, 3) tensor, running distances initialised to 1e10, and its start rule
(``RAN=True`` starts at index 0, ``RAN=False`` at index 1). It is deliberately slow: it exists
to reproduce the 'Original PF-Net' timings and results. Use ``completion.sampling.ifps`` for
the same selection, fast.
"""

from __future__ import annotations

from typing import Any

import numpy as np


def ifps_reference(points: Any, k: int, *, ran: bool = True) -> np.ndarray:
    """PF-Net's farthest point sampling.

    points: (n, 3) or (b, n, 3), a numpy array or a torch tensor (used as it is, on its device
        and dtype, as PF-Net would).
    k: number of samples, 1 <= k <= n.
    ran: PF-Net's flag: True starts at index 0, False at index 1.
    Returns int64 indices (k,) or (b, k). PF-Net's quirks are kept: a point farther than 1e5
    units from every sample never lowers its initial distance of 1e10.
    """
    import torch  # only here: the samplers and the CLI load without it

    xyz = points if isinstance(points, torch.Tensor) else torch.from_numpy(np.asarray(points))
    single = xyz.dim() == 2
    if single:
        xyz = xyz.unsqueeze(0)
    if xyz.dim() != 3 or xyz.shape[-1] != 3:
        raise ValueError(f"points must have shape (n, 3) or (b, n, 3), got {tuple(points.shape)}")
    b, n, _ = xyz.shape
    if n == 0:
        raise ValueError("points is empty (0 points)")
    if not 0 < k <= n:
        raise ValueError(f"k must be in [1, n={n}], got k={k}")
    if not ran and n < 2:
        raise ValueError("ran=False starts at index 1 and needs at least 2 points")
    if not torch.isfinite(xyz).all():
        raise ValueError("points has NaN or inf coordinates")
    device = xyz.device
    centroids = torch.zeros(b, k, dtype=torch.long, device=device)
    # PF-Net's tensors were float32; a float64 cloud keeps its precision here.
    distance = torch.ones(b, n, device=device, dtype=xyz.dtype) * 1e10
    farthest = torch.full((b,), 0 if ran else 1, dtype=torch.long, device=device)
    batch_indices = torch.arange(b, dtype=torch.long, device=device)
    for i in range(k):
        centroids[:, i] = farthest
        centroid = xyz[batch_indices, farthest, :].view(b, 1, 3)
        dist = torch.sum((xyz - centroid) ** 2, -1)
        mask = dist < distance
        distance[mask] = dist[mask]
        farthest = torch.max(distance, -1)[1]
    out = centroids.cpu().numpy()
    return out[0] if single else out
