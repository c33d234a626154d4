import json
import os
import shutil
import subprocess
import sys

import pytest

from experiments.cli import main


def test_bench_sampling_prints_the_table_and_writes_json(tmp_path, capsys):
    out = tmp_path / "bench.json"
    code = main(
        [
            "bench",
            "sampling",
            "--sizes",
            "2048",
            "--shapes",
            "car_scan",
            "--methods",
            "cell_ifps",
            "ifps",
            "--repeats",
            "1",
            "--json",
            str(out),
        ]
    )
    assert code == 0
    printed = capsys.readouterr().out
    assert "car_scan, n = 2048" in printed and "cell_ifps" in printed and f"wrote {out}" in printed
    report = json.loads(out.read_text())
    assert report["rows"][0]["n"] == 2048 and report["environment"]["clouds"] == "seed 0"


def test_bench_sampling_times_the_clouds_of_another_seed(tmp_path):
    runs = {}
    args = ["bench", "sampling", "--sizes", "2048", "--shapes", "car_scan", "--methods", "cell_ifps", "ifps"]
    for seed in (0, 5):
        out = tmp_path / f"bench{seed}.json"
        assert main([*args, "--repeats", "1", "--batch", "0", "--seed", str(seed), "--json", str(out)]) == 0
        runs[seed] = json.loads(out.read_text())
    assert runs[5]["environment"]["clouds"] == "seed 5"
    out = tmp_path / "round.json"
    round_two = ["--repeats", "2", "--batch", "0", "--seed", "5", "--clouds", "2", "--json", str(out)]
    assert main([*args, *round_two]) == 0
    assert json.loads(out.read_text())["environment"]["clouds"] == "seeds 5-6 in turn (quality on seed 5)"
    # other clouds: the quality ratios of cell_ifps against IFPS differ
    ratio = {seed: r["rows"][0]["chamfer_ratio"] for seed, r in runs.items()}
    assert ratio[0] != ratio[5]


def test_bench_sampling_keeps_idle_openmp_threads_off_the_timed_core(tmp_path):
    # a fresh process: the policy only counts if it is set before torch loads OpenMP
    out = tmp_path / "bench.json"
    args = ["bench", "sampling", "--sizes", "2048", "--shapes", "car_scan", "--methods", "cell_ifps", "ifps"]
    code = "import sys; from experiments.cli import main; sys.exit(main(sys.argv[1:]))"
    env = {k: v for k, v in os.environ.items() if k != "OMP_WAIT_POLICY"}
    subprocess.run(
        [sys.executable, "-c", code, *args, "--repeats", "1", "--batch", "0", "--json", str(out)],
        check=True,
        capture_output=True,
        env=env,
    )
    assert json.loads(out.read_text())["environment"]["omp_wait_policy"] == "PASSIVE"


def test_errors_are_a_message_and_a_non_zero_exit(tmp_path, capsys):
    assert main(["bench", "sampling", "--methods", "cell_ifps", "ifps", "magic", "--repeats", "1"]) == 2
    assert "not available here" in capsys.readouterr().err
    missing = tmp_path / "no" / "such" / "dir" / "x.json"
    assert main(["bench", "sampling", "--json", str(missing)]) == 2
    assert "does not exist" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exit_:
        main(["bench", "sampling", "--repeats", "-3"])
    assert exit_.value.code == 2
    assert "positive integer" in capsys.readouterr().err


def test_console_script_is_installed():
    script = shutil.which("occbench")
    assert script, "the occbench console script is not on PATH"
    done = subprocess.run([script, "bench", "sampling", "--help"], capture_output=True, text=True)
    assert done.returncode == 0 and "--repeats" in done.stdout


def test_the_command_line_loads_nothing_heavy_before_a_command_needs_it():
    import subprocess
    import sys

    code = (
        "import sys\nfrom experiments.cli import build_parser\nbuild_parser()\n"
        "heavy = ('torch', 'pybullet', 'trimesh', 'rerun', 'scipy.spatial')\n"
        "print(sorted(m for m in heavy if m in sys.modules))"
    )
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, cwd="/")
    assert done.stdout.strip() == "[]", done.stderr


def test_an_output_that_cannot_be_written_is_one_line_naming_it(tmp_path, capsys):
    from experiments.study import StudyConfig, run_study

    run = tmp_path / "run"
    run_study(
        StudyConfig(
            situations=("following",),
            densities=(2048,),
            samplers=(),
            baselines=("none",),
            symmetric=False,
            duration=3.0,
            record=False,
        ),
        run,
    )
    (run / "table2.csv").unlink()
    (run / "table2.csv").mkdir()  # as a read-only or full disk would, the write fails
    assert main(["report", str(run)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "occbench: error:" in err and "table2.csv" in err
    blocker = tmp_path / "file"
    blocker.write_text("")
    assert main(["vehicles", "--out", str(blocker / "cars"), "--count", "1"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "file" in err


def test_train_and_dataset_defaults_are_the_configs_own():
    import dataclasses

    from completion.train_config import TrainConfig
    from experiments.cli import build_parser
    from lidar.dataset import DatasetConfig

    parser = build_parser()
    train = parser.parse_args(["train", "--data", "d", "--out", "w.safetensors"])
    dataset = parser.parse_args(["dataset", "--samples", "3", "--out", "d"])
    for args, config, names in (
        (
            train,
            TrainConfig,
            (
                "epochs",
                "width",
                "unit",
                "batch_size",
                "lr",
                "sampler",
                "seed",
                "scan_weight",
                "strays",
                "as_inferred",
            ),
        ),
        (dataset, DatasetConfig, ("seed", "shard_size", "points", "vehicles", "caster")),
    ):
        defaults = {f.name: f.default for f in dataclasses.fields(config)}
        assert {n: getattr(args, n) for n in names} == {n: defaults[n] for n in names}
    augmented = parser.parse_args(
        ["train", "--data", "d", "--out", "w.safetensors", "--strays", "0.5", "--as-inferred"]
    )
    assert (augmented.strays, augmented.as_inferred) == (0.5, True)


def test_train_refuses_a_share_of_strays_outside_0_to_1(tmp_path, capsys):
    out = tmp_path / "w.safetensors"
    assert main(["train", "--data", str(tmp_path), "--out", str(out), "--strays", "1.5"]) == 2
    assert "strays must be a share from 0 to 1, got 1.5" in capsys.readouterr().err
    assert not out.exists()
