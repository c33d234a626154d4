"""The embree caster against pybullet, and target-window scans against whole revolutions, on
real scenes of the paper's situations."""

from dataclasses import replace

import numpy as np
import pytest

from lidar.casters import open_world
from lidar.scan import scan
from lidar.sensors import sensor
from scene.generate import make_scenario

pytest.importorskip("embreex")


@pytest.fixture(scope="module")
def overtaking_frame():
    scenario = make_scenario("sumo", "overtaking", seed=0, duration=4.0)
    return scenario.frames[-1]


def test_embree_agrees_with_pybullet_on_a_whole_revolution(overtaking_frame):
    spec = replace(sensor("hdl64"), range_noise=0.0)
    scans = {}
    for caster in ("pybullet", "embree"):
        with open_world(caster) as world:
            scans[caster] = scan(world, overtaking_frame, spec)
    a, b = scans["pybullet"], scans["embree"]
    assert len(a.label) == 288000
    assert (a.label == b.label).mean() >= 0.999
    seen = [(a.label == actor.id).sum() for actor in overtaking_frame.others]
    assert sum(count > 50 for count in seen) >= 2  # the comparison covers real car surfaces
    for actor, count in zip(overtaking_frame.others, seen, strict=True):
        assert abs((b.label == actor.id).sum() - count) <= max(3, 0.01 * count)
    both = (a.label == b.label) & np.isfinite(a.range)
    gap = np.linalg.norm(a.points_world[both] - b.points_world[both], axis=1)
    assert np.quantile(gap, 0.999) < 1e-3 and gap.max() < 5e-3


def test_embree_moves_bodies_between_frames(overtaking_frame):
    spec = replace(sensor("vlp16"), range_noise=0.0)
    moved = replace(overtaking_frame, others=tuple(replace(a, x=a.x + 3.0) for a in overtaking_frame.others))
    with open_world("pybullet") as pb, open_world("embree") as em:
        for frame in (overtaking_frame, moved, overtaking_frame):
            a, b = scan(pb, frame, spec), scan(em, frame, spec)
            assert (a.label == b.label).mean() >= 0.999


@pytest.mark.parametrize("caster", ["pybullet", "embree"])
def test_a_window_scan_returns_what_the_revolution_returns_on_targets(overtaking_frame, caster):
    spec = sensor("hdl64")  # with range noise and dropout: drawn per ray, so they agree too
    spec = replace(spec, dropout=0.05)
    targets = [a.id for a in overtaking_frame.others]
    with open_world(caster) as world:
        full = scan(world, overtaking_frame, spec, seed=3)
        window = scan(world, overtaking_frame, spec, seed=3, targets=targets)
    assert len(window.ray) < len(full.ray) / 20
    on_full, on_window = np.isin(full.label, targets), np.isin(window.label, targets)
    np.testing.assert_array_equal(full.ray[on_full], window.ray[on_window])
    np.testing.assert_array_equal(full.points_world[on_full], window.points_world[on_window])
    assert on_window.sum() > 500
    with pytest.raises(ValueError, match="no targets \\['nobody'\\]"):
        with open_world(caster) as world:
            scan(world, overtaking_frame, spec, targets=["nobody"])


def test_unknown_caster_is_named():
    with pytest.raises(ValueError, match="unknown ray caster 'optix'"):
        open_world("optix")


def test_pybullet_s_build_banner_stays_out_of_the_output():
    import subprocess
    import sys

    code = "from lidar.world import World\nwith World() as w: print('ready')"
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, cwd="/")
    assert done.stdout.strip() == "ready" and "pybullet build time" not in done.stderr


def test_both_casters_are_casters_and_neither_module_imports_the_other():
    import ast
    from pathlib import Path

    from lidar.casters import Caster

    for name in ("pybullet", "embree"):
        with open_world(name) as world:
            assert isinstance(world, Caster)
    for module, other in (("world", "lidar.embree_world"), ("embree_world", "lidar.world")):
        tree = ast.parse(Path(__file__).resolve().parents[2].joinpath("lidar", f"{module}.py").read_text())
        imported = {n.module for n in ast.walk(tree) if isinstance(n, ast.ImportFrom)}
        assert other not in imported, module
