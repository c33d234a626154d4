"""experiments.completion_benchmark: the real-car targets, judged per view."""

import pytest

from experiments.completion_benchmark import REAL_ROWS, RealRow, real_checks, real_totals, spanned_extents


def test_an_extent_the_partial_spans_may_not_come_out_more_than_5_cm_worse():
    raw = {"length_error": 0.04, "width_error": 0.30}  # the length spanned, the width not
    assert spanned_extents(raw, {"length_error": 0.12, "width_error": 0.60}) == (1, 1)
    assert spanned_extents(raw, {"length_error": 0.08, "width_error": 0.60}) == (1, 0)
    # better is fine, and an extent the partial does not span is not judged at all
    assert spanned_extents(raw, {"length_error": 0.01, "width_error": 0.90}) == (1, 0)
    assert spanned_extents({"length_error": 0.10, "width_error": 0.02}, raw) == (2, 1)


def _row(occlusion: str, count: int, spanned: int, worse: int, view: str = "self-occluded") -> RealRow:
    score = {"pred_gt_cm2": 1.0, "gt_pred_cm2": 1.0, "outside": 0.0, "length_error": 0.1, "width_error": 0.1}
    scores = {m: dict(score) for m in REAL_ROWS}
    scores["mirror"] = {**score, "pred_gt_cm2": 2.0, "gt_pred_cm2": 2.0}
    raw = {"length_error": 0.1, "width_error": 0.1, "centre_error": 0.1}
    return RealRow(view, 2048, occlusion, count, scores, raw, "real", spanned, worse)


@pytest.mark.parametrize("worse", [0, 1])
def test_one_spanned_extent_made_worse_in_any_bin_misses_the_target(worse):
    rows = [_row("0.0-0.6", 3, 4, 0), _row("0.6-0.7", 2, 2, worse)]
    assert real_totals(rows)[("self-occluded", 2048)].spanned == 6
    checks = dict(real_checks(rows))
    (text,) = [t for t in checks if "never more than 5 cm worse" in t]
    assert f"{worse} of the 6 lengths and widths it spans within 10 cm" in text
    assert checks[text] is (worse == 0)
    # the means alone, the same either way, would not tell
    assert checks["self-occluded 2048: symmetric beats mirror on both errors"]
