"""The README's examples, run as a user runs them, in a fresh folder: its scene command, its
scan example on that scene, then its sampling and completion examples on the car scanned."""

import re
import shlex
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def the_block(language: str, containing: str) -> str:
    """The one fenced block of the README in `language` that contains the text."""
    blocks = re.findall(rf"```{language}\n(.*?)```", (ROOT / "README.md").read_text(), re.S)
    found = [b for b in blocks if containing in b]
    assert len(found) == 1, f"the README has {len(found)} {language} blocks with {containing!r}"
    return found[0]


@pytest.fixture(scope="module")
def readme_folder(tmp_path_factory) -> Path:
    """A fresh folder holding scene.json, made by the README's scene command (its plot is for
    the reader)."""
    folder = tmp_path_factory.mktemp("readme")
    command = shlex.split(the_block("bash", "occbench scene --backend sumo").strip())
    assert command[0] == "occbench"
    if "--plot" in command:
        at = command.index("--plot")
        del command[at : at + 2]
    subprocess.run([shutil.which("occbench"), *command[1:]], cwd=folder, check=True, capture_output=True)
    return folder


def test_the_readme_scan_example_runs_on_the_readme_scene(readme_folder):
    code = the_block("python", "target_clouds(world, frame")
    # what the example says it gives: the target's 2048 hits, its truth, and the scan's hits on it
    check = "\nprint(len(t.partial), len(t.complete), len(t.missing), len(s.of('slow_van')), t.occlusion)"
    done = subprocess.run(
        [sys.executable, "-c", code + check], cwd=readme_folder, capture_output=True, text=True
    )
    assert done.returncode == 0, done.stderr[-2000:]
    partial, complete, missing, hits, occlusion = done.stdout.split()
    assert (int(partial), int(complete)) == (2048, 16384)
    assert 0 < int(missing) < 16384 and 0 < float(occlusion) < 1 and int(hits) > 0


def test_the_readme_sampling_and_completion_examples_run_on_a_scanned_car(readme_folder):
    # the names the examples take as given: the car of the scan example (saved as car.npy, as
    # the sampling example loads it), its scan context, and a frame of three cars
    given = (
        the_block("python", "target_clouds(world, frame")
        + "\nimport numpy as np\nnp.save('car.npy', t.partial)\npoints = t.partial"
        + "\nsensor_xyz, other_returns = t.sensor, t.context"
        + "\ncar_a, car_b, car_c = t.partial, t.partial[:1500], t.partial[::2].copy()\n"
    )
    # and what each says it gives, checked after it
    examples = {
        "cell_ifps_stages(points": "assert (len(first), len(second)) == (1024, 512)"
        "\nassert len(set(first)) == 1024 and [len(b) for b in batch] == [512] * 3",
        "completion.complete(": "assert result.missing.shape == (512, 3)"
        "\nassert result.completed.shape == (len(points) + 512, 3)",
    }
    for containing, claims in examples.items():
        code = given + the_block("python", containing) + "\n" + claims
        done = subprocess.run([sys.executable, "-c", code], cwd=readme_folder, capture_output=True, text=True)
        assert done.returncode == 0, done.stderr[-2000:]
