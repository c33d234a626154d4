"""PF-Net's parts, losses and input scales, on small real tensors."""

import numpy as np
import pytest
import torch

from completion.inputs import MIN_POINTS, Normalisation, check_cloud, input_scales
from completion.losses import alpha, chamfer, completion_loss, directed
from completion.pfnet import CMLP, Discriminator, Generator, PFNetConfig

SMALL = PFNetConfig(width=0.0625, scales=(256, 128, 64), primary=16, secondary=32, detail=128)


def test_generator_and_discriminator_shapes_follow_the_config():
    torch.manual_seed(0)
    g, d = Generator(SMALL).eval(), Discriminator(SMALL).eval()
    scales = tuple(torch.randn(3, s, 3) for s in SMALL.scales)
    primary, secondary, detail = g(scales)
    assert primary.shape == (3, 16, 3) and secondary.shape == (3, 32, 3) and detail.shape == (3, 128, 3)
    assert d(detail).shape == (3,)
    assert CMLP(PFNetConfig()).features == 1920  # the authors' latent at full width
    full = sum(p.numel() for p in Generator(PFNetConfig(width=0.125)).parameters())
    assert 1.0e6 < full < 1.5e6  # the shipped variant: a few MB of float32


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"width": 0}, "width"),
        ({"scales": (512, 1024, 256)}, "decreasing"),
        ({"primary": 64, "secondary": 100}, "multiple"),
        ({"primary": 128, "secondary": 64}, "primary <= secondary"),
    ],
)
def test_bad_configs_are_named(kwargs, match):
    with pytest.raises(ValueError, match=match):
        PFNetConfig(**kwargs)


def test_config_round_trips_through_json():
    assert PFNetConfig.from_json(SMALL.to_json()) == SMALL


def test_directed_errors_and_chamfer_match_brute_force():
    rng = np.random.default_rng(0)
    a, b = rng.normal(size=(2, 40, 3)), rng.normal(size=(2, 25, 3))
    brute = ((a[:, :, None] - b[:, None]) ** 2).sum(-1).min(axis=2).mean(axis=1)
    got = directed(torch.from_numpy(a), torch.from_numpy(b)).numpy()
    np.testing.assert_allclose(got, brute, rtol=1e-10)
    back = ((b[:, :, None] - a[:, None]) ** 2).sum(-1).min(axis=2).mean(axis=1)
    np.testing.assert_allclose(chamfer(torch.from_numpy(a), torch.from_numpy(b)).numpy(), brute + back)
    same = torch.from_numpy(a)
    truth = (same[:, :4], same[:, :8], same)
    assert completion_loss(truth, truth, 0.1).item() == pytest.approx(0.0, abs=1e-12)


def test_alpha_schedule_keeps_the_authors_shape():
    assert [alpha(e, 201) for e in (0, 29, 30, 79, 80, 200)] == [0.01, 0.01, 0.05, 0.05, 0.1, 0.1]
    assert [alpha(e, 10) for e in range(10)] == [0.01, 0.01, 0.05, 0.05, 0.1, 0.1, 0.1, 0.1, 0.1, 0.1]


def test_clouds_are_checked_with_the_problem_named():
    good = np.random.default_rng(0).normal(size=(100, 3))
    with pytest.raises(ValueError, match=r"shape \(n, 3\), got \(100, 2\)"):
        check_cloud(good[:, :2])
    with pytest.raises(ValueError, match=f"has 10 points; completion needs at least {MIN_POINTS}"):
        check_cloud(good[:10])
    bad = good.copy()
    bad[7, 1] = np.nan
    with pytest.raises(ValueError, match=r"NaN or infinite coordinates \(point 7\)"):
        check_cloud(bad)
    with pytest.raises(ValueError, match="coincide"):
        check_cloud(np.ones((50, 3)))
    with pytest.raises(ValueError, match="array of numbers"):
        check_cloud([["a", "b", "c"]] * 40)


def test_normalisation_fits_the_unit_sphere_and_goes_back():
    points = np.random.default_rng(1).normal(size=(500, 3)) * 2 + (100, -50, 1)
    norm = Normalisation.of(points)
    model = norm.to_model(points)
    assert np.linalg.norm(model, axis=1).max() == pytest.approx(1.0, abs=1e-6)
    np.testing.assert_allclose(norm.to_caller(model), points, atol=1e-4)


def test_small_clouds_fill_every_scale_and_repeats_change_nothing():
    rng = np.random.default_rng(2)
    cloud = rng.normal(size=(100, 3)).astype(np.float32)
    scales = input_scales(cloud, SMALL.scales, "cell_ifps", rng)
    assert [len(s) for s in scales] == list(SMALL.scales)
    assert {tuple(p) for p in scales[0]} == {tuple(p) for p in cloud}  # every point kept
    g = Generator(SMALL).eval()
    doubled = np.concatenate([cloud, cloud])
    again = input_scales(doubled, SMALL.scales, "cell_ifps", rng)
    with torch.no_grad():
        a = g(tuple(torch.from_numpy(s)[None] for s in scales))[2]
        b = g(tuple(torch.from_numpy(s)[None] for s in again))[2]
    torch.testing.assert_close(a, b, rtol=1e-5, atol=1e-6)  # max pooling ignores the repeats
    with pytest.raises(ValueError, match="unknown sampler 'voxel'"):
        input_scales(cloud, SMALL.scales, "voxel", rng)


def test_every_sampler_gives_points_of_the_cloud():
    rng = np.random.default_rng(3)
    cloud = rng.normal(size=(3000, 3)).astype(np.float32)
    members = {tuple(p) for p in cloud}
    for sampler in ("cell_ifps", "ifps", "ifps_reference"):
        scales = input_scales(cloud, (2048, 1024, 512), sampler, np.random.default_rng(0))
        assert [len(s) for s in scales] == [2048, 1024, 512]
        assert all(tuple(p) in members for s in scales for p in s)
        assert len({tuple(p) for p in scales[1]}) == 1024  # distinct samples
    exact = input_scales(cloud, (2048, 1024, 512), "ifps", np.random.default_rng(0))
    reference = input_scales(cloud, (2048, 1024, 512), "ifps_reference", np.random.default_rng(0))
    for x, y in zip(exact, reference, strict=True):  # the same selection, fast and slow
        np.testing.assert_array_equal(x, y)


def test_folding_batch_norm_for_inference_keeps_the_outputs():
    from completion.pfnet import fused_for_inference

    torch.manual_seed(3)
    g = Generator(SMALL)
    g.train()
    for _ in range(3):  # give the batch norms real running statistics
        g(tuple(torch.randn(4, s, 3) * 0.5 + 0.1 for s in SMALL.scales))
    g.eval()
    fused = fused_for_inference(g)
    assert not any(isinstance(m, torch.nn.BatchNorm1d) for m in fused.modules())
    x = tuple(torch.randn(2, s, 3) for s in SMALL.scales)
    with torch.no_grad():
        for a, b in zip(g(x), fused(x), strict=True):
            torch.testing.assert_close(a, b, rtol=1e-4, atol=1e-5)


def test_a_fixed_unit_keeps_sizes_and_is_stored_with_the_config():

    piece = np.random.default_rng(0).normal(size=(100, 3)) * 0.2 + 5.0
    own, fixed = Normalisation.of(piece), Normalisation.of(piece, 2.5)
    assert fixed.scale == 2.5 and own.scale < 1.0  # a small piece stays small for the model
    np.testing.assert_array_equal(own.centre, fixed.centre)
    np.testing.assert_allclose(fixed.to_caller(fixed.to_model(piece)), piece, atol=1e-5)
    config = PFNetConfig(width=0.125, unit=2.5)
    assert PFNetConfig.from_json(config.to_json()) == config
    assert PFNetConfig.from_json('{"width": 0.125, "scales": [2048, 1024, 512]}').unit == 0.0  # older files
    with pytest.raises(ValueError, match="unit must be 0"):
        PFNetConfig(unit=-1.0)
