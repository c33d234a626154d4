from experiments.cli import main


def test_bench_lidar_prints_the_ratio_for_the_same_returns(capsys):
    assert main(["bench", "lidar", "--casters", "pybullet", "--repeats", "1", "--sensor", "vlp16"]) == 0
    out = capsys.readouterr().out
    rows = [line for line in out.splitlines() if line.startswith("| ") and "pybullet" in line]
    assert len(rows) == 3  # the three situations
    for row in rows:
        cells = [c.strip() for c in row.strip("|").split("|")]
        full_rays, window_rays = int(cells[3]), int(cells[4])
        assert full_rays == 16 * 1800 and 0 < window_rays < full_rays
        assert float(cells[8].rstrip("x")) > 1.0
    assert "target <= 50 ms" in out
