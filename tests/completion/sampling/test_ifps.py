import threading

import numpy as np
import pytest

from completion.sampling import _native, fps_kernel, ifps


def clouds(rng):
    """Random and degenerate clouds, float32 and float64."""
    out = {
        "uniform": rng.random((500, 3)),
        "gaussian": rng.normal(size=(333, 3)) * 10,
        "line": np.outer(rng.random(200), [1.0, 2.0, -0.5]),
        "plane": np.column_stack([rng.random(300), rng.random(300), np.zeros(300)]),
        "two_far_clusters": np.concatenate([rng.random((100, 3)), rng.random((100, 3)) + 1e4]),
        "grid_with_ties": np.stack(np.meshgrid(*[np.arange(6.0)] * 3), -1).reshape(-1, 3),
        "many_duplicates": np.repeat(rng.random((7, 3)), 40, axis=0),
    }
    return {
        f"{name}-{dt.__name__}": c.astype(dt) for name, c in out.items() for dt in (np.float32, np.float64)
    }


@pytest.mark.parametrize("start", [0, 17])
def test_matches_the_numpy_reference_exactly(rng, reference, start):
    for name, points in clouds(rng).items():
        k = min(len(points), 150)
        got = ifps(points, k, start=start)
        assert got.dtype == np.int64 and got.shape == (k,), name
        np.testing.assert_array_equal(got, reference.ifps(points, k, start), err_msg=name)


def test_scalar_and_simd_kernels_agree(rng):
    assert fps_kernel() in ("avx2", "scalar")
    for name, points in clouds(rng).items():
        points = np.ascontiguousarray(points)
        k = min(len(points), 100)
        suffix = "f32" if points.dtype == np.float32 else "f64"
        native = getattr(_native, f"ifps_{suffix}")
        simd = native([points], k, [3], 1)[0]
        scalar = native([points], k, [3], 1, scalar=True)[0]
        np.testing.assert_array_equal(simd, scalar, err_msg=name)


def test_identical_points_give_distinct_indices():
    points = np.ones((50, 3), dtype=np.float32)
    got = ifps(points, 50)
    assert sorted(got.tolist()) == list(range(50))
    np.testing.assert_array_equal(ifps(points, 5), [0, 1, 2, 3, 4])  # lowest index among ties


def test_k_equal_n_is_a_permutation(rng):
    points = rng.random((64, 3))
    assert sorted(ifps(points, 64).tolist()) == list(range(64))


def test_start_rule(rng):
    points = rng.random((100, 3)).astype(np.float32)
    assert ifps(points, 3)[0] == 0
    assert ifps(points, 3, start=42)[0] == 42
    expected_start = np.random.default_rng(7).integers(100)
    assert ifps(points, 3, seed=7)[0] == expected_start
    np.testing.assert_array_equal(ifps(points, 10, seed=7), ifps(points, 10, seed=7))
    np.testing.assert_array_equal(ifps(points, 10, seed=np.random.default_rng(7)), ifps(points, 10, seed=7))


def test_second_pick_is_the_farthest_point():
    points = np.array([[0, 0, 0], [1, 0, 0], [5, 0, 0], [2, 2, 0]], dtype=np.float64)
    np.testing.assert_array_equal(ifps(points, 3), [0, 2, 3])


def test_non_contiguous_input_equals_contiguous(rng):
    base = rng.random((400, 6)).astype(np.float32)
    strided = base[::2, ::2]  # (200, 3), neither row nor column contiguous
    fortran = np.asfortranarray(rng.random((200, 3)))
    for points in (strided, fortran):
        np.testing.assert_array_equal(ifps(points, 50), ifps(np.ascontiguousarray(points), 50))


def test_batches_match_single_calls(rng):
    stacked = rng.random((4, 300, 3)).astype(np.float32)
    got = ifps(stacked, 32, threads=2)
    assert got.shape == (4, 32)
    for b in range(4):
        np.testing.assert_array_equal(got[b], ifps(stacked[b], 32))
    ragged = [rng.random((n, 3)) for n in (40, 400, 90)]
    got = ifps(ragged, 40, seed=3)
    assert isinstance(got, list) and len(got) == 3
    draws = np.random.default_rng(3)  # one start per cloud, drawn in order
    for cloud, indices in zip(ragged, got, strict=True):
        np.testing.assert_array_equal(indices, ifps(cloud, 40, start=int(draws.integers(len(cloud)))))


def test_one_thread_and_many_threads_agree(rng):
    batch = [rng.random((500, 3)).astype(np.float32) for _ in range(6)]
    one = ifps(batch, 64, threads=1)
    many = ifps(batch, 64, threads=4)
    for a, b in zip(one, many, strict=True):
        np.testing.assert_array_equal(a, b)


def test_concurrent_python_threads_get_correct_results(rng, reference):
    points = rng.random((2000, 3)).astype(np.float32)
    expected = reference.ifps(points, 64)
    results = [None] * 4

    def work(i):
        results[i] = ifps(points, 64)

    threads = [threading.Thread(target=work, args=(i,)) for i in range(4)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    for r in results:
        np.testing.assert_array_equal(r, expected)


def test_mixed_dtypes_in_a_list_are_promoted(rng):
    a = rng.random((50, 3)).astype(np.float32)
    b = rng.random((60, 3))
    got = ifps([a, b], 10)
    np.testing.assert_array_equal(got[0], ifps(a.astype(np.float64), 10))
    np.testing.assert_array_equal(got[1], ifps(b, 10))


def test_native_calls_release_the_gil(rng):
    """While a long native call runs in one thread, another Python thread keeps running.

    The main thread sleeps (letting the worker into its call), then runs Python code, which
    needs the GIL: held by the call, that code could only run once the call had ended. The
    call lasts hundreds of times longer than the sleep and the code together, so a loaded
    machine does not decide the outcome (an earlier form of this test counted a thread's ticks
    against the call's time, and failed under load).
    """
    import time

    points = rng.random((200_000, 3)).astype(np.float32)
    start = time.perf_counter()
    ifps(points, 100)
    per_sample = (time.perf_counter() - start) / 100
    k = int(min(len(points), max(2000, 0.5 / per_sample)))  # a call of about half a second

    started, done = threading.Event(), threading.Event()

    def work():
        started.set()
        ifps(points, k)
        done.set()

    worker = threading.Thread(target=work)
    worker.start()
    started.wait()
    time.sleep(0.02)  # the worker reaches its call, and releases the GIL in it
    total = sum(i * i for i in range(1000))  # Python code: it runs only with the GIL
    during = not done.is_set()
    worker.join()
    assert total == 332833500 and during, "the native call held the GIL: nothing else ran until it ended"
