"""Point cloud completion: PF-Net with exact-count samplers, and simple baselines.

>>> result = completion.complete(points)            # (n, 3) metres, vehicle axes
>>> result.missing, result.completed                # (m, 3), (n + m, 3), same frame
>>> completer = completion.Completer.from_pretrained()
>>> completer.complete_batch([cloud_a, cloud_b])    # one forward pass

This package imports none of scene, lidar or experiments, so it serves real scans as well.
"""

from completion.api import METHODS, Completer, CompletionResult, complete

__all__ = ["METHODS", "Completer", "CompletionResult", "complete"]
