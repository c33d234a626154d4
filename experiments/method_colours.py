"""One colour per completion method, shared by the report's figures and the Rerun recording,
so that a method looks the same in a PNG and in the viewer."""

from __future__ import annotations

# matplotlib's tab10, fixed per method instead of by plotting order
METHOD_COLOURS = {
    "pfnet/ifps_reference": "#1f77b4",
    "pfnet/cell_ifps": "#ff7f0e",
    "symmetric": "#2ca02c",
    "mirror": "#d62728",
    "box": "#9467bd",
    "none": "#8c564b",
    "pfnet/ifps": "#e377c2",
}
OTHER_COLOURS = ("#bcbd22", "#17becf", "#7f7f7f")


def method_colour(method: str) -> str:
    """The '#rrggbb' colour of a method; a method not listed gets one from its name."""
    if method in METHOD_COLOURS:
        return METHOD_COLOURS[method]
    return OTHER_COLOURS[sum(method.encode()) % len(OTHER_COLOURS)]


def method_rgb(method: str) -> tuple[int, int, int]:
    """method_colour as (r, g, b), 0-255."""
    code = method_colour(method)
    return int(code[1:3], 16), int(code[3:5], 16), int(code[5:7], 16)
