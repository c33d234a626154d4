"""Weights and training checkpoints as safetensors: tensors plus JSON metadata, no pickle.

A weights file holds the generator's tensors under "generator." and, in its metadata,
"format" (FORMAT), "config" (PFNetConfig as JSON), "sampler" (the sampler it was trained
with) and "training" (a JSON summary: command, data, epochs, scores). A checkpoint adds the
discriminator ("discriminator."), both Adam states ("optimizer_g.", "optimizer_d.") and the
epoch reached, so that training resumes where it stopped.
"""

from __future__ import annotations

import json
from pathlib import Path

import torch

from completion.pfnet import Discriminator, Generator, PFNetConfig
from storage.atomic import written_whole

FORMAT = "occbench-pfnet-1"


def _save(tensors: dict[str, torch.Tensor], metadata: dict[str, str], path: Path) -> Path:
    from safetensors.torch import save_file

    path = Path(path)
    with written_whole(path) as tmp:
        save_file({k: v.detach().cpu().contiguous() for k, v in tensors.items()}, str(tmp), metadata=metadata)
    return path


def _read(path: Path) -> tuple[dict[str, torch.Tensor], dict[str, str]]:
    from safetensors import SafetensorError, safe_open

    path = Path(path)
    if not path.is_file():
        raise ValueError(f"{path}: no such weights file")
    try:
        with safe_open(str(path), framework="pt") as f:
            metadata = f.metadata() or {}
            tensors = {k: f.get_tensor(k) for k in f.keys()}
    except (SafetensorError, OSError, ValueError) as error:
        raise ValueError(f"{path}: not a readable safetensors file ({error})") from None
    if metadata.get("format") != FORMAT:
        raise ValueError(
            f"{path}: not occbench PF-Net weights (format {metadata.get('format')!r}, expected {FORMAT!r})"
        )
    return tensors, metadata


def _part(tensors: dict[str, torch.Tensor], prefix: str) -> dict[str, torch.Tensor]:
    return {k[len(prefix) :]: v for k, v in tensors.items() if k.startswith(prefix)}


def _load_module(module: torch.nn.Module, state: dict[str, torch.Tensor], path: Path, what: str) -> None:
    own = module.state_dict()
    missing, extra = sorted(set(own) - set(state)), sorted(set(state) - set(own))
    wrong = [k for k in own if k in state and own[k].shape != state[k].shape]
    if missing or extra or wrong:
        detail = "; ".join(
            p
            for p in (
                f"missing {missing[:3]}" if missing else "",
                f"unexpected {extra[:3]}" if extra else "",
                f"shape of {wrong[0]} is {tuple(state[wrong[0]].shape)}, the config needs "
                f"{tuple(own[wrong[0]].shape)}"
                if wrong
                else "",
            )
            if p
        )
        raise ValueError(f"{path}: the {what} tensors do not match its config ({detail})")
    # load_state_dict casts silently: integer weights would load as whole numbers
    cast = [k for k in own if state[k].dtype != own[k].dtype]
    if cast:
        found, needed = state[cast[0]].dtype, own[cast[0]].dtype
        raise ValueError(f"{path}: the {what} tensor {cast[0]} is {found}, the model needs {needed}")
    module.load_state_dict(state)


def without_denormals(tensors: dict[str, torch.Tensor]) -> dict[str, torch.Tensor]:
    """The tensors with subnormal float values (below the smallest normal float, which weight
    decay leaves behind in unused weights) set to zero: on a CPU each one costs a slow path,
    and a fifth of them made the generator twice as slow. Outputs change by less than 1e-37."""
    out = {}
    for key, value in tensors.items():
        if value.is_floating_point():
            tiny = torch.finfo(value.dtype).tiny
            value = torch.where(value.abs() < tiny, torch.zeros_like(value), value)
        out[key] = value
    return out


def save_weights(path: Path, generator: Generator, sampler: str, training: dict) -> Path:
    """Writes the generator as a weights file (module docstring), without subnormal values;
    whole or not at all."""
    tensors = without_denormals({f"generator.{k}": v for k, v in generator.state_dict().items()})
    metadata = {
        "format": FORMAT,
        "config": generator.config.to_json(),
        "sampler": sampler,
        "training": json.dumps(training, sort_keys=True),
    }
    return _save(tensors, metadata, path)


def load_weights(path: Path) -> tuple[Generator, str, dict]:
    """(generator in eval mode, sampler, training summary) of a weights or checkpoint file;
    ValueError naming the file for a missing, corrupt or mismatched one."""
    tensors, metadata = _read(path)
    try:
        config = PFNetConfig.from_json(metadata["config"])
        training = json.loads(metadata.get("training", "{}"))
    except (KeyError, TypeError, ValueError) as error:
        raise ValueError(f"{path}: its config metadata is unreadable ({error})") from None
    generator = Generator(config)
    _load_module(generator, without_denormals(_part(tensors, "generator.")), path, "generator")
    return generator.eval(), metadata.get("sampler", "cell_ifps"), training


def _optimizer_tensors(optimizer: torch.optim.Optimizer, prefix: str) -> tuple[dict, str]:
    state = optimizer.state_dict()
    tensors = {}
    for index, values in state["state"].items():
        for key, value in values.items():
            tensors[f"{prefix}{index}.{key}"] = torch.as_tensor(value)
    return tensors, json.dumps(state["param_groups"])


def _optimizer_state(tensors: dict[str, torch.Tensor], prefix: str, groups: str) -> dict:
    state: dict[int, dict[str, torch.Tensor]] = {}
    for key, value in _part(tensors, prefix).items():
        index, _, name = key.partition(".")
        state.setdefault(int(index), {})[name] = value
    return {"state": state, "param_groups": json.loads(groups)}


def save_checkpoint(
    path: Path,
    generator: Generator,
    discriminator: Discriminator,
    optimizers: tuple[torch.optim.Optimizer, torch.optim.Optimizer],
    sampler: str,
    training: dict,
) -> Path:
    """Everything needed to resume training after `training["epoch"]` epochs."""
    tensors = {f"generator.{k}": v for k, v in generator.state_dict().items()}
    tensors.update({f"discriminator.{k}": v for k, v in discriminator.state_dict().items()})
    g_tensors, g_groups = _optimizer_tensors(optimizers[0], "optimizer_g.")
    d_tensors, d_groups = _optimizer_tensors(optimizers[1], "optimizer_d.")
    tensors.update(g_tensors)
    tensors.update(d_tensors)
    metadata = {
        "format": FORMAT,
        "config": generator.config.to_json(),
        "sampler": sampler,
        "training": json.dumps(training, sort_keys=True),
        "groups_g": g_groups,
        "groups_d": d_groups,
    }
    return _save(tensors, metadata, path)


def load_checkpoint(
    path: Path,
    generator: Generator,
    discriminator: Discriminator,
    optimizers: tuple[torch.optim.Optimizer, torch.optim.Optimizer],
) -> dict:
    """Restores a checkpoint into the given modules and optimizers; returns its training dict."""
    tensors, metadata = _read(path)
    if metadata.get("config") != generator.config.to_json():
        raise ValueError(f"{path}: the checkpoint is of another model config ({metadata.get('config')})")
    _load_module(generator, _part(tensors, "generator."), path, "generator")
    _load_module(discriminator, _part(tensors, "discriminator."), path, "discriminator")
    try:
        optimizers[0].load_state_dict(_optimizer_state(tensors, "optimizer_g.", metadata["groups_g"]))
        optimizers[1].load_state_dict(_optimizer_state(tensors, "optimizer_d.", metadata["groups_d"]))
        return json.loads(metadata["training"])
    except (KeyError, ValueError) as error:
        raise ValueError(f"{path}: the checkpoint's optimizer state is unreadable ({error})") from None


def blend_weights(first: Path, second: Path, share: float, out: Path) -> Path:
    """Writes to `out` the generator whose every float tensor is (1 - share) * first's + share *
    second's (a "model soup"; integer tensors, BatchNorm's batch counts, are second's). Meant for
    a fine-tune and the weights it started from: a blend of the two can keep most of what the
    fine-tune gained and less of what it lost. Both must have the same config and sampler;
    ValueError naming what differs, and `out` is left as it was."""
    if not 0.0 <= share <= 1.0:
        raise ValueError(f"blend share must lie in [0, 1], got {share}")
    start, start_sampler, _ = load_weights(first)
    generator, sampler, training = load_weights(second)
    if start.config != generator.config:
        raise ValueError(
            f"{first} and {second} have different configs ({start.config} vs {generator.config})"
        )
    if start_sampler != sampler:
        raise ValueError(f"{first} was trained with sampler {start_sampler}, {second} with {sampler}")
    own = start.state_dict()
    generator.load_state_dict(
        {
            key: torch.lerp(own[key].double(), value.double(), share).to(value.dtype)
            if value.is_floating_point()
            else value
            for key, value in generator.state_dict().items()
        }
    )
    # the second's summary, with this blend's record over any blend it came from itself (whose
    # record stays in that file)
    training = {**training, "blend": {"share": share, "first": str(first), "second": str(second)}}
    return save_weights(out, generator, sampler, training)
