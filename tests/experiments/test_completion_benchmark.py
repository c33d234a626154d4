"""experiments.completion_benchmark: the real-car targets, judged per view."""

from dataclasses import fields

import pytest

from experiments.completion_benchmark import (
    REAL_ROWS,
    RealRow,
    RealViews,
    WorseExtent,
    box_crop,
    format_real,
    predict,
    real_checks,
    real_totals,
    shown_prediction,
    spanned_extents,
)
from experiments.real_cars import Score


def test_an_extent_the_partial_spans_may_not_come_out_more_than_5_cm_worse():
    raw = {"length_error": 0.04, "width_error": 0.30}  # the length spanned, the width not
    assert spanned_extents(raw, {"length_error": 0.12, "width_error": 0.60}) == (["length"], ["length"])
    assert spanned_extents(raw, {"length_error": 0.08, "width_error": 0.60}) == (["length"], [])
    # better is fine, and an extent the partial does not span is not judged at all
    assert spanned_extents(raw, {"length_error": 0.01, "width_error": 0.90}) == (["length"], [])
    assert spanned_extents({"length_error": 0.10, "width_error": 0.02}, raw) == (
        ["length", "width"],
        ["width"],
    )


def _row(occlusion: str, count: int, spanned: int, worse: int, view: str = "self-occluded") -> RealRow:
    score = {f.name: 0.1 for f in fields(Score)} | {"pred_gt_cm2": 1.0, "gt_pred_cm2": 1.0, "outside": 0.0}
    scores = {m: dict(score) for m in REAL_ROWS}
    scores["mirror"] = {**score, "pred_gt_cm2": 2.0, "gt_pred_cm2": 2.0}
    raw = {"length_error": 0.1, "width_error": 0.1, "centre_error": 0.1}
    made_worse = (WorseExtent("builtin:car-normal", view, 2048, 0, "length", 0.02, 0.3),) * worse
    return RealRow(view, 2048, occlusion, count, scores, raw, "real", spanned, made_worse)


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
    # and the report names the view, so that a user can look at it
    listed = [line for line in format_real(rows) if line.startswith("- builtin:car-normal")]
    assert listed == ["- builtin:car-normal self-occluded 2048 view 0: length 0.020 -> 0.300 m"] * worse


def test_the_views_scored_are_named_and_bad_ones_refused():
    assert RealViews().describe() == "views 0 to 1 of each mesh, view kind and density"
    shown = RealViews(3, first=2, heading_error=2.5, align=True).describe()
    assert shown.startswith("views 2 to 4 of each mesh") and "turned 2.5 degrees off" in shown
    assert "aligned to the partial's fitted footprint" in shown
    with pytest.raises(ValueError, match="must be >= 0, got 2 and -1"):
        RealViews(2, first=-1)
    with pytest.raises(ValueError, match="within \\(-90, 90\\) degrees, got 95"):
        RealViews(heading_error=95.0)
    assert "a box crop of the scan 0.2 m wider than the car" in RealViews(crop=0.2).describe()
    with pytest.raises(ValueError, match=r"the crop's margin must be 0 to 2\.0 m, got -0\.1"):
        RealViews(crop=-0.1)
    assert "10 stray returns added to each (0.3-1.5 m on" in RealViews(strays=10).describe()
    assert "symmetric not told the ground" in RealViews(ground_told=False).describe()
    assert "ground" not in RealViews().describe()
    with pytest.raises(ValueError, match="stray returns a view must be >= 0, got -1"):
        RealViews(strays=-1)


def test_a_view_shown_in_a_turned_frame_is_scored_in_its_own():
    import numpy as np

    from completion import Completer
    from experiments.real_cars import footprint_errors, make_view

    completer = Completer.from_pretrained()
    v = make_view("builtin:car-normal", "self-occluded", 10048, 0, caster="pybullet")
    exact = shown_prediction(completer, "symmetric", v, RealViews(), 0)
    context = {"sensor": v.sensor, "ground": 0.0, "scan": v.context, "top_elevation": v.top_elevation}
    np.testing.assert_array_equal(exact, predict(completer, "symmetric", v.partial, context))
    # not told the ground, the default takes the one the scan's road shows: here z = 0 exactly
    unknown = shown_prediction(completer, "symmetric", v, RealViews(ground_told=False), 0)
    del context["ground"]
    np.testing.assert_array_equal(unknown, predict(completer, "symmetric", v.partial, context))
    np.testing.assert_allclose(unknown, exact, atol=1e-9)
    width = {}
    for align in (False, True):
        turned = shown_prediction(completer, "symmetric", v, RealViews(heading_error=4.0, align=align), 1)
        # back in the view's frame: the car's own box holds it as it holds the exact frame's
        assert abs(turned[:, 2].max() - exact[:, 2].max()) < 0.05
        width[align] = footprint_errors(np.concatenate([v.partial, turned]), v)[1]
    exact_width = footprint_errors(np.concatenate([v.partial, exact]), v)[1]
    # 4 degrees off, the mirror image lies 8 off the far side; aligned, the width holds
    assert width[False] > exact_width + 0.08 and width[True] < exact_width + 0.03


def test_a_box_crop_holds_the_car_and_the_road_and_is_completed_as_the_car():
    import numpy as np

    from completion import Completer
    from experiments.real_cars import make_view

    v = make_view("builtin:car-normal", "self-occluded", 2048, 0, caster="pybullet")
    crop, rest = box_crop(v, 0.2)
    np.testing.assert_array_equal(crop[: len(v.partial)], v.partial)
    added = crop[len(v.partial) :]
    assert len(added) > 300 and (np.abs(added[:, 2]) < 0.01).all()  # the road beside and under it
    assert len(added) + len(rest) == len(v.context)
    assert (np.abs(added[:, :2]) <= v.hi[:2] + 0.2 + 1e-9).all()
    # the crop's road goes among the scan's returns, so the completion is the car's own
    completer = Completer.from_pretrained()
    cropped = shown_prediction(completer, "symmetric", v, RealViews(crop=0.2), 0)
    car = crop[:, 2] >= 0.05
    context = {"sensor": v.sensor, "ground": 0.0, "top_elevation": v.top_elevation}
    alone = predict(
        completer, "symmetric", crop[car], {**context, "scan": np.concatenate([rest, crop[~car]])}
    )
    np.testing.assert_allclose(cropped, alone, atol=1e-6)


def test_stray_returns_lie_on_along_the_rays_of_the_partials_points():
    import numpy as np

    from experiments.completion_benchmark import STRAY_REACH, with_strays
    from experiments.real_cars import make_view

    v = make_view("builtin:car-normal", "self-occluded", 2048, 0, caster="pybullet")
    out = with_strays(v, v.partial, 10, seed=3)
    np.testing.assert_array_equal(out[:2048], v.partial)
    np.testing.assert_array_equal(out, with_strays(v, v.partial, 10, seed=3))  # seeded
    strays = out[2048:]
    # each one STRAY_REACH past a partial point, on that point's ray from the sensor
    seen = v.partial - v.sensor
    seen_range = np.linalg.norm(seen, axis=1)
    for stray in strays - v.sensor:
        cosine = seen @ stray / (seen_range * np.linalg.norm(stray))
        j = int(np.argmax(cosine))
        assert cosine[j] > 1 - 1e-12
        assert STRAY_REACH[0] <= np.linalg.norm(stray) - seen_range[j] <= STRAY_REACH[1]
