"""The recording of a small real study read back from the file: blueprint views, the errors
against density, the tables as text, and readable labels (`rerun rrd print -vvv`)."""

import subprocess

import numpy as np
import pandas as pd
import pytest

from experiments.study import StudyConfig, run_study

SMALL = StudyConfig(
    situations=("following",),
    densities=(2048, 4048),
    samplers=("cell_ifps",),
    baselines=("mirror",),
    duration=4.0,
)


def read_rrd(path) -> list[dict]:
    """Every row of every chunk in the file: {"store": "Recording" | "Blueprint", "entity": path,
    column name: cell text} from the table dump of `rerun rrd print -vvv`."""
    text = subprocess.run(
        ["rerun", "rrd", "print", "-vvv", str(path)], capture_output=True, text=True, timeout=300, check=True
    ).stdout
    rows, store, entity, header = [], None, None, None
    for line in text.splitlines():
        stripped = line.strip()
        if stripped in ("Recording,", "Blueprint,"):
            store = stripped[:-1]
        elif line.startswith("Chunk("):
            entity, header = line.split(" - ")[1].strip(), None
        elif stripped.startswith("│ │ RowId"):
            header = [c.strip(" │") for c in stripped.split("┆")]
        elif stripped.startswith("│ │ row_") and header is not None:
            cells = [c.strip(" │") for c in stripped.split("┆")]
            rows.append({"store": store, "entity": entity, **dict(zip(header, cells, strict=True))})
    return rows


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    run_study(SMALL, out)
    return pd.read_parquet(out / "results.parquet"), read_rrd(out / "recording.rrd")


def test_the_blueprint_shows_the_frame_each_targets_methods_the_errors_and_the_tables(recorded):
    _, rows = recorded
    views = {
        (
            r["ViewBlueprint:class_identifier"],
            r["ViewBlueprint:space_origin"],
            r.get("ViewBlueprint:display_name"),
        )
        for r in rows
        if r["store"] == "Blueprint" and "ViewBlueprint:class_identifier" in r
    }
    kinds = {}
    for kind, origin, name in views:
        kinds.setdefault(kind.strip("[]"), set()).add((origin.strip("[]"), (name or "").strip("[]")))
    assert any(o == "following" and n.startswith("following: frame") for o, n in kinds["3D"])
    methods = {"pfnet/cell_ifps", "symmetric", "mirror"}
    for target in ("car_ahead", "car_beyond", "oncoming"):
        shown = {n for o, n in kinds["3D"] if o == f"following/targets/{target}"}
        assert shown == methods, target
    assert {o for o, _ in kinds["TimeSeries"]} == {"errors/pred_gt", "errors/gt_pred"}
    assert {o for o, _ in kinds["TextDocument"]} == {"report/table2", "report/clearance"}
    panel = {k: v for r in rows if r["entity"] == "/time_panel" for k, v in r.items()}
    assert panel["TimePanelBlueprint:timeline"] == "[density]"


def test_the_errors_lie_on_the_density_timeline_as_the_mean_over_targets(recorded):
    results, rows = recorded
    scored = results[results["method"] != "ground_truth"]
    for method, escaped in (("symmetric", "symmetric"), ("pfnet/cell_ifps", "pfnet\\/cell_ifps")):
        for key in ("pred_gt", "gt_pred"):
            logged = {
                int(r["density"]): float(r["Scalars:scalars"].strip("[]"))
                for r in rows
                if r["entity"] == f"/errors/{key}/{escaped}" and "Scalars:scalars" in r
            }
            expected = scored[scored["method"] == method].groupby("density")[key].mean() * 1e3
            assert sorted(logged) == [2048, 4048]
            np.testing.assert_allclose(
                [logged[d] for d in (2048, 4048)], expected.loc[[2048, 4048]], rtol=1e-5
            )
    paper = {
        int(r["density"]) for r in rows if r["entity"] == "/errors/pred_gt/paper_original" and "density" in r
    }
    assert paper == {2048, 4048, 6048, 8048, 10048}
    table = next(r for r in rows if r["entity"] == "/report/table2" and "TextDocument:text" in r)
    assert "Table 2" in table["TextDocument:text"]


def test_one_label_per_vehicle_above_its_roof_and_the_boxes_unlabelled(recorded):
    _, rows = recorded
    labels = next(r for r in rows if r["entity"] == "/following/vehicles/labels" and "Points3D:labels" in r)
    assert set(labels["Points3D:labels"].strip("[]").split(", ")) == {
        "ego",
        "car_ahead",
        "car_beyond",
        "oncoming",
    }
    boxes = [r for r in rows if r["entity"] == "/following/vehicles" and "Boxes3D:half_sizes" in r]
    assert boxes and not any("Boxes3D:labels" in r for r in boxes)
