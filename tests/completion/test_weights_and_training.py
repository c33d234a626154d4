"""Weights files, checkpoints and resumed training on a real (small) scanned dataset."""

import json

import numpy as np
import pytest
import torch

from completion.data import make_examples, read_dataset
from completion.pfnet import Generator, PFNetConfig
from completion.train import TrainConfig, checkpoint_path, train
from completion.weights import load_weights, save_weights
from lidar.dataset import DatasetConfig, make_dataset

TINY = dict(epochs=2, width=0.03125, batch_size=4, threads=1, device="cpu")


@pytest.fixture(scope="module")
def tiny_data(tmp_path_factory):
    folder = tmp_path_factory.mktemp("tiny")
    make_dataset(
        DatasetConfig(samples=12, seed=5, shard_size=6, points=512, gt_points=1024), folder, workers=1
    )
    return folder


def test_weights_round_trip_and_bad_files_are_named(tmp_path):
    torch.manual_seed(0)
    g = Generator(PFNetConfig(width=0.0625)).eval()
    path = save_weights(tmp_path / "w.safetensors", g, "ifps", {"note": "test"})
    loaded, sampler, training = load_weights(path)
    assert sampler == "ifps" and training == {"note": "test"} and loaded.config == g.config
    x = tuple(torch.randn(1, s, 3) for s in g.config.scales)
    with torch.no_grad():
        torch.testing.assert_close(g(x), loaded(x), rtol=0, atol=0)
    with pytest.raises(ValueError, match="no such weights file"):
        load_weights(tmp_path / "nope.safetensors")
    corrupt = tmp_path / "corrupt.safetensors"
    corrupt.write_bytes(path.read_bytes()[:5000])
    with pytest.raises(ValueError, match=r"corrupt.safetensors: not a readable safetensors file"):
        load_weights(corrupt)
    pickle = tmp_path / "model.pt"
    torch.save(g.state_dict(), pickle)
    with pytest.raises(ValueError, match=r"model.pt: not a readable safetensors file"):
        load_weights(pickle)  # a pickled state dict is never unpickled
    from safetensors import safe_open
    from safetensors.torch import load_file, save_file

    tensors = load_file(path)
    metadata = {"format": "occbench-pfnet-1", "config": PFNetConfig(width=0.125).to_json()}
    save_file(tensors, tmp_path / "mismatch.safetensors", metadata=metadata)
    with pytest.raises(ValueError, match=r"do not match its config .*shape of"):
        load_weights(tmp_path / "mismatch.safetensors")
    save_file(tensors, tmp_path / "other.safetensors", metadata={"format": "something-else"})
    with pytest.raises(ValueError, match="not occbench PF-Net weights"):
        load_weights(tmp_path / "other.safetensors")
    # integer weights would load, cast to whole numbers, and predict one point 512 times
    with safe_open(str(path), framework="pt") as f:
        own_metadata = f.metadata()
    whole = {k: v.to(torch.int64) for k, v in tensors.items()}
    save_file(whole, tmp_path / "int.safetensors", metadata=own_metadata)
    with pytest.raises(
        ValueError,
        match=r"int.safetensors: the generator tensor .* is torch.int64, the model needs torch.float32",
    ):
        load_weights(tmp_path / "int.safetensors")


def test_examples_hold_scales_and_missing_regions_in_the_partials_frame(tiny_data):
    config = PFNetConfig(width=0.0625)
    samples = read_dataset(tiny_data)
    ex = make_examples(samples, config, "cell_ifps")
    assert len(ex) == 12
    assert [tuple(s.shape) for s in ex.scales] == [(12, 2048, 3), (12, 1024, 3), (12, 512, 3)]
    assert [tuple(t.shape) for t in ex.truth] == [(12, 64, 3), (12, 128, 3), (12, 512, 3)]
    assert ex.scales[0].norm(dim=-1).amax().item() == pytest.approx(1.0, abs=1e-5)
    # the missing region, taken back to metres, lies on the hidden side of the true surface
    missing = ex.truth[2][0].numpy() * ex.scale[0] + ex.centre[0]
    hidden = samples["complete"][0][~samples["visible"][0]]
    gap = np.min(np.linalg.norm(missing[:, None] - hidden[None], axis=-1), axis=1)
    assert gap.max() < 1e-5
    # what the scan says, in the same frame: the sensor where it stood, the ground at z = 0
    sensor = ex.sensor.numpy() * ex.scale[:, None] + ex.centre
    np.testing.assert_allclose(sensor, samples["sensor_position"], atol=1e-4)
    np.testing.assert_allclose(ex.ground.numpy() * ex.scale + ex.centre[:, 2], 0.0, atol=1e-5)
    # the true box: the complete surface's corners
    box = ex.box.numpy() * ex.scale[:, None, None] + ex.centre[:, None, :]
    np.testing.assert_allclose(box[:, 0], samples["complete"].min(axis=1), atol=1e-4)
    np.testing.assert_allclose(box[:, 1], samples["complete"].max(axis=1), atol=1e-4)
    # a dataset that did not record its sensors still trains, on the ground alone
    unknown = make_examples({k: v for k, v in samples.items() if k != "sensor_position"}, config, "cell_ifps")
    assert torch.isnan(unknown.sensor).all() and torch.equal(unknown.ground, ex.ground)


def test_training_writes_weights_resumes_and_refuses_other_runs(tiny_data, tmp_path):
    out = tmp_path / "straight.safetensors"
    summary = train(TrainConfig(data=tiny_data, out=out, **TINY), log=lambda _: None)
    assert summary["epoch"] == 2 and len(summary["history"]) == 2
    assert {"pred_gt", "gt_pred", "scan"} <= set(summary["history"][0])
    assert summary["config"]["scan_weight"] == 0.1 and summary["history"][0]["scan"] >= 0
    assert summary["config"]["box_weight"] == 0.0 and summary["history"][0]["box"] >= 0
    assert out.exists() and checkpoint_path(out).exists()
    _, _, stored = load_weights(out)
    assert stored["best"]["epoch"] in (1, 2)

    resumed = tmp_path / "resumed.safetensors"
    train(TrainConfig(data=tiny_data, out=resumed, **{**TINY, "epochs": 1}), log=lambda _: None)
    # a longer run of otherwise the same settings is another run; copy the checkpoint to test
    # resuming the same run after an interruption instead
    lines = []
    with pytest.raises(ValueError, match="belongs to another training run"):
        train(TrainConfig(data=tiny_data, out=resumed, **TINY), log=lines.append)
    checkpoint = checkpoint_path(resumed)
    from safetensors import safe_open
    from safetensors.torch import save_file

    with safe_open(str(checkpoint), framework="pt") as f:
        meta = f.metadata()
        tensors = {k: f.get_tensor(k) for k in f.keys()}
    training = json.loads(meta["training"])
    training["config"]["epochs"] = 2  # as if the two-epoch run had stopped after its first
    meta["training"] = json.dumps(training, sort_keys=True)
    save_file(tensors, checkpoint, metadata=meta)
    # where it goes on (threads, device) is not part of the run: it resumes on another machine
    second = train(
        TrainConfig(data=tiny_data, out=resumed, **{**TINY, "threads": 2}, keep_epochs=True), log=lines.append
    )
    assert any("resuming after epoch 1" in line for line in lines)
    assert second["epoch"] == 2 and [h["epoch"] for h in second["history"]] == [1, 2]
    assert resumed.with_name("resumed.epoch2.safetensors").exists()
    straight_ckpt = load_weights(checkpoint_path(out))[0].state_dict()
    resumed_ckpt = load_weights(checkpoint)[0].state_dict()
    for key in straight_ckpt:
        torch.testing.assert_close(straight_ckpt[key], resumed_ckpt[key], rtol=1e-4, atol=1e-5)


def test_training_settings_that_cannot_work_are_refused_before_any_work(tmp_path):
    base = {"data": tmp_path, "out": tmp_path / "w.safetensors"}
    for change, message in [
        ({"threads": 100000}, "threads must lie in 1.."),
        ({"lr": float("inf")}, "lr must be a finite positive"),
        ({"scan_weight": -1.0}, "scan_weight must be a finite number >= 0"),
        ({"scan_weight": float("nan")}, "scan_weight must be a finite number >= 0"),
        ({"box_weight": -0.5}, "box_weight must be a finite number >= 0"),
        ({"extent_weight": float("inf")}, "extent_weight must be a finite number >= 0"),
        ({"extent_short": 0.0}, "extent_short must be a finite number > 0"),
        ({"mirror_input": True, "scan_weight": 0.0, "extent_weight": 1.0}, "without the extent loss"),
        ({"mirror_input": True}, "mirror_input trains without the scan-consistency loss"),
        ({"out": tmp_path}, "it is a folder"),
        ({"out": tmp_path / "missing" / "w.safetensors"}, "not a writable folder"),
    ]:
        with pytest.raises(ValueError, match=message):
            TrainConfig(**{**base, **change})
    if not torch.cuda.is_available():
        with pytest.raises(ValueError, match="sees no CUDA device"):
            TrainConfig(**base, device="cuda")


def test_fine_tuning_starts_from_the_given_weights_and_refuses_another_config(tiny_data, tmp_path):
    torch.manual_seed(3)
    start = Generator(PFNetConfig(width=TINY["width"]))
    init = save_weights(tmp_path / "start.safetensors", start, "cell_ifps", {})
    out = tmp_path / "tuned.safetensors"
    lines = []
    # a vanishing learning rate leaves the parameters where the start put them
    config = TrainConfig(data=tiny_data, out=out, init=init, lr=1e-12, **{**TINY, "epochs": 1})
    train(config, log=lines.append)
    assert any("starts from" in line for line in lines)
    tuned = dict(load_weights(checkpoint_path(out))[0].named_parameters())
    for name, value in start.named_parameters():
        torch.testing.assert_close(tuned[name], value, rtol=0, atol=1e-6)
    with pytest.raises(ValueError, match=r"another config.*--width"):
        train(
            TrainConfig(
                data=tiny_data, out=tmp_path / "x.safetensors", init=init, **{**TINY, "width": 0.0625}
            ),
            log=lambda _: None,
        )
    # another unit keeps the layers' shapes: a radius-scaled start fine-tunes to a fixed unit
    lines.clear()
    train(
        TrainConfig(
            data=tiny_data, out=tmp_path / "u.safetensors", init=init, **{**TINY, "epochs": 1, "unit": 2.5}
        ),
        log=lines.append,
    )
    assert any("trained at unit 0.0; this run trains at unit 2.5" in line for line in lines)
    assert load_weights(tmp_path / "u.safetensors")[0].config.unit == 2.5
    with pytest.raises(ValueError, match="no such weights file"):
        train(
            TrainConfig(
                data=tiny_data, out=tmp_path / "y.safetensors", init=tmp_path / "none.safetensors", **TINY
            ),
            log=lambda _: None,
        )


def test_a_partial_without_extent_is_named_not_turned_into_infinities():
    from completion.inputs import Normalisation
    from lidar.dataset import DatasetConfig

    with pytest.raises(ValueError, match="all 5 points of the partial cloud coincide"):
        Normalisation.of(np.ones((5, 3)))
    samples = {
        "partial": np.ones((1, 8, 3), np.float32),
        "complete": np.zeros((1, 4, 3), np.float32),
        "visible": np.zeros((1, 4), bool),
        "occlusion": np.ones(1, np.float32),
        "mesh_id": np.array(["m"]),
    }
    with pytest.raises(ValueError, match="sample 0 of the dataset: all 8 points"):
        make_examples(samples, PFNetConfig(width=0.03125), "cell_ifps")
    with pytest.raises(ValueError, match="dataset points must be at least 16"):
        DatasetConfig(samples=4, points=1)


def test_keep_epochs_writes_each_epochs_weights(tiny_data, tmp_path):
    from completion.train import epoch_path

    out = tmp_path / "kept.safetensors"
    summary = train(TrainConfig(data=tiny_data, out=out, keep_epochs=True, **TINY), log=lambda _: None)
    for epoch in (1, 2):
        _, _, stored = load_weights(epoch_path(out, epoch))
        assert stored["epoch"] == epoch and stored["history"][-1] == summary["history"][epoch - 1]


def test_subnormal_weights_are_zeroed_on_save_and_load(tmp_path):
    from safetensors.torch import load_file, save_file

    from completion.weights import without_denormals

    torch.manual_seed(1)
    g = Generator(PFNetConfig(width=0.0625)).eval()
    first = next(n for n, p in g.named_parameters() if p.dim() > 1)
    with torch.no_grad():
        dict(g.named_parameters())[first].view(-1)[:10] = 1e-40  # subnormal in float32
    x = tuple(torch.randn(1, s, 3) for s in g.config.scales)
    with torch.no_grad():
        before = g(x)
    path = save_weights(tmp_path / "w.safetensors", g, "cell_ifps", {})
    assert int((load_file(path)[f"generator.{first}"].view(-1)[:10] != 0).sum()) == 0
    tensors = load_file(path)
    tensors[f"generator.{first}"].view(-1)[:10] = 1e-40  # a file written by something else
    metadata = {"format": "occbench-pfnet-1", "config": g.config.to_json()}
    save_file(tensors, tmp_path / "other.safetensors", metadata=metadata)
    loaded, _, _ = load_weights(tmp_path / "other.safetensors")
    assert int((dict(loaded.named_parameters())[first].view(-1)[:10] != 0).sum()) == 0
    with torch.no_grad():
        torch.testing.assert_close(loaded(x), before, rtol=0, atol=1e-30)
    assert without_denormals({"i": torch.arange(3)})["i"].tolist() == [0, 1, 2]  # integers untouched


def test_a_mirror_input_model_sees_the_partial_with_its_mirror_image_and_learns_what_lies_beyond(
    tiny_data, tmp_path
):
    from completion.api import Completer
    from completion.symmetric import beyond_mirror, mirror_image, mirror_of, smoothed_across
    from completion.train import mirror_planes

    samples = read_dataset(tiny_data)
    plain = make_examples(samples, PFNetConfig(width=0.0625), "cell_ifps")
    config = PFNetConfig(width=0.0625, mirror_input=True)
    with pytest.raises(ValueError, match="needs one mirror plane per sample: 12, got none"):
        make_examples(samples, config, "cell_ifps")
    mirrored = make_examples(samples, config, "cell_ifps", planes=np.zeros(12))  # the true planes
    # the same frame (the partial's); the input reaches the far side, and the missing region
    # is what lies beyond the mirror image
    np.testing.assert_array_equal(mirrored.centre, plain.centre)
    checked = 0
    for i in range(len(samples["partial"])):
        partial = samples["partial"][i].astype(np.float64)
        image = mirror_image(partial, 0.0)
        truth = mirrored.truth[2][i].numpy() * mirrored.scale[i] + mirrored.centre[i]
        gap = np.linalg.norm(truth[:, None] - image[None], axis=-1).min(axis=1)
        hidden = samples["complete"][i][~samples["visible"][i]]
        if beyond_mirror(hidden, image, partial).any():
            assert gap.min() > 0.02 * np.linalg.norm(np.ptp(partial, axis=0)) - 1e-4
            checked += 1
    assert checked >= 6
    widths = [s[:, :, 1].amax(dim=1) - s[:, :, 1].amin(dim=1) for s in (plain.scales[0], mirrored.scales[0])]
    assert (widths[1] > widths[0] + 0.05).sum() >= len(samples["partial"]) // 2, widths
    assert not torch.equal(mirrored.truth[2], plain.truth[2])

    # in training the planes are the ones inference would take: the shipped PF-Net's
    planes = mirror_planes(samples, None)
    shipped = Completer.from_pretrained()
    for i in (0, 5):
        partial = samples["partial"][i].astype(np.float64)
        assert planes[i] == mirror_of(partial, shipped.complete(partial, seed=i % 256).missing).plane
    assert np.median(np.abs(planes)) < 0.1  # mostly near the true plane, y = 0

    out = tmp_path / "mirror.safetensors"
    train(
        TrainConfig(data=tiny_data, out=out, mirror_input=True, scan_weight=0.0, **{**TINY, "epochs": 1}),
        log=lambda _: None,
    )
    generator, _, stored = load_weights(out)
    assert generator.config.mirror_input
    assert np.isnan(stored["history"][0]["scan"])  # mirrored points are no returns

    # the symmetric completion in two stages: the first model's prediction places the mirror,
    # the mirror-input model predicts beyond it; PF-Net alone is the first model's
    torch.manual_seed(1)
    first = save_weights(
        tmp_path / "first.safetensors", Generator(PFNetConfig(width=TINY["width"])), "cell_ifps", {}
    )
    two, one = Completer.from_pretrained(first, mirror=out), Completer.from_pretrained(first)
    partial, other = samples["partial"][0].astype(np.float64), samples["partial"][1].astype(np.float64)
    staged = two.complete(partial, symmetric=True)
    assert staged.missing.shape == (512, 3) and staged.t_sample_ms > 0 and staged.t_generate_ms > 0
    assert not np.array_equal(staged.missing, one.complete(partial, symmetric=True).missing)
    np.testing.assert_array_equal(two.complete(partial).missing, one.complete(partial).missing)
    mirror = mirror_of(partial, one.complete(partial).missing)
    image = smoothed_across(mirror.image, mirror.plane, partial, mirror.partial_tree)
    on_image = (np.abs(staged.missing[:, None] - image[None]).max(axis=-1) == 0).any(axis=1)
    assert on_image.mean() > 0.3  # the mirror image's own points stand for the far side
    batch = two.complete_batch([partial, other], symmetric=True)
    np.testing.assert_allclose(batch[0].missing, staged.missing, atol=1e-5)
    assert batch[1].missing.shape == (512, 3)
    with pytest.raises(ValueError, match="is a mirror-input model: it completes only as the second stage"):
        Completer.from_pretrained(out)
    with pytest.raises(ValueError, match=r"first\.safetensors is not a mirror-input model"):
        Completer.from_pretrained(first, mirror=first)
    # weights written before the option existed read as models of the partial alone
    assert (
        PFNetConfig.from_json(
            '{"width": 0.125, "scales": [2048, 1024, 512], "primary": 64, '
            '"secondary": 128, "detail": 512, "unit": 0.0}'
        ).mirror_input
        is False
    )


@pytest.mark.parametrize("weight", ["box_weight", "extent_weight"])
def test_the_box_and_extent_losses_train_and_runs_from_before_them_still_resume(tiny_data, tmp_path, weight):
    plain = train(TrainConfig(data=tiny_data, out=tmp_path / "plain.safetensors", **TINY), log=lambda _: None)
    weighted_config = TrainConfig(data=tiny_data, out=tmp_path / "w.safetensors", **TINY, **{weight: 50.0})
    weighted = train(weighted_config, log=lambda _: None)
    assert weighted["config"][weight] == 50.0
    assert weighted["history"][-1]["extent"] >= 0  # validation reports it either way
    # the same data order and start, so the loss is what differs: it is in the generator's steps
    assert weighted["history"][-1]["loss"] != plain["history"][-1]["loss"]
    # a checkpoint written before the losses existed is a run without them
    newer = ("box_weight", "extent_weight", "extent_short")
    before = {k: v for k, v in plain["config"].items() if k not in newer}
    assert TrainConfig(data=tiny_data, out=tmp_path / "plain.safetensors", **TINY).same_run(before)
    assert not TrainConfig(
        data=tiny_data, out=tmp_path / "plain.safetensors", **TINY, **{weight: 1.0}
    ).same_run(before)


def test_a_blend_lies_between_its_two_weights_and_refuses_mismatched_ones(tmp_path):
    from completion.weights import blend_weights

    torch.manual_seed(2)
    one, two = Generator(PFNetConfig(width=0.0625)).eval(), Generator(PFNetConfig(width=0.0625)).eval()
    a = save_weights(tmp_path / "a.safetensors", one, "cell_ifps", {"note": "start"})
    b = save_weights(tmp_path / "b.safetensors", two, "cell_ifps", {"note": "tuned"})
    blended, _, training = load_weights(blend_weights(a, b, 0.7, tmp_path / "ab.safetensors"))
    key = next(n for n, p in one.named_parameters() if p.dim() > 1)
    expected = 0.3 * one.state_dict()[key] + 0.7 * two.state_dict()[key]
    torch.testing.assert_close(blended.state_dict()[key], expected, rtol=0, atol=1e-6)
    assert training["note"] == "tuned" and training["blend"]["share"] == 0.7
    _, _, again = load_weights(
        blend_weights(a, tmp_path / "ab.safetensors", 0.2, tmp_path / "aab.safetensors")
    )
    assert again["blend"]["share"] == 0.2 and again["blend"]["second"].endswith("ab.safetensors")
    x = tuple(torch.randn(1, s, 3) for s in one.config.scales)
    with torch.no_grad():  # share 0 is the first file's model itself
        edge, _, _ = load_weights(blend_weights(a, b, 0.0, tmp_path / "edge.safetensors"))
        torch.testing.assert_close(edge(x), one(x), rtol=0, atol=1e-6)

    wide = save_weights(tmp_path / "wide.safetensors", Generator(PFNetConfig(width=0.125)), "cell_ifps", {})
    other = save_weights(tmp_path / "ifps.safetensors", two, "ifps", {})
    out = tmp_path / "kept.safetensors"
    out.write_bytes(b"already here")
    for second, share, message in (
        (wide, 0.5, "different configs"),
        (other, 0.5, "trained with sampler cell_ifps, .* with ifps"),
        (b, 1.5, r"share must lie in \[0, 1\], got 1.5"),
        (tmp_path / "nope.safetensors", 0.5, "nope.safetensors: no such weights file"),
    ):
        with pytest.raises(ValueError, match=message):
            blend_weights(a, second, share, out)
    assert out.read_bytes() == b"already here"
