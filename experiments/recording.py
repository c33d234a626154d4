"""Rerun recordings of a study: scenes, scans, and each target's clouds on a frame timeline.

World z up, metres. Entity paths, for situation S (the timeline "frame" is the scenario's
frame index; the timeline "density" orders a target's densities):
  S/road                   LineStrips3D: lane centres and road edges
  S/vehicles               Boxes3D: every actor's box, labelled
  S/vehicles/<id>/mesh     Mesh3D: the actor's mesh at its pose
  S/scan                   Points3D: the ego's revolution, coloured by the actor hit
  S/targets/<id>/partial   Points3D: the partial cloud (world frame), per density
  S/targets/<id>/ground_truth, S/targets/<id>/missing: the complete and hidden surfaces
  S/targets/<id>/predicted/<method>: each method's missing region
  S/metrics/<id>/<method>/pred_gt, .../gt_pred: Scalars (normalised units x 1000)
"""

from __future__ import annotations

import colorsys
from pathlib import Path

import numpy as np

GROUND_GREY = (120, 120, 120)
MISS_COLOUR = (40, 40, 40)


def _colour(i: int) -> tuple[int, int, int]:
    r, g, b = colorsys.hsv_to_rgb((0.13 + 0.61803 * i) % 1.0, 0.75, 0.95)
    return int(255 * r), int(255 * g), int(255 * b)


def _path(part: str) -> str:
    import rerun as rr

    return rr.escape_entity_path_part(part)


class Recorder:
    """Writes one .rrd file; call scene() once per situation, then target() for its clouds."""

    def __init__(self, path: str | Path) -> None:
        import rerun as rr

        self._rr = rr
        self.path = Path(path)
        self.stream = rr.RecordingStream("occbench")
        self.stream.save(str(self.path))
        self.stream.log("/", rr.ViewCoordinates.RIGHT_HAND_Z_UP, static=True)
        self._frame: dict[str, int] = {}

    def close(self) -> None:
        self.stream.flush()
        self.stream.disconnect()

    def scene(self, situation: str, scenario, frame_index: int, revolution) -> None:
        rr, rec = self._rr, self.stream
        root = _path(situation)
        self._frame[situation] = frame_index
        rec.set_time("frame", sequence=frame_index)
        lanes = [
            np.column_stack([np.asarray(lane.centre), np.zeros(len(lane.centre))])
            for lane in scenario.road.lanes
        ]
        rec.log(f"{root}/road", rr.LineStrips3D(lanes, colors=[(200, 200, 200)]), static=True)
        frame = scenario.frames[frame_index]
        actors = (frame.ego, *frame.others)
        colours = {a.id: _colour(i) for i, a in enumerate(actors)}
        rec.log(
            f"{root}/vehicles",
            rr.Boxes3D(
                centers=[(a.x, a.y, a.height / 2) for a in actors],
                half_sizes=[(a.length / 2, a.width / 2, a.height / 2) for a in actors],
                rotation_axis_angles=[rr.RotationAxisAngle(axis=(0, 0, 1), radians=a.yaw) for a in actors],
                colors=[colours[a.id] for a in actors],
                labels=[a.id for a in actors],
            ),
        )
        from scene.vehicles import resolve_mesh

        for a in actors:
            if not a.mesh_id:
                continue
            mesh = resolve_mesh(a.mesh_id)
            rec.log(
                f"{root}/vehicles/{_path(a.id)}/mesh",
                rr.Mesh3D(
                    vertex_positions=a.to_world(mesh.vertices),
                    triangle_indices=mesh.faces,
                    albedo_factor=(*colours[a.id], 120),
                ),
            )
        hit = np.isfinite(revolution.range)
        labels = revolution.label[hit]
        scan_colours = np.array(
            [colours.get(lab, GROUND_GREY if lab == "ground" else MISS_COLOUR) for lab in labels],
            dtype=np.uint8,
        )
        rec.log(f"{root}/scan", rr.Points3D(revolution.points_world[hit], colors=scan_colours, radii=0.02))

    def target(
        self, situation: str, actor, density: int, clouds, predictions: dict, rows: list[dict]
    ) -> None:
        rr, rec = self._rr, self.stream
        root = f"{_path(situation)}/targets/{_path(actor.id)}"
        rec.set_time("frame", sequence=self._frame[situation])
        rec.set_time("density", sequence=density)
        rec.log(
            f"{root}/partial",
            rr.Points3D(actor.to_world(clouds.partial), colors=[(255, 255, 255)], radii=0.02),
        )
        rec.log(
            f"{root}/ground_truth",
            rr.Points3D(actor.to_world(clouds.complete), colors=[(90, 200, 90)], radii=0.01),
        )
        rec.log(
            f"{root}/missing",
            rr.Points3D(actor.to_world(clouds.missing), colors=[(60, 140, 255)], radii=0.015),
        )
        for i, (method, points) in enumerate(predictions.items()):
            rec.log(
                f"{root}/predicted/{_path(method)}",
                rr.Points3D(actor.to_world(points), colors=[_colour(i + 7)], radii=0.02),
            )
        for row in rows:
            if row["method"] == "ground_truth":
                continue
            base = f"{_path(situation)}/metrics/{_path(actor.id)}/{_path(row['method'])}"
            rec.log(f"{base}/pred_gt", rr.Scalars(1e3 * row["pred_gt"]))
            rec.log(f"{base}/gt_pred", rr.Scalars(1e3 * row["gt_pred"]))
