import json

import numpy as np
import pytest

from experiments.cli import main
from scene.generate import make_scenario
from scene.scenario_file import save_scenario


@pytest.fixture(scope="module")
def scene_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("scene") / "scene.json"
    return save_scenario(make_scenario("sumo", "following", seed=0, duration=1.0), path)


def test_scan_writes_plain_arrays(scene_file, tmp_path, capsys):
    out = tmp_path / "scan.npz"
    assert (
        main(
            [
                "scan",
                "--scene",
                str(scene_file),
                "--frame",
                "3",
                "--sensor",
                "vlp16",
                "--density",
                "500",
                "--out",
                str(out),
            ]
        )
        == 0
    )
    data = np.load(out, allow_pickle=False)
    targets = list(data["targets"])
    assert targets == ["car_ahead", "car_beyond", "oncoming"]
    for vid in targets:
        assert data[f"{vid}/partial"].shape == (500, 3)
        assert data[f"{vid}/complete"].shape == (16384, 3)
        assert len(data[f"{vid}/missing"]) == (~data[f"{vid}/visible"]).sum()
        assert 0 < float(data[f"{vid}/occlusion"]) < 1
        assert float(data[f"{vid}/top_elevation"]) == pytest.approx(np.radians(15.0))  # the VLP-16's
    assert data["scan/points_world"].shape == (16 * 1800, 3) and "ground" in set(data["scan/label"])
    assert "car_ahead" in capsys.readouterr().out


def test_scan_on_the_embree_caster_sees_what_pybullet_sees(scene_file, tmp_path):
    pytest.importorskip("embreex")
    base = ["scan", "--scene", str(scene_file), "--sensor", "vlp16", "--density", "500"]
    assert main([*base, "--out", str(tmp_path / "pb.npz")]) == 0
    assert main([*base, "--out", str(tmp_path / "em.npz"), "--caster", "embree"]) == 0
    pb, em = np.load(tmp_path / "pb.npz"), np.load(tmp_path / "em.npz")
    assert (pb["scan/label"] == em["scan/label"]).mean() > 0.999
    for vid in pb["targets"]:
        assert em[f"{vid}/partial"].shape == (500, 3)
        assert abs(float(pb[f"{vid}/occlusion"]) - float(em[f"{vid}/occlusion"])) < 0.01


def test_scan_errors_leave_no_file(scene_file, tmp_path, capsys):
    out = tmp_path / "scan.npz"
    assert main(["scan", "--scene", str(scene_file), "--frame", "99", "--out", str(out)]) == 2
    assert "frame 99 is out of range" in capsys.readouterr().err
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"format": "occbench-scenario/1"}))
    assert main(["scan", "--scene", str(bad), "--out", str(out)]) == 2
    assert "bad.json: missing key" in capsys.readouterr().err
    assert main(["scan", "--scene", str(tmp_path / "none.json"), "--out", str(out)]) == 2
    assert "none.json: not a readable scenario file: cannot read it" in capsys.readouterr().err
    assert main(["scan", "--scene", str(scene_file), "--out", str(tmp_path / "no" / "x.npz")]) == 2
    with pytest.raises(SystemExit):
        main(["scan", "--scene", str(scene_file), "--sensor", "hdl128", "--out", str(out)])
    assert not out.exists() and [p.name for p in tmp_path.iterdir()] == ["bad.json"]


def test_scan_of_random_traffic_writes_the_scannable_cars_and_names_the_others(tmp_path, capsys):
    path = save_scenario(make_scenario("sumo", "random", seed=11, duration=3.0), tmp_path / "random.json")
    out = tmp_path / "x.npz"
    args = ["scan", "--scene", str(path), "--frame", "0", "--density", "2048", "--out", str(out)]
    assert main(args) == 0
    printed = capsys.readouterr().out
    data = np.load(out, allow_pickle=False)
    assert len(data["targets"]) >= 1 and len(data["skipped"]) >= 1
    for vid, reason in zip(data["skipped"], data["skipped_reason"], strict=True):
        assert f"{vid}" in printed and "skipped" in printed and " m away" in reason
    far = str(data["skipped"][0])
    assert main([*args[:-2], "--targets", far, "--out", str(tmp_path / "far.npz")]) == 2
    assert far in capsys.readouterr().err and not (tmp_path / "far.npz").exists()
    assert main([*args[:-2], "--targets", "nobody", "--out", str(tmp_path / "n.npz")]) == 2
    assert "no car ['nobody']" in capsys.readouterr().err


def test_a_density_no_window_scan_can_give_is_refused_at_once(scene_file, tmp_path, capsys):
    out = tmp_path / "x.npz"
    assert main(["scan", "--scene", str(scene_file), "--density", "1000000000", "--out", str(out)]) == 2
    assert "more than a window scan can give" in capsys.readouterr().err and not out.exists()
