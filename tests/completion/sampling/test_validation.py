"""Bad input gets a clear error that names the problem, from every sampler."""

import os

import numpy as np
import pytest

from completion.sampling import _native, cell_ifps, cell_ifps_details, cell_sample, ifps, ifps_reference

GOOD = np.random.default_rng(0).random((50, 3)).astype(np.float32)


def samplers_with_k():
    return [
        ("ifps", lambda p, k: ifps(p, k)),
        ("cell_ifps", lambda p, k: cell_ifps(p, k)),
    ]


@pytest.mark.parametrize("name,sample", samplers_with_k())
@pytest.mark.parametrize("bad", [np.nan, np.inf, -np.inf])
def test_non_finite_coordinates_are_named(name, sample, bad):
    points = GOOD.copy()
    points[13, 1] = bad
    with pytest.raises(ValueError, match=r"point 13 has a non-finite coordinate"):
        sample(points, 5)


def test_non_finite_in_cell_sample_and_in_a_batch():
    points = GOOD.astype(np.float64)
    points[7, 2] = np.nan
    with pytest.raises(ValueError, match="point 7"):
        cell_sample(points, 0.1)
    with pytest.raises(ValueError, match=r"cloud 1: .*point 7"):
        ifps([GOOD, points.astype(np.float32)], 5)


@pytest.mark.parametrize("name,sample", samplers_with_k())
@pytest.mark.parametrize(
    "points,message",
    [
        (np.zeros((10, 2), np.float32), r"shape \(n, 3\), got \(10, 2\)"),
        (np.zeros((10,), np.float32), r"shape \(n, 3\) or \(b, n, 3\), got \(10,\)"),
        (np.zeros((2, 3, 4, 3), np.float32), r"got \(2, 3, 4, 3\)"),
        (np.zeros((0, 3), np.float32), "empty"),
        (np.zeros((0, 5, 3), np.float32), "empty batch"),
        ([], "empty list"),
    ],
)
def test_wrong_shapes(name, sample, points, message):
    with pytest.raises(ValueError, match=message):
        sample(points, 1)


@pytest.mark.parametrize("name,sample", samplers_with_k())
def test_wrong_types(name, sample):
    with pytest.raises(TypeError, match="dtype int64"):
        sample(np.zeros((10, 3), np.int64), 2)
    with pytest.raises(TypeError, match="dtype float16"):
        sample(np.zeros((10, 3), np.float16), 2)
    with pytest.raises(TypeError, match="numpy array"):
        sample([[0.0, 0.0, 0.0]], 1)
    with pytest.raises(TypeError, match="numpy array or a list"):
        sample("points", 1)
    with pytest.raises(TypeError, match="k must be an integer"):
        sample(GOOD, 2.0)
    with pytest.raises(TypeError, match="k must be an integer"):
        sample(GOOD, True)


@pytest.mark.parametrize("name,sample", samplers_with_k())
@pytest.mark.parametrize(
    "k,message", [(0, "k must be positive"), (-3, "k must be positive"), (51, "k=51 is larger")]
)
def test_k_out_of_range(name, sample, k, message):
    with pytest.raises(ValueError, match=message):
        sample(GOOD, k)


def test_k_larger_than_one_cloud_of_a_batch_names_it():
    with pytest.raises(ValueError, match=r"k=20 is larger than cloud 1 \(10 points\)"):
        ifps([GOOD, GOOD[:10]], 20)


@pytest.mark.parametrize("size", [0, -1.0, np.nan, np.inf])
def test_cell_size_must_be_finite_and_positive(size):
    with pytest.raises(ValueError, match="cell_size must be a finite positive number"):
        cell_sample(GOOD, size)


def test_cell_size_type_and_too_fine_a_grid():
    with pytest.raises(TypeError, match="cell_size must be a number"):
        cell_sample(GOOD, "0.1")
    spread = np.array([[0, 0, 0], [1e6, 0, 0]], dtype=np.float64)
    with pytest.raises(ValueError, match=r"too small for the cloud's extent .* along axis 0"):
        cell_sample(spread, 1e-3)


def test_start_seed_fill_representative_threads():
    with pytest.raises(ValueError, match="either start or seed"):
        ifps(GOOD, 3, start=0, seed=1)
    with pytest.raises(ValueError, match=r"start=50 is outside the cloud \(50 points\)"):
        ifps(GOOD, 3, start=50)
    with pytest.raises(ValueError, match="start=-1"):
        ifps(GOOD, 3, start=-1)
    with pytest.raises(TypeError, match="start must be an integer"):
        ifps(GOOD, 3, start=1.5)
    for fill in (0.0, 1.5, -0.1, np.nan):
        with pytest.raises(ValueError, match=r"fill must lie in \(0, 1\]"):
            cell_ifps(GOOD, 3, fill=fill)
    with pytest.raises(ValueError, match="representative must be 'centre' or 'centroid', got 'middle'"):
        cell_ifps(GOOD, 3, representative="middle")
    with pytest.raises(ValueError, match="representative"):
        cell_sample(GOOD, 0.1, representative="center")
    with pytest.raises(ValueError, match="threads must be positive"):
        ifps(GOOD, 3, threads=0)
    for sample in (lambda t: ifps(GOOD, 3, threads=t), lambda t: cell_ifps(GOOD, 3, threads=t)):
        with pytest.raises(
            ValueError, match=r"threads must lie in 1\.\.\d+ on this machine's \d+ cores, got 10+"
        ):
            sample(10**12)
    # more threads than clouds (as many as this machine allows, up to 8) change nothing
    most = min(8, 4 * len(os.sched_getaffinity(0)))
    np.testing.assert_array_equal(ifps([GOOD, GOOD], 3, threads=most), ifps([GOOD, GOOD], 3, threads=1))
    with pytest.raises(ValueError, match=r"takes one cloud of shape \(n, 3\)"):
        cell_ifps_details(np.stack([GOOD, GOOD]), 3)


def test_native_entry_points_check_everything_themselves():
    """The wrappers check first, but the native core must never trust its caller."""
    with pytest.raises(ValueError, match="k must be positive"):
        _native.ifps_f32([GOOD], 0, [0], 1)
    with pytest.raises(ValueError, match="larger than the cloud"):
        _native.cell_ifps_f32([GOOD], [99], 0.9, "centroid", [(0.0, 0.0, 0.0)], 1)
    with pytest.raises(ValueError, match="stage 1 takes k=4 of the stage before's 3 points"):
        _native.cell_ifps_f32([GOOD], [3, 4], 0.9, "centroid", [(0.0, 0.0, 0.0)] * 2, 1)
    with pytest.raises(ValueError, match="got 1 grid shifts for 1 clouds and 2 stages"):
        _native.cell_ifps_f32([GOOD], [3, 2], 0.9, "centroid", [(0.0, 0.0, 0.0)], 1)
    with pytest.raises(ValueError, match="start index 77"):
        _native.ifps_f32([GOOD], 3, [77], 1)
    with pytest.raises(ValueError, match="got 2 start indices for 1 clouds"):
        _native.ifps_f32([GOOD], 3, [0, 0], 1)
    with pytest.raises(ValueError, match="threads must be at least 1"):
        _native.cell_sample_f32([GOOD], 0.1, "centre", 0)
    with pytest.raises(ValueError, match=r"grid shifts must lie in \[0, 1\)"):
        _native.cell_ifps_f32([GOOD], [3], 0.9, "centroid", [(0.0, 1.0, 0.0)], 1)
    with pytest.raises(ValueError, match="the cloud is empty"):
        _native.ifps_f64([np.zeros((0, 3))], 1, [0], 1)
    with pytest.raises(TypeError):  # a float64 cloud is never silently converted to float32
        _native.ifps_f32([GOOD.astype(np.float64)], 3, [0], 1)
    with pytest.raises(TypeError):  # nor is a non-contiguous one copied
        _native.ifps_f32([np.asfortranarray(GOOD)], 3, [0], 1)


def test_reference_checks_its_input():
    with pytest.raises(ValueError, match="shape"):
        ifps_reference(np.zeros((5, 2), np.float32), 2)
    with pytest.raises(ValueError, match=r"k must be in \[1, n=5\]"):
        ifps_reference(np.zeros((5, 3), np.float32), 6)
    with pytest.raises(ValueError, match="NaN or inf"):
        ifps_reference(np.full((5, 3), np.nan, np.float32), 2)
    with pytest.raises(ValueError, match="empty"):
        ifps_reference(np.zeros((0, 3), np.float32), 1)


@pytest.mark.parametrize("name,sample", samplers_with_k())
@pytest.mark.parametrize("dtype,scale,fine", [(np.float64, 1e200, 1e100), (np.float32, 1e20, 1e16)])
def test_clouds_too_large_for_squared_distances_are_refused(name, sample, dtype, scale, fine):
    points = (GOOD.astype(np.float64) * scale).astype(dtype)
    with pytest.raises(ValueError, match=r"spans \d\.\d+e\+\d+ units, too far for squared distances"):
        sample(points, 5)
    fits = (GOOD.astype(np.float64) * fine).astype(dtype)  # well inside the precision's range
    assert len(sample(fits, 5)) == 5


def test_cell_ifps_details_takes_one_cloud_and_says_so_for_a_list():
    with pytest.raises(ValueError, match=r"one cloud of shape .*got list; use cell_ifps for a batch"):
        cell_ifps_details([GOOD, GOOD], 5)
    with pytest.raises(ValueError, match=r"got shape \(2, 50, 3\)"):
        cell_ifps_details(np.stack([GOOD, GOOD]), 5)
