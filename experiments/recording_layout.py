"""The Rerun blueprint sent with every study recording: the layout the viewer opens with.

Left, large: one tab per situation, the frame in 3D seen from behind the ego, to its right and above (road,
labelled vehicles, the scan coloured by actor); under it Pred->GT and GT->Pred of every method
against density (the paper's Fig. 6). Right: one tab per target holding one small view per
method (the target's partial cloud, the true hidden part and that method's prediction, in the
target's vehicle frame); under it the report's Table 2 and clearance table as text. The time
panel opens paused on the density timeline. Entity paths are experiments.recording's.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

ERRORS = (("pred_gt", "Pred->GT"), ("gt_pred", "GT->Pred"))
TEXTS = (("report/table2", "Table 2: Pred->GT / GT->Pred"), ("report/clearance", "Collision clearance"))


@dataclass(frozen=True)
class SituationLayout:
    """What the layout shows of one situation: its entity root, a title, the eye of its 3D
    view (position and target, metres, world frame) and its targets (entity root, label)."""

    root: str
    title: str
    eye: tuple[float, float, float]
    look: tuple[float, float, float]
    targets: tuple[tuple[str, str], ...]


def eye_on(frame, reach: float = 80.0) -> tuple[tuple, tuple]:
    """(eye position, look target), world frame, metres: a three-quarter view from behind the
    ego and to its right, looking at the middle of the vehicles within `reach` of the ego,
    so that vehicles in a line along the road (and their labels) stand apart."""
    ego = frame.ego
    near = [a for a in frame.others if np.hypot(a.x - ego.x, a.y - ego.y) <= reach] or [ego]
    centre = np.array([[np.mean([a.x for a in near]), np.mean([a.y for a in near]), 0.0]])
    middle = ego.to_vehicle(centre)[0]
    eye, look = ego.to_world(np.array([middle + np.array([-16.0, -12.0, 10.0]), middle]))
    return tuple(float(v) for v in eye), tuple(float(v) for v in look)


def study_blueprint(situations: list[SituationLayout], methods: list[str], densities: list[int]):
    """The rerun.blueprint.Blueprint of a study recording (module docstring); the error plots
    span `densities` (the viewer would otherwise frame only the first points it receives)."""
    import rerun.blueprint as rrb

    margin = max(500, (max(densities) - min(densities)) // 20) if densities else 500
    span = rrb.TimeAxis(
        view_range=rrb.TimeRange(
            start=rrb.TimeRangeBoundary.absolute(seq=min(densities, default=0) - margin),
            end=rrb.TimeRangeBoundary.absolute(seq=max(densities, default=0) + margin),
        )
    )

    scenes = [
        rrb.Spatial3DView(
            origin=s.root,
            contents=[f"{s.root}/road", f"{s.root}/vehicles/**", f"{s.root}/scan"],
            name=s.title,
            background=rrb.BackgroundKind.GradientDark,
            eye_controls=rrb.EyeControls3D(position=s.eye, look_target=s.look, eye_up=(0.0, 0.0, 1.0)),
        )
        for s in situations
    ]
    errors = [
        rrb.TimeSeriesView(
            origin=f"errors/{key}",
            name=f"{title} x1000 against density",
            plot_legend=rrb.Corner2D.RightTop,
            axis_x=span,
        )
        for key, title in ERRORS
    ]
    targets = [
        rrb.Grid(
            *[
                rrb.Spatial3DView(
                    origin=root,
                    contents=[f"{root}/partial", f"{root}/missing", f"{root}/predicted/{method}"],
                    name=method,
                    background=rrb.BackgroundKind.GradientDark,
                )
                for method in methods
            ],
            name=label,
        )
        for s in situations
        for root, label in s.targets
    ]
    texts = [rrb.TextDocumentView(origin=origin, name=name) for origin, name in TEXTS]
    left = rrb.Vertical(rrb.Tabs(*scenes), rrb.Horizontal(*errors), row_shares=[3, 2])
    right = rrb.Vertical(rrb.Tabs(*targets), rrb.Tabs(*texts), row_shares=[3, 2])
    return rrb.Blueprint(
        rrb.Horizontal(left, right, column_shares=[3, 2]),
        rrb.TimePanel(timeline="density", play_state="paused", state="collapsed"),
        rrb.BlueprintPanel(state="collapsed"),
        rrb.SelectionPanel(state="collapsed"),
    )
