import numpy as np
import pytest

from completion.sampling import cell_ifps, cell_ifps_details, cell_ifps_stages, cell_sample
from experiments.benchmark_clouds import box_surface, car_scan


def scan(n=3000, dtype=np.float32):
    return car_scan(n, seed=5).astype(dtype)


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
@pytest.mark.parametrize("size", [0.03, 0.1, 0.4, 10.0])
def test_cell_sample_matches_the_numpy_reference(reference, dtype, size):
    points = scan(dtype=dtype)
    np.testing.assert_array_equal(cell_sample(points, size), reference.cell_sample(points, size))


def test_cell_sample_centroid_matches_the_reference_in_float64(reference):
    points = scan(dtype=np.float64)
    for size in (0.05, 0.2):
        got = cell_sample(points, size, representative="centroid")
        np.testing.assert_array_equal(got, reference.cell_sample(points, size, "centroid"))


def test_cell_sample_takes_one_point_per_cell_nearest_its_centre():
    points = np.array(
        [[0.1, 0.1, 0.1], [0.45, 0.5, 0.55], [0.9, 0.9, 0.9], [1.2, 0.1, 0.1], [1.9, 0.2, 0.1]],
        dtype=np.float64,
    )
    # The grid starts at the bounding-box minimum (0.1, 0.1, 0.1): cell (0, 0, 0) holds points
    # 0-2 (centre (0.6, 0.6, 0.6), nearest: 1), cell (1, 0, 0) points 3-4 (centre (1.6, 0.6,
    # 0.6), nearest: 4).
    np.testing.assert_array_equal(cell_sample(points, 1.0), [1, 4])


def test_cell_sample_uses_a_hash_grid_for_sparse_extents(reference, rng):
    # one far outlier makes the grid too large for the dense index
    points = np.concatenate([rng.random((500, 3)), [[5000.0, 5000.0, 5000.0]]])
    np.testing.assert_array_equal(cell_sample(points, 0.05), reference.cell_sample(points, 0.05))


def test_cell_sample_counts_fall_as_cells_grow():
    points = scan()
    counts = [len(cell_sample(points, s)) for s in (0.02, 0.05, 0.1, 0.3, 1.0, 100.0)]
    assert counts == sorted(counts, reverse=True)
    assert counts[-1] == 1


@pytest.mark.parametrize("shape", [car_scan, box_surface])
@pytest.mark.parametrize("n,k", [(2048, 1024), (6048, 1024), (1024, 512), (500, 7), (300, 300)])
def test_cell_ifps_gives_exactly_k_distinct_indices(shape, n, k):
    points = shape(n, seed=2)
    got = cell_ifps(points, k)
    assert got.dtype == np.int64 and got.shape == (k,)
    assert len(np.unique(got)) == k
    assert got.min() >= 0 and got.max() < n


@pytest.mark.parametrize("representative", ["centroid", "centre"])
@pytest.mark.parametrize("fill", [1.0, 0.9, 0.5])
def test_cell_ifps_is_cells_then_exact_farthest_point_steps(reference, representative, fill):
    points = scan(4000, np.float64)
    r = cell_ifps_details(points, 700, fill=fill, representative=representative)
    assert r.cells + r.added == 700 and r.cells <= int(fill * 700) and r.tries >= (r.added > 0)
    assert r.cells >= int(fill * 700) - 700 // 8 or r.passes >= 6  # the search band, or gave up
    cells = cell_sample(points, r.cell_size, representative=representative)
    np.testing.assert_array_equal(r.indices[: r.cells], cells)
    np.testing.assert_array_equal(r.indices, reference.fps_continue(points, cells, 700))


@pytest.mark.parametrize("n,k,seed,fill", [(3000, 300, 4, 0.5), (4000, 300, 1, 0.5), (3000, 1024, 0, 0.75)])
def test_a_second_floor_keeps_the_steps_taken_and_stays_exact(reference, n, k, seed, fill):
    # clouds whose first candidate floor was too high: the steps went on from a lower one
    points = car_scan(n, seed=seed).astype(np.float64)
    r = cell_ifps_details(points, k, fill=fill)
    assert r.tries >= 2
    cells = r.indices[: r.cells]
    np.testing.assert_array_equal(r.indices, reference.fps_continue(points, cells, k))


def test_a_jittery_large_scan_keeps_its_cells():
    # A 100000-point ring scan whose subsample undercounts the cells and whose full count
    # jitters with the size (800, 830, 783 cells as the size grew 5% and 8%): the search grows
    # on until the cells fit instead of falling back to one cell and 1023 farthest steps.
    points = car_scan(100000, seed=4).astype(np.float32)
    r = cell_ifps_details(points, 1024)
    assert 512 <= r.cells <= 768 and r.passes <= 12
    assert len(np.unique(r.indices)) == 1024


def test_cell_ifps_details_time_every_phase_of_the_call():
    import time

    from completion.sampling import CELL_IFPS_PHASES

    points = scan(6000)
    cell_ifps_details(points, 1024)  # the workspace allocated
    start = time.perf_counter()
    r = cell_ifps_details(points, 1024)
    call_us = (time.perf_counter() - start) * 1e6
    assert list(r.phases_us) == list(CELL_IFPS_PHASES)
    assert all(us > 0 for us in r.phases_us.values()) and r.added > 0
    assert sum(r.phases_us.values()) < call_us  # the phases lie inside the call
    np.testing.assert_array_equal(r.indices, cell_ifps(points, 1024))  # timing changes nothing


def test_cell_ifps_is_deterministic_and_seed_shifts_the_grid():
    points = scan()
    np.testing.assert_array_equal(cell_ifps(points, 512), cell_ifps(points, 512))
    a, b = cell_ifps(points, 512, seed=1), cell_ifps(points, 512, seed=1)
    np.testing.assert_array_equal(a, b)
    c = cell_ifps(points, 512, seed=2)
    assert not np.array_equal(a, c)
    assert len(np.unique(c)) == 512


def test_cell_ifps_does_not_depend_on_what_the_thread_sampled_before():
    # The native scratch arrays grow without being cleared and are reused across calls: a
    # large cloud after a small one (a pipeline's two stages), a second floor's retry, the
    # other precision. Any value left from an earlier call would change some call's indices.
    calls = [
        (car_scan(10048, seed=3), 1024, 0.75),
        (box_surface(700, seed=4), 300, 0.75),
        (car_scan(4000, seed=1).astype(np.float64), 300, 0.5),  # takes a second floor
        (car_scan(2048, seed=6), 512, 0.75),
        (box_surface(10048, seed=7).astype(np.float64), 1024, 0.75),
    ]
    assert cell_ifps_details(calls[2][0], 300, fill=0.5).tries >= 2
    first = [cell_ifps(p, k, fill=fill) for p, k, fill in calls]
    for order in ([4, 3, 2, 1, 0], [1, 0, 3, 2, 4, 0, 1]):
        for i in order:
            p, k, fill = calls[i]
            np.testing.assert_array_equal(cell_ifps(p, k, fill=fill), first[i], err_msg=f"call {i}")


def test_cell_ifps_handles_duplicates():
    same = np.zeros((100, 3), dtype=np.float32)
    assert sorted(cell_ifps(same, 100).tolist()) == list(range(100))
    assert len(np.unique(cell_ifps(same, 10))) == 10
    mostly = np.concatenate([np.zeros((900, 3)), np.random.default_rng(0).random((100, 3))]).astype(
        np.float32
    )
    assert len(np.unique(cell_ifps(mostly, 150))) == 150


def test_cell_ifps_on_a_line_and_a_plane(rng):
    line = np.outer(rng.random(2000), [3.0, 1.0, 0.0])
    plane = np.column_stack([rng.random(2000) * 4, rng.random(2000), np.zeros(2000)])
    for points in (line, plane):
        assert len(np.unique(cell_ifps(points, 256))) == 256


def test_cell_ifps_batches_match_single_calls():
    batch = [car_scan(n, seed=s) for s, n in enumerate((1500, 3000, 2200))]
    together = cell_ifps(batch, 512, threads=2)
    for cloud, got in zip(batch, together, strict=True):
        np.testing.assert_array_equal(got, cell_ifps(cloud, 512))
    stacked = np.stack([car_scan(2000, seed=s) for s in range(3)])
    assert cell_ifps(stacked, 256).shape == (3, 256)


def test_cell_ifps_stages_are_cell_ifps_of_the_stage_before():
    batch = [car_scan(n, seed=s) for s, n in enumerate((10048, 3000, 1500))]
    first, second = cell_ifps_stages(batch, (1024, 512), threads=2)
    for cloud, got1, got2 in zip(batch, first, second, strict=True):
        expected = cell_ifps(cloud, 1024)
        np.testing.assert_array_equal(got1, expected)
        np.testing.assert_array_equal(got2, expected[cell_ifps(cloud[expected], 512)])  # into the cloud
    single = cell_ifps_stages(batch[0], (1024, 512, 512, 100))
    assert [s.shape for s in single] == [(1024,), (512,), (512,), (100,)]
    assert sorted(single[2].tolist()) == sorted(single[1].tolist())  # all of the stage before
    assert set(single[3].tolist()) <= set(single[1].tolist())
    stacked = cell_ifps_stages(np.stack([car_scan(2000, seed=s) for s in range(3)]), [256, 64])
    assert [s.shape for s in stacked] == [(3, 256), (3, 64)]


def test_cell_ifps_stages_draw_the_first_stages_shifts_as_cell_ifps_does():
    batch = [car_scan(3000, seed=s) for s in range(3)]
    first, second = cell_ifps_stages(batch, (700, 300), seed=5)
    for got, expected in zip(first, cell_ifps(batch, 700, seed=5), strict=True):
        np.testing.assert_array_equal(got, expected)
    again = cell_ifps_stages(batch, (700, 300), seed=5)[1]
    assert all((a == b).all() for a, b in zip(second, again, strict=True))  # same seed, same result
    unshifted = cell_ifps_stages(batch, (700, 300))[1]
    assert any((a != b).any() for a, b in zip(second, unshifted, strict=True))


@pytest.mark.parametrize(
    "ks, error, match",
    [
        ((512, 1024), ValueError, r"ks\[1\]=1024 is more than ks\[0\]=512"),
        ((), TypeError, "non-empty sequence"),
        (1024, TypeError, "non-empty sequence"),
        ((1024, 0), ValueError, r"ks\[1\] must be positive"),
        ((1024, 2.5), TypeError, r"ks\[1\] must be an integer"),
        ((5000,), ValueError, r"k=5000 is larger than the cloud \(3000 points\)"),
        ((9,) * 9, ValueError, "at most 8 stages"),
    ],
)
def test_cell_ifps_stages_name_bad_counts(ks, error, match):
    with pytest.raises(error, match=match):
        cell_ifps_stages(car_scan(3000, seed=0), ks)


def test_cell_ifps_is_as_uniform_as_ifps_on_a_scan():
    """Coverage and Chamfer within the issue's bounds of exact IFPS on one scan (n -> 1024)."""
    from scipy.spatial import cKDTree

    from completion.sampling import ifps

    points = car_scan(8048, seed=3)

    def scores(idx):
        d, _ = cKDTree(points[idx]).query(points)
        return d.max(), np.mean(d**2)

    cov, cd = scores(cell_ifps(points, 1024))
    cov_ref, cd_ref = scores(ifps(points, 1024))
    assert cov <= 1.10 * cov_ref
    assert cd <= 1.05 * cd_ref


def test_cell_ifps_is_exact_on_a_hash_grid(reference, rng):
    # a far outlier makes any useful grid too large for the dense index
    points = np.concatenate([rng.random((3000, 3)), [[5000.0, 5000.0, 5000.0]]])
    r = cell_ifps_details(points, 400)
    assert r.cell_size < 1.0  # cells sized for the cluster, not the outlier
    cells = cell_sample(points, r.cell_size, representative="centroid")
    np.testing.assert_array_equal(r.indices[: r.cells], cells)
    np.testing.assert_array_equal(r.indices, reference.fps_continue(points, cells, 400))


def test_batches_reuse_kept_workers_and_work_in_a_forked_child():
    import os

    batch = [car_scan(n, seed=s) for s, n in enumerate((4000, 1200, 2500, 3100))]
    first = cell_ifps(batch, 700, threads=2)
    for _ in range(3):  # the kept workers reuse their scratch from call to call
        for a, b in zip(first, cell_ifps(batch, 700, threads=2), strict=True):
            np.testing.assert_array_equal(a, b)
    pid = os.fork()
    if pid == 0:  # the child has none of the parent's workers: it must start its own
        same = all(np.array_equal(a, b) for a, b in zip(first, cell_ifps(batch, 700, threads=2), strict=True))
        os._exit(0 if same else 1)
    _, status = os.waitpid(pid, 0)
    assert os.WIFEXITED(status) and os.WEXITSTATUS(status) == 0
