import shutil
import subprocess

import pytest

from experiments.cli import main
from scene.scenario_file import load_scenario


def test_scene_writes_json_and_a_top_view(tmp_path, capsys):
    out, png = tmp_path / "scene.json", tmp_path / "scene.png"
    assert (
        main(
            [
                "scene",
                "--situation",
                "following",
                "--seed",
                "3",
                "--duration",
                "2",
                "--out",
                str(out),
                "--plot",
                str(png),
            ]
        )
        == 0
    )
    printed = capsys.readouterr().out
    assert "ego" in printed and "car_ahead" in printed and "procedural:suv:13" in printed
    s = load_scenario(out)
    assert s.seed == 3 and len(s.frames) == 21
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000


def test_scene_errors_are_messages_not_tracebacks(tmp_path, capsys):
    assert main(["scene", "--out", str(tmp_path / "missing" / "s.json")]) == 2
    assert "folder does not exist" in capsys.readouterr().err
    for bad in (["--backend", "carla"], ["--situation", "parking"], ["--duration", "-1"]):
        with pytest.raises(SystemExit) as exit_:
            main(["scene", *bad])
        assert exit_.value.code == 2
        assert "error" in capsys.readouterr().err


def test_console_script_runs_a_scene(tmp_path):
    done = subprocess.run(
        [shutil.which("occbench"), "scene", "--duration", "0.5"], capture_output=True, text=True
    )
    assert done.returncode == 0, done.stderr
    assert "Traceback" not in done.stderr and "ego" in done.stdout


def test_a_seed_outside_the_simulators_range_is_a_one_line_error(tmp_path, capsys):
    assert main(["scene", "--seed", "99999999999999", "--out", str(tmp_path / "s.json")]) == 2
    assert "seed must be an integer from 0 to 2147483647" in capsys.readouterr().err
    assert not (tmp_path / "s.json").exists()


def test_a_scene_file_is_readable_like_every_other_output(tmp_path):
    assert main(["scene", "--duration", "1", "--out", str(tmp_path / "s.json")]) == 0
    assert (tmp_path / "s.json").stat().st_mode & 0o777 == 0o644


def test_a_plot_name_matplotlib_cannot_write_is_refused_before_the_simulation(tmp_path, capsys):
    for name in ("x.txt", "plotnoext"):
        assert main(["scene", "--plot", str(tmp_path / name), "--out", str(tmp_path / "s.json")]) == 2
        assert "name a picture file ending in one of .png" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []
