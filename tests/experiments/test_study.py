"""occbench run, report and view on a small real study: one situation, one density."""

import subprocess

import numpy as np
import pandas as pd
import pytest

from experiments.cli import main
from experiments.study import StudyConfig, load_config, run_study

SMALL = StudyConfig(
    situations=("following",),
    densities=(2048,),
    samplers=("cell_ifps", "ifps"),
    baselines=("mirror", "none"),
    duration=4.0,
)


@pytest.fixture(scope="module")
def run(tmp_path_factory):
    out = tmp_path_factory.mktemp("run")
    run_study(SMALL, out)
    return out


def test_a_run_writes_rows_manifest_report_and_figures(run):
    rows = pd.read_parquet(run / "results.parquet")
    assert len(rows) == 3 * 1 * (5 + 1)  # three targets x one density x (methods + ground truth)
    methods = {"pfnet/cell_ifps", "pfnet/ifps", "symmetric", "mirror", "none", "ground_truth"}
    assert set(rows["method"]) == methods
    scored = rows[rows["method"] != "ground_truth"]
    assert scored[["pred_gt", "gt_pred", "cd_l1_m", "fscore"]].notna().all().all()
    assert (scored["t3_ms"] == scored["t1_ms"] + scored["t2_ms"]).all()
    truth = rows[rows["method"] == "ground_truth"]
    assert (truth["false_safe"] == 0).all() and (truth["length_error"].abs() < 0.05).all()
    assert ((rows["occlusion"] > 0) & (rows["occlusion"] < 1)).all()
    # the default completion, held to the scan, fits the footprint better than PF-Net alone
    # (over three targets its width alone can be a few cm worse; length and the sum are not)
    footprint = scored.groupby("method")[["length_error", "width_error"]].agg(lambda e: e.abs().mean())
    assert footprint.loc["symmetric", "length_error"] < footprint.loc["pfnet/cell_ifps", "length_error"]
    assert footprint.loc["symmetric"].sum() < footprint.loc["pfnet/cell_ifps"].sum()
    manifest = (run / "manifest.json").read_text()
    assert '"git_revision"' in manifest and '"torch"' in manifest and '"situations"' in manifest
    report = (run / "report.md").read_text()
    assert "## Table 2" in report and "## Table 3" in report and "## Collision clearance" in report
    for name in ("fig6_errors.png", "fig7_times.png", "fig8_generation.png", "table2.csv", "clearance.csv"):
        assert (run / name).stat().st_size > 0


def test_report_rebuilds_from_results_alone(run, capsys):
    before = (run / "table2.csv").read_text()
    for name in ("table2.csv", "report.md", "fig6_errors.png"):
        (run / name).unlink()
    assert main(["report", str(run)]) == 0
    assert (run / "table2.csv").read_text() == before and (run / "fig6_errors.png").exists()
    assert main(["report", str(run / "nothing")]) == 2
    assert "no results.parquet" in capsys.readouterr().err


def test_the_recording_holds_scene_scan_clouds_and_metrics(run):
    command = ["rerun", "rrd", "print", str(run / "recording.rrd")]
    out = subprocess.run(command, capture_output=True, text=True, timeout=120, check=True).stdout
    assert "/following/scan - data columns: [Points3D:colors Points3D:positions" in out
    assert "/following/vehicles - data columns: [Boxes3D:" in out
    assert "/following/vehicles/car_ahead/mesh - data columns: [Mesh3D:" in out
    for target in ("car_ahead", "car_beyond", "oncoming"):
        for part in (
            "partial",
            "ground_truth",
            "missing",
            "predicted/pfnet\\/cell_ifps",
            "predicted/symmetric",
            "predicted/mirror",
        ):
            assert f"/following/targets/{target}/{part} - data columns: [Points3D:" in out
        assert f"/following/metrics/{target}/mirror/gt_pred - data columns: [Scalars:scalars]" in out
    assert main(["view", str(run), "--check"]) == 0


def test_configs_name_their_mistakes(tmp_path):
    path = tmp_path / "study.toml"
    path.write_text('[study]\nsituations = ["following"]\ndensity = [2048]\n')
    with pytest.raises(ValueError, match=r"study.toml: unknown key\(s\) \['density'\] in \[study\]"):
        load_config(path)
    path.write_text('[study]\nsamplers = ["fps"]\n')
    with pytest.raises(ValueError, match=r"study samplers: unknown \['fps'\]"):
        load_config(path)
    path.write_text("[study\n")
    with pytest.raises(ValueError, match="not a readable TOML file"):
        load_config(path)
    for text, message in [
        ('situations = ["following", "following"]', r"study situations repeats a value"),
        ("densities = [2048, 2048]", r"study densities repeats a value"),
    ]:
        path.write_text(f"[study]\n{text}\n")
        with pytest.raises(ValueError, match=message):
            load_config(path)
    path.write_text('[study]\nsituations = ["following"]\ndensities = [2048]\nsamplers = ["cell_ifps"]\n')
    config = load_config(path)
    assert config.situations == ("following",) and config.densities == (2048,)


def test_an_existing_run_is_not_overwritten(run):
    before = (run / "results.parquet").read_bytes()
    with pytest.raises(ValueError, match="already holds a run"):
        run_study(SMALL, run)
    assert (run / "results.parquet").read_bytes() == before
    assert np.isfinite(pd.read_parquet(run / "results.parquet")["t1_ms"].iloc[0])


def test_run_command_prints_where_the_report_is(tmp_path, capsys):
    config = tmp_path / "study.toml"
    config.write_text(
        '[study]\nsituations = ["following"]\ndensities = [2048]\nsamplers = ["cell_ifps"]\n'
        'baselines = ["none"]\nduration = 3.0\nrecord = false\n'
    )
    assert main(["run", "--config", str(config), "--out", str(tmp_path / "run")]) == 0
    out = capsys.readouterr().out
    assert f"report: {tmp_path / 'run' / 'report.md'}" in out and "recording:" not in out
    assert main(["run", "--config", str(config), "--out", str(tmp_path / "run")]) == 2
    assert "already holds a run" in capsys.readouterr().err
    config.write_text("[study]\nsensor = 'hdl128'\n")
    assert main(["run", "--config", str(config)]) == 2
    assert "study sensor: unknown ['hdl128']" in capsys.readouterr().err


def test_run_prints_its_progress_bar_and_result_lines_only(tmp_path):
    import shutil
    import subprocess

    config = tmp_path / "study.toml"
    config.write_text(
        '[study]\nsituations = ["following"]\ndensities = [2048]\nsamplers = ["cell_ifps"]\n'
        'baselines = ["none"]\nduration = 3.0\n'
    )
    command = [
        shutil.which("occbench") or "occbench",
        "run",
        "--config",
        str(config),
        "--out",
        str(tmp_path / "r"),
    ]
    done = subprocess.run(command, capture_output=True, text=True, timeout=600)
    assert done.returncode == 0
    # the bar redraws with carriage returns; pybullet's banner, warnings or tracebacks would not
    stderr = [line for line in done.stderr.replace("\r", "\n").splitlines() if line.strip()]
    assert stderr and all(line.startswith("study") for line in stderr), stderr[:5]
    assert not any("<-" in line for line in stderr)  # a negative time left was printed once
    stdout = done.stdout.splitlines()
    assert len(stdout) == 3 and [line.split(" ")[0] for line in stdout] == ["study", "report:", "recording:"]


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ('frame = "first"', r"frame = 'first' is not an integer"),
        ('densities = [2048, "x"]', r"densities = \[2048, 'x'\] is not a list of integers"),
        ('record = "no"', r"record = 'no' is not true or false"),
    ],
)
def test_values_of_the_wrong_type_are_named_before_any_work(tmp_path, text, message):
    path = tmp_path / "study.toml"
    path.write_text(f"[study]\n{text}\n")
    with pytest.raises(ValueError, match=message):
        load_config(path)


def test_a_config_that_is_not_utf8_is_named(tmp_path):
    path = tmp_path / "study.toml"
    path.write_bytes(b"[study]\nsituations = ['\xff']\n")
    with pytest.raises(ValueError, match=r"study\.toml: not a readable TOML file"):
        load_config(path)


def test_view_check_refuses_empty_cut_and_dataless_recordings(run, tmp_path, capsys):
    import rerun as rr

    empty = tmp_path / "empty.rrd"
    empty.write_bytes(b"")
    assert main(["view", str(empty), "--check"]) == 2
    assert "is empty: not a recording" in capsys.readouterr().err
    cut = tmp_path / "cut.rrd"
    cut.write_bytes((run / "recording.rrd").read_bytes()[:2000])  # a run interrupted while writing
    assert main(["view", str(cut), "--check"]) == 2
    said = capsys.readouterr().err
    assert said.count("\n") == 1 and "cut.rrd: not a readable recording (Missing RRD footer" in said
    blank = tmp_path / "blank.rrd"
    stream = rr.RecordingStream("occbench-test")
    stream.save(str(blank))
    stream.disconnect()
    assert main(["view", str(blank), "--check"]) == 2
    assert "holds no logged data" in capsys.readouterr().err


def test_a_study_without_targets_is_named_and_leaves_nothing_behind(tmp_path):
    far = StudyConfig(
        situations=("following",),
        densities=(2048,),
        samplers=(),
        baselines=("none",),
        duration=3.0,
        max_distance=1.0,
    )
    with pytest.raises(ValueError, match=r"found no target: no vehicle within max_distance = 1 m"):
        run_study(far, tmp_path / "new")
    assert not (tmp_path / "new").exists()
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "notes.txt").write_text("kept")
    with pytest.raises(ValueError, match="found no target"):
        run_study(far, mine)
    assert sorted(p.name for p in mine.iterdir()) == ["notes.txt"]  # the user's folder and file stay
