import json

import numpy as np
import pytest

from experiments import sampling_benchmark as bench


def test_quality_matches_brute_force(rng):
    points = rng.random((400, 3))
    samples = points[:50]
    d = np.linalg.norm(points[:, None] - samples[None], axis=2)
    q = bench.quality(points, samples)
    assert q.coverage == pytest.approx(d.min(axis=1).max())
    # samples are points of the cloud, so the samples->points half is zero
    assert q.chamfer == pytest.approx(np.mean(d.min(axis=1) ** 2))
    shifted = bench.quality(points, samples + 0.01)
    assert shifted.chamfer > q.chamfer * 0 + np.mean(d.min(axis=1) ** 2) - 1e-12


def test_a_small_run_gives_rows_ratios_and_targets(tmp_path):
    report = bench.run_sampling_benchmark(
        sizes=[2048], shapes=["box_surface"], methods=["cell_ifps", "ifps", "ifps_reference"], repeats=2
    )
    rows = {r.method: r for r in report.rows}
    assert set(rows) == {"cell_ifps", "ifps", "ifps_reference"}
    assert rows["ifps"].coverage_ratio == (1.0, 1.0) and rows["ifps"].chamfer_ratio == (1.0, 1.0)
    assert rows["ifps_reference"].coverage_ratio[0] == 1.0  # the same first stage as ifps
    assert rows["cell_ifps"].speedup_of_cell_ifps == 1.0
    assert rows["ifps_reference"].speedup_of_cell_ifps > 10  # a torch loop against native code
    assert all(r.counts == (1024, 512) for r in report.rows)
    quality = [t for t in report.targets if "coverage" in t.description]
    assert len(quality) == 1 and "n=2048" in quality[0].description
    text = bench.format_report(report)
    assert "box_surface, n = 2048" in text and "targets:" in text
    path = tmp_path / "bench.json"
    bench.write_json(report, path)
    loaded = json.loads(path.read_text())
    assert len(loaded["rows"]) == 3 and loaded["environment"]["fps_kernel"] in ("avx2", "scalar")


def test_timed_runs_go_round_the_clouds_each_after_an_untimed_run_on_the_one_before():
    calls = []

    def runner(method, cloud):
        def run():
            calls.append((method, cloud))
            return (np.full((1, 3), cloud), np.full((1, 3), cloud))

        return run

    runners = {m: [runner(m, c) for c in range(3)] for m in ("a", "b")}
    times, outputs = bench._time_alternately(runners, warmup=1, repeats=4)
    # run r: each method untimed on cloud (r - 1) % 3, then timed on r % 3, the methods in turn
    expected = [(m, c) for r in range(5) for m in ("a", "b") for c in ((r - 1) % 3, r % 3)]
    assert calls == expected
    assert {m: len(t) for m, t in times.items()} == {"a": 4, "b": 4}
    assert all(out[0][0, 0] == 0 for out in outputs.values())  # the first cloud's output


def test_the_phase_profile_goes_round_the_clouds_on_both_stages(monkeypatch):
    seen = []
    details = bench.cell_ifps_details

    def counted(points, k):
        seen.append((len(points), k, float(points[0, 0])))
        return details(points, k)

    monkeypatch.setattr(bench, "cell_ifps_details", counted)
    rows = bench.phase_profile("box_surface", 2048, clouds=2, repeats=3)
    assert [(r.stage, r.clouds, r.runs) for r in rows] == [(0, 2, 3), (1, 2, 3)]
    # each of the four runs (one untimed round first) an untimed call on the cloud before
    firsts = [bench.SHAPES["box_surface"](2048, seed=c)[0, 0] for c in (0, 1)]
    assert [(n, k) for n, k, _ in seen] == [(2048, 1024)] * 8 + [(1024, 512)] * 8
    assert [x for _, _, x in seen[:8]] == pytest.approx(
        [firsts[i] for r in range(4) for i in ((r - 1) % 2, r % 2)]
    )
    for r in rows:
        assert set(r.phases_us) == set(bench.CELL_IFPS_PHASES) and all(v >= 0 for v in r.phases_us.values())
        assert sum(r.phases_us.values()) <= r.call_us * 1.5  # medians of parts, beside the call's
    report = bench.Report([], [], phases=rows)
    text = bench.format_report(report)
    assert "where cell_ifps's time goes" in text and "box_surface x2" in text and "1024 -> 512" in text
    with pytest.raises(ValueError, match="at least 1 repeat and 1 cloud"):
        bench.phase_profile("box_surface", 2048, clouds=0)


def test_round_several_clouds_the_quality_is_still_the_first_clouds():
    args = dict(sizes=[2048], shapes=["box_surface"], methods=["cell_ifps", "ifps"], repeats=3)
    one = bench.run_sampling_benchmark(**args)
    round_three = bench.run_sampling_benchmark(**args, clouds=3)
    assert one.environment["clouds"] == "seed 0"
    assert round_three.environment["clouds"] == "seeds 0-2 in turn (quality on seed 0)"
    for a, b in zip(one.rows, round_three.rows, strict=True):
        assert (a.method, a.coverage_ratio, a.chamfer_ratio) == (b.method, b.coverage_ratio, b.chamfer_ratio)


def test_targets_are_judged_from_the_rows():
    def row(method, ms, n=10048, cov=(1.0, 1.0), cd=(1.0, 1.0)):
        return bench.Row("car_scan", n, method, ms, 21, (1024, 512), cov, cd)

    rows = [
        row("cell_ifps", 0.2, cov=(1.1, 1.4), cd=(1.04, 1.2)),
        row("ifps", 1.0),
        row("fpsample_bucket", 2.5),
        row("fpsample_plain", 1.5),
        row("ifps_reference", 150.0),
        row("cell_ifps", 2.0, n=100000, cov=(1.11, 1.0)),
        row("ifps", 40.0, n=100000),
        row("fpsample_bucket", 19.0, n=100000),
    ]
    batch = bench.BatchThroughput(30, 10048, (1, 2), (1000.0, 1650.0), 11)
    targets = bench.check_targets(rows, batch)
    by = {t.description: t for t in targets}
    assert by["car_scan n=10048: cell_ifps >= 10x faster than fpsample_bucket"].met  # 12.5x
    assert by["car_scan n=10048: cell_ifps >= 500x faster than ifps_reference"].met  # 750x
    assert not by["car_scan n=100000: cell_ifps >= 10x faster than fpsample_bucket"].met  # 9.5x
    assert not by["car_scan n=10048: ifps >= 2x faster than fpsample_plain"].met  # 1.5x
    quality = "cell_ifps coverage <= 1.10x and Chamfer <= 1.05x of IFPS"
    assert by[f"car_scan n=10048: {quality}"].met  # stage 1 only
    assert not by[f"car_scan n=100000: {quality}"].met  # coverage 1.11
    scaling = by["a frame of 30 vehicles: 2 threads >= 1.7x the throughput of 1"]
    assert not scaling.met and scaling.measured.startswith("1.65x")


def test_a_frame_goes_through_the_batch_call_on_one_and_two_threads():
    batch = bench.run_batch_benchmark(vehicles=4, points=2048, repeats=1)
    if batch is None:
        pytest.skip("this process may use only one core")
    assert batch.vehicles == 4 and batch.threads == (1, 2) and batch.runs == 1
    assert all(v > 0 for v in batch.per_second)
    report = bench.Report([], bench.check_targets([], batch), {}, batch)
    assert "a frame of 4 vehicles of 2048 points" in bench.format_report(report)
    with pytest.raises(ValueError, match="at least 2 vehicles"):
        bench.run_batch_benchmark(vehicles=1)


def test_bad_arguments():
    with pytest.raises(ValueError, match="at least 1024 points"):
        bench.run_sampling_benchmark(sizes=[1000])
    with pytest.raises(ValueError, match="unknown shape"):
        bench.run_sampling_benchmark(shapes=["sphere"])
    with pytest.raises(ValueError, match="not available here"):
        bench.run_sampling_benchmark(methods=["cell_ifps", "ifps", "magic"])
    with pytest.raises(ValueError, match="needs 'cell_ifps'"):
        bench.run_sampling_benchmark(methods=["ifps"])
    with pytest.raises(ValueError, match="repeats"):
        bench.run_sampling_benchmark(repeats=0)
    with pytest.raises(ValueError, match="batch_vehicles"):
        bench.run_sampling_benchmark(batch_vehicles=1)
    with pytest.raises(ValueError, match="clouds must be at least 1, got 0"):
        bench.run_sampling_benchmark(clouds=0)
