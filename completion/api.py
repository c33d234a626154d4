"""completion.complete and Completer: a partial vehicle cloud in, its missing region out.

Contract: points (n, 3) in metres with the vehicle's axes (x forward, y left, z up), origin
anywhere; the result is in the same frame. `completed` is the input unchanged followed by the
prediction. t_sample_ms is the paper's t1 (normalising and the three input scales),
t_generate_ms its t2 (the generator's forward pass and the way back to the caller's frame;
for "symmetric", the fusion with the mirror image too).

Methods: "symmetric" (the default: PF-Net fused with the partial's mirror image,
completion.symmetric), "pfnet" (the paper's PF-Net alone) and the baselines. What the caller
knows of the scan (`sensor`, `ground`, `scan`: completion.consistency, same frame) is
optional; with it, no predicted point lies in space the scan saw through or below the ground.
"""

from __future__ import annotations

import functools
import time
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from completion import baselines
from completion.consistency import ScanContext, enforce
from completion.inputs import Normalisation, check_cloud, check_sampler, input_scales
from completion.methods import DEFAULT_METHOD, METHODS
from completion.pfnet import Generator, fused_for_inference
from completion.symmetric import fuse
from completion.weights import load_weights

DEFAULT_WEIGHTS = Path(__file__).parent / "pretrained" / "pfnet_default.safetensors"


@dataclass(frozen=True, eq=False)
class CompletionResult:
    """missing (m, 3) and completed (n + m, 3), float64, the caller's frame; times in ms."""

    missing: np.ndarray
    completed: np.ndarray
    t_sample_ms: float
    t_generate_ms: float
    method: str
    sampler: str | None

    @property
    def t_total_ms(self) -> float:
        return self.t_sample_ms + self.t_generate_ms


class Completer:
    """A loaded PF-Net generator; load once, complete many clouds."""

    def __init__(self, generator: Generator, sampler: str, training: dict, path: Path | None = None) -> None:
        self.generator = fused_for_inference(generator.eval())
        self.sampler = check_sampler(sampler)
        self.training = training
        self.path = path
        self.device = next(generator.parameters()).device
        self._model = self._frozen_for_cpu() or self.generator
        with torch.inference_mode():  # warm up now, not inside the first t2
            zeros = tuple(torch.zeros(1, s, 3, device=self.device) for s in self.config.scales)
            for _ in range(2):
                self._forward(zeros)

    @classmethod
    def from_pretrained(cls, path: str | Path | None = None, *, device: str = "cpu") -> Completer:
        """The shipped default weights (no download), or the weights file `path`."""
        path = Path(path) if path is not None else DEFAULT_WEIGHTS
        generator, sampler, training = load_weights(path)
        return cls(generator.to(device), sampler, training, path)

    def _frozen_for_cpu(self) -> torch.jit.ScriptModule | None:
        """On the CPU, the generator traced and frozen (torch.jit.freeze and
        optimize_for_inference fuse each convolution with its ReLU and pick faster kernels):
        about 30% off t2 for the same outputs, to float rounding. None elsewhere, or where
        that fails (a torch without torch.jit, say): then the eager generator answers."""
        if self.device.type != "cpu":
            return None
        example = tuple(torch.zeros(1, s, 3) for s in self.config.scales)
        try:
            with warnings.catch_warnings(), torch.inference_mode():
                # torch.jit warns that it is deprecated, on every call: that one warning only
                warnings.filterwarnings("ignore", category=DeprecationWarning)
                warnings.filterwarnings("ignore", message=".*deprecated.*")
                traced = torch.jit.trace(self.generator, (example,), check_trace=False)
                return torch.jit.optimize_for_inference(torch.jit.freeze(traced.eval()))
        except Exception as error:  # any failure of the optimisation leaves the eager path
            warnings.warn(
                f"the generator could not be frozen for the CPU ({type(error).__name__}: {error}); "
                "the eager model answers, about 30% slower",
                RuntimeWarning,
                stacklevel=3,
            )
            return None

    def _forward(self, scales: tuple[torch.Tensor, torch.Tensor, torch.Tensor]) -> torch.Tensor:
        """The generator's detail points (b, d, 3) for the scales."""
        return self._model(scales)[2]

    @property
    def config(self):
        return self.generator.config

    def _prepare(self, points, sampler: str, seed: int):
        cloud = check_cloud(points)
        norm = Normalisation.of(cloud, self.config.unit)
        scales = input_scales(norm.to_model(cloud), self.config.scales, sampler, np.random.default_rng(seed))
        return cloud, norm, scales

    def complete(
        self,
        points,
        *,
        sampler: str | None = None,
        seed: int = 0,
        symmetric: bool = False,
        sensor=None,
        ground: float | None = None,
        scan=None,
    ) -> CompletionResult:
        """The completion of one cloud (module docstring); `sampler` overrides the one the
        weights were trained with; `seed` draws the largest scale's subset; `symmetric`
        fuses the prediction with the mirror image; sensor (3,), ground (z) and scan (m, 3)
        are what the caller knows of the scan, in the points' frame."""
        sampler = check_sampler(sampler or self.sampler)
        context = ScanContext.of(sensor, ground, scan)
        start = time.perf_counter()
        cloud, norm, scales = self._prepare(points, sampler, seed)
        sampled = time.perf_counter()
        with torch.inference_mode():
            detail = self._forward(tuple(torch.from_numpy(s)[None].to(self.device) for s in scales))
        missing = self._finish(cloud, norm.to_caller(detail[0].cpu().numpy()), context, symmetric)
        done = time.perf_counter()
        return CompletionResult(
            missing,
            np.concatenate([cloud, missing]),
            1e3 * (sampled - start),
            1e3 * (done - sampled),
            _method(symmetric),
            sampler,
        )

    def _finish(self, cloud: np.ndarray, predicted: np.ndarray, context: ScanContext | None, symmetric: bool):
        """The generator's points (caller's frame) fused with the mirror image or held to the
        scan context; ValueError when the generator gave NaN or infinite points (broken
        weights), rather than passing them on."""
        if not np.isfinite(predicted).all():
            raise ValueError(
                f"the model predicted NaN or infinite points: its weights ({self.path}) are broken"
            )
        return fuse(cloud, predicted, context) if symmetric else enforce(predicted, cloud, context)

    def complete_batch(
        self,
        clouds: Sequence,
        *,
        sampler: str | None = None,
        seed: int = 0,
        symmetric: bool = False,
        contexts: Sequence[dict] | None = None,
    ) -> list[CompletionResult]:
        """complete() of every cloud (each its own n), with one forward pass for all of them;
        each result carries the batch's times divided evenly. contexts: one dict of
        complete()'s sensor/ground/scan per cloud, or None."""
        sampler = check_sampler(sampler or self.sampler)
        if contexts is not None and len(contexts) != len(clouds):
            raise ValueError(f"contexts has {len(contexts)} entries for {len(clouds)} clouds")
        known = [ScanContext.of(**c) for c in contexts] if contexts is not None else [None] * len(clouds)
        if len(clouds) == 0:
            return []
        start = time.perf_counter()
        prepared = []
        for i, points in enumerate(clouds):
            try:
                prepared.append(self._prepare(points, sampler, seed + i))
            except ValueError as error:
                raise ValueError(f"cloud {i}: {error}") from None
        sampled = time.perf_counter()
        batch = tuple(
            torch.from_numpy(np.stack([p[2][j] for p in prepared])).to(self.device) for j in range(3)
        )
        with torch.inference_mode():
            detail = self._forward(batch).cpu().numpy()
        results = [
            (cloud, self._finish(cloud, norm.to_caller(d), context, symmetric))
            for (cloud, norm, _), d, context in zip(prepared, detail, known, strict=True)
        ]
        done = time.perf_counter()
        t1, t2 = 1e3 * (sampled - start) / len(clouds), 1e3 * (done - sampled) / len(clouds)
        method = _method(symmetric)
        return [CompletionResult(m, np.concatenate([c, m]), t1, t2, method, sampler) for c, m in results]


def _method(symmetric: bool) -> str:
    return "symmetric" if symmetric else "pfnet"


@functools.lru_cache(maxsize=4)
def _completer(path: str | None) -> Completer:
    return Completer.from_pretrained(path)


def complete(
    points,
    *,
    method: str = DEFAULT_METHOD,
    sampler: str | None = None,
    weights: str | Path | None = None,
    sensor=None,
    ground: float | None = None,
    scan=None,
) -> CompletionResult:
    """Completes one partial cloud with the symmetry-aware PF-Net (the default), PF-Net alone
    (the shipped weights, or `weights`) or a baseline ("none", "mirror", "box"); sensor (3,),
    ground (z) and scan (m, 3): what is known of the scan (module docstring), same frame.
    `sampler` defaults to the one the weights were trained with, as in Completer.complete."""
    if method not in METHODS:
        raise ValueError(f"unknown method {method!r}; choose from {METHODS}")
    if method in ("symmetric", "pfnet"):
        return _completer(None if weights is None else str(weights)).complete(
            points, sampler=sampler, symmetric=method == "symmetric", sensor=sensor, ground=ground, scan=scan
        )
    context = ScanContext.of(sensor, ground, scan)
    start = time.perf_counter()
    cloud = check_cloud(points)
    missing = enforce(baselines.BASELINES[method](cloud), cloud, context)
    elapsed = 1e3 * (time.perf_counter() - start)
    return CompletionResult(missing, np.concatenate([cloud, missing]), 0.0, elapsed, method, None)
