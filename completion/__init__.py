"""Point cloud completion: PF-Net with exact-count samplers, and simple baselines.

>>> result = completion.complete(points)            # (n, 3) metres, vehicle axes
>>> result.missing, result.completed                # (m, 3), (n + m, 3), same frame
>>> completer = completion.Completer.from_pretrained()
>>> completer.complete_batch([cloud_a, cloud_b])    # one forward pass

This package imports none of scene, lidar or experiments, so it serves real scans as well.
"""

from completion.methods import METHODS

__all__ = ["METHODS", "Completer", "CompletionResult", "complete"]


def __getattr__(name: str):
    """The API is imported on first use: its torch takes seconds to load, and a command such
    as `occbench --help` or a script that only samples points needs none of it."""
    if name in ("Completer", "CompletionResult", "complete"):
        from completion import api

        return getattr(api, name)
    raise AttributeError(f"module 'completion' has no attribute {name!r}")
