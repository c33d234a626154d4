import numpy as np
import torch

from completion.sampling import ifps, ifps_reference


def test_pfnet_reference_picks_what_exact_ifps_picks(rng):
    for n, k in ((300, 64), (2048, 256)):
        points = rng.random((n, 3)).astype(np.float32)
        np.testing.assert_array_equal(ifps_reference(points, k), ifps(points, k, start=0))
        np.testing.assert_array_equal(ifps_reference(points, k, ran=False), ifps(points, k, start=1))


def test_reference_takes_tensors_and_batches(rng):
    stacked = rng.random((3, 200, 3)).astype(np.float32)
    got = ifps_reference(torch.from_numpy(stacked), 20)
    assert got.shape == (3, 20) and got.dtype == np.int64
    np.testing.assert_array_equal(got, ifps(stacked, 20, start=0))


def test_reference_keeps_pfnet_quirk_of_the_1e10_start_distance():
    # Squared distances above 1e10 never replace PF-Net's initial 1e10, so the far point that
    # exact IFPS takes second is not preferred by the reference.
    points = np.array([[0, 0, 0], [2e5, 0, 0], [1, 0, 0], [3e5, 0, 0]], dtype=np.float64)
    assert ifps(points, 2).tolist() == [0, 3]
    assert ifps_reference(points, 2).tolist() == [0, 1]
