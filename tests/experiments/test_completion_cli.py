"""occbench complete, train and bench completion, run as a user would."""

import numpy as np
import pytest

from completion.cloud_files import read_cloud
from experiments.cli import main
from experiments.completion_benchmark import held_out_samples as held_out


def test_complete_a_users_cloud_in_its_own_frame(tmp_path, capsys):
    partial = held_out("held-out", 2048, 1)[0]["partial"].astype(np.float64)
    yaw = 0.7  # the file's frame has the car turned by 0.7 rad and moved
    c, s = np.cos(yaw), np.sin(yaw)
    turn = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    in_file = partial @ turn.T + (30.0, 4.0, -1.7)
    np.save(tmp_path / "car.npy", in_file)
    assert (
        main(["complete", str(tmp_path / "car.npy"), "--out", str(tmp_path / "car.ply"), "--yaw", "0.7"]) == 0
    )
    assert "2048 points + 512 predicted (symmetric, cell_ifps" in capsys.readouterr().out
    completed = read_cloud(tmp_path / "car.ply")
    np.testing.assert_allclose(completed[:2048], in_file, atol=1e-6)
    # the same prediction as completing the car in its own axes, carried into the file's frame
    assert main(["complete", str(tmp_path / "car.npy"), "--out", str(tmp_path / "plain.npy")]) == 0
    from completion import complete

    expected = complete(partial).missing @ turn.T + (30.0, 4.0, -1.7)
    np.testing.assert_allclose(completed[2048:], expected, atol=1e-3)


def test_complete_holds_the_prediction_to_the_sensor_and_ground_given_in_the_files_frame(tmp_path, capsys):
    from experiments.real_cars import make_view

    v = make_view("builtin:car-normal", "self-occluded", 2048, 0, caster="pybullet")
    shift = np.array([30.0, 4.0, -1.7])  # the file's frame: the car moved, its ground at z = -1.7
    np.save(tmp_path / "car.npy", v.partial + shift)
    sensor = [str(x) for x in v.sensor + shift]
    args = ["complete", str(tmp_path / "car.npy"), "--out", str(tmp_path / "out.npy"), "--ground", "-1.7"]
    assert main([*args, "--sensor", *sensor]) == 0
    held = np.load(tmp_path / "out.npy")[2048:] - shift
    assert main(["complete", str(tmp_path / "car.npy"), "--out", str(tmp_path / "blind.npy")]) == 0
    blind = np.load(tmp_path / "blind.npy")[2048:] - shift
    assert held[:, 2].min() >= 0.0  # nothing below the ground
    # the sensor and ground were carried into the car's frame: the same prediction as the API's
    # told them there, and not the one told nothing
    from completion import complete

    expected = complete(v.partial, sensor=v.sensor, ground=0.0).missing
    np.testing.assert_allclose(held, expected, atol=1e-3)
    assert np.abs(blind - expected).max() > 0.01
    capsys.readouterr()
    assert main([*args[:-2], "--sensor", "0", "nan", "1", "--out", str(tmp_path / "bad.npy")]) == 2
    assert "sensor must be a finite (3,) position" in capsys.readouterr().err
    assert not (tmp_path / "bad.npy").exists()


def test_complete_leaves_the_road_of_a_box_crop_out_and_says_so(tmp_path, capsys):
    from experiments.completion_benchmark import box_crop
    from experiments.real_cars import make_view

    v = make_view("builtin:car-normal", "self-occluded", 2048, 0, caster="pybullet")
    crop, _ = box_crop(v, 0.2)
    assert (np.abs(crop[len(v.partial) :, 2]) < 0.01).all()  # what the box adds is the road
    crop[:, 2] -= 1.73  # the file's frame: KITTI's, the sensor 1.73 m above the road
    np.save(tmp_path / "crop.npy", crop)
    road = int((crop[:, 2] < -1.73 + 0.05).sum())
    args = ["complete", str(tmp_path / "crop.npy"), "--out", str(tmp_path / "out.npy"), "--ground", "-1.73"]
    assert main(args) == 0
    assert (
        f"{len(crop)} points (of them {road} the road's, left out of the completion) + 512"
        in capsys.readouterr().out
    )
    out = np.load(tmp_path / "out.npy")
    np.testing.assert_allclose(out[: len(crop)], crop)  # the road is still in the file written
    assert out[len(crop) :, 2].min() >= -1.73


def test_complete_takes_the_ground_the_scan_file_shows_and_says_so(tmp_path, capsys):
    from experiments.completion_benchmark import box_crop
    from experiments.real_cars import make_view

    v = make_view("builtin:car-normal", "self-occluded", 2048, 0, caster="pybullet")
    crop, rest = box_crop(v, 0.2)
    down = np.array([0.0, 0.0, -1.73])  # KITTI's frame: the sensor 1.73 m above the road
    np.save(tmp_path / "crop.npy", crop + down)
    np.save(tmp_path / "rest.npy", rest + down)
    sensor = [str(x) for x in v.sensor + down]
    args = ["complete", str(tmp_path / "crop.npy"), "--out", str(tmp_path / "out.npy"), "--sensor", *sensor]
    assert main([*args, "--scan", str(tmp_path / "rest.npy")]) == 0
    out = capsys.readouterr().out
    road = int((crop[:, 2] < 0.05).sum())
    assert f"(of them {road} the road's, left out of the completion)" in out
    assert "the ground at z = -1.730 m, as the scan's road shows it" in out
    assert np.load(tmp_path / "out.npy")[len(crop) :, 2].min() >= -1.73 - 1e-6
    # told the ground, the line does not claim the scan showed it
    assert main([*args, "--scan", str(tmp_path / "rest.npy"), "--ground", "-1.73"]) == 0
    assert "as the scan's road shows it" not in capsys.readouterr().out
    # a road a hair below z = 0 reads 0.000, not -0.000
    hair = np.array([0.0, 0.0, -2e-4])
    np.save(tmp_path / "crop0.npy", crop + hair)
    np.save(tmp_path / "rest0.npy", rest + hair)
    near_zero = ["complete", str(tmp_path / "crop0.npy"), "--out", str(tmp_path / "out0.npy")]
    near_zero += ["--sensor", *(str(x) for x in v.sensor + hair), "--scan", str(tmp_path / "rest0.npy")]
    assert main(near_zero) == 0
    assert "the ground at z = 0.000 m, as the scan's road shows it" in capsys.readouterr().out
    # a scan file without the sensor is a clear error, and nothing is written
    assert (
        main(
            [
                "complete",
                str(tmp_path / "crop.npy"),
                "--out",
                str(tmp_path / "bad.npy"),
                "--scan",
                str(tmp_path / "rest.npy"),
            ]
        )
        == 2
    )
    assert "--scan needs the sensor's position (--sensor X Y Z" in capsys.readouterr().err
    assert not (tmp_path / "bad.npy").exists()
    # an unreadable scan file names itself, and nothing is written
    (tmp_path / "empty.pcd").write_bytes(b"")
    assert main([*args, "--scan", str(tmp_path / "empty.pcd"), "--out", str(tmp_path / "bad.npy")]) == 2
    assert "empty.pcd: the file is empty" in capsys.readouterr().err
    assert not (tmp_path / "bad.npy").exists()


def test_complete_leaves_stray_returns_out_and_says_so(tmp_path, capsys):
    from experiments.real_cars import make_view

    v = make_view("builtin:car-normal", "self-occluded", 2048, 0, caster="pybullet")
    strays = v.hi + np.array([[0.8, 0.0, 0.5], [0.0, 0.9, 0.4], [-1.5, 0.7, 0.3]])  # off the car, apart
    points = np.concatenate([v.partial, strays])
    np.save(tmp_path / "car.npy", points)
    assert main(["complete", str(tmp_path / "car.npy"), "--out", str(tmp_path / "out.npy")]) == 0
    said = capsys.readouterr().out
    assert "2051 points (of them 3 stray returns, left out of the completion) + 512" in said
    out = np.load(tmp_path / "out.npy")
    np.testing.assert_allclose(out[:2051], points)  # the strays are still in the file written
    from completion import complete

    np.testing.assert_allclose(out[2051:], complete(v.partial).missing, atol=1e-9)


def test_complete_aligns_a_heading_known_only_roughly(tmp_path):
    from completion import complete
    from completion.heading import alignment
    from experiments.real_cars import make_view

    v = make_view("builtin:car-normal", "self-occluded", 2048, 0, caster="pybullet")
    yaw, off = 0.7, np.radians(4.0)  # the file's frame has the car at 0.7 rad; its box says 4 degrees less
    c, s = np.cos(yaw), np.sin(yaw)
    turn = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    np.save(tmp_path / "car.npy", v.partial @ turn.T)
    args = ["complete", str(tmp_path / "car.npy"), "--yaw", str(yaw - off), "--align"]
    assert main([*args, "--out", str(tmp_path / "out.npy")]) == 0
    got = np.load(tmp_path / "out.npy")[2048:]
    # the API's aligned completion of the car in the box's frame, carried into the file's
    c, s = np.cos(yaw - off), np.sin(yaw - off)
    box = np.array([[c, -s, 0], [s, c, 0], [0, 0, 1]])
    in_box = v.partial @ turn.T @ box
    assert np.degrees(alignment(in_box).angle) == pytest.approx(-4.0, abs=0.6)
    np.testing.assert_allclose(got, complete(in_box, align=True).missing @ box.T, atol=1e-3)


def test_complete_takes_the_sensors_highest_beam_in_degrees(tmp_path, capsys):
    from completion import complete
    from experiments.real_cars import make_view

    v = make_view("builtin:car-minibus", "self-occluded", 2048, 0, caster="pybullet")  # its roof hidden
    np.save(tmp_path / "car.npy", v.partial)
    args = ["complete", str(tmp_path / "car.npy"), "--sensor", *(str(x) for x in v.sensor)]
    # a beam just above the partial's highest point: its top may be the field of view's cut
    offset = v.partial - v.sensor
    top = float(np.degrees(np.arctan2(offset[:, 2], np.hypot(offset[:, 0], offset[:, 1])).max())) + 0.1
    assert main([*args, "--top-elevation", str(top), "--out", str(tmp_path / "cut.npy")]) == 0
    told = complete(v.partial, sensor=v.sensor, top_elevation=np.radians(top)).missing
    np.testing.assert_allclose(np.load(tmp_path / "cut.npy")[2048:], told, atol=1e-3)
    # not the roof cap's prediction, told nothing of the field of view
    assert np.abs(told - complete(v.partial, sensor=v.sensor).missing).max() > 0.1
    capsys.readouterr()
    assert main([*args, "--top-elevation", "95", "--out", str(tmp_path / "bad.npy")]) == 2
    assert "--top-elevation must be an angle between -90 and 90 degrees, got 95" in capsys.readouterr().err
    assert not (tmp_path / "bad.npy").exists()


def test_complete_errors_leave_no_output(tmp_path, capsys):
    (tmp_path / "empty.pcd").write_bytes(b"")
    assert main(["complete", str(tmp_path / "empty.pcd"), "--out", str(tmp_path / "out.npy")]) == 2
    assert "empty.pcd: the file is empty" in capsys.readouterr().err
    np.save(tmp_path / "few.npy", np.random.default_rng(0).normal(size=(10, 3)))
    assert main(["complete", str(tmp_path / "few.npy"), "--out", str(tmp_path / "out.npy")]) == 2
    # the error names the file whose cloud is too small, as the readers' errors do
    assert "few.npy: points has 10 points; completion needs at least 32" in capsys.readouterr().err
    assert not (tmp_path / "out.npy").exists()
    np.save(tmp_path / "one.npy", np.zeros((1, 3)))
    assert main(["complete", str(tmp_path / "one.npy"), "--out", str(tmp_path / "out.npy")]) == 2
    assert "one.npy: points has 1 point; completion" in capsys.readouterr().err
    assert main(["complete", str(tmp_path / "few.npy"), "--out", str(tmp_path / "no" / "out.npy")]) == 2
    assert "folder does not exist" in capsys.readouterr().err


def test_bench_completion_prints_scores_and_latency(capsys):
    args = [
        "bench",
        "completion",
        "--count",
        "2",
        "--sumo-count",
        "1",
        "--densities",
        "2048",
        "--repeats",
        "2",
    ]
    assert main(args) == 0
    out = capsys.readouterr().out
    assert "| held-out | 2048 | 2 |" in out and "| sumo-data | 2048 | 1 |" in out
    assert "Cell-IFPS within 3% of exact IFPS" in out
    assert "Latency, one vehicle of 10048 points, one core" in out and "vehicles/s" in out
    # the real cars, with the true hidden exterior scored beside the methods
    assert "| self-occluded | 2048 | all |" in out and "| ideal-exterior |" in out
    assert "- occluded 10048: whole truth " in out and "Real-car targets:" in out
    # and the procedural control group in the same views, after them, with its own targets
    control = out.index("Held-out procedural cars in the same views")
    assert control > out.index("Real-car targets:")
    assert "The same targets on the control group:" in out[control:]
    assert "| self-occluded | 10048 | all |" in out[control:]


def test_train_command_writes_weights_that_complete(tmp_path, capsys):
    from lidar.dataset import DatasetConfig, make_dataset

    make_dataset(DatasetConfig(samples=6, seed=9, shard_size=6, points=512, gt_points=1024), tmp_path / "d")
    out = tmp_path / "w.safetensors"
    args = ["train", "--data", str(tmp_path / "d"), "--epochs", "1", "--width", "0.03125"]
    args += ["--batch-size", "3", "--threads", "1", "--out", str(out)]
    assert main(args) == 0
    assert "best epoch 1, validation Pred->GT" in capsys.readouterr().out
    np.save(tmp_path / "car.npy", held_out("held-out", 2048, 1)[0]["partial"])
    assert (
        main(["complete", str(tmp_path / "car.npy"), "--out", str(tmp_path / "c.npy"), "--weights", str(out)])
        == 0
    )
    assert np.load(tmp_path / "c.npy").shape == (2048 + 512, 3)
    assert main([*args[:-1], str(tmp_path / "missing" / "w.safetensors")]) == 2
    capsys.readouterr()
    assert main([*args, "--scan-weight", "-0.5"]) == 2
    assert "scan_weight must be a finite number >= 0, got -0.5" in capsys.readouterr().err


def test_a_yaw_that_is_not_a_number_is_named(tmp_path, capsys):
    np.save(tmp_path / "car.npy", np.random.default_rng(0).normal(size=(100, 3)))
    assert (
        main(["complete", str(tmp_path / "car.npy"), "--out", str(tmp_path / "o.npy"), "--yaw", "nan"]) == 2
    )
    err = capsys.readouterr().err
    assert "--yaw must be a finite angle" in err and "points" not in err


def test_blend_command_writes_weights_that_complete_and_names_bad_input(tmp_path, capsys):
    from completion import complete
    from completion.api import DEFAULT_WEIGHTS

    out = tmp_path / "same.safetensors"
    assert (
        main(["blend", str(DEFAULT_WEIGHTS), str(DEFAULT_WEIGHTS), "--share", "0.4", "--out", str(out)]) == 0
    )
    assert f"wrote {out}: 0.6 x" in capsys.readouterr().out
    partial = held_out("held-out", 2048, 1)[0]["partial"]
    # a blend of a file with itself is that file's model
    np.testing.assert_allclose(complete(partial, weights=out).missing, complete(partial).missing, atol=1e-5)
    assert (
        main(
            [
                "blend",
                str(DEFAULT_WEIGHTS),
                str(tmp_path / "nope.safetensors"),
                "--share",
                "0.4",
                "--out",
                str(tmp_path / "x.safetensors"),
            ]
        )
        == 2
    )
    assert "nope.safetensors: no such weights file" in capsys.readouterr().err
    assert not (tmp_path / "x.safetensors").exists()


def test_the_benches_score_a_users_own_real_meshes(tmp_path, capsys):
    import trimesh

    from completion import Completer
    from experiments.completion_benchmark import RealViews, format_real, real_car_rows
    from scene.vehicles import load_builtin, mesh_id_for

    reference = load_builtin("car-microcargo")
    path = tmp_path / "van.ply"
    trimesh.Trimesh(reference.vertices, reference.faces, process=False).export(path)
    assert main(["bench", "shapes", "--real-meshes", str(path), "--seeds", "1", "--samples", "256"]) == 0
    (row,) = [line for line in capsys.readouterr().out.splitlines() if line.startswith("| file:")]
    assert row.startswith(f"| file:{path}#sha256=") and "| procedural:" in row
    # the real-car evaluation of that mesh alone: one view of each kind at one density
    mesh_id = mesh_id_for(str(path))
    rows = real_car_rows(Completer.from_pretrained(), (2048,), RealViews(1), mesh_ids=[mesh_id])
    assert sum(r.count for r in rows) == 2 and {r.view for r in rows} == {"self-occluded", "occluded"}
    assert f"Real cars ({mesh_id}): " in "\n".join(format_real(rows, [mesh_id]))
    # a name that is neither a file nor a mesh id is named before anything runs
    assert main(["bench", "completion", "--real-meshes", str(tmp_path / "missing.obj")]) == 2
    assert "missing.obj' is neither a mesh file nor a mesh id" in capsys.readouterr().err


def test_the_benches_take_the_axes_and_unit_declared_for_the_users_files(tmp_path, capsys):
    import trimesh

    from scene.vehicles import load_builtin

    reference = load_builtin("car-microcargo")
    path = tmp_path / "van_cm.ply"
    trimesh.Trimesh(reference.vertices * 100, reference.faces, process=False).export(path)
    args = ["bench", "shapes", "--real-meshes", str(path), "--seeds", "1", "--samples", "256"]
    assert main([*args, "--real-up", "+z", "--real-forward", "+x", "--real-unit", "0.01"]) == 0
    (row,) = [line for line in capsys.readouterr().out.splitlines() if line.startswith("| file:")]
    assert ",up=+z,forward=+x,unit=0.01 |" in row
    assert main(args) == 2  # 340 units long: detection cannot tell the unit
    assert "declare its unit" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main([*args, "--real-unit", "cm"])
    assert "expected auto or a positive number of metres, got 'cm'" in capsys.readouterr().err
    assert main(["bench", "shapes", "--real-up", "+z", "--seeds", "1"]) == 2
    assert "declare the files of --real-meshes" in capsys.readouterr().err
    # mesh ids only: each carries its own axes and unit, so a declaration has nothing to take it
    assert main(["bench", "shapes", "--real-meshes", "builtin:car-normal", "--real-unit", "0.01"]) == 2
    assert "none of builtin:car-normal is a file" in capsys.readouterr().err
