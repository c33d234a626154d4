import pytest

from scene.generate import make_scenario
from scene.parallel import make_scenarios


def test_parallel_scenarios_equal_sequential_ones():
    jobs = [
        {"backend": "sumo", "situation": "following", "seed": 1, "duration": 1.0},
        {"backend": "sumo", "situation": "random", "seed": 2, "duration": 1.0},
        {"backend": "highway", "situation": "random", "seed": 3, "duration": 0.5},
    ]
    together = make_scenarios(jobs, processes=2)
    assert together == [make_scenario(**job) for job in jobs]


def test_errors_come_back():
    with pytest.raises(ValueError, match="unknown situation"):
        make_scenarios([{"situation": "parking"}, {"situation": "following", "duration": 0.2}], processes=2)
    assert make_scenarios([]) == []
    with pytest.raises(ValueError, match="processes must be at least 1"):
        make_scenarios([{"duration": 0.1}], processes=0)
