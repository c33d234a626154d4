"""occbench dataset: real pybullet scans of random vehicles, sharded, resumable, seeded."""

import json

import numpy as np
import pytest
import trimesh
from scipy.spatial import cKDTree

from experiments.cli import main
from lidar.dataset import DatasetConfig, make_dataset, read_manifest, shard_path
from scene.vehicles import resolve_mesh

SMALL = DatasetConfig(samples=5, seed=3, shard_size=2, points=512, gt_points=1024)


def load(folder):
    _, shards = read_manifest(folder)
    parts = [dict(np.load(shard_path(folder, s), allow_pickle=False)) for s in shards]
    return {k: np.concatenate([p[k] for p in parts]) for k in parts[0]}


@pytest.fixture(scope="module")
def straight(tmp_path_factory):
    folder = tmp_path_factory.mktemp("straight")
    assert make_dataset(SMALL, folder, workers=1) == 5
    return folder


def test_samples_are_real_partial_scans_with_their_ground_truth(straight):
    data = load(straight)
    assert data["partial"].shape == (5, 512, 3) and data["partial"].dtype == np.float32
    assert data["complete"].shape == (5, 1024, 3) and data["visible"].shape == (5, 1024)
    np.testing.assert_array_equal(data["index"], np.arange(5))
    for i in range(5):
        mesh = resolve_mesh(str(data["mesh_id"][i]))
        dense, _ = trimesh.sample.sample_surface(trimesh.Trimesh(mesh.vertices, mesh.faces), 200_000, seed=0)
        gap, _ = cKDTree(dense).query(data["partial"][i])
        # range noise (up to twice the presets' 3 cm sigma) and sampling spacing
        assert np.quantile(gap, 0.99) < 0.16
        np.testing.assert_allclose(data["dims"][i], mesh.dims, rtol=1e-5)
        distance = np.hypot(*data["sensor_position"][i][:2])
        assert 5.0 <= distance <= 40.0 and 1.5 < data["sensor_position"][i][2] < 2.1
        # visible and missing split the complete surface, and the share hidden is the occlusion
        visible = data["visible"][i]
        assert 0 < visible.sum() < len(visible)
        assert data["occlusion"][i] == pytest.approx(1 - visible.mean()) and data["occlusion"][i] <= 0.9
        # the partial lies on the visible side: nearer the visible samples than the hidden ones
        near, _ = cKDTree(data["complete"][i][visible]).query(data["partial"][i])
        far, _ = cKDTree(data["complete"][i][~visible]).query(data["partial"][i])
        assert (near <= far + 0.05).mean() > 0.85 and near.mean() < far.mean()


def test_an_interrupted_run_resumes_without_loss_or_repeat(straight, tmp_path):
    class Stop(Exception):
        pass

    seen = []

    def stop_after_first_shard(n):
        seen.append(n)
        if sum(seen) >= 2:
            raise Stop

    with pytest.raises(Stop):
        make_dataset(SMALL, tmp_path, workers=1, progress=stop_after_first_shard)
    assert read_manifest(tmp_path)[1] == [0]
    (tmp_path / ".shard-00001.npz.tmp.npz").write_bytes(b"half a file")  # a write cut short
    assert make_dataset(SMALL, tmp_path, workers=2) == 3
    assert not list(tmp_path.glob(".shard-*"))
    a, b = load(straight), load(tmp_path)
    for key in a:
        np.testing.assert_array_equal(a[key], b[key])
    assert make_dataset(SMALL, tmp_path) == 0


def test_an_interruption_during_the_manifest_write_still_records_the_finished_shard(tmp_path, monkeypatch):
    import lidar.dataset as dataset

    writes = []
    write = dataset._write_manifest

    def cut_short_after_the_first_shard(out, config, done):
        writes.append(list(done))
        if writes == [[], [0]]:  # the signal arrives as the shard just made is being recorded
            raise KeyboardInterrupt
        write(out, config, done)

    monkeypatch.setattr(dataset, "_write_manifest", cut_short_after_the_first_shard)
    with pytest.raises(KeyboardInterrupt):
        make_dataset(SMALL, tmp_path, workers=1)
    monkeypatch.undo()
    assert writes == [[], [0], [0]]  # the start, the write cut short, the one after it
    assert read_manifest(tmp_path)[1] == [0]
    assert sorted(p.name for p in tmp_path.glob("shard-*.npz")) == [shard_path(tmp_path, 0).name]
    assert not list(tmp_path.glob(".manifest*"))


def test_another_config_or_a_corrupt_manifest_is_refused(straight, tmp_path):
    with pytest.raises(ValueError, match="holds another dataset \\(seed 4 here, 3 there\\)"):
        make_dataset(DatasetConfig(samples=5, seed=4, shard_size=2, points=512, gt_points=1024), straight)
    (tmp_path / "manifest.json").write_text("{not json")
    with pytest.raises(ValueError, match="not a readable dataset manifest"):
        make_dataset(SMALL, tmp_path)
    (tmp_path / "manifest.json").write_text(json.dumps({"format": "other"}))
    with pytest.raises(ValueError, match="format 'other'"):
        read_manifest(tmp_path)
    with pytest.raises(ValueError, match="dataset sensors must be presets"):
        DatasetConfig(samples=1, sensors=("hdl128",))
    with pytest.raises(ValueError, match="dataset samples must be a positive integer"):
        DatasetConfig(samples=0)


def test_dataset_command_makes_builtin_vehicle_samples(tmp_path, capsys):
    out = tmp_path / "held_out"
    args = ["dataset", "--samples", "2", "--out", str(out), "--points", "256", "--vehicles", "builtin"]
    assert main(args) == 0
    assert "2 samples in 1 shards; made 2 of them now" in capsys.readouterr().out
    data = load(out)
    assert all(str(m).startswith("builtin:") for m in data["mesh_id"])
    assert main([*args[:-1], "procedural"]) == 2
    assert "vehicles 'procedural' here, 'builtin' there" in capsys.readouterr().err


def test_ray_tasks_make_the_same_shards_as_local_processes(straight, tmp_path):
    pytest.importorskip("ray")
    config, folder = SMALL, straight
    assert make_dataset(config, tmp_path / "ray", executor="ray", workers=2) == config.samples
    for shard in range(config.shards):
        with np.load(shard_path(folder, shard)) as a, np.load(shard_path(tmp_path / "ray", shard)) as b:
            for key in a.files:
                np.testing.assert_array_equal(a[key], b[key])
    assert read_manifest(tmp_path / "ray")[1] == list(range(config.shards))
    with pytest.raises(ValueError, match="unknown executor 'slurm'"):
        make_dataset(config, tmp_path / "other", executor="slurm")
    assert not (tmp_path / "other").exists()


def test_the_sensor_position_is_in_the_vehicle_frame(straight):
    data = load(straight)
    for partial, sensor in zip(data["partial"], data["sensor_position"], strict=True):
        distance = np.linalg.norm(sensor[:2])
        assert SMALL.min_distance - 3 <= distance <= SMALL.max_distance + 3
        # the seen points face the sensor: nearer to it than the car's centre is
        assert np.linalg.norm(partial - sensor, axis=1).mean() < distance


@pytest.mark.parametrize("sig", ["SIGTERM", "SIGINT"])
def test_a_signal_stops_the_dataset_and_its_workers_and_keeps_what_is_finished(
    tmp_path, sig, start_in_own_group, stops_cleanly
):
    import shutil
    import subprocess
    import time

    command = [
        shutil.which("occbench") or "occbench",
        "dataset",
        "--samples",
        "400",
        "--shard-size",
        "4",
        "--points",
        "256",
        "--workers",
        "2",
        "--out",
        str(tmp_path / "d"),
    ]
    process = start_in_own_group(command, stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 120
    while time.monotonic() < deadline:
        if (tmp_path / "d" / "manifest.json").exists() and read_manifest(tmp_path / "d")[1]:
            break
        time.sleep(0.2)
    stops_cleanly(process, sig)
    _, shards = read_manifest(tmp_path / "d")
    assert sorted(p.name for p in (tmp_path / "d").glob("shard-*.npz")) == [
        shard_path(tmp_path / "d", s).name for s in shards
    ]
    assert 0 < len(shards) < 100


def test_what_a_dataset_cannot_be_is_said_before_any_work(tmp_path):
    with pytest.raises(ValueError, match="dataset points must be at most"):
        DatasetConfig(samples=1, points=1_000_000_000)
    with pytest.raises(ValueError, match=r"need about .* GB; .* GB free"):
        make_dataset(DatasetConfig(samples=1_000_000_000_000), tmp_path / "huge")
    assert not (tmp_path / "huge").exists()


def test_a_dataset_too_large_for_the_disk_is_one_line_without_a_bar(tmp_path):
    import shutil
    import subprocess

    command = [
        shutil.which("occbench") or "occbench",
        "dataset",
        "--samples",
        str(10**12),
        "--out",
        str(tmp_path / "d"),
    ]
    done = subprocess.run(command, capture_output=True, text=True, timeout=120)
    assert done.returncode == 2
    assert done.stderr.count("\n") == 1 and "GB free" in done.stderr and "sample/s" not in done.stderr


def test_a_failed_start_leaves_nothing_that_blocks_the_fixed_rerun(tmp_path, capsys):
    out = tmp_path / "d"
    assert main(["dataset", "--samples", "2", "--seed", "-1", "--out", str(out)]) == 2
    assert "dataset seed must be an integer from 0" in capsys.readouterr().err and not out.exists()
    args = ["dataset", "--samples", "2", "--shard-size", "2", "--points", "256", "--workers", "1"]
    assert main([*args, "--seed", "0", "--out", str(out)]) == 0


def test_a_ray_address_where_nothing_listens_is_named_at_once(tmp_path):
    pytest.importorskip("ray")
    with pytest.raises(ValueError, match=r"no Ray cluster answers at 127\.0\.0\.1:1"):
        make_dataset(SMALL, tmp_path / "d", executor="ray", address="127.0.0.1:1")
    with pytest.raises(ValueError, match="expected HOST:PORT"):
        make_dataset(SMALL, tmp_path / "d", executor="ray", address="nowhere")
    assert not (tmp_path / "d").exists()
