"""The report's clearance table, on clearance checks of real box clouds."""

from dataclasses import asdict

import numpy as np
import pandas as pd
import pytest

from experiments.clearance import check, true_footprint
from experiments.report import clearance_table


def _rows(box_surface) -> pd.DataFrame:
    """Two targets at one density: a method that sees each car whole, one that sees it 0.4 m
    short and 0.3 m narrow, and one that sees it 0.2 m long."""
    truth = true_footprint(0.0, 0.0, 0.0, 4.6, 1.9)
    clouds = {
        "whole": box_surface(4.6, 1.9, 1.5),
        "small": box_surface(4.2, 1.6, 1.5),
        "long": box_surface(4.8, 1.9, 1.5),
    }
    rows = []
    for target, occlusion in (("a", 0.55), ("b", 0.85)):
        for method, cloud in clouds.items():
            r = check(cloud, truth, 0.0, 3.5, 1.8)
            row = {"density": 2048, "method": method, "occlusion": occlusion, "target": target}
            rows.append({**row, **asdict(r)})
    return pd.DataFrame(rows)


def test_the_biases_keep_the_sign_the_errors_drop(box_surface):
    frame = _rows(box_surface)
    table = clearance_table(frame).set_index("method")
    assert table.loc["small", "length bias m"] == pytest.approx(-0.4, abs=0.02)
    assert table.loc["small", "length err m"] == pytest.approx(0.4, abs=0.02)
    assert table.loc["small", "width bias m"] == pytest.approx(-0.3, abs=0.02)
    assert table.loc["long", "length bias m"] == pytest.approx(0.2, abs=0.02)
    assert table.loc["long", "width bias m"] == pytest.approx(0.0, abs=0.02)
    assert abs(table.loc["whole", "length bias m"]) < 0.02
    # 0.15 m too narrow at each side: of the six colliding paths a side, the one 0.1 m inside
    # is called clear; a footprint too long calls none clear
    assert table.loc["small", "false-safe rate"] == pytest.approx(1 / 6)
    assert table.loc["long", "false-safe rate"] == 0.0
    assert (table["targets"] == 2).all()


def test_the_biases_by_occlusion_bin(box_surface):
    frame = _rows(box_surface)
    frame.loc[(frame["target"] == "b") & (frame["method"] == "small"), "length_error"] = 0.6
    table = clearance_table(frame, by="occlusion")
    small = table[table["method"] == "small"].set_index("occlusion bin")
    assert sorted(small.index) == ["(0.5, 0.6]", "(0.8, 0.9]"]
    assert small.loc["(0.5, 0.6]", "length bias m"] == pytest.approx(-0.4, abs=0.02)
    assert small.loc["(0.8, 0.9]", "length bias m"] == pytest.approx(0.6)
    assert np.allclose(small["length err m"], small["length bias m"].abs())
