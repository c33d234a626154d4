"""completion.complete and Completer on real simulated scans, with the shipped weights."""

import numpy as np
import pytest

import completion
from completion import Completer, baselines, complete
from completion.baselines import MIRROR_SLACK, WIDTHS, fitted_box, mirror, mirror_plane
from completion.inputs import check_cloud
from experiments.completion_benchmark import held_out_samples as held_out
from experiments.metrics import errors


@pytest.fixture(scope="module")
def scans():
    return held_out("held-out", 2048, 6)


@pytest.fixture(scope="module")
def completer():
    return Completer.from_pretrained()


def test_the_shipped_weights_load_without_a_download(completer):
    assert completion.api.DEFAULT_WEIGHTS.stat().st_size <= 25 * 2**20
    assert completer.sampler == "cell_ifps"
    assert completer.training["best"]["epoch"] >= 1


@pytest.mark.parametrize("method", completion.METHODS)
def test_the_contract_holds_for_every_method(scans, method):
    partial = scans[0]["partial"].astype(np.float64)
    shifted = partial + np.array([120.0, -40.0, 0.0])  # the origin anywhere
    a, b = complete(partial, method=method), complete(shifted, method=method)
    assert a.missing.shape[1] == 3 and 0 < len(a.missing) <= 512
    np.testing.assert_array_equal(a.completed[: len(partial)], partial)  # the input unchanged
    np.testing.assert_array_equal(a.completed[len(partial) :], a.missing)
    np.testing.assert_allclose(b.missing, a.missing + np.array([120.0, -40.0, 0.0]), atol=2e-3)
    assert a.t_sample_ms >= 0 and a.t_generate_ms > 0 and a.method == method


def test_bad_input_is_a_clear_error():
    with pytest.raises(ValueError, match="unknown method 'pcn'"):
        complete(np.zeros((100, 3)), method="pcn")
    with pytest.raises(ValueError, match="unknown sampler 'fps'"):
        complete(np.random.default_rng(0).normal(size=(100, 3)), sampler="fps")
    with pytest.raises(ValueError, match=r"shape \(n, 3\)"):
        complete(np.zeros((100, 4)))
    with pytest.raises(ValueError, match="at least 32"):
        complete(np.random.default_rng(0).normal(size=(5, 3)))
    with pytest.raises(ValueError, match=r"cloud 1: .*NaN"):
        Completer.from_pretrained().complete_batch(
            [np.random.default_rng(0).normal(size=(50, 3)), np.full((50, 3), np.nan)]
        )


def test_small_inputs_still_complete(scans, completer):
    few = scans[0]["partial"][:300].astype(np.float64)  # below the 1024 where the paper's method fails
    result = completer.complete(few)
    assert result.missing.shape == (512, 3) and np.isfinite(result.missing).all()


def test_a_batch_gives_what_single_calls_give(scans, completer):
    clouds = [s["partial"] for s in scans[:4]]
    batch = completer.complete_batch(clouds)
    for i, cloud in enumerate(clouds):
        single = completer.complete(cloud, seed=i)
        np.testing.assert_allclose(batch[i].missing, single.missing, atol=1e-4)


def test_pfnet_beats_the_baselines_on_held_out_vehicles(scans, completer):
    scores = {m: [] for m in ("pfnet", "mirror", "box", "none")}
    for s in scans:
        missing = s["complete"][~s["visible"]]
        for m in scores:
            e = errors(complete(s["partial"], method=m).missing, missing, s["complete"])
            scores[m].append((e.pred_gt, e.gt_pred))
    mean = {m: np.mean(v, axis=0) for m, v in scores.items()}
    assert (mean["pfnet"] < mean["mirror"]).all()
    assert mean["pfnet"][1] < mean["box"][1] and mean["pfnet"][1] < mean["none"][1]


def test_mirror_and_box_baselines_recover_simple_shapes():
    rng = np.random.default_rng(4)
    # the left half and the front of a 4.4 x 1.8 m box car whose centre plane is y = 0.5
    left = np.column_stack([rng.uniform(-2.2, 2.2, 400), np.full(400, 1.4), rng.uniform(0.3, 1.4, 400)])
    front = np.column_stack([np.full(200, 2.2), rng.uniform(-0.4, 1.4, 200), rng.uniform(0.3, 1.4, 200)])
    car = np.concatenate([left, front])
    assert mirror_plane(car) == pytest.approx(0.5, abs=0.05)
    assert mirror(car)[:, 1].min() == pytest.approx(-0.4, abs=0.1)
    turn = np.array([[np.cos(0.3), -np.sin(0.3), 0], [np.sin(0.3), np.cos(0.3), 0], [0, 0, 1]])
    _, axes, size, z_lo, z_hi = fitted_box(car @ turn.T)
    np.testing.assert_allclose(size, (4.4, 1.8), atol=0.02)
    assert abs(abs(axes[0] @ (np.cos(0.3), np.sin(0.3))) - 1) < 1e-3 and (z_lo, z_hi) == pytest.approx(
        (0.3, 1.4), abs=0.01
    )


def test_the_frozen_cpu_generator_answers_as_the_eager_one(scans):
    import torch

    completer = Completer.from_pretrained()
    result = completer.complete(scans[1]["partial"])
    assert isinstance(completer._model, torch.jit.ScriptModule)  # the fast path was taken
    norm, scales = completer._prepare(check_cloud(scans[1]["partial"]), "cell_ifps", 0)
    with torch.inference_mode():
        eager = completer.generator(tuple(torch.from_numpy(s)[None] for s in scales))[2][0].numpy()
    np.testing.assert_allclose(result.missing, norm.to_caller(eager), atol=1e-4)


def test_answers_that_would_be_quietly_wrong_are_errors(scans):
    import torch

    from completion.pfnet import Generator, PFNetConfig

    partial = scans[0]["partial"].astype(np.float64)
    with pytest.raises(ValueError, match="not a vehicle in metres"):
        complete(partial * 1e160)
    broken = Generator(PFNetConfig(width=0.125))
    with torch.no_grad():
        for p in broken.parameters():
            p.fill_(float("nan"))
    with pytest.raises(ValueError, match="predicted NaN or infinite points"):
        Completer(broken, "cell_ifps", {}).complete(partial)


def test_the_method_names_match_the_methods():
    from completion import baselines, methods

    assert tuple(baselines.BASELINES) == methods.BASELINE_NAMES
    assert methods.DEFAULT_METHOD in methods.METHODS and completion.METHODS == methods.METHODS


def test_a_generator_that_cannot_be_frozen_says_so_and_still_answers(scans, monkeypatch):
    import torch

    def broken(*args, **kwargs):
        raise RuntimeError("no tracing here")

    monkeypatch.setattr(torch.jit, "trace", broken)
    with pytest.warns(RuntimeWarning, match="could not be frozen for the CPU .*no tracing here"):
        completer = Completer.from_pretrained()
    assert completer._model is completer.generator
    assert completer.complete(scans[0]["partial"]).missing.shape == (512, 3)


def test_a_batch_with_scan_contexts_gives_what_single_calls_give(scans, completer):
    clouds = [s["partial"].astype(np.float64) for s in scans[:3]]
    contexts = [{"sensor": s["sensor_position"], "ground": 0.0} for s in scans[:3]]
    batch = completer.complete_batch(clouds, symmetric=True, contexts=contexts)
    for cloud, context, result in zip(clouds, contexts, batch, strict=True):
        single = completer.complete(cloud, symmetric=True, **context)
        # the same points; a batched forward rounds differently, which may swap two equally
        # far points in the final farthest point sampling
        from scipy.spatial import cKDTree

        assert cKDTree(single.missing).query(result.missing)[0].max() < 1e-4
        assert cKDTree(result.missing).query(single.missing)[0].max() < 1e-4
        assert result.method == "symmetric" and result.missing[:, 2].min() >= 0.0
    with pytest.raises(ValueError, match="contexts has 1 entries for 3 clouds"):
        completer.complete_batch(clouds, contexts=contexts[:1])


def test_complete_and_the_completer_take_the_weights_own_sampler_by_default(scans, tmp_path):
    from completion.weights import load_weights, save_weights

    generator, _, training = load_weights(completion.api.DEFAULT_WEIGHTS)
    path = save_weights(tmp_path / "ifps.safetensors", generator, "ifps", training)
    partial = scans[0]["partial"].astype(np.float64)
    for result in (
        complete(partial, method="pfnet", weights=path),
        Completer.from_pretrained(path).complete(partial),
    ):
        assert result.sampler == "ifps"
    assert complete(partial, method="pfnet", weights=path, sampler="cell_ifps").sampler == "cell_ifps"


def _side_and_front(rng) -> np.ndarray:
    """The left side (y = 0.96) and 1.2 m of the front of a car whose far side is hidden: its
    own mirror image overlaps it best about a plane 1.4 m-car-wide, that image past the side."""
    side = np.column_stack([rng.uniform(-2.2, 2.2, 600), np.full(600, 0.96), rng.uniform(0.3, 1.3, 600)])
    front = np.column_stack([np.full(300, 2.2), rng.uniform(-0.25, 0.96, 300), rng.uniform(0.3, 1.3, 300)])
    return np.concatenate([side, front])


def test_the_mirror_plane_keeps_its_image_inside_the_extent_the_scan_shows():
    rng = np.random.default_rng(7)
    partial = _side_and_front(rng)
    free = mirror_plane(partial)
    assert 2 * free - partial[:, 1].min() > 0.96 + MIRROR_SLACK  # past the seen side
    held = mirror_plane(partial, within=(-np.inf, 0.96))
    assert 2 * held - partial[:, 1].min() <= 0.96 + MIRROR_SLACK + 1e-9
    assert 2 * max(0.96 - held, held + 0.25) >= WIDTHS[0] - 1e-9  # still a car's width
    # an extent no plane within WIDTHS can keep the image inside (here one the partial itself
    # does not fit): the widths alone decide
    assert mirror_plane(partial, within=(-np.inf, -0.5)) == free


def test_the_mirror_plane_avoids_planes_whose_image_the_scan_contradicts(monkeypatch):
    rng = np.random.default_rng(7)
    partial = _side_and_front(rng)  # its free plane's image past the seen side
    free = mirror_plane(partial)
    # a scan that saw through everything past the side (the space towards the sensor); with
    # no slack, only the planes whose image it contradicts least are left
    seen_through = lambda points: points[:, 1] > 0.96 + 0.01  # noqa: E731
    assert seen_through(partial * (1, -1, 1) + (0, 2 * free, 0)).mean() > 0
    monkeypatch.setattr(baselines, "CONTRADICTED_SLACK", 0.0)
    held = mirror_plane(partial, contradicted=seen_through)
    assert not seen_through(partial * (1, -1, 1) + (0, 2 * held, 0)).any()
    assert 2 * max(0.96 - held, held + 0.25) >= WIDTHS[0] - 1e-9  # still a car's width
    # a scan that contradicts nothing, or every plane alike, leaves the plane as it was
    assert mirror_plane(partial, contradicted=lambda points: np.zeros(len(points), dtype=bool)) == free
    assert mirror_plane(partial, contradicted=lambda points: np.ones(len(points), dtype=bool)) == free


def test_the_mirror_plane_stays_between_the_planes_the_caller_allows():
    rng = np.random.default_rng(7)
    partial = _side_and_front(rng)  # its free plane 1.4 m-car-wide from the seen side
    free = mirror_plane(partial)
    held = mirror_plane(partial, between=(-np.inf, free - 0.1))
    assert held <= free - 0.1 + 1e-9
    assert 2 * max(0.96 - held, held + 0.25) <= WIDTHS[1] + 1e-9  # still a car's width
    # planes no car within WIDTHS allows (a car 4 m wide): the widths alone decide
    assert mirror_plane(partial, between=(-np.inf, -2.0)) == free


def test_the_mirror_plane_reaches_as_far_as_the_caller_knows_the_car_extends():
    rng = np.random.default_rng(8)
    # a lone left side (y = 0.9) seen edge-on: symmetric about itself, so the overlap is
    # best at the narrow end of WIDTHS, a car 1.4 m wide
    side = np.column_stack(
        [rng.uniform(-2.2, 2.2, 600), rng.uniform(0.65, 0.9, 600), rng.uniform(0.3, 1.3, 600)]
    )
    narrow = mirror_plane(side)
    assert 2 * narrow - 0.9 > -0.6
    y_lo, y_hi = side[:, 1].min(), side[:, 1].max()
    # told that the car reaches y = -0.9 at least, the image's far side gets there, and no
    # farther: past it the overlap tells nothing
    assert 2 * mirror_plane(side, reach=-0.9) - y_hi == pytest.approx(-0.9, abs=1e-9)
    assert 2 * mirror_plane(side, reach=2.6) - y_lo == pytest.approx(2.6, abs=1e-9)  # the other way
    # where another bound keeps the plane from it, the nearest plane within that bound
    assert mirror_plane(side, reach=-0.9, between=(-1.0, -0.2)) == pytest.approx(-0.2, abs=1e-9)
    # a reach no plane within WIDTHS gets to is ignored
    assert mirror_plane(side, reach=-5.0) == narrow


def _mirror_plane_by_exhaustive_search(points, reference):
    """mirror_plane the slow way: every plane of both grids scored by an unbounded search."""
    from scipy.spatial import cKDTree

    from completion.baselines import COARSE_STRIDE, WIDTHS

    y_lo, y_hi = points[:, 1].min(), points[:, 1].max()
    lo, hi = y_hi - WIDTHS[1] / 2, y_lo + WIDTHS[1] / 2
    tree, subset = cKDTree(reference), points[:: max(1, len(points) // 512)]

    def score(c, sample):
        if y_hi - WIDTHS[0] / 2 < c < y_lo + WIDTHS[0] / 2:
            return np.inf
        return np.sort(tree.query(sample * (1, -1, 1) + (0, 2 * c, 0))[0])[: max(1, len(sample) // 2)].mean()

    # the coarse grid on a subset of the points, the fine one on all of them
    best = float(min(np.linspace(lo, hi, 25), key=lambda c: score(c, subset[::COARSE_STRIDE])))
    step = (hi - lo) / 24
    fine = np.linspace(max(lo, best - step), min(hi, best + step), 11)
    return float(min(fine, key=lambda c: score(c, subset)))


def test_the_bounded_mirror_plane_search_finds_the_exhaustive_searchs_plane(completer):
    for density in (2048, 10048):
        for s in held_out("held-out", density, 4):
            partial = s["partial"].astype(np.float64)
            reference = np.concatenate([partial, completer.complete(partial).missing])
            for against in (partial, reference):
                assert mirror_plane(partial, reference=against) == _mirror_plane_by_exhaustive_search(
                    partial, against
                )
