import json
import math

import pytest

from scene.model import Actor, Frame, Lane, RoadParams, Scenario
from scene.road import straight_two_way_road
from scene.scenario_file import load_scenario, save_scenario, scenario_from_dict, scenario_to_dict


def actor(id="ego", x=10.0, y=-1.6, yaw=0.0, **kw):
    values = dict(kind="car", length=4.5, width=1.8, height=1.5, speed=10.0, mesh_id="sedan:1")
    values.update(kw)
    return Actor(id=id, x=x, y=y, yaw=yaw, **values)


def scenario():
    road = straight_two_way_road(RoadParams(length=300.0))
    frames = tuple(
        Frame(
            time=0.1 * t,
            ego=actor(x=10.0 + t, kind="ego"),
            others=(actor("car_1", x=30.0 + 0.9 * t), actor("car_2", x=200.0 - t, y=1.6, yaw=math.pi)),
        )
        for t in range(5)
    )
    return Scenario(road, frames, seed=7, backend="test", provenance={"situation": "unit"})


def test_straight_road_lanes_sit_either_side_of_the_centre_line():
    road = straight_two_way_road(RoadParams(length=100.0, lanes_per_direction=2, lane_width=3.5))
    by_id = {lane.id: lane for lane in road.lanes}
    assert set(by_id) == {"east_0", "east_1", "west_0", "west_1"}
    assert by_id["east_0"].centre == ((0.0, -1.75), (100.0, -1.75))
    assert by_id["west_1"].centre[0] == (100.0, 5.25)
    assert by_id["east_0"].heading == pytest.approx(0.0)
    assert by_id["west_0"].heading == pytest.approx(math.pi)
    default = straight_two_way_road()
    assert [lane.centre[0][1] for lane in default.lanes] == [-1.6, 1.6]  # SUMO's lanes (design.md)


def test_scenario_round_trips_through_json(tmp_path):
    original = scenario()
    path = save_scenario(original, tmp_path / "scene.json")
    assert load_scenario(path) == original
    assert scenario_from_dict(json.loads(json.dumps(scenario_to_dict(original)))) == original


def test_json_pose_keys_are_x_y_yaw(tmp_path):
    data = json.loads(save_scenario(scenario(), tmp_path / "s.json").read_text())
    ego = data["frames"][0]["ego"]
    assert {"x", "y", "yaw"} <= set(ego) and ego["y"] == -1.6
    assert data["frames"][1]["others"][1]["yaw"] == math.pi


def test_unknown_and_missing_keys_name_the_key_and_the_file(tmp_path):
    data = scenario_to_dict(scenario())
    data["frames"][2]["ego"]["colour"] = "red"
    path = tmp_path / "bad.json"
    path.write_text(json.dumps(data))
    with pytest.raises(ValueError, match=r"bad\.json: unknown key 'colour' in frames\[2\]\.ego"):
        load_scenario(path)
    data = scenario_to_dict(scenario())
    del data["road"]["params"]["lane_width"]
    path.write_text(json.dumps(data))
    with pytest.raises(ValueError, match=r"missing key 'lane_width' in road\.params"):
        load_scenario(path)


def test_bad_files_and_values(tmp_path):
    with pytest.raises(
        ValueError, match=r"missing\.json: not a readable scenario file: cannot read it \(No such file"
    ):
        load_scenario(tmp_path / "missing.json")
    (tmp_path / "broken.json").write_text("{not json")
    with pytest.raises(ValueError, match=r"broken\.json: not a readable scenario file: not valid JSON"):
        load_scenario(tmp_path / "broken.json")
    data = scenario_to_dict(scenario())
    data["frames"][0]["others"][0]["length"] = -4.5
    with pytest.raises(ValueError, match=r"frames\[0\]\.others\[0\]: actor 'car_1' length must be positive"):
        scenario_from_dict(data, "x.json")
    data = scenario_to_dict(scenario())
    data["frames"][3]["time"] = 0.0
    with pytest.raises(ValueError, match="frame times must increase"):
        scenario_from_dict(data)
    data = scenario_to_dict(scenario())
    data["format"] = "other/2"
    with pytest.raises(ValueError, match="format 'other/2'"):
        scenario_from_dict(data)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda d: d.update(frames=5), r"x\.json: frames must be a JSON list, got int"),
        (lambda d: d["frames"][1].update(others={}), r"frames\[1\]\.others must be a JSON list, got dict"),
        (lambda d: d["road"].update(lanes="two"), r"road\.lanes must be a JSON list, got str"),
        (
            lambda d: d["road"]["lanes"][0].update(centre=[1.0, 2.0]),
            r"road\.lanes\[0\]\.centre\[0\] must be a point",
        ),
    ],
)
def test_a_scenario_of_the_wrong_shape_names_the_part(change, message):
    data = scenario_to_dict(scenario())
    change(data)
    with pytest.raises(ValueError, match=message):
        scenario_from_dict(data, "x.json")


def test_files_that_are_not_json_text_are_named(tmp_path):
    nested = tmp_path / "nested.json"
    nested.write_text("[" * 100_000 + "]" * 100_000)
    with pytest.raises(
        ValueError, match=r"nested\.json: not a readable scenario file: its JSON is nested too deeply"
    ):
        load_scenario(nested)
    latin = tmp_path / "latin.json"
    latin.write_bytes(b'\xff\xfe{"a": 1}')
    with pytest.raises(ValueError, match=r"latin\.json: .*not UTF-8 text \(byte 0xff at offset 0\)"):
        load_scenario(latin)


def test_model_checks_its_values():
    with pytest.raises(ValueError, match="must be finite"):
        actor(x=float("nan"))
    with pytest.raises(ValueError, match="actor ids must be unique"):
        Frame(0.0, actor(), (actor(),))
    with pytest.raises(ValueError, match="at least 2 points"):
        Lane("l", ((0.0, 0.0),), 3.2)
    with pytest.raises(ValueError, match="lanes per direction must be at least 1"):
        RoadParams(lanes_per_direction=0)
    with pytest.raises(TypeError, match="seed must be an integer"):
        Scenario(straight_two_way_road(), (Frame(0.0, actor()),), seed=1.5, backend="x")


def test_save_leaves_no_partial_file_behind(tmp_path, monkeypatch):
    target = tmp_path / "s.json"
    target.write_text("previous contents")

    def fail(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr("scene.scenario_file.os.replace", fail)
    with pytest.raises(OSError, match="disk full"):
        save_scenario(scenario(), target)
    assert target.read_text() == "previous contents"
    assert [p.name for p in tmp_path.iterdir()] == ["s.json"]
