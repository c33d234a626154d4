"""Top views of scenarios: lanes, vehicle footprints and their tracks."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from scene.model import Scenario


def plot_top_view(scenario: Scenario, path: str | Path, *, frame: int = 0, margin: float = 40.0) -> Path:
    """Draws frame `frame` (footprints, ids) over every actor's track, around the ego.

    The view spans the actors of that frame plus `margin` metres; world frame, x right, y up.
    Writes a PNG (or any format matplotlib knows from the suffix) and returns its path.
    """
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    from matplotlib.patches import Polygon

    if not -len(scenario.frames) <= frame < len(scenario.frames):
        raise ValueError(f"frame {frame} is out of range: the scenario has {len(scenario.frames)} frames")
    shown = scenario.frames[frame]
    xs = [a.x for a in shown.actors]
    x_lo, x_hi = min(xs) - margin, max(xs) + margin
    fig, ax = plt.subplots(figsize=(12, 3.2), dpi=120)
    for lane in scenario.road.lanes:
        (x0, y0), (x1, y1) = lane.centre[0], lane.centre[-1]
        ax.plot([x0, x1], [y0, y1], color="0.75", lw=0.8, ls="--")
        for side in (-0.5, 0.5):
            ax.plot([x0, x1], [y0 + side * lane.width, y1 + side * lane.width], color="0.4", lw=0.8)
    tracks: dict[str, list[tuple[float, float]]] = {}
    for f in scenario.frames:
        for a in f.actors:
            tracks.setdefault(a.id, []).append((a.x, a.y))
    for vid, track in tracks.items():
        ax.plot(
            [p[0] for p in track],
            [p[1] for p in track],
            lw=0.6,
            color="tab:red" if vid == "ego" else "tab:blue",
        )
    for a in shown.actors:
        half = np.array([a.length / 2, a.width / 2, 0.0])
        corners = a.to_world(half * [[1, 1, 0], [-1, 1, 0], [-1, -1, 0], [1, -1, 0]])[:, :2]
        colour = "tab:red" if a.id == shown.ego.id else "tab:blue"
        ax.add_patch(Polygon(corners, closed=True, facecolor=colour, alpha=0.6, edgecolor="k"))
        ax.annotate(a.id, (a.x, a.y + a.width), ha="center", fontsize=7)
    ax.set_xlim(x_lo, x_hi)
    half = sum(lane.width for lane in scenario.road.lanes) / 2 + 3
    ax.set_ylim(-half, half)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    situation = scenario.provenance.get("situation", "")
    ax.set_title(f"{scenario.backend} {situation}, seed {scenario.seed}, t = {shown.time:.1f} s", fontsize=9)
    fig.tight_layout()
    path = Path(path)
    fig.savefig(path, bbox_inches="tight")
    plt.close(fig)
    return path
