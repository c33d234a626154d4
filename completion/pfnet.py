"""PF-Net (Huang et al., CVPR 2020) as its authors built it, with one width multiplier.

Generator = multi-resolution encoder (one CMLP per input scale, fused by a 1x1 convolution
over the scale axis) + point pyramid decoder (primary, secondary and detail points of the
missing region). Discriminator = the authors' small PointNet on the detail points. Channel
counts are the authors' times `width` (design.md section 4 has the full-width figures); the
point counts are parameters too. Everything works in the normalised frame of
completion.inputs (the partial cloud centred and scaled to the unit sphere).
"""

from __future__ import annotations

import copy
import itertools
import json
from dataclasses import asdict, dataclass

import torch
from torch import nn


@dataclass(frozen=True)
class PFNetConfig:
    """width: multiplier of every channel count (1.0 = the authors' model);
    scales: points of the encoder's three inputs, largest first;
    primary, secondary, detail: points the decoder predicts at each level (each level must
    multiply the one before by a whole number);
    unit: metres that the model's unit length stands for (completion.inputs.Normalisation);
    0 scales each partial by its own radius, as the paper does;
    mirror_input: the encoder sees the partial together with its mirror image
    (completion.symmetric.mirror_image) rather than the partial alone, and the decoder predicts
    the hidden surface beyond both (completion.data); the normalisation is the partial's
    either way."""

    width: float = 1.0
    scales: tuple[int, int, int] = (2048, 1024, 512)
    primary: int = 64
    secondary: int = 128
    detail: int = 512
    unit: float = 0.0
    mirror_input: bool = False

    def __post_init__(self) -> None:
        object.__setattr__(self, "scales", tuple(int(s) for s in self.scales))
        if not (self.unit == 0 or 0.1 <= self.unit <= 100):
            raise ValueError(f"unit must be 0 (the partial's radius) or 0.1 to 100 metres, got {self.unit}")
        if not (0 < self.width <= 4):
            raise ValueError(f"width must lie in (0, 4], got {self.width}")
        if len(self.scales) != 3 or not (self.scales[0] >= self.scales[1] >= self.scales[2] >= 1):
            raise ValueError(f"scales must be three decreasing point counts, got {self.scales}")
        if not (0 < self.primary <= self.secondary <= self.detail):
            raise ValueError(
                f"need 0 < primary <= secondary <= detail, got "
                f"{self.primary}, {self.secondary}, {self.detail}"
            )
        if self.secondary % self.primary or self.detail % self.secondary:
            raise ValueError(
                f"secondary must be a multiple of primary and detail of secondary, got "
                f"{self.primary}, {self.secondary}, {self.detail}"
            )

    def channels(self, full: int) -> int:
        """The authors' channel count `full`, times the width (at least 4)."""
        return max(4, round(full * self.width))

    def to_json(self) -> str:
        return json.dumps(asdict(self), sort_keys=True)

    @classmethod
    def from_json(cls, text: str) -> PFNetConfig:
        data = json.loads(text)
        return cls(**{**data, "scales": tuple(data["scales"])})


def _conv_bn(c_in: int, c_out: int) -> nn.Sequential:
    return nn.Sequential(nn.Conv1d(c_in, c_out, 1), nn.BatchNorm1d(c_out), nn.ReLU())


class CMLP(nn.Module):
    """Per-point MLP 3 -> 64 -> 64 -> 128 -> 256 -> 512 -> 1024 (times width); the last four
    layers are max-pooled over the points and concatenated: (b, 3, n) -> (b, 1920 * width)."""

    def __init__(self, config: PFNetConfig) -> None:
        super().__init__()
        c = [3, *(config.channels(f) for f in (64, 64, 128, 256, 512, 1024))]
        self.layers = nn.ModuleList(_conv_bn(a, b) for a, b in itertools.pairwise(c))
        self.features = sum(c[3:])

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        pooled = []
        for i, layer in enumerate(self.layers):
            x = layer(x)
            if i >= 2:
                pooled.append(x.amax(dim=2))
        return torch.cat(pooled, dim=1)


class Generator(nn.Module):
    """Three scales ((b, s_i, 3), normalised) -> primary (b, p, 3), secondary (b, s, 3) and
    detail (b, d, 3) points of the missing region, normalised frame."""

    def __init__(self, config: PFNetConfig) -> None:
        super().__init__()
        self.config = config
        ch = config.channels
        self.encoders = nn.ModuleList(CMLP(config) for _ in range(3))
        latent = self.encoders[0].features
        self.fuse = nn.Sequential(nn.Conv1d(3, 1, 1), nn.BatchNorm1d(1), nn.ReLU())
        self.fc1 = nn.Sequential(nn.Linear(latent, ch(1024)), nn.ReLU())
        self.fc2 = nn.Sequential(nn.Linear(ch(1024), ch(512)), nn.ReLU())
        self.fc3 = nn.Sequential(nn.Linear(ch(512), ch(256)), nn.ReLU())
        self.primary = nn.Linear(ch(256), config.primary * 3)
        self.per_primary = config.secondary // config.primary
        self.per_secondary = config.detail // config.secondary
        self.secondary_features = nn.Sequential(nn.Linear(ch(512), ch(128) * config.primary), nn.ReLU())
        self.secondary_offsets = nn.Conv1d(ch(128), self.per_primary * 3, 1)
        self.detail_features = nn.Sequential(nn.Linear(ch(1024), ch(512) * config.secondary), nn.ReLU())
        self.detail_offsets = nn.Sequential(
            nn.Conv1d(ch(512), ch(512), 1),
            nn.ReLU(),
            nn.Conv1d(ch(512), ch(256), 1),
            nn.ReLU(),
            nn.Conv1d(ch(256), self.per_secondary * 3, 1),
        )

    def forward(self, scales: tuple[torch.Tensor, torch.Tensor, torch.Tensor]):
        b = scales[0].shape[0]
        ch, cfg = self.config.channels, self.config
        latent = torch.stack(
            [enc(s.transpose(1, 2)) for enc, s in zip(self.encoders, scales, strict=True)], 1
        )
        latent = self.fuse(latent).squeeze(1)  # (b, 1920 w): the scales fused by a 1x1 convolution
        x1 = self.fc1(latent)
        x2 = self.fc2(x1)
        x3 = self.fc3(x2)
        primary = self.primary(x3).view(b, cfg.primary, 3)
        f2 = self.secondary_features(x2).view(b, ch(128), cfg.primary)
        offsets2 = self.secondary_offsets(f2).transpose(1, 2).reshape(b, cfg.primary, self.per_primary, 3)
        secondary = (primary.unsqueeze(2) + offsets2).reshape(b, cfg.secondary, 3)
        f3 = self.detail_features(x1).view(b, ch(512), cfg.secondary)
        offsets3 = self.detail_offsets(f3).transpose(1, 2).reshape(b, cfg.secondary, self.per_secondary, 3)
        detail = (secondary.unsqueeze(2) + offsets3).reshape(b, cfg.detail, 3)
        return primary, secondary, detail


class Discriminator(nn.Module):
    """(b, d, 3) points -> (b,) logits that they are a real missing region. Per-point MLP
    64 -> 64 -> 128 -> 256 (times width); the last three max-pooled and concatenated, then
    FC 256 -> 128 -> 16 -> 1 (the first two times width)."""

    def __init__(self, config: PFNetConfig) -> None:
        super().__init__()
        ch = config.channels
        c = [3, ch(64), ch(64), ch(128), ch(256)]
        self.layers = nn.ModuleList(_conv_bn(a, b) for a, b in itertools.pairwise(c))
        self.head = nn.Sequential(
            nn.Linear(sum(c[2:]), ch(256)),
            nn.BatchNorm1d(ch(256)),
            nn.ReLU(),
            nn.Linear(ch(256), ch(128)),
            nn.BatchNorm1d(ch(128)),
            nn.ReLU(),
            nn.Linear(ch(128), 16),
            nn.BatchNorm1d(16),
            nn.ReLU(),
            nn.Linear(16, 1),
        )

    def forward(self, points: torch.Tensor) -> torch.Tensor:
        x, pooled = points.transpose(1, 2), []
        for i, layer in enumerate(self.layers):
            x = layer(x)
            if i >= 1:
                pooled.append(x.amax(dim=2))
        return self.head(torch.cat(pooled, dim=1)).squeeze(1)


def fused_for_inference(generator: Generator) -> Generator:
    """An inference-only copy of `generator` with every batch normalisation folded into the
    convolution before it: the same outputs in eval mode (to float rounding), with a third
    fewer operations on the paper's t2 path. Not for training (the statistics are gone)."""
    from torch.nn.utils.fusion import fuse_conv_bn_eval

    fused = copy.deepcopy(generator).eval()
    for module in fused.modules():
        if isinstance(module, nn.Sequential) and len(module) == 3 and isinstance(module[1], nn.BatchNorm1d):
            conv, bn, relu = module[0], module[1], module[2]
            if isinstance(conv, nn.Conv1d):
                module[0] = fuse_conv_bn_eval(conv, bn)
                module[1] = nn.Identity()
                module[2] = relu
    return fused
