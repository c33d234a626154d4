"""Training PF-Net on an occbench dataset: the authors' recipe, shortened for a CPU.

One epoch visits every training example once in a seeded order, in batches. Each batch
takes a discriminator step (real missing regions against the generator's detail points) and
a generator step on lambda_c * equation 1 + lambda_a * the adversarial loss (+ scan_weight
times the scan-consistency loss: no point below the ground or where the partial's rays went
through, the training side of what `complete` enforces given the sensor), with Adam and
a step decay of the learning rate (x0.2 every 40/201 of the run, as the authors' 40 of 201
epochs). After every epoch it scores the validation set (Pred->GT and GT->Pred of the detail
points, normalised units), writes a checkpoint beside the output, and writes the weights when
the validation Chamfer distance is the best so far. A run on an existing checkpoint of the
same settings resumes after the last finished epoch.
"""

from __future__ import annotations

import os
import time
from collections.abc import Callable
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import torch

from completion.data import Examples, make_examples, read_dataset
from completion.losses import (
    LAMBDA_A,
    LAMBDA_C,
    adversarial_loss,
    alpha,
    box_loss,
    completion_loss,
    directed,
    extent_loss,
    scan_loss,
)
from completion.pfnet import Discriminator, Generator, PFNetConfig
from completion.train_config import TrainConfig
from completion.weights import load_checkpoint, load_weights, save_checkpoint, save_weights


def checkpoint_path(out: Path) -> Path:
    return Path(out).with_name(Path(out).stem + ".ckpt.safetensors")


def epoch_path(out: Path, epoch: int) -> Path:
    """Where keep_epochs puts the weights after `epoch` (1-based)."""
    return Path(out).with_name(f"{Path(out).stem}.epoch{epoch}.safetensors")


@dataclass(frozen=True)
class Batch:
    """One batch on the device: the three input scales and the three truths (Examples), what
    the scan says (sensor (b, 3), ground (b,), scale (b,) metres per model unit) and the true
    box (b, 2, 3)."""

    scales: tuple[torch.Tensor, ...]
    truth: tuple[torch.Tensor, ...]
    sensor: torch.Tensor
    ground: torch.Tensor
    scale: torch.Tensor
    box: torch.Tensor

    @classmethod
    def of(cls, examples: Examples, index: torch.Tensor, device: torch.device) -> Batch:
        return cls(
            tuple(s[index].to(device) for s in examples.scales),
            tuple(t[index].to(device) for t in examples.truth),
            examples.sensor[index].to(device),
            examples.ground[index].to(device),
            torch.from_numpy(examples.scale[index.numpy()]).float().to(device),
            examples.box[index].to(device),
        )


def evaluate(generator: Generator, examples: Examples, device: torch.device, batch: int = 64) -> dict:
    """Mean Pred->GT and GT->Pred of the detail points, normalised units (the partial's sphere),
    their scan-consistency loss (`scan`, the same units squared), box loss (`box`) and, where
    the largest scale is the scan's returns, extent loss (`extent`, ends short and past alike)."""
    generator.eval()
    pred_gt, gt_pred, scan, box, extent = [], [], [], [], []
    with torch.inference_mode():
        for lo in range(0, len(examples), batch):
            part = Batch.of(examples, torch.arange(lo, min(lo + batch, len(examples))), device)
            detail = generator(part.scales)[2]
            pred_gt.append(directed(detail, part.truth[2]).cpu())
            gt_pred.append(directed(part.truth[2], detail).cpu())
            box.append(box_loss(detail, part.box[:, 0], part.box[:, 1]).cpu())
            if not generator.config.mirror_input:  # else the largest scale is not the scan's returns
                scan.append(scan_loss(detail, part.scales[0], part.sensor, part.ground, part.scale).cpu())
                extent.append(extent_loss(detail, part.scales[0], part.box[:, 0], part.box[:, 1]).cpu())
    p, g = torch.cat(pred_gt).mean().item(), torch.cat(gt_pred).mean().item()
    return {
        "pred_gt": p,
        "gt_pred": g,
        "chamfer": p + g,
        "scan": torch.cat(scan).mean().item() if scan else float("nan"),
        "box": torch.cat(box).mean().item(),
        "extent": torch.cat(extent).mean().item() if extent else float("nan"),
    }


def mirror_planes(samples: dict[str, np.ndarray], weights: Path | None, batch: int = 256) -> np.ndarray:
    """(N,) the y of each sample's mirror plane as the symmetric completion would choose it at
    inference (completion.symmetric.mirror_of with the prediction of `weights`, the shipped
    PF-Net by default): a mirror-input model trains on the mirror images it will be given,
    wrong planes included (on the real-car views 8-31% are more than 10 cm off)."""
    from completion.api import Completer
    from completion.symmetric import mirror_of

    completer = Completer.from_pretrained(weights)
    partials = samples["partial"].astype(np.float64)
    planes = np.empty(len(partials))
    for lo in range(0, len(partials), batch):
        chunk = partials[lo : lo + batch]
        for i, r in enumerate(completer.complete_batch(chunk)):
            planes[lo + i] = mirror_of(chunk[i], r.missing).plane
    return planes


def _examples(folder: Path, config: TrainConfig, model: PFNetConfig, seed: int) -> Examples:
    samples = read_dataset(folder)
    planes = mirror_planes(samples, config.plane_weights) if model.mirror_input else None
    return make_examples(
        samples,
        model,
        config.sampler,
        seed=seed,
        planes=planes,
        strays=config.strays,
        inferred=config.as_inferred,
    )


def _split(config: TrainConfig, model: PFNetConfig, log: Callable[[str], None]) -> tuple[Examples, Examples]:
    start = time.perf_counter()
    train = _examples(config.data, config, model, config.seed)
    if config.val_data is not None:
        val = _examples(config.val_data, config, model, config.seed + 1)
    else:
        order = np.random.default_rng(config.seed).permutation(len(train))
        cut = max(1, round(config.val_share * len(train)))
        train, val = train.subset(np.sort(order[cut:])), train.subset(np.sort(order[:cut]))
    log(f"{len(train)} training and {len(val)} validation examples in {time.perf_counter() - start:.1f} s")
    return train, val


def _start_from(generator: Generator, init: Path, model: PFNetConfig, log: Callable[[str], None]) -> None:
    """Loads init's generator weights. Its unit and mirror_input may differ from this run's: the
    layers have the same shapes, and starting a fixed-unit model from a radius-scaled one (or a
    mirror-input model from one that saw the partial alone) is how a run changes what the
    model sees without learning the features again."""
    start, _, _ = load_weights(init)
    if replace(start.config, unit=model.unit, mirror_input=model.mirror_input) != model:
        raise ValueError(
            f"{init} is a model of another config ({start.config.to_json()}); "
            f"this run trains {model.to_json()}: pass its --width"
        )
    generator.load_state_dict(start.state_dict())
    if start.config.unit != model.unit:
        log(f"{init} was trained at unit {start.config.unit}; this run trains at unit {model.unit}")


def _batches(config: TrainConfig, epoch: int, count: int) -> list[torch.Tensor]:
    """The epoch's batches of example indices, in a seeded order; none of one example, which
    batch normalisation cannot take."""
    order = torch.from_numpy(np.random.default_rng([config.seed, epoch]).permutation(count))
    batches = [order[i : i + config.batch_size] for i in range(0, len(order), config.batch_size)]
    return [b for b in batches if len(b) > 1]


def _step(generator, discriminator, optimizers, batch: Batch, a: float, config: TrainConfig) -> float:
    """One batch: a discriminator step (true missing regions against the detail points), then a
    generator step on LAMBDA_C * equation 1 + LAMBDA_A * the adversarial loss + the config's
    weights times the scan-consistency, box and extent losses of the detail points; its loss."""
    predicted = generator(batch.scales)
    d_loss = adversarial_loss(discriminator(batch.truth[2]), True) + adversarial_loss(
        discriminator(predicted[2].detach()), False
    )
    optimizers[1].zero_grad()
    d_loss.backward()
    optimizers[1].step()
    g_loss = LAMBDA_C * completion_loss(predicted, batch.truth, a) + LAMBDA_A * adversarial_loss(
        discriminator(predicted[2]), True
    )
    lo, hi = batch.box[:, 0], batch.box[:, 1]
    if config.scan_weight > 0:
        scan = scan_loss(predicted[2], batch.scales[0], batch.sensor, batch.ground, batch.scale)
        g_loss = g_loss + config.scan_weight * scan.mean()
    if config.box_weight > 0:
        g_loss = g_loss + config.box_weight * box_loss(predicted[2], lo, hi).mean()
    if config.extent_weight > 0:
        extent = extent_loss(predicted[2], batch.scales[0], lo, hi, config.extent_short)
        g_loss = g_loss + config.extent_weight * extent.mean()
    optimizers[0].zero_grad()
    g_loss.backward()
    optimizers[0].step()
    return g_loss.item()


def train(config: TrainConfig, log: Callable[[str], None] = print, progress=None) -> dict:
    """Trains (or resumes) and returns the training summary stored in the weights."""
    torch.set_num_threads(config.threads or len(os.sched_getaffinity(0)))
    torch.manual_seed(config.seed)
    device = torch.device(config.device or ("cuda" if torch.cuda.is_available() else "cpu"))
    model = PFNetConfig(width=config.width, unit=config.unit, mirror_input=config.mirror_input)
    generator, discriminator = Generator(model).to(device), Discriminator(model).to(device)
    adam = dict(lr=config.lr, betas=(0.9, 0.999), weight_decay=config.weight_decay)
    optimizers = (
        torch.optim.Adam(generator.parameters(), **adam),
        torch.optim.Adam(discriminator.parameters(), **adam),
    )
    step = max(1, round(config.epochs * 40 / 201))
    summary = {"config": config.summary(), "epoch": 0, "history": [], "best": None, "device": str(device)}
    if config.init is not None:
        _start_from(generator, config.init, model, log)
        log(f"generator starts from {config.init}")
    checkpoint = checkpoint_path(config.out)
    if checkpoint.exists():
        summary = load_checkpoint(checkpoint, generator, discriminator, optimizers)
        if not config.same_run(summary["config"]):
            raise ValueError(
                f"{checkpoint} belongs to another training run ({summary['config']}); "
                "remove it or train with the same settings"
            )
        log(f"resuming after epoch {summary['epoch']} from {checkpoint}")
    train_set, val_set = _split(config, model, log)
    for epoch in range(summary["epoch"], config.epochs):
        started = time.perf_counter()
        lr = config.lr * 0.2 ** (epoch // step)
        for optimizer in optimizers:
            for group in optimizer.param_groups:
                group["lr"] = lr
        a = alpha(epoch, config.epochs)
        generator.train()
        discriminator.train()
        batches = _batches(config, epoch, len(train_set))
        losses = []
        for b in batches if progress is None else progress(batches, f"epoch {epoch + 1}/{config.epochs}"):
            batch = Batch.of(train_set, b, device)
            losses.append(_step(generator, discriminator, optimizers, batch, a, config))
        scores = evaluate(generator, val_set, device)
        seconds = time.perf_counter() - started
        record = {"epoch": epoch + 1, "loss": float(np.mean(losses)), "seconds": seconds, "lr": lr, **scores}
        summary["history"].append(record)
        summary["epoch"] = epoch + 1
        log(
            f"epoch {epoch + 1}: loss {record['loss']:.5f}  val Pred->GT {scores['pred_gt']:.5f}  "
            f"GT->Pred {scores['gt_pred']:.5f}  scan {scores['scan']:.6f}  box {scores['box']:.6f}  "
            f"extent {scores['extent']:.5f}  "
            f"({record['seconds']:.0f} s)"
        )
        if summary["best"] is None or scores["chamfer"] < summary["best"]["chamfer"]:
            summary["best"] = record
            summary["train_examples"], summary["val_examples"] = len(train_set), len(val_set)
            save_weights(config.out, generator, config.sampler, summary)
        if config.keep_epochs:  # the best by validation need not be the best elsewhere
            save_weights(epoch_path(config.out, epoch + 1), generator, config.sampler, summary)
        save_checkpoint(checkpoint, generator, discriminator, optimizers, config.sampler, summary)
    return summary
