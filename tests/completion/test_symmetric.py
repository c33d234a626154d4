"""completion.symmetric: the mirror image and PF-Net's prediction fused."""

import dataclasses

import numpy as np
import pytest
import trimesh

from completion import baselines
from completion.consistency import BUMPER_MARGIN, FREE_MARGIN, ScanContext, checker
from completion.nearest import NearestTree
from completion.sampling import ifps
from completion.symmetric import (
    FAR_STRAYS,
    FARTHEST_SHARE,
    LENGTH_TAIL,
    OPEN_SIDE_WIDTH,
    ROOF_STEP,
    Mirror,
    _least_spread,
    beyond_mirror,
    face_plane,
    fuse,
    mirror_image,
    mirror_of,
    refined_plane,
    roof_cap,
    smoothed_across,
    spread_and_dense,
    within_length_tails,
)
from scene.vehicles import resolve_mesh


def _car_half(rng, n=2000, width=1.8):
    """The right half (y < 0) of a 4.4 m box car's surface: side, roof and front, seen."""
    side = np.column_stack([rng.uniform(-2.2, 2.2, n), np.full(n, -width / 2), rng.uniform(0.3, 1.5, n)])
    roof = np.column_stack([rng.uniform(-2.2, 2.2, n), rng.uniform(-width / 2, 0.1, n), np.full(n, 1.5)])
    return np.concatenate([side, roof])


def test_the_mirror_image_gives_the_far_side_and_the_prediction_the_rest():
    rng = np.random.default_rng(0)
    partial = _car_half(rng)
    # PF-Net's far side: in the right place, but blurred by 8 cm
    far_side_guess = np.column_stack(
        [rng.uniform(-2.2, 2.2, 400), rng.normal(0.9, 0.08, 400), rng.uniform(0.3, 1.5, 400)]
    )
    rear = np.column_stack([np.full(112, -2.2), rng.uniform(-0.9, 0.9, 112), rng.uniform(0.3, 1.5, 112)])
    fused = fuse(partial, np.concatenate([far_side_guess, rear]))
    assert fused.shape == (512, 3)
    far = fused[fused[:, 1] > 0.5]
    # the far side comes from the mirror image: a sharp wall near y = +0.9 (the plane is found
    # to a few cm), where PF-Net's was blurred
    wall = np.median(far[:, 1])
    assert (
        (np.abs(far[:, 1] - wall) < 0.005).mean() > 0.6 > (np.abs(far_side_guess[:, 1] - 0.9) < 0.005).mean()
    )
    assert abs(wall - 0.9) < 0.06
    assert (np.abs(fused[:, 0] + 2.2) < 1e-9).sum() > 0  # the rear, which the mirror cannot give, kept


def test_points_the_scan_saw_through_are_left_out_of_both():
    rng = np.random.default_rng(1)
    partial = _car_half(rng)
    sensor = np.array([0.0, -10.0, 1.8])
    in_front = np.column_stack([rng.uniform(-2.0, 2.0, 512), np.full(512, -3.0), rng.uniform(0.4, 1.4, 512)])
    fused = fuse(partial, in_front, ScanContext.of(sensor=sensor, ground=0.0))
    # the whole prediction contradicts the scan: only the mirror image is left, none of it
    # more than the free-space margin in front of the seen side
    assert fused.shape == (512, 3)
    assert fused[:, 1].min() > -0.9 - FREE_MARGIN - 1e-6


def _wide_guess(rng, x_lo, x_hi, n=512):
    """PF-Net's far side 20 cm wider than the car (y = +1.1 where the car ends at +0.9)."""
    return np.column_stack([rng.uniform(x_lo, x_hi, n), np.full(n, 1.1), rng.uniform(0.3, 1.5, n)])


def test_the_width_the_mirror_spans_bounds_the_prediction_of_a_car_seen_whole():
    rng = np.random.default_rng(2)
    partial = _car_half(rng)  # 4.4 m along x: the whole length of the near side
    fused = fuse(partial, _wide_guess(rng, -2.2, 2.2))
    # the mirror image spans the width (to about +0.9); PF-Net's wider points are left out
    assert fused[:, 1].max() < 0.9 + 0.1


def test_a_piece_of_a_car_keeps_the_predictions_width():
    rng = np.random.default_rng(3)
    piece = _car_half(rng)
    piece = piece[piece[:, 0] > 1.0]  # the front 1.2 m only, as behind an occluder
    guess = _wide_guess(rng, 0.8, 2.2)
    fused = fuse(piece, guess)
    # a piece's mirror image says nothing of the width: PF-Net's far side stays
    assert (np.abs(fused[:, 1] - 1.1) < 1e-9).sum() > 50


def test_the_mirror_image_a_mirror_input_model_sees_and_what_lies_beyond_it():
    rng = np.random.default_rng(4)
    partial = _car_half(rng)
    image = mirror_image(partial, 0.0)
    # the far side wall (y = +0.9) and the roof's other half, none of the seen points again
    assert np.abs(np.median(image[image[:, 1] > 0.5, 1]) - 0.9) < 0.06
    assert image[:, 1].min() > 0.05
    far_side = np.column_stack([rng.uniform(-2, 2, 50), np.full(50, 0.9), rng.uniform(0.4, 1.4, 50)])
    rear = np.column_stack([np.full(50, -2.2), rng.uniform(-0.9, 0.9, 50), rng.uniform(0.3, 1.5, 50)])
    assert not beyond_mirror(far_side, image, partial).any()
    assert beyond_mirror(rear, image, partial).mean() > 0.9


def test_the_strays_of_a_blurred_end_are_left_out_of_the_length():
    rng = np.random.default_rng(5)
    partial = _car_half(rng)
    far_side = np.column_stack([rng.uniform(-2.2, 2.2, 400), np.full(400, 0.9), rng.uniform(0.3, 1.5, 400)])
    rear = np.column_stack([np.full(104, -2.2), rng.uniform(-0.9, 0.9, 104), rng.uniform(0.3, 1.5, 104)])
    # 8 of 512 points (1.6%) strayed up to 80 cm past the rear, as PF-Net's blur does
    strays = np.column_stack(
        [rng.uniform(-3.0, -2.4, 8), rng.uniform(-0.9, 0.9, 8), rng.uniform(0.3, 1.5, 8)]
    )
    guess = np.concatenate([far_side, rear, strays])
    assert not within_length_tails(guess, partial)[-8:].any()
    fused = fuse(partial, guess)
    assert fused[:, 0].min() > -2.2 - 1e-9  # a fitted footprint ends at the rear, not 80 cm past it
    assert (np.abs(fused[:, 0] + 2.2) < 1e-9).sum() > 0  # the rear itself kept


def test_a_hidden_end_predicted_whole_keeps_all_but_its_farthest_points():
    rng = np.random.default_rng(6)
    piece = _car_half(rng)
    piece = piece[piece[:, 0] > 1.0]  # the front 1.2 m seen, the rest of the car hidden
    guess = np.column_stack(
        [rng.uniform(-2.2, 2.0, 1000), rng.uniform(-0.9, 0.9, 1000), rng.uniform(0.3, 1.5, 1000)]
    )
    keep = within_length_tails(guess, piece)
    # nothing reaches past the seen front; past the hidden rear the farthest
    # LENGTH_TAIL of the points go, those within the piece's extent all stay
    assert (~keep).sum() == int(LENGTH_TAIL * 1000)
    assert guess[~keep, 0].max() < guess[keep, 0].min() + 0.05
    assert keep[guess[:, 0] >= 1.0].all()


def test_an_end_the_scan_bounds_and_a_piece_of_a_car_keep_their_tails():
    rng = np.random.default_rng(7)
    partial = _car_half(rng)
    guess = np.column_stack(
        [rng.uniform(-3.0, 2.2, 500), rng.uniform(-0.9, 0.9, 500), rng.uniform(0.3, 1.5, 500)]
    )
    context = ScanContext.of(sensor=np.array([0.0, -10.0, 1.8]), ground=0.0)
    bounded = checker(partial, context)
    bounded = dataclasses.replace(bounded, lo=np.array([-2.5, -np.inf, -np.inf]))
    # the known extent holds the rear at -2.5: nothing more of it is trimmed there
    assert within_length_tails(guess, partial, bounded).all()
    assert not within_length_tails(guess, partial).all()
    # unless a bumper rule holds it (a margin for a hidden nose): trimmed as an open end is
    at_bumper = np.zeros((2, 3), dtype=bool)
    at_bumper[0, 0] = True
    bumper = dataclasses.replace(
        bounded, lo=np.array([-2.2 - BUMPER_MARGIN, -np.inf, -np.inf]), at_bumper=at_bumper
    )
    np.testing.assert_array_equal(
        within_length_tails(guess, partial, bumper), within_length_tails(guess, partial)
    )
    assert (~within_length_tails(guess, partial, bumper)).sum() == int(LENGTH_TAIL * 500)
    # a piece (the front 1.2 m): PF-Net's far rear is its only guess of the length
    piece = partial[partial[:, 0] > 1.0]
    fused = fuse(piece, guess)
    assert fused[:, 0].min() < -2.95


def _narrow_mirror(partial, check):
    """The image through y = 0.2, a 1.4 m car (the narrow end of WIDTHS) where it is 1.8 m."""
    return Mirror(0.2, mirror_image(partial, 0.2), check, NearestTree(partial))


def test_a_side_the_scan_leaves_open_keeps_a_car_wide_guess_past_a_narrow_image():
    rng = np.random.default_rng(8)
    left = _car_half(rng) * (1, -1, 1)  # the left half seen (y > 0), the right hidden
    far_side = np.column_stack([rng.uniform(-2.2, 2.2, 512), np.full(512, -0.85), rng.uniform(0.3, 1.5, 512)])
    # without a scan, nothing bounds the right side: PF-Net's far side 1.75 m from the left
    # stays, where the narrow image alone would make the car 1.4 m wide
    assert 0.9 - OPEN_SIDE_WIDTH < -0.85
    fused = fuse(left, far_side, mirror=_narrow_mirror(left, None))
    assert (np.abs(fused[:, 1] + 0.85) < 1e-9).sum() > 50
    # a scan whose known extent bounds the right side (here at -1.2 m) leaves the width to
    # the image: PF-Net's far side past it goes
    context = ScanContext.of(sensor=np.array([0.0, 10.0, 1.8]), ground=0.0)
    bounded = dataclasses.replace(checker(left, context), lo=np.array([-np.inf, -1.2, -np.inf]))
    assert bounded(far_side).all()  # the scan itself does not contradict those points
    fused = fuse(left, far_side, mirror=_narrow_mirror(left, bounded))
    assert fused[:, 1].min() > -0.5 - 0.1


def _lone_side(rng, guess_from: float):
    """The left side of a 1.8 m car seen edge-on from 100 m behind (a wall 25 cm across, its
    scan context) and PF-Net's guess, spread across from `guess_from` to the wall (m)."""
    side = np.column_stack(
        [rng.uniform(-2.2, 2.2, 1500), rng.uniform(0.65, 0.9, 1500), rng.uniform(0.3, 1.3, 1500)]
    )
    context = ScanContext.of(sensor=np.array([-100.0, 3.0, 1.7]), ground=0.0)
    guess = np.column_stack(
        [rng.uniform(-2.2, 2.2, 512), rng.uniform(guess_from, 0.9, 512), rng.uniform(0.3, 1.3, 512)]
    )
    return side, context, guess


def test_a_lone_side_whose_far_side_the_scan_leaves_open_is_completed_a_car_wide():
    # PF-Net centred on the partial: its guess reaches only 0.5 m past the wall's middle
    side, context, guess = _lone_side(np.random.default_rng(9), -0.4)
    fused = fuse(side, guess, context)
    width = np.concatenate([side, fused])[:, 1]
    assert width.max() - width.min() >= OPEN_SIDE_WIDTH - 0.05
    # without the scan nothing says which side is the far one: the narrow image stays
    blind = np.concatenate([side, fuse(side, guess)])[:, 1]
    assert blind.max() - blind.min() < 1.6


def test_a_lone_side_is_completed_just_a_car_wide_not_as_wide_as_a_blurred_guess_reaches():
    # PF-Net's guess blurred across 2.4 m past the wall: planes from a 1.8 m car to one over
    # 3 m wide all meet some of it
    side, context, guess = _lone_side(np.random.default_rng(10), -1.5)
    mirror = mirror_of(side, guess, context)
    # the plane whose image of the wall (0.65 - 0.9 m) just reaches a car OPEN_SIDE_WIDTH wide
    assert mirror.plane == pytest.approx(0.9 - OPEN_SIDE_WIDTH / 2, abs=0.01)
    assert mirror.image[:, 1].min() == pytest.approx(0.9 - OPEN_SIDE_WIDTH, abs=0.02)


def test_a_front_seen_whole_does_not_mirror_onto_itself_where_the_scan_saw_it():
    rng = np.random.default_rng(8)
    # a sparse sensor's four rings across a car's front (x = 2.2) and the front half of its
    # right side (y = -0.9), 12.8 m ahead and 3.1 m to the right, at random places along
    # each ring
    heights = (0.5, 0.8, 1.1, 1.4)
    front = [np.column_stack([np.full(14, 2.2), rng.uniform(-0.9, 0.9, 14), np.full(14, z)]) for z in heights]
    side = [np.column_stack([rng.uniform(0.2, 2.2, 30), np.full(30, -0.9), np.full(30, z)]) for z in heights]
    partial = np.concatenate(front + side)
    sensor = np.array([15.0, -4.0, 1.0])
    # PF-Net's guess of the rest: the other side and the rear of a 4.4 m car
    n = 512
    rest = np.concatenate(
        [
            np.column_stack(
                [rng.uniform(-2.2, 2.0, n // 2), np.full(n // 2, 0.9), rng.uniform(0.3, 1.5, n // 2)]
            ),
            np.column_stack(
                [np.full(n // 2, -2.2), rng.uniform(-0.9, 0.9, n // 2), rng.uniform(0.3, 1.5, n // 2)]
            ),
        ]
    )
    # the front away from its corners, where the side's rays lie near too
    on_front = lambda cloud: int(((np.abs(cloud[:, 0] - 2.2) < 1e-9) & (np.abs(cloud[:, 1]) < 0.8)).sum())  # noqa: E731
    on_far_side = lambda cloud: int(((cloud[:, 0] > 0.2) & (np.abs(cloud[:, 1] - 0.9) < 0.05)).sum())  # noqa: E731
    blind = fuse(partial, rest)
    told = fuse(partial, rest, ScanContext.of(sensor=sensor, ground=0.0))
    # told nothing, the front's mirror image lands between its rings' points and is kept;
    # told the sensor, those points lie where the scan saw the front and none is kept
    assert on_front(blind) > 5 and on_front(told) == 0
    # while the side's mirror image, on the far side the scan did not see, stays
    assert on_far_side(told) > 50


@pytest.fixture(scope="module")
def sumo_car() -> np.ndarray:
    """(20000, 3) samples of the surface of sumo-data's passenger car, its frame (metres),
    symmetric about y = 0."""
    mesh = resolve_mesh("builtin:car-normal")
    points, _ = trimesh.sample.sample_surface(trimesh.Trimesh(mesh.vertices, mesh.faces), 20000, seed=0)
    assert abs(points[:, 1].min() + points[:, 1].max()) < 0.01
    return points


@pytest.mark.parametrize("off", [0.04, -0.04, 0.08])
def test_a_partial_that_shows_both_sides_refines_the_plane_to_its_middle(sumo_car, off):
    rear = sumo_car[sumo_car[:, 0] < -0.5]  # both sides of the rear half, as seen from behind and above
    assert abs(refined_plane(rear, off)) <= 0.005


@pytest.mark.parametrize("off", [0.04, -0.04, 0.08, 0.0])
def test_a_partial_with_one_side_keeps_the_plane_it_was_given(sumo_car, off):
    # the left side, the roof and the hood up to 0.4 m right of the middle: slid along y, the
    # roof and the hood still lie on themselves, and would pull the plane to the partial's own
    # middle (0.3 m left); the side's image meets nothing of the partial
    partial = sumo_car[sumo_car[:, 1] > -0.4]
    assert refined_plane(partial, off) == off


def test_the_plane_is_not_refined_to_where_the_scan_contradicts_its_image(sumo_car, monkeypatch):
    rear = sumo_car[sumo_car[:, 0] < -0.5]  # refined to its middle from 8 cm right, unless...
    assert abs(refined_plane(rear, -0.08, contradicted=lambda p: np.zeros(len(p), dtype=bool))) <= 0.005
    # ...the scan saw through the 10 cm inside the left side: the plane through the middle
    # puts the right side's image there, one 5 cm right or more nothing; with no slack, only
    # the least contradicted planes are left
    inside_left = lambda p: p[:, 1] > rear[:, 1].max() - 0.1  # noqa: E731
    monkeypatch.setattr(baselines, "CONTRADICTED_SLACK", 0.0)
    held = refined_plane(rear, -0.08, contradicted=inside_left)
    assert -0.08 <= held <= -0.05 + 1e-9
    assert not inside_left(rear * (1, -1, 1) + (0, 2 * held, 0)).any()


def _van_side(rng, n=4000, length=5.0, half_width=0.95, height=1.9):
    """The near side (y = -half_width) of a box van up to its roof's edge, seen from beside it
    below the roof."""
    side = np.column_stack(
        [rng.uniform(-length / 2, length / 2, n), np.full(n, -half_width), rng.uniform(0.3, height, n)]
    )
    along = np.linspace(-length / 2, length / 2, 200)
    edge = np.column_stack([along, np.full(200, -half_width), np.full(200, height)])
    return np.concatenate([side, edge])


def test_a_roof_seen_from_below_is_capped_between_its_edges():
    rng = np.random.default_rng(7)
    partial = _van_side(rng)
    mirrored = partial * (1, -1, 1)
    below = checker(partial, ScanContext.of(sensor=np.array([0.0, -10.0, 1.2]), ground=0.0))
    cap = roof_cap(partial, mirrored, below)
    # a grid at the top edge's height (each slice's own), across the van between its two
    # sides, along its length
    assert len(cap) > 200
    np.testing.assert_allclose(cap[:, 2], 1.9)
    jitter = ROOF_STEP / 10  # what breaks the grid's ties in the farthest point sampling
    assert -0.95 + ROOF_STEP - jitter <= cap[:, 1].min() and cap[:, 1].max() <= 0.95 - ROOF_STEP / 2 + jitter
    assert cap[:, 0].min() < -2.3 and cap[:, 0].max() > 2.3 and abs(cap[:, 1].mean()) < 0.1
    # a sensor above the roof sees it; no sensor, or a piece of a car, says nothing of it
    above = checker(partial, ScanContext.of(sensor=np.array([0.0, -10.0, 2.5]), ground=0.0))
    assert len(roof_cap(partial, mirrored, above)) == 0
    assert len(roof_cap(partial, mirrored, None)) == 0
    piece = partial[np.abs(partial[:, 0]) < 0.8]
    assert len(roof_cap(piece, piece * (1, -1, 1), below)) == 0


def test_no_cap_where_the_field_of_view_ends_below_the_roof():
    # a van 2.2 m tall 10 m beside a sensor 1.2 m up whose highest beam passes 1.9-1.93 m up
    # along its side: the scan shows it up to that cut, not its roof
    rng = np.random.default_rng(10)
    sensor = np.array([0.0, -10.0, 1.2])
    side = _van_side(rng, height=2.2)
    offset = side - sensor
    elevation = np.arctan2(offset[:, 2], np.hypot(offset[:, 0], offset[:, 1]))
    top = float(np.arctan2(0.7, 9.05))
    # the highest beam's ring along the side, and what the rings below it hit
    along = np.linspace(-2.5, 2.5, 200)
    ring = np.column_stack([along, np.full(200, -0.95), 1.2 + np.hypot(along, 9.05) * np.tan(top)])
    partial = np.concatenate([side[elevation < top], ring])
    mirrored = partial * (1, -1, 1)

    def cap(top_elevation):
        context = ScanContext.of(sensor=sensor, ground=0.0, top_elevation=top_elevation)
        return roof_cap(partial, mirrored, checker(partial, context))

    # told nothing of the field of view, the cut looks like a roof's edge: capped 0.3 m low
    assert len(cap(None)) > 200 and cap(None)[:, 2].max() < 1.95
    # told the highest beam, no slice the partial reaches at it is capped
    assert len(cap(top)) == 0
    # a beam well above the partial's top leaves the cap as it was
    np.testing.assert_array_equal(cap(top + np.radians(5.0)), cap(None))


def test_the_fusion_covers_a_hidden_roof_that_neither_the_mirror_nor_pfnet_reaches():
    rng = np.random.default_rng(8)
    partial = _van_side(rng)
    # PF-Net's guess: the far side and the ends, nothing on the roof
    predicted = np.concatenate(
        [
            np.column_stack([rng.uniform(-2.5, 2.5, 400), np.full(400, 0.95), rng.uniform(0.3, 1.9, 400)]),
            np.column_stack([np.full(112, 2.5), rng.uniform(-0.95, 0.95, 112), rng.uniform(0.3, 1.9, 112)]),
        ]
    )

    def on_roof(sensor_z):
        fused = fuse(partial, predicted, ScanContext.of(sensor=np.array([0.0, -10.0, sensor_z]), ground=0.0))
        assert fused.shape == (512, 3)
        return ((fused[:, 2] > 1.85) & (np.abs(fused[:, 1]) < 0.6)).sum()

    assert on_roof(1.2) > 30 and on_roof(2.5) == 0


def test_only_slices_as_high_as_the_partial_are_roof():
    # a pickup's near side: the cab up to 1.9 m, the bed's wall up to 1.0 m behind it
    rng = np.random.default_rng(9)
    side = _van_side(rng)
    partial = side[(side[:, 0] >= 0) | (side[:, 2] <= 1.0)]
    below = checker(partial, ScanContext.of(sensor=np.array([0.0, -10.0, 1.2]), ground=0.0))
    cap = roof_cap(partial, partial * (1, -1, 1), below)
    # (the slice across the cab's rear edge holds some of the cab)
    assert len(cap) > 100 and cap[:, 0].min() >= -0.1 and (cap[:, 2] > 1.85).all()


def test_a_rear_seen_whole_puts_the_plane_at_its_middle():
    from completion import Completer
    from experiments.real_cars import make_view

    # sumo-data's passenger car (symmetric about y = 0) behind other cars, its rear seen
    # straight on from 16.5 m, 2.2 m off its middle
    v = make_view("builtin:car-normal", "occluded", 10048, 1, caster="pybullet")
    context = ScanContext.of(sensor=v.sensor, ground=0.0, scan=v.context)
    assert abs(face_plane(v.partial, checker(v.partial, context))) < 0.01
    # against PF-Net's blurred guess of the rest, the overlap alone put the plane 15 cm off
    guess = Completer.from_pretrained().complete(v.partial).missing
    assert abs(mirror_of(v.partial, guess, context).plane) < 0.01


def _rear_scene(rng, sensor, wall=None):
    """A 4.4 x 1.8 x 1.5 m box car's rear face (x = -2.2) as a sensor behind it sees it, and
    the scan's other returns: the ground around it that neither the car nor the wall hides,
    and the wall's own. wall: (x, y_lo, y_hi) of an occluder 2 m tall between them, or None."""

    def hidden_by_wall(points):
        if wall is None:
            return np.zeros(len(points), dtype=bool)
        t = (wall[0] - sensor[0]) / (points[:, 0] - sensor[0])
        at = sensor + t[:, None] * (points - sensor)
        return (t > 0) & (t < 1) & (at[:, 1] >= wall[1]) & (at[:, 1] <= wall[2]) & (at[:, 2] <= 2.0)

    face = np.column_stack([np.full(1500, -2.2), rng.uniform(-0.9, 0.9, 1500), rng.uniform(0.3, 1.5, 1500)])
    ground = np.column_stack([rng.uniform(-14.0, 8.0, 6000), rng.uniform(-5.0, 5.0, 6000), np.zeros(6000)])
    # beyond the rear, the car hides the ground inside the lines from the sensor past its corners
    past = ground[:, 0] > -2.2
    spread = 0.9 * (ground[:, 0] - sensor[0]) / (-2.2 - sensor[0])
    ground = ground[~past | (np.abs(ground[:, 1] - sensor[1] * (1 - spread / 0.9)) > spread)]
    scan = ground[~hidden_by_wall(ground)]
    if wall is not None:
        wall_returns = np.column_stack(
            [np.full(800, wall[0]), rng.uniform(wall[1], wall[2], 800), rng.uniform(0.0, 2.0, 800)]
        )
        scan = np.concatenate([scan, wall_returns])
    return face[~hidden_by_wall(face)], scan


def test_a_face_cut_short_by_an_occluder_or_seen_askew_gives_no_plane():
    rng = np.random.default_rng(3)
    behind = np.array([-15.0, 0.3, 1.8])
    face, scan = _rear_scene(rng, behind)
    assert abs(face_plane(face, checker(face, ScanContext.of(sensor=behind, ground=0.0, scan=scan)))) < 0.02
    # a car 7 m ahead of the sensor hides the face's left 0.5 m: what is left of it spans
    # -0.9 to 0.4, and the wall's returns stand in front of the space past its left edge
    cut, scan = _rear_scene(rng, behind, wall=(-8.0, 0.35, 2.0))
    assert 0.3 < cut[:, 1].max() < 0.5
    assert face_plane(cut, checker(cut, ScanContext.of(sensor=behind, ground=0.0, scan=scan))) is None
    # (had the scan seen the ground past that edge instead, the cut face's middle would pass
    # for the plane)
    _, open_ground = _rear_scene(rng, behind)
    assert face_plane(cut, checker(cut, ScanContext.of(sensor=behind, ground=0.0, scan=open_ground))) < -0.2
    # seen 40 degrees off straight on, the far corner's silhouette is no extreme of the face
    askew = np.array([-12.0, -8.0, 1.8])
    face, scan = _rear_scene(rng, askew)
    assert face_plane(face, checker(face, ScanContext.of(sensor=askew, ground=0.0, scan=scan))) is None
    # one scan ring across a hood (no height) is no face; without a sensor nothing is known
    ring = np.column_stack([np.full(200, -2.2), rng.uniform(-0.9, 0.9, 200), np.full(200, 1.0)])
    assert face_plane(ring, checker(ring, ScanContext.of(sensor=behind, ground=0.0, scan=scan))) is None
    assert face_plane(face, None) is None


def test_a_side_seen_flat_with_the_roof_across_is_not_folded_onto_itself():
    from completion import Completer
    from experiments.real_cars import make_view

    # a held-out procedural city car behind other cars, seen from 26 m beside it: its near
    # side (y = 0.77) and the roof across to y = -0.72. The overlap alone folded the side's
    # band of points onto itself about a plane 67 cm off, whose image left the roof outside
    # the car; the side seen facing the sensor holds the plane to where the car holds the roof
    v = make_view("procedural:city:7000000", "occluded", 10048, 1, caster="pybullet")
    context = ScanContext.of(sensor=v.sensor, ground=0.0, scan=v.context)
    guess = Completer.from_pretrained().complete(v.partial).missing
    plane = mirror_of(v.partial, guess, context).plane
    assert abs(plane) < 0.05  # the car is symmetric about y = 0
    far = np.sort(v.partial[:, 1])[FAR_STRAYS]
    assert 2 * plane - v.partial[:, 1].max() <= far  # the side's image reaches past the roof


def test_the_closed_form_least_spread_direction_is_eighs(rng):
    # neighbourhoods of a surface, of a curved one, of a line and of nothing, and random spreads
    around = rng.normal(size=(500, 12, 3)) * rng.uniform(0.001, 1.0, size=(500, 1, 3))
    line = np.zeros((1, 12, 3))
    line[0, :, 0] = np.arange(12.0)
    plane = np.zeros((1, 12, 3))
    plane[0, :, :2] = rng.normal(size=(12, 2))
    cov = np.concatenate([a.transpose(0, 2, 1) @ a for a in (around, line, plane, np.zeros((1, 12, 3)))])
    got = _least_spread(cov)
    want = np.linalg.eigh(cov)[1][:, :, 0]
    np.testing.assert_allclose(np.linalg.norm(got, axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(np.abs((got[:-3] * want[:-3]).sum(axis=1)), 1.0, atol=1e-9)  # either sign
    np.testing.assert_allclose(np.abs(got[-2]), [0.0, 0.0, 1.0], atol=1e-12)  # the plane's normal
    # the line's least spread is any direction across it, nothing's any at all: eigh's answer
    np.testing.assert_array_equal(got[[-3, -1]], want[[-3, -1]])


def test_the_output_covers_every_region_then_follows_the_fused_sets_density():
    """A dense patch (a mirror image of many scan points) beside a sparse spread (PF-Net's
    guesses): farthest point sampling alone gives each by area; the last quarter goes by
    density, so mostly to the patch, and the extremes are all taken."""
    rng = np.random.default_rng(0)
    patch = rng.uniform([0, 0, 0], [0.5, 0.5, 0.01], (3000, 3))
    spread = rng.uniform([1, 0, 0], [3, 2, 0.01], (500, 3))
    fused = np.concatenate([patch, spread])
    chosen = spread_and_dense(fused, 512)
    assert len(chosen) == 512 and len(set(chosen.tolist())) == 512
    first = round(FARTHEST_SHARE * 512)
    assert chosen[:first].tolist() == ifps(fused, first).tolist()
    in_patch = chosen < len(patch)
    assert in_patch[first:].mean() > 0.8 > in_patch[:first].mean()
    for axis in range(2):  # a footprint fitted to the output spans the set's
        assert fused[chosen, axis].max() == pytest.approx(fused[:, axis].max(), abs=0.05)
        assert fused[chosen, axis].min() == pytest.approx(fused[:, axis].min(), abs=0.05)
    assert spread_and_dense(fused, 512, share=1.0).tolist() == ifps(fused, 512).tolist()


def test_the_mirror_image_of_a_noisy_side_is_smoothed_across_not_its_noise_doubled():
    from experiments.real_cars import make_view

    # a real car's near side seen with the sensor's range noise: mirrored point by point, the
    # image's outermost points lie as far past the true far side as the noise put the near
    # side's past the near one, and a footprint fitted to the completed cloud takes both
    v = make_view("builtin:car-normal", "self-occluded", 10048, 1, caster="pybullet")
    assert v.sensor[1] < 0 and v.partial[:, 1].min() < v.lo[1] - 0.02  # as described
    tree = NearestTree(v.partial)
    image = mirror_image(v.partial, 0.0, tree)  # the mesh is centred on y = 0
    smoothed = smoothed_across(image, 0.0, v.partial, tree)
    past = image[:, 1].max() - v.hi[1]
    assert past > 0.02
    assert smoothed[:, 1].max() - v.hi[1] < past / 2
    np.testing.assert_array_equal(smoothed[:, [0, 2]], image[:, [0, 2]])  # across y only
    assert abs(smoothed[:, 1].mean() - image[:, 1].mean()) < 0.005  # not moved as a whole
    assert smoothed_across(image, 0.0, v.partial, tree, neighbours=1) is image
    # the fusion's far side is the smoothed image's (fed the true hidden surface as PF-Net's)
    hidden = v.complete[~v.visible]
    fused = fuse(v.partial, hidden[:: max(1, len(hidden) // 512)][:512])
    assert fused[:, 1].max() - v.hi[1] < past / 2
