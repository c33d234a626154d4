"""completion.complete and Completer: a partial vehicle cloud in, its missing region out.

Contract: points (n, 3) in metres with the vehicle's axes (x forward, y left, z up), origin
anywhere; the result is in the same frame. `completed` is the input unchanged followed by the
prediction. t_sample_ms is the paper's t1 (normalising and the three input scales),
t_generate_ms its t2 (the generator's forward pass and the way back to the caller's frame;
for "symmetric", the fusion with the mirror image too).

Methods: "symmetric" (the default: PF-Net fused with the partial's mirror image,
completion.symmetric), "pfnet" (the paper's PF-Net alone) and the baselines. What the caller
knows of the scan (`sensor`, `ground`, `scan`, `top_elevation`: completion.consistency, same frame) is
optional; with it, no predicted point lies in space the scan saw through or below the ground
(given the scan's other returns but not the ground, the height of the road they show:
completion.ground.ground_from_scan; `CompletionResult.ground` says which height was used).
`align` turns the frame by the partial's own fitted footprint first, for a heading known only
roughly (a detector's box; completion.heading); the result is still in the caller's frame.
The road's returns in the cloud (a box crop of a real scan holds them) and stray returns off
the car (mixed pixels, dust) are left out of the completion (completion.ground,
completion.strays; `CompletionResult.road` and `.strays` say which), and `completed` keeps them.
"""

from __future__ import annotations

import functools
import time
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np
import torch

from completion import baselines
from completion.consistency import ScanContext, enforce
from completion.ground import ground_from_scan, off_road
from completion.heading import alignment
from completion.inputs import Normalisation, check_cloud, check_sampler, input_scales
from completion.methods import DEFAULT_METHOD, METHODS
from completion.pfnet import Generator, fused_for_inference
from completion.strays import stray_returns
from completion.symmetric import fuse, mirror_of
from completion.weights import load_weights

DEFAULT_WEIGHTS = Path(__file__).parent / "pretrained" / "pfnet_default.safetensors"
# the second model of the default symmetric completion (PFNetConfig.mirror_input)
DEFAULT_MIRROR_WEIGHTS = Path(__file__).parent / "pretrained" / "mirror_default.safetensors"


@dataclass(frozen=True, eq=False)
class CompletionResult:
    """missing (m, 3) and completed (n + m, 3), float64, the caller's frame; times in ms; road
    and strays (n,) bool: the input points taken as the road's returns and as stray returns,
    left out of the completion (completion.ground, completion.strays; `completed` holds them
    still); ground: the ground's height (z, metres) the completion held to, the caller's or,
    where only the scan's other returns were given, the one they show
    (completion.ground.ground_from_scan); None where neither is known."""

    missing: np.ndarray
    completed: np.ndarray
    t_sample_ms: float
    t_generate_ms: float
    method: str
    sampler: str | None
    road: np.ndarray | None = None
    strays: np.ndarray | None = None
    ground: float | None = None

    @property
    def t_total_ms(self) -> float:
        return self.t_sample_ms + self.t_generate_ms


class Completer:
    """A loaded PF-Net generator; load once, complete many clouds. With a second, mirror-input
    generator (PFNetConfig.mirror_input; `mirror`), the symmetric completion runs in two
    stages: this generator's prediction chooses the mirror plane (completion.symmetric.mirror_of),
    and the second one, fed the partial with its mirror image, predicts what lies beyond it."""

    def __init__(
        self,
        generator: Generator,
        sampler: str,
        training: dict,
        path: Path | None = None,
        mirror: Generator | None = None,
        mirror_path: Path | None = None,
    ) -> None:
        if generator.config.mirror_input:
            raise ValueError(
                f"{path or 'the generator'} is a mirror-input model: it completes only as the second "
                "stage of the symmetric completion (Completer.from_pretrained(mirror=...))"
            )
        if mirror is not None and not mirror.config.mirror_input:
            raise ValueError(f"{mirror_path or 'the second generator'} is not a mirror-input model")
        self.generator = fused_for_inference(generator.eval())
        self.sampler = check_sampler(sampler)
        self.training = training
        self.path = path
        self.device = next(generator.parameters()).device
        self._model = _for_inference(self.generator, self.device)
        self.mirror = None if mirror is None else fused_for_inference(mirror.eval()).to(self.device)
        self.mirror_path = mirror_path
        self._mirror_model = None if self.mirror is None else _for_inference(self.mirror, self.device)

    @classmethod
    def from_pretrained(
        cls, path: str | Path | None = None, *, mirror: str | Path | None = None, device: str = "cpu"
    ) -> Completer:
        """The shipped default weights (no download), or the weights file `path`; `mirror`, the
        second stage's weights (a mirror-input model), defaults to the shipped one with the
        shipped weights and to none with a file of the caller's (then the symmetric completion
        fuses that file's prediction with the mirror image, in one stage)."""
        path = Path(path) if path is not None else DEFAULT_WEIGHTS
        generator, sampler, training = load_weights(path)
        if mirror is None and path == DEFAULT_WEIGHTS and DEFAULT_MIRROR_WEIGHTS.exists():
            mirror = DEFAULT_MIRROR_WEIGHTS
        second = None if mirror is None else load_weights(Path(mirror))[0]
        return cls(
            generator.to(device), sampler, training, path, second, None if mirror is None else Path(mirror)
        )

    def _forward(self, scales: tuple[torch.Tensor, torch.Tensor, torch.Tensor], model=None) -> torch.Tensor:
        """The detail points (b, d, 3) of the generator (or `model`) for the scales."""
        return (self._model if model is None else model)(scales)[2]

    @property
    def config(self):
        return self.generator.config

    def _prepare(self, cloud: np.ndarray, sampler: str, seed: int):
        """The normalisation and input scales of a checked cloud (n, 3)."""
        norm = Normalisation.of(cloud, self.config.unit)
        scales = input_scales(norm.to_model(cloud), self.config.scales, sampler, np.random.default_rng(seed))
        return norm, scales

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
        top_elevation: float | None = None,
        align: bool = False,
    ) -> CompletionResult:
        """The completion of one cloud (module docstring); `sampler` overrides the one the
        weights were trained with; `seed` draws the largest scale's subset; `symmetric`
        fuses the prediction with the mirror image; sensor (3,), ground (z), scan (m, 3) and
        top_elevation (the sensor's highest beam, radians) are what the caller knows of the
        scan, in the points' frame (completion.consistency.ScanContext); `align` completes in
        the frame of the partial's fitted footprint (completion.heading), for a heading known
        only to a few degrees."""
        sampler = check_sampler(sampler or self.sampler)
        context = ScanContext.of(sensor, ground, scan, top_elevation)
        (cloud,), (found,), (missing,), t_sample, t_generate = self._complete_all(
            [points], sampler, seed, symmetric, [context], lambda _: "", align
        )
        return _result(cloud, found, missing, 1e3 * t_sample, 1e3 * t_generate, _method(symmetric), sampler)

    def complete_batch(
        self,
        clouds: Sequence,
        *,
        sampler: str | None = None,
        seed: int = 0,
        symmetric: bool = False,
        contexts: Sequence[dict] | None = None,
        align: bool = False,
    ) -> list[CompletionResult]:
        """complete() of every cloud (each its own n), with one forward pass for all of them
        (per stage); each result carries the batch's times divided evenly. contexts: one dict
        of complete()'s sensor/ground/scan/top_elevation per cloud, or None; `align` as in
        complete()."""
        sampler = check_sampler(sampler or self.sampler)
        if contexts is not None and len(contexts) != len(clouds):
            raise ValueError(f"contexts has {len(contexts)} entries for {len(clouds)} clouds")
        known = [ScanContext.of(**c) for c in contexts] if contexts is not None else [None] * len(clouds)
        if len(clouds) == 0:
            return []
        inputs, findings, missing, t_sample, t_generate = self._complete_all(
            clouds, sampler, seed, symmetric, known, lambda i: f"cloud {i}: ", align
        )
        t1, t2 = 1e3 * t_sample / len(clouds), 1e3 * t_generate / len(clouds)
        method = _method(symmetric)
        return [
            _result(c, found, m, t1, t2, method, sampler)
            for c, found, m in zip(inputs, findings, missing, strict=True)
        ]

    def _complete_all(self, clouds, sampler: str, seed: int, symmetric: bool, contexts, label, align=False):
        """The checked clouds, the Findings of each (_in_completion_frame), their predictions
        (caller's frame) and the seconds spent sampling (t1, the alignment included) and on the
        rest (t2). Cloud i takes seed + i; label(i) prefixes its errors."""
        start = time.perf_counter()
        # checked: the caller's clouds; inputs and contexts: the car's points in the
        # completion's frame, the aligned one where asked (turns)
        checked, findings, turns, inputs, prepared = [], [], [], [], []
        contexts = list(contexts)
        for i, points in enumerate(clouds):
            try:
                cloud, found, seen, contexts[i], turn = _in_completion_frame(points, contexts[i], align)
                prepared.append(self._prepare(seen, sampler, seed + i))
            except ValueError as error:
                raise ValueError(f"{label(i)}{error}") from None
            checked.append(cloud)
            findings.append(found)
            turns.append(turn)
            inputs.append(seen)
        t_sample = time.perf_counter() - start
        first = self._generate([p[1] for p in prepared], self._model, self.path)
        predicted = [norm.to_caller(d) for (norm, _), d in zip(prepared, first, strict=True)]
        missing, t_second = self._held(inputs, predicted, sampler, seed, symmetric, contexts)
        t_sample += t_second
        missing = [m if t is None else t.back(m) for m, t in zip(missing, turns, strict=True)]
        return checked, findings, missing, t_sample, time.perf_counter() - start - t_sample

    def _held(self, inputs, predicted, sampler: str, seed: int, symmetric: bool, contexts):
        """The predictions (completion frame) held to what each scan shows, fused with the
        mirror image where `symmetric` (through the second model where there is one), and the
        seconds its input scales took (part of t1)."""
        if not symmetric:
            return [enforce(p, c, k) for c, p, k in zip(inputs, predicted, contexts, strict=True)], 0.0
        if self.mirror is None:
            return [fuse(c, p, k) for c, p, k in zip(inputs, predicted, contexts, strict=True)], 0.0
        # the second stage: the mirror this prediction chooses, then the model beyond it
        mirrors = [mirror_of(c, p, k) for c, p, k in zip(inputs, predicted, contexts, strict=True)]
        sampled = time.perf_counter()
        seconds = [
            self._mirror_input(c, m.image, sampler, seed + i)
            for i, (c, m) in enumerate(zip(inputs, mirrors, strict=True))
        ]
        t_second = time.perf_counter() - sampled
        beyond = self._generate([s[1] for s in seconds], self._mirror_model, self.mirror_path)
        missing = [
            fuse(c, norm.to_caller(d), k, mirror=m)
            for c, (norm, _), d, k, m in zip(inputs, seconds, beyond, contexts, mirrors, strict=True)
        ]
        return missing, t_second

    def _mirror_input(self, cloud: np.ndarray, image: np.ndarray, sampler: str, seed: int):
        """The second model's normalisation (the partial's) and input scales: the partial
        followed by its mirror image."""
        norm = Normalisation.of(cloud, self.mirror.config.unit)
        seen = norm.to_model(np.concatenate([cloud, image]))
        return norm, input_scales(seen, self.mirror.config.scales, sampler, np.random.default_rng(seed))

    def _generate(self, scales: list, model, path: Path | None) -> np.ndarray:
        """The detail points (b, d, 3), normalised, of one forward pass of `model` over every
        cloud's scales; ValueError when it gave NaN or infinite points (broken weights), rather
        than passing them on."""
        batch = tuple(torch.from_numpy(np.stack([s[j] for s in scales])).to(self.device) for j in range(3))
        with torch.inference_mode():
            detail = self._forward(batch, model).cpu().numpy()
        if not np.isfinite(detail).all():
            raise ValueError(f"the model predicted NaN or infinite points: its weights ({path}) are broken")
        return detail


def _for_inference(generator: Generator, device: torch.device):
    """The generator to run: on the CPU traced and frozen (torch.jit.freeze and
    optimize_for_inference fuse each convolution with its ReLU and pick faster kernels):
    about 30% off t2 for the same outputs, to float rounding. Elsewhere, or where that fails
    (a torch without torch.jit, say), the eager generator. Warmed up either way, so that the
    first t2 is not the warm-up."""
    model = generator
    zeros = tuple(torch.zeros(1, s, 3, device=device) for s in generator.config.scales)
    if device.type == "cpu":
        try:
            with warnings.catch_warnings(), torch.inference_mode():
                # torch.jit warns that it is deprecated, on every call: that one warning only
                warnings.filterwarnings("ignore", category=DeprecationWarning)
                warnings.filterwarnings("ignore", message=".*deprecated.*")
                traced = torch.jit.trace(generator, (zeros,), check_trace=False)
                model = torch.jit.optimize_for_inference(torch.jit.freeze(traced.eval()))
        except Exception as error:  # any failure of the optimisation leaves the eager path
            warnings.warn(
                f"the generator could not be frozen for the CPU ({type(error).__name__}: {error}); "
                "the eager model answers, about 30% slower",
                RuntimeWarning,
                stacklevel=4,
            )
    with torch.inference_mode():
        for _ in range(2):
            model(zeros)
    return model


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
    top_elevation: float | None = None,
    align: bool = False,
) -> CompletionResult:
    """Completes one partial cloud with the symmetry-aware PF-Net (the default), PF-Net alone
    (the shipped weights, or `weights`) or a baseline ("none", "mirror", "box"); sensor (3,),
    ground (z), scan (m, 3) and top_elevation (radians): what is known of the scan (module
    docstring, completion.consistency.ScanContext), same frame; `align`: complete in the
    frame of the partial's fitted footprint (completion.heading).
    `sampler` defaults to the one the weights were trained with, as in Completer.complete."""
    if method not in METHODS:
        raise ValueError(f"unknown method {method!r}; choose from {METHODS}")
    if method in ("symmetric", "pfnet"):
        return _completer(None if weights is None else str(weights)).complete(
            points,
            sampler=sampler,
            symmetric=method == "symmetric",
            sensor=sensor,
            ground=ground,
            scan=scan,
            top_elevation=top_elevation,
            align=align,
        )
    context = ScanContext.of(sensor, ground, scan, top_elevation)
    start = time.perf_counter()
    checked, found, seen, context, turn = _in_completion_frame(points, context, align)
    missing = enforce(baselines.BASELINES[method](seen), seen, context)
    missing = missing if turn is None else turn.back(missing)
    elapsed = 1e3 * (time.perf_counter() - start)
    return _result(checked, found, missing, 0.0, elapsed, method, None)


def car_returns(
    checked: np.ndarray, context: ScanContext | None
) -> tuple[np.ndarray, np.ndarray, np.ndarray, ScanContext | None]:
    """(car, road, strays, context): of a checked cloud (n, 3) (check_cloud; metres), the points
    the completion keeps for the model, and which of the n it leaves out as stray returns
    (completion.strays) and, of the rest, as the road's (completion.ground.off_road), both (n,)
    bool; the context with the road's returns among its scan's and, where it has the scan's
    other returns but not the ground, the ground they show (completion.ground.ground_from_scan).
    ValueError where too few points lie above the road. Training cuts its partials with it too
    (completion.augment)."""
    strays = stray_returns(checked)
    # strays first: one below the car would pass for the road's bottom
    kept = checked[~strays] if strays.any() else checked
    if context is not None and context.ground is None and context.scan is not None:
        estimate = ground_from_scan(kept, context.scan)
        if estimate is not None:
            context = replace(context, ground=estimate)
    car, kept_road, context = off_road(kept, context)
    road = np.zeros(len(checked), dtype=bool)
    road[~strays] = kept_road
    return car, road, strays, context


@dataclass(frozen=True, eq=False)
class Findings:
    """What the completion found in a cloud of n points before completing it: road and strays
    (n,) bool, the points it leaves out as the road's returns and as stray returns
    (completion.ground, completion.strays); ground, the ground's height (z, metres, the
    caller's frame) it holds to, None where unknown (car_returns)."""

    road: np.ndarray
    strays: np.ndarray
    ground: float | None


def _result(
    checked: np.ndarray,
    found: Findings,
    missing: np.ndarray,
    t_sample_ms: float,
    t_generate_ms: float,
    method: str,
    sampler: str | None,
) -> CompletionResult:
    """The CompletionResult of a checked cloud (n, 3) and its prediction (m, 3)."""
    return CompletionResult(
        missing,
        np.concatenate([checked, missing]),
        t_sample_ms,
        t_generate_ms,
        method,
        sampler,
        road=found.road,
        strays=found.strays,
        ground=found.ground,
    )


def _in_completion_frame(points, context: ScanContext | None, align: bool):
    """(checked, findings, seen, context, turn): the caller's points checked (check_cloud),
    what car_returns found in them (Findings); the car's points and the context in the
    completion's frame, and the Turn to it where `align` (completion.heading), else None.
    ValueError names what is wrong with the points."""
    checked = check_cloud(points)
    cloud, road, strays, context = car_returns(checked, context)
    found = Findings(road, strays, None if context is None else context.ground)
    if not align:
        return checked, found, cloud, context, None
    turn = alignment(cloud)
    return checked, found, turn.forward(cloud), turn.context(context), turn
