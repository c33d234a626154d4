"""Point samplers with an exact count: IFPS, cell sampling, Cell-IFPS, and PF-Net's original.

>>> idx = cell_ifps(points, 1024)       # (1024,) int64 indices into points
>>> idx = ifps(points, 1024, start=0)   # exact farthest point sampling
>>> first, second = cell_ifps_stages(points, (1024, 512))  # PF-Net's pyramid, indices into points
"""

from completion.sampling.reference import ifps_reference
from completion.sampling.samplers import (
    CELL_IFPS_PHASES,
    CellIfpsResult,
    cell_ifps,
    cell_ifps_details,
    cell_ifps_stages,
    cell_sample,
    fps_kernel,
    ifps,
)

__all__ = [
    "CELL_IFPS_PHASES",
    "CellIfpsResult",
    "cell_ifps",
    "cell_ifps_details",
    "cell_ifps_stages",
    "cell_sample",
    "fps_kernel",
    "ifps",
    "ifps_reference",
]
