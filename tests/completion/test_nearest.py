import numpy as np
import pytest
from scipy.spatial import cKDTree

from completion.nearest import NearestTree, neighbour_counts
from experiments.benchmark_clouds import box_surface, car_scan


def brute_force(points: np.ndarray, queries: np.ndarray, bound: float = np.inf) -> np.ndarray:
    """The nearest distances the slow, obvious way: ((dx*dx + dy*dy) + dz*dz), then sqrt."""
    p = np.asarray(points, dtype=np.float64)
    out = np.empty(len(queries))
    for i, q in enumerate(np.asarray(queries, dtype=np.float64)):
        d = p - q
        d2 = (d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1]) + d[:, 2] * d[:, 2]
        best = d2.min()
        out[i] = np.sqrt(best) if best < bound * bound else np.inf
    return out


def mirrored(points: np.ndarray, plane: float) -> np.ndarray:
    return points[:: max(1, len(points) // 512)] * (1, -1, 1) + (0, 2 * plane, 0)


@pytest.mark.parametrize("shape", [car_scan, box_surface])
@pytest.mark.parametrize("n", [1, 5, 17, 300, 10048])
def test_distances_equal_the_brute_force_exactly(shape, n):
    points = shape(max(n, 2), seed=3)[:n].astype(np.float64)
    queries = np.concatenate([mirrored(shape(2048, seed=4).astype(np.float64), 0.1), points[:50]])
    tree = NearestTree(points)
    np.testing.assert_array_equal(tree.distances(queries), brute_force(points, queries))
    # the points themselves are at distance 0
    assert (tree.distances(points[:50]) == 0).all()


@pytest.mark.parametrize("bound, within", [(1e-3, 0.0), (0.02, 0.34), (0.1, 0.45), (1.0, 0.78)])
def test_a_bounded_search_answers_as_the_brute_force_and_cKDTree(bound, within):
    points = car_scan(10048, seed=1).astype(np.float64)
    queries = mirrored(points, -0.05)
    got = NearestTree(points).distances(queries, bound)
    np.testing.assert_array_equal(got, brute_force(points, queries, bound))
    np.testing.assert_array_equal(got, cKDTree(points).query(queries, distance_upper_bound=bound)[0])
    assert np.isfinite(got).mean() == pytest.approx(within, abs=0.01)  # the share the bound keeps


def test_a_point_exactly_at_the_bound_is_not_within_it():
    tree = NearestTree(np.array([[0.0, 0.0, 0.0]]))
    assert tree.distances([[0.5, 0.0, 0.0]], 0.5)[0] == np.inf
    assert tree.distances([[0.5, 0.0, 0.0]], np.nextafter(0.5, 1.0))[0] == 0.5


def test_degenerate_clouds_duplicates_a_line_and_clusters(rng):
    same = np.full((100, 3), 2.5)  # every point the same: one leaf, whatever its size
    line = np.column_stack([np.linspace(0, 1, 1000), np.zeros(1000), np.zeros(1000)])
    # exponentially spaced clusters: splits at the middle would leave one side nearly empty
    clusters = np.concatenate([rng.normal(scale=10.0**-e, size=(200, 3)) + 10.0**-e for e in range(8)])
    queries = rng.normal(size=(300, 3))
    for points in (same, line, clusters, np.concatenate([line, line])):
        np.testing.assert_array_equal(NearestTree(points).distances(queries), brute_force(points, queries))


def test_large_coordinates_and_integer_input():
    points = car_scan(2048, seed=2).astype(np.float64) + np.array([6.5e6, 4.2e5, 30.0])  # a UTM frame
    queries = points[::7] + 0.01
    np.testing.assert_array_equal(NearestTree(points).distances(queries), brute_force(points, queries))
    grid = np.argwhere(np.ones((4, 4, 4)))  # int64 points
    assert NearestTree(grid).distances([[0.5, 0.0, 0.0]])[0] == 0.5


def test_no_queries_give_no_distances_and_the_data_is_kept_read_only():
    points = box_surface(64, seed=0)
    tree = NearestTree(points)
    assert tree.distances(np.zeros((0, 3))).shape == (0,)
    assert len(tree) == 64 and tree.data.dtype == np.float64
    np.testing.assert_array_equal(tree.data, points)
    with pytest.raises(ValueError):
        tree.data[0, 0] = 1.0
    mine = points.astype(np.float64)  # the caller's own float64 array is not made read-only
    NearestTree(mine)
    mine[0, 0] = 1.0


@pytest.mark.parametrize(
    "points, message",
    [
        (np.zeros((0, 3)), "empty"),
        (np.zeros((5, 2)), r"shape \(n, 3\), got \(5, 2\)"),
        (np.zeros(3), r"shape \(n, 3\), got \(3,\)"),
        (np.array([[0.0, 0.0, 0.0], [np.nan, 1.0, 0.0]]), r"NaN or infinite coordinates \(point 1\)"),
        ([["a", "b", "c"]], "array of numbers"),
    ],
)
def test_bad_points_are_named(points, message):
    with pytest.raises(ValueError, match=message):
        NearestTree(points)


def test_bad_queries_and_bounds_are_named():
    tree = NearestTree(box_surface(64, seed=0))
    with pytest.raises(ValueError, match=r"queries must have shape \(n, 3\), got \(4,\)"):
        tree.distances(np.zeros(4))
    with pytest.raises(ValueError, match=r"queries has NaN or infinite coordinates \(point 2\)"):
        tree.distances([[0, 0, 0], [1, 1, 1], [np.inf, 0, 0]])
    for bound in (0.0, -1.0, np.nan):
        with pytest.raises(ValueError, match="upper_bound must be positive"):
            tree.distances([[0, 0, 0]], bound)


@pytest.mark.parametrize("shape", [car_scan, box_surface])
@pytest.mark.parametrize("n, k", [(1, 1), (17, 17), (300, 5), (2048, 12)])
def test_k_nearest_equal_the_brute_force(shape, n, k):
    points = shape(max(n, 2), seed=3)[:n].astype(np.float64)
    queries = np.concatenate([mirrored(shape(2048, seed=4).astype(np.float64), 0.1)[:200], points[:50]])
    index, distance = NearestTree(points).k_nearest(queries, k)
    assert index.shape == distance.shape == (len(queries), k) and index.dtype == np.int64
    d = queries[:, None, :] - points[None, :, :]
    d2 = (d[..., 0] * d[..., 0] + d[..., 1] * d[..., 1]) + d[..., 2] * d[..., 2]
    want = np.sqrt(np.sort(d2, axis=1)[:, :k])
    np.testing.assert_array_equal(distance, want)  # the k smallest, nearest first
    np.testing.assert_array_equal(np.sqrt(np.take_along_axis(d2, index, axis=1)), distance)  # of those points
    assert all(len(set(row)) == k for row in index.tolist())  # k distinct points
    np.testing.assert_array_equal(distance, cKDTree(points).query(queries, k=k)[0].reshape(len(queries), k))


@pytest.mark.parametrize("bound, within", [(0.02, 0.10), (0.1, 0.43), (0.3, 0.57)])
def test_a_bounded_k_nearest_answers_as_cKDTree(bound, within):
    points = car_scan(4048, seed=1).astype(np.float64)
    queries = mirrored(points, -0.05)
    index, distance = NearestTree(points).k_nearest(queries, 3, bound)
    want_distance, want_index = cKDTree(points).query(queries, k=3, distance_upper_bound=bound)
    np.testing.assert_array_equal(distance, want_distance)
    missing = ~np.isfinite(distance)
    assert (index[missing] == len(points)).all()
    assert 1 - missing.mean() == pytest.approx(within, abs=0.01)  # the share the bound keeps
    same = (index == want_index) | missing
    assert same.mean() > 0.999  # only points at exactly the same distance may come in another order


def test_k_nearest_of_duplicates_and_bad_ks():
    same = np.full((20, 3), 1.5)
    index, distance = NearestTree(same).k_nearest([[1.5, 1.5, 1.5]], 20)
    assert sorted(index[0].tolist()) == list(range(20)) and (distance == 0).all()
    tree = NearestTree(box_surface(64, seed=0))
    assert tree.k_nearest(np.zeros((0, 3)), 3)[0].shape == (0, 3)
    for k in (0, 65, 2.5, -1):
        with pytest.raises(ValueError, match="k must be a whole number from 1 to the tree's 64 points"):
            tree.k_nearest([[0, 0, 0]], k)
    with pytest.raises(ValueError, match=r"queries must have shape \(n, 3\)"):
        tree.k_nearest(np.zeros(3), 1)
    for bound in (0.0, -1.0, np.nan):
        with pytest.raises(ValueError, match="upper_bound must be positive"):
            tree.k_nearest([[0, 0, 0]], 1, bound)


def counts_brute_force(points: np.ndarray, radius: float, at_most: int) -> np.ndarray:
    """How many other points lie nearer than radius, every pair computed as the tree's distances
    are ((dx*dx + dy*dy) + dz*dz) < radius^2, capped at at_most."""
    d = points[:, None, :] - points[None, :, :]
    d2 = (d[..., 0] * d[..., 0] + d[..., 1] * d[..., 1]) + d[..., 2] * d[..., 2]
    np.fill_diagonal(d2, np.inf)
    return np.minimum((d2 < radius * radius).sum(axis=1), at_most)


@pytest.mark.parametrize("shape", [car_scan, box_surface])
@pytest.mark.parametrize("radius, at_most", [(0.005, 1), (0.03, 3), (0.3, 3), (0.3, 10_000), (5.0, 7)])
def test_neighbour_counts_equal_the_brute_force(shape, radius, at_most, rng):
    points = shape(2048, seed=5).astype(np.float64)
    # lone returns scattered around the car, a few of them close to each other or to the car
    strays = rng.uniform(points.min(0) - 1.5, points.max(0) + 1.5, size=(60, 3))
    cloud = np.concatenate([points, strays, strays[:5] + 0.01])
    got = neighbour_counts(cloud, radius, at_most)
    assert got.dtype == np.int32
    np.testing.assert_array_equal(got, counts_brute_force(cloud, radius, at_most))
    if (radius, at_most) == (0.3, 3):  # the car's own returns lie among many; the strays alone
        assert (got[:2048] == 3).all() and 40 <= (got[2048:2108] == 0).sum() and (got[2108:] >= 1).all()


def test_neighbour_counts_of_duplicates_exact_distances_and_wide_clouds():
    # duplicates are each other's neighbours; a point exactly at the radius is not nearer
    np.testing.assert_array_equal(neighbour_counts(np.zeros((3, 3)), 0.1, 5), [2, 2, 2])
    pair = np.array([[0.0, 0.0, 0.0], [0.5, 0.0, 0.0]])
    assert (neighbour_counts(pair, 0.5, 1) == 0).all()
    assert (neighbour_counts(pair, np.nextafter(0.5, 1), 1) == 1).all()
    assert neighbour_counts(np.zeros((1, 3)), 1.0, 1)[0] == 0
    assert neighbour_counts(np.zeros((0, 3)), 1.0, 1).shape == (0,)
    # a scene-wide cloud with a small radius: the grid's cells widen to fit, the counts stay exact
    rng = np.random.default_rng(7)
    wide = np.concatenate([rng.uniform(-5e3, 5e3, size=(500, 3)), rng.normal(scale=0.01, size=(300, 3))])
    np.testing.assert_array_equal(neighbour_counts(wide, 0.02, 50), counts_brute_force(wide, 0.02, 50))
    utm = car_scan(1024, seed=2).astype(np.float64) + np.array([6.5e6, 4.2e5, 30.0])
    np.testing.assert_array_equal(neighbour_counts(utm, 0.05, 4), counts_brute_force(utm, 0.05, 4))


def test_neighbour_counts_name_bad_points_radii_and_caps():
    with pytest.raises(ValueError, match=r"points must have shape \(n, 3\), got \(4,\)"):
        neighbour_counts(np.zeros(4), 0.1, 1)
    with pytest.raises(ValueError, match=r"NaN or infinite coordinates \(point 1\)"):
        neighbour_counts([[0, 0, 0], [np.nan, 0, 0]], 0.1, 1)
    for radius in (0.0, -1.0, np.nan, np.inf):
        with pytest.raises(ValueError, match="radius must be positive and finite"):
            neighbour_counts(np.zeros((3, 3)), radius, 1)
    for at_most in (0, -2, 1.5, 2**31):
        with pytest.raises(ValueError, match="at_most must be a whole number of at least 1"):
            neighbour_counts(np.zeros((3, 3)), 0.1, at_most)
