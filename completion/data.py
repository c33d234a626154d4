"""Training examples from an occbench dataset folder (the format written by `occbench
dataset`: manifest.json and shard-*.npz of partial, complete and visible arrays, vehicle
frame, metres). This package reads the files itself rather than importing lidar.

Each sample becomes one example in the model's normalised frame (completion.inputs), taken
from its partial cloud: the three input scales from the chosen sampler, and the missing
region (the complete surface's hidden samples) at the decoder's three point counts: exact
IFPS of it down to `detail` points (repeated in turn when it has fewer), then IFPS of those
down to `secondary` and `primary`, as the paper obtains Y'_gt and Y''_gt; and what the scan
says is empty, for the training's scan-consistency loss: the sensor's position and the
ground (z = 0 of the vehicle frame), in the model's frame.

A model with PFNetConfig.mirror_input sees the partial followed by its mirror image
(completion.symmetric.mirror_image, through the plane the caller gives: in training the one
that inference would take, completion.train.mirror_planes), and its
missing region is what lies beyond that mirror image (completion.symmetric.beyond_mirror), as
PF-Net's is what lies beyond its input: the fusion puts the mirror image's own points on the
rest, so the model's points are spent on the ends and the roof that no mirror reaches.

Where asked, a share of the partials is given a few stray returns and every partial is cut as
the completion cuts it before the model sees it (completion.augment), before the
normalisation, so that training sees what inference gives the model.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from completion.augment import as_inferred, training_strays
from completion.inputs import Normalisation, input_scales
from completion.pfnet import PFNetConfig
from completion.sampling import ifps
from completion.symmetric import beyond_mirror, mirror_image
from storage.dataset_layout import read_manifest, shard_path


@dataclass(frozen=True, eq=False)
class Examples:
    """scales: three (N, s_i, 3) float32 tensors; truth: (N, primary|secondary|detail, 3);
    sensor (N, 3) and ground (N,) float32 tensors in the model's frame (the sensor NaN where
    the dataset did not record it); box (N, 2, 3) float32, the true vehicle's box (its complete
    surface's lowest and highest corner) in the model's frame; centre (N, 3) and scale (N,)
    undo the normalisation; occlusion (N,)."""

    scales: tuple[torch.Tensor, torch.Tensor, torch.Tensor]
    truth: tuple[torch.Tensor, torch.Tensor, torch.Tensor]
    sensor: torch.Tensor
    ground: torch.Tensor
    box: torch.Tensor
    centre: np.ndarray
    scale: np.ndarray
    occlusion: np.ndarray
    mesh_id: np.ndarray

    def __len__(self) -> int:
        return len(self.scale)

    def subset(self, index) -> Examples:
        index = np.asarray(index)
        t = torch.from_numpy(index)
        return Examples(
            tuple(s[t] for s in self.scales),
            tuple(g[t] for g in self.truth),
            self.sensor[t],
            self.ground[t],
            self.box[t],
            self.centre[index],
            self.scale[index],
            self.occlusion[index],
            self.mesh_id[index],
        )


def read_dataset(folder: str | Path) -> dict[str, np.ndarray]:
    """All samples of a dataset folder, concatenated: partial (N, n, 3), complete (N, m, 3),
    visible (N, m), occlusion (N,), mesh_id (N,), and sensor_position (N, 3) where the shards
    have it... ValueError naming the problem."""
    folder = Path(folder)
    _, shards = read_manifest(folder)
    if not shards:
        raise ValueError(f"{folder}: the dataset has no finished shards")
    parts = []
    for s in shards:
        path = shard_path(folder, s)
        try:
            with np.load(path, allow_pickle=False) as f:
                part = {k: f[k] for k in ("partial", "complete", "visible", "occlusion", "mesh_id")}
                if "sensor_position" in f:  # make_examples takes a dataset without it
                    part["sensor_position"] = f["sensor_position"]
                parts.append(part)
        except (OSError, KeyError, ValueError) as error:
            raise ValueError(f"{path}: unreadable shard ({error})") from None
    return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}


def missing_targets(missing: np.ndarray, config: PFNetConfig) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The missing region (k, 3), normalised, at the decoder's (primary, secondary, detail) counts."""
    if len(missing) >= config.detail:
        detail = missing[ifps(missing, config.detail)]
    else:
        detail = missing[np.arange(config.detail) % len(missing)]
    unique = np.unique(detail, axis=0)

    def fewer(k):
        return unique[ifps(unique, k)] if len(unique) >= k else unique[np.arange(k) % len(unique)]

    return fewer(config.primary), fewer(config.secondary), detail


def make_examples(
    samples: dict[str, np.ndarray],
    config: PFNetConfig,
    sampler: str,
    seed: int = 0,
    planes: np.ndarray | None = None,
    strays: float = 0.0,
    inferred: bool = False,
) -> Examples:
    """The examples of read_dataset's samples (module docstring); samples with no hidden
    surface sample are left out (nothing to predict). planes (N,): the y of each sample's
    mirror plane (metres, vehicle frame), which a mirror-input model needs. `strays`: the
    share of partials given stray returns (completion.augment.training_strays, drawn from
    `seed`); `inferred`: each partial as the completion would give it to the model
    (completion.augment.as_inferred: lone returns and the road left out), after the strays."""
    if not 0 <= strays <= 1:
        raise ValueError(f"the share of partials given strays must lie in [0, 1], got {strays}")
    if config.mirror_input and (planes is None or len(planes) != len(samples["partial"])):
        got = "none" if planes is None else len(planes)
        raise ValueError(
            f"a mirror-input model needs one mirror plane per sample: {len(samples['partial'])}, got {got}"
        )
    rng = np.random.default_rng(seed)
    # its own stream: the input scales drawn as without strays
    stray_rng = np.random.default_rng([seed, 1])
    unknown = np.full((len(samples["partial"]), 3), np.nan)
    sensor_positions = samples.get("sensor_position", unknown)
    scales = [[], [], []]
    truth = [[], [], []]
    centres, sizes, sensors, grounds, boxes, kept = [], [], [], [], [], []
    for i in range(len(samples["partial"])):
        hidden = ~samples["visible"][i]
        if not hidden.any():
            continue
        partial = samples["partial"][i].astype(np.float64)
        sensor = sensor_positions[i].astype(np.float64)
        if strays > 0 and stray_rng.random() < strays:
            partial = np.concatenate([partial, training_strays(partial, sensor, stray_rng)])
        if inferred:
            partial = as_inferred(partial, sensor)
        try:
            norm = Normalisation.of(partial, config.unit)
        except ValueError as error:
            raise ValueError(f"sample {i} of the dataset: {error}") from None
        seen, missing = partial, samples["complete"][i][hidden]
        if config.mirror_input:
            mirrored = mirror_image(partial, float(planes[i]))
            seen = np.concatenate([partial, mirrored])
            beyond = beyond_mirror(missing, mirrored, partial)
            if beyond.any():  # else the mirror gives all of it: PF-Net's points stand on it too
                missing = missing[beyond]
        for j, s in enumerate(input_scales(norm.to_model(seen), config.scales, sampler, rng)):
            scales[j].append(s)
        for j, g in enumerate(missing_targets(norm.to_model(missing), config)):
            truth[j].append(g)
        centres.append(norm.centre)
        sizes.append(norm.scale)
        sensors.append(norm.to_model(sensor))
        grounds.append(norm.to_model(np.zeros(3))[2])
        complete = samples["complete"][i].astype(np.float64)
        boxes.append(norm.to_model(np.stack([complete.min(axis=0), complete.max(axis=0)])))
        kept.append(i)
    if not kept:
        raise ValueError("no sample has a hidden region to learn from")
    kept = np.array(kept)
    stack = lambda xs: torch.from_numpy(np.stack(xs).astype(np.float32))  # noqa: E731
    return Examples(
        tuple(stack(s) for s in scales),
        tuple(stack(t) for t in truth),
        stack(sensors),
        stack(grounds),
        stack(boxes),
        np.array(centres),
        np.array(sizes),
        samples["occlusion"][kept],
        samples["mesh_id"][kept],
    )
