"""Hypothesis drives the samplers and their native entry points over shapes, dtypes,
duplicates and extreme coordinates: every call returns a valid answer or a ValueError."""

import os

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from completion.sampling import _native, cell_ifps, cell_sample, ifps

SETTINGS = settings(
    # OCCBENCH_FUZZ_EXAMPLES=5000 pytest tests/completion/sampling/test_fuzz.py for a long run
    max_examples=int(os.environ.get("OCCBENCH_FUZZ_EXAMPLES", "150")),
    deadline=None,
    # `reference` only hands out pure functions, so sharing it between examples is safe
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.function_scoped_fixture],
)

coordinates = st.one_of(
    st.floats(-1e3, 1e3, allow_nan=False, width=32),
    # extremes as float32 holds them exactly (hypothesis refuses an element the dtype rounds)
    st.sampled_from(
        [float(np.float32(v)) for v in (0.0, 1e-30, -1e-30, 1e30, -1e30, 3.4e38, -3.4e38, 1e-45)]
    ),
)


@st.composite
def clouds(draw):
    dtype = draw(st.sampled_from([np.float32, np.float64]))
    n = draw(st.integers(1, 300))
    if draw(st.booleans()):  # few distinct points, many repeats
        distinct = draw(arrays(dtype, (draw(st.integers(1, 5)), 3), elements=coordinates))
        points = distinct[draw(arrays(np.int64, n, elements=st.integers(0, len(distinct) - 1)))]
    else:
        points = draw(arrays(dtype, (n, 3), elements=coordinates))
    if draw(st.booleans()):
        points = np.asfortranarray(points)
    return points


def too_far(points) -> bool:
    """Whether squared distances across the cloud overflow its dtype (the samplers refuse it)."""
    wide = points.astype(np.float64)
    span = float((wide.max(axis=0) - wide.min(axis=0)).max())
    return 3.0 * span * span > float(np.finfo(points.dtype).max)


def assert_valid(indices, n, k):
    assert indices.dtype == np.int64 and indices.shape == (k,)
    assert len(np.unique(indices)) == k
    assert indices.min() >= 0 and indices.max() < n


@SETTINGS
@given(points=clouds(), data=st.data())
def test_ifps_and_cell_ifps_always_give_k_distinct_indices(points, data):
    n = len(points)
    k = data.draw(st.integers(1, n))
    start = data.draw(st.integers(0, n - 1))
    if too_far(points):
        with pytest.raises(ValueError, match="too far for squared distances"):
            ifps(points, k, start=start)
    else:
        assert_valid(ifps(points, k, start=start), n, k)
    fill = data.draw(st.sampled_from([1.0, 0.9, 0.5, 0.01]))
    rep = data.draw(st.sampled_from(["centre", "centroid"]))
    try:
        got = cell_ifps(points, k, fill=fill, representative=rep, seed=data.draw(st.integers(0, 3)))
    except ValueError as error:  # only a spread beyond what the dtype's squares hold is refused
        assert "overflows its precision" in str(error) or "too far for squared distances" in str(error)
        assert too_far(points)
        return
    assert not too_far(points)
    assert_valid(got, n, k)


def test_a_cloud_too_small_for_a_float_cells_square_is_sampled():
    # found by the test above: two points 1e-30 apart in float32, so the squared cell size
    # underflows to 0 and a histogram bin of 0 * inf (NaN) was written before the histogram
    points = np.repeat(np.array([[-1e-30, -0.0, -0.0], [-0.0, -0.0, -0.0]], dtype=np.float32), 150, axis=0)
    for seed in range(4):
        for fill in (1.0, 0.5):
            assert_valid(cell_ifps(points, 7, fill=fill, representative="centre", seed=seed), 300, 7)


@SETTINGS
@given(points=clouds(), size=st.floats(1e-6, 1e6))
def test_cell_sample_gives_distinct_valid_indices_or_a_clear_error(points, size):
    try:
        got = cell_sample(points, size)
    except ValueError as error:
        message = str(error)
        assert (
            "too small for the cloud's extent" in message
            or "overflows its precision" in message
            or ("too far for squared distances" in message and too_far(points))
        )
        return
    assert len(np.unique(got)) == len(got) >= 1
    assert got.max() < len(points)


@SETTINGS
@given(points=clouds(), data=st.data())
def test_ifps_matches_the_reference_on_fuzzed_clouds(points, data, reference):
    if too_far(points):
        return  # refused, as the test above holds
    k = data.draw(st.integers(1, min(len(points), 40)))
    np.testing.assert_array_equal(ifps(points, k), reference.ifps(points, k))


@SETTINGS
@given(
    n=st.integers(0, 50),
    k=st.integers(-2, 60),
    start=st.integers(-2, 60),
    threads=st.integers(-1, 4),
    size=st.one_of(st.floats(allow_nan=True, allow_infinity=True), st.just(0.0)),
    shift=st.one_of(st.floats(-1, 2), st.just(float("nan"))),
    fill=st.one_of(st.floats(-1, 2), st.just(float("nan"))),
    poison=st.sampled_from([None, np.nan, np.inf]),
)
def test_native_entry_points_never_crash(n, k, start, threads, size, shift, fill, poison):
    points = np.random.default_rng(n).random((n, 3))
    if poison is not None and n:
        points[n // 2, 1] = poison
    for suffix, cloud in (("f32", points.astype(np.float32)), ("f64", points)):
        calls = [
            (f"ifps_{suffix}", ([cloud], k, [start], threads)),
            (f"cell_sample_{suffix}", ([cloud], size, "centre", threads)),
            (f"cell_ifps_{suffix}", ([cloud, cloud], [k], fill, "centroid", [(shift,) * 3] * 2, threads)),
            (f"cell_ifps_{suffix}", ([cloud], [k, k - 1], fill, "centre", [(shift,) * 3] * 2, threads)),
        ]
        for name, args in calls:
            try:
                result = getattr(_native, name)(*args)
            except ValueError:
                continue
            if name.startswith("cell_ifps"):  # per cloud, one index array a stage
                assert all(r.dtype == np.int64 for stages in result[0] for r in stages)
            else:
                assert all(r.dtype == np.int64 for r in result)


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_extreme_magnitudes(dtype):
    big = np.finfo(dtype).max / 2
    points = np.array([[-big, 0, 0], [big, 0, 0], [0, big, 0], [0, 0, -big], [1, 1, 1]], dtype=dtype)
    for sample in (lambda: ifps(points, 5), lambda: cell_ifps(points, 3)):
        with pytest.raises(ValueError, match="too far for squared distances"):  # not the first indices
            sample()
    largest = np.sqrt(np.finfo(dtype).max / 3) / 2.2  # nearly the widest cloud whose squares fit
    fits = np.array(
        [[-largest, 0, 0], [largest, 0, 0], [0, largest, 0], [0, 0, -largest], [1, 1, 1]], dtype=dtype
    )
    assert_valid(ifps(fits, 5), 5, 5)
    assert_valid(cell_ifps(fits, 3), 5, 3)
    tiny = np.random.default_rng(0).random((100, 3)).astype(dtype) * np.finfo(dtype).tiny
    assert_valid(cell_ifps(tiny, 40), 100, 40)
