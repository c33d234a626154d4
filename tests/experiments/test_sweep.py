"""occbench sweep: a grid of real runs that resumes after a kill and agrees across executors."""

import os
import signal
import subprocess
import sys
import time

import pandas as pd
import pytest

from experiments.sweep import SweepConfig, load_sweep, run_sweep, same_results

TOML = """[sweep]
situations = ["following", "oncoming_behind_lead"]
seeds = [0, 1]
densities = [2048]
baselines = ["mirror"]
duration = 3.0
workers = 1
"""


@pytest.fixture(scope="module")
def straight(tmp_path_factory):
    folder = tmp_path_factory.mktemp("sweep")
    (folder / "grid.toml").write_text(TOML)
    assert run_sweep(load_sweep(folder / "grid.toml"), folder / "out") == 4
    return folder


def test_a_sweep_covers_its_grid(straight):
    rows = pd.read_parquet(straight / "out" / "results.parquet")
    assert sorted(rows["run"].unique()) == sorted(
        f"{s}-seed{seed}-hdl64" for s in ("following", "oncoming_behind_lead") for seed in (0, 1)
    )
    assert len(rows) == 4 * 3 * 4  # runs x targets x (cell_ifps, symmetric, mirror, ground truth)
    assert set(rows["occlusion_level"]) <= {"0-0.6", "0.6-0.7", "0.7-0.8", "0.8-0.9", "0.9-1"}
    assert run_sweep(load_sweep(straight / "grid.toml"), straight / "out") == 0  # nothing left to do


def test_a_killed_sweep_resumes_with_no_row_lost_or_repeated(straight, tmp_path):
    out = tmp_path / "killed"
    command = [
        sys.executable,
        "-m",
        "experiments.cli",
        "sweep",
        str(straight / "grid.toml"),
        "--out",
        str(out),
    ]
    process = subprocess.Popen(
        command, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL, cwd=tmp_path
    )
    deadline = time.time() + 300
    while time.time() < deadline and not list((out / "parts").glob("*.parquet")):
        time.sleep(0.2)
    os.killpg(process.pid, signal.SIGKILL)
    process.wait()
    done = list((out / "parts").glob("*.parquet"))
    assert 1 <= len(done) < 4
    assert run_sweep(load_sweep(straight / "grid.toml"), out) == 4 - len(done)
    a = pd.read_parquet(straight / "out" / "results.parquet")
    b = pd.read_parquet(out / "results.parquet")
    assert same_results(a, b)


def test_ray_gives_the_local_results(straight, tmp_path):
    pytest.importorskip("ray")
    config = load_sweep(straight / "grid.toml")
    assert run_sweep(config, tmp_path / "ray", executor="ray") == 4
    a = pd.read_parquet(straight / "out" / "results.parquet")
    assert same_results(a, pd.read_parquet(tmp_path / "ray" / "results.parquet"))


def test_sweep_configs_name_their_mistakes(straight, tmp_path):
    (tmp_path / "bad.toml").write_text("[sweep]\nseed = [0]\n")
    with pytest.raises(ValueError, match=r"bad.toml: unknown key\(s\) \['seed'\] in \[sweep\]"):
        load_sweep(tmp_path / "bad.toml")
    with pytest.raises(ValueError, match=r"study sensor: unknown \['hdl128'\]"):
        SweepConfig(sensors=("hdl128",))
    with pytest.raises(ValueError, match="occlusion_levels must be increasing"):
        SweepConfig(occlusion_levels=(0.5, 0.2))
    with pytest.raises(ValueError, match=r"holds another sweep \(its seeds, situations differ\)"):
        run_sweep(
            SweepConfig(
                situations=("following",),
                seeds=(5,),
                densities=(2048,),
                baselines=("mirror",),
                duration=3.0,
                workers=1,
            ),
            straight / "out",
        )
    with pytest.raises(ValueError, match="unknown executor 'dask'"):
        run_sweep(load_sweep(straight / "grid.toml"), tmp_path / "x", executor="dask")


def test_grids_that_would_name_one_run_twice_are_refused():
    with pytest.raises(ValueError, match="sweep seeds repeats a value"):
        SweepConfig(situations=("random",), seeds=(1, 1))
    with pytest.raises(ValueError, match="name run random-seed0-hdl64-traffic10 twice"):
        SweepConfig(situations=("random",), traffic_densities=(10.0, 10.000001))


def test_a_recorded_sweep_writes_one_recording_per_run_and_view_names_them(straight, tmp_path, capsys):
    from experiments.cli import main

    toml = TOML.replace('situations = ["following", "oncoming_behind_lead"]', 'situations = ["following"]')
    (tmp_path / "grid.toml").write_text(toml + "record = true\n")
    out = tmp_path / "out"
    assert run_sweep(load_sweep(tmp_path / "grid.toml"), out) == 2
    recordings = sorted(p.name for p in (out / "recordings").iterdir())
    assert recordings == ["following-seed0-hdl64.rrd", "following-seed1-hdl64.rrd"]  # no temporary left
    assert main(["view", str(out / "recordings" / recordings[0]), "--check"]) == 0
    capsys.readouterr()
    assert main(["view", str(out), "--check"]) == 2
    err = capsys.readouterr().err
    assert (
        "sweep of 2 recorded runs; pick one" in err
        and f"occbench view {out / 'recordings' / recordings[1]}" in err
    )
    (out / "recordings" / recordings[1]).unlink()
    assert main(["view", str(out), "--check"]) == 0  # the one recording left is the one to open
    assert main(["view", str(straight / "out"), "--check"]) == 2
    assert "a sweep without recordings: set record = true" in capsys.readouterr().err
    with pytest.raises(ValueError, match="sweep record must be true or false"):
        SweepConfig(record="yes")


def test_a_sweep_started_before_a_setting_existed_resumes_with_its_default(straight):
    import json

    manifest = straight / "out" / "sweep.json"
    stored = json.loads(manifest.read_text())
    del stored["config"]["record"]  # as an occbench without sweep recordings wrote it
    manifest.write_text(json.dumps(stored))
    assert run_sweep(load_sweep(straight / "grid.toml"), straight / "out") == 0


def test_a_sweep_that_cannot_run_leaves_no_folder_behind(tmp_path):
    broken = tmp_path / "broken.safetensors"
    broken.write_bytes(b"not weights")
    config = SweepConfig(
        situations=("following",), densities=(2048,), duration=3.0, workers=1, weights=str(broken)
    )
    with pytest.raises(ValueError, match=r"broken\.safetensors: not a readable safetensors file"):
        run_sweep(config, tmp_path / "out")
    assert not (tmp_path / "out").exists()


def test_a_sweep_folder_whose_manifest_is_not_readable_is_named_and_kept(straight, tmp_path):
    import shutil

    out = tmp_path / "out"
    shutil.copytree(straight / "out", out)
    parts = sorted(p.name for p in (out / "parts").iterdir())
    for text, reason in [("{cut", "not valid JSON"), ("[" * 100_000, "nested too deeply"), ("[]", "config")]:
        (out / "sweep.json").write_text(text)
        with pytest.raises(ValueError, match=rf"sweep\.json: not a readable sweep manifest \(.*{reason}"):
            run_sweep(load_sweep(straight / "grid.toml"), out)
        assert sorted(p.name for p in (out / "parts").iterdir()) == parts


@pytest.mark.parametrize("sig", ["SIGTERM", "SIGINT"])
def test_a_signal_stops_the_sweep_and_its_workers_and_keeps_what_is_finished(
    straight, tmp_path, sig, start_in_own_group, stops_cleanly
):
    import shutil

    grid = tmp_path / "grid.toml"
    grid.write_text(TOML.replace("workers = 1", "workers = 2"))
    out = tmp_path / "stopped"
    command = [shutil.which("occbench") or "occbench", "sweep", str(grid), "--out", str(out)]
    process = start_in_own_group(command, stderr=subprocess.PIPE, text=True, cwd=tmp_path)
    deadline = time.monotonic() + 300
    while time.monotonic() < deadline and not list((out / "parts").glob("*.parquet")):
        time.sleep(0.2)
    stops_cleanly(process, sig)
    done = list((out / "parts").glob("*.parquet"))
    assert 1 <= len(done) <= 4
    assert run_sweep(load_sweep(grid), out) == 4 - len(done)  # the rerun finishes the rest
    assert same_results(
        pd.read_parquet(straight / "out" / "results.parquet"), pd.read_parquet(out / "results.parquet")
    )
