"""The native module (samplers, nearest-neighbour tree, neighbour counts) built once under
AddressSanitizer and driven through every entry point."""

import os
import shutil
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[3]

DRIVER = textwrap.dedent(
    """
    import importlib.machinery, importlib.util, sys
    import numpy as np

    loader = importlib.machinery.ExtensionFileLoader("_native", sys.argv[1])
    spec = importlib.util.spec_from_file_location("_native", sys.argv[1], loader=loader)
    native = importlib.util.module_from_spec(spec)
    loader.exec_module(native)

    rng = np.random.default_rng(0)
    clouds = [
        rng.random((3000, 3)),
        np.repeat(rng.random((5, 3)), 50, axis=0),
        np.zeros((40, 3)),
        np.outer(rng.random(500), [1.0, 2.0, 3.0]),
        np.concatenate([rng.random((300, 3)), [[1e4, 1e4, 1e4]]]),
        rng.random((1, 3)),
        np.repeat([[-1e-30, 0.0, 0.0], [0.0, 0.0, 0.0]], 150, axis=0),  # cells whose square underflows
    ]
    calls = 0
    for dtype, suffix in ((np.float32, "f32"), (np.float64, "f64")):
        batch = [np.ascontiguousarray(c, dtype=dtype) for c in clouds]
        ifps = getattr(native, "ifps_" + suffix)
        cell_sample = getattr(native, "cell_sample_" + suffix)
        cell_ifps = getattr(native, "cell_ifps_" + suffix)
        for c in batch:
            for k in sorted({1, min(len(c), 7), len(c) // 2 or 1, len(c)}):
                ifps([c], k, [len(c) - 1], 1)
                ifps([c], k, [0], 1, scalar=True)
                for fill in (1.0, 0.9, 0.3):
                    for rep in ("centre", "centroid"):
                        out, _ = cell_ifps([c], [k], fill, rep, [(0.0, 0.0, 0.0)], 1)
                        assert len(set(out[0][0].tolist())) == k
                        cell_ifps([c], [k], fill, rep, [(0.3, 0.7, 0.99)], 1)
                        # two stages: the second samples the first's points, gathered natively
                        out, _ = cell_ifps([c], [k, k // 2 or 1], fill, rep, [(0.1, 0.2, 0.3)] * 2, 1)
                        assert set(out[0][1].tolist()) <= set(out[0][0].tolist())
                        calls += 3
            for size in (1e-3, 0.05, 1.0, 1e3):
                try:
                    cell_sample([c], size, "centroid", 1)
                except ValueError:
                    pass
            if dtype == np.float64:  # the nearest-neighbour tree, on the same clouds
                tree = native.NearestTree(c)
                for bound in (1e-6, 0.1, float("inf")):
                    assert len(tree.distances(batch[0][:100], bound)) == 100
                tree.distances(np.zeros((0, 3)), 1.0)
                for k in sorted({1, min(len(c), 12), len(c)}):
                    index, distance = tree.k_nearest(batch[0][:50], k, 0.05 if k > 1 else float("inf"))
                    assert index.shape == (50, k) and int(index.max()) <= len(c)
                for radius, at_most in ((1e-6, 1), (0.1, 3), (1e-3, 1000), (1e9, 2)):  # tiny cells widen
                    assert len(native.neighbour_counts(c, radius, at_most)) == len(c)
                calls += 1
        ifps(batch, 1, [0] * len(batch), 3)
        cell_ifps(batch, [1], 0.9, "centroid", [(0.0, 0.0, 0.0)] * len(batch), 3)
        cell_ifps(batch, [1, 1], 0.9, "centroid", [(0.0, 0.0, 0.0)] * 2 * len(batch), 3)
        bad = batch[0].copy()
        bad[5, 1] = np.nan
        for call in (
            lambda: ifps([batch[0], bad], 3, [0, 0], 2),
            lambda: cell_ifps([bad], [3], 0.9, "centre", [(0.0, 0.0, 0.0)], 1),
            lambda: cell_ifps([batch[0]], [3, 5], 0.9, "centre", [(0.0, 0.0, 0.0)] * 2, 1),
            lambda: cell_ifps([batch[0]], [], 0.9, "centre", [], 1),
            lambda: cell_sample([bad], 0.1, "centre", 1),
            lambda: ifps([np.zeros((0, 3), dtype)], 1, [0], 1),
            lambda: cell_ifps([batch[0]], [10**6], 0.9, "centre", [(0.0, 0.0, 0.0)], 1),
            lambda: native.neighbour_counts(np.ascontiguousarray(clouds[0]), 0.0, 1),
            lambda: native.NearestTree(np.ascontiguousarray(clouds[0])).k_nearest(np.zeros((2, 3)), 0, 1.0),
            lambda: native.NearestTree(np.ascontiguousarray(clouds[0])).k_nearest(np.zeros((2, 3)), 1, 0.0),
            lambda: native.neighbour_counts(np.ascontiguousarray(clouds[0]), 0.1, 0),
            lambda: native.neighbour_counts(np.array([[-1e308, 0, 0], [1e308, 0, 0]]), 0.1, 1),
        ):
            try:
                call()
            except ValueError:
                calls += 1
    print("asan driver done", calls)
    """
)


def _preload() -> str:
    """The ASan runtime, then libstdc++: Python itself is no C++ program, and ASan's exception
    interceptor needs libstdc++ loaded before the module throws its first ValueError."""
    compiler = shutil.which("g++") or shutil.which("c++")
    if compiler is None:
        pytest.fail("no C++ compiler found; the AddressSanitizer build needs g++")
    paths = []
    for library in ("libasan.so", "libstdc++.so"):
        path = subprocess.run(
            [compiler, f"-print-file-name={library}"], capture_output=True, text=True
        ).stdout.strip()
        if not os.path.isabs(path):
            pytest.fail(f"{compiler} does not ship {library}")
        paths.append(os.path.realpath(path))
    return " ".join(paths)


@pytest.mark.slow
def test_native_code_is_clean_under_address_sanitizer(tmp_path):
    if not (ROOT / "CMakeLists.txt").exists():
        pytest.skip("needs the source tree (CMakeLists.txt) to rebuild the native module")
    cmake = shutil.which("cmake")
    assert cmake, "cmake is needed to build the AddressSanitizer module: pip install '.[dev]'"
    nanobind = subprocess.run(
        [sys.executable, "-m", "nanobind", "--cmake_dir"], capture_output=True, text=True
    )
    assert nanobind.returncode == 0, (
        "nanobind is needed to build the AddressSanitizer module: pip install '.[dev]'"
    )
    build = tmp_path / "build"
    configure = [
        cmake,
        "-S",
        str(ROOT),
        "-B",
        str(build),
        "-DCMAKE_BUILD_TYPE=RelWithDebInfo",
        "-DOCCBENCH_SANITIZE=address",
        f"-DPython_EXECUTABLE={sys.executable}",
    ]
    for command in (configure, [cmake, "--build", str(build), "-j", "2"]):
        done = subprocess.run(command, capture_output=True, text=True)
        assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-3000:]
    modules = list(build.glob("_native*.so"))
    assert len(modules) == 1, f"expected one built module in {build}, found {modules}"
    env = dict(
        os.environ,
        LD_PRELOAD=_preload(),
        ASAN_OPTIONS="detect_leaks=0:abort_on_error=1:strict_string_checks=1",
        PYTHONMALLOC="malloc",
    )
    run = subprocess.run(
        [sys.executable, "-c", DRIVER, str(modules[0])], capture_output=True, text=True, env=env, timeout=600
    )
    assert "AddressSanitizer" not in run.stderr, run.stderr[-5000:]
    assert run.returncode == 0, run.stderr[-5000:]
    assert "asan driver done" in run.stdout
