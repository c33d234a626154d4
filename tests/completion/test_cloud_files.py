"""Reading users' clouds: every format, and the broken files named."""

import numpy as np
import pytest

from completion.cloud_files import read_cloud, write_cloud

POINTS = np.random.default_rng(0).normal(size=(200, 3)) * (2.0, 0.9, 0.7)


@pytest.mark.parametrize("suffix", [".npy", ".ply", ".pcd"])
def test_written_clouds_read_back(tmp_path, suffix):
    path = write_cloud(tmp_path / f"cloud{suffix}", POINTS)
    np.testing.assert_allclose(read_cloud(path), POINTS, atol=1e-6 if suffix == ".ply" else 1e-8)
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


def test_kitti_bin_and_binary_pcd_with_extra_fields(tmp_path):
    records = np.column_stack([POINTS, np.linspace(0, 1, len(POINTS))]).astype("<f4")
    records.tofile(tmp_path / "000000.bin")
    np.testing.assert_allclose(read_cloud(tmp_path / "000000.bin"), POINTS, atol=1e-6)
    header = (
        "VERSION 0.7\nFIELDS x y z intensity\nSIZE 4 4 4 4\nTYPE F F F F\nCOUNT 1 1 1 1\n"
        f"WIDTH {len(POINTS)}\nHEIGHT 1\nPOINTS {len(POINTS)}\nDATA binary\n"
    )
    (tmp_path / "b.pcd").write_bytes(header.encode() + records.tobytes())
    np.testing.assert_allclose(read_cloud(tmp_path / "b.pcd"), POINTS, atol=1e-6)
    np.save(tmp_path / "wide.npy", records)  # (n, 4): the first three columns are x, y, z
    np.testing.assert_allclose(read_cloud(tmp_path / "wide.npy"), POINTS, atol=1e-6)


def test_broken_files_are_named(tmp_path):
    with pytest.raises(ValueError, match=r"unknown point cloud format '.xyz'"):
        read_cloud(tmp_path / "a.xyz")
    with pytest.raises(ValueError, match=r"nope\.npy: no such file"):
        read_cloud(tmp_path / "nope.npy")
    (tmp_path / "empty.pcd").write_bytes(b"")
    with pytest.raises(ValueError, match=r"empty\.pcd: the file is empty"):
        read_cloud(tmp_path / "empty.pcd")
    (tmp_path / "odd.bin").write_bytes(np.zeros(7, "<f4").tobytes())
    with pytest.raises(ValueError, match=r"odd\.bin: .*not a whole number"):
        read_cloud(tmp_path / "odd.bin")
    (tmp_path / "junk.npy").write_bytes(b"\x93NUMPY garbage")
    with pytest.raises(ValueError, match=r"junk\.npy: cannot read the cloud"):
        read_cloud(tmp_path / "junk.npy")
    (tmp_path / "flat.ply").write_text(
        "ply\nformat ascii 1.0\nelement vertex 2\nproperty float x\nend_header\n1\n2\n"
    )
    with pytest.raises(
        ValueError, match=r"flat\.ply: cannot read the cloud: its vertices have no 'y' coordinate"
    ):
        read_cloud(tmp_path / "flat.ply")
    np.save(tmp_path / "flat.npy", np.zeros((5, 2)))
    with pytest.raises(ValueError, match=r"flat\.npy: .*expected an \(n, 3\)"):
        read_cloud(tmp_path / "flat.npy")
    nan = POINTS.copy()
    nan[3, 0] = np.nan
    np.save(tmp_path / "nan.npy", nan)
    with pytest.raises(ValueError, match="NaN or infinite"):
        read_cloud(tmp_path / "nan.npy")
    (tmp_path / "short.pcd").write_bytes(
        b"FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nPOINTS 10\nDATA binary\n" + b"\0" * 12
    )
    with pytest.raises(ValueError, match="ends before its 10 points"):
        read_cloud(tmp_path / "short.pcd")
    (tmp_path / "c.pcd").write_bytes(
        b"FIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nPOINTS 1\nDATA binary_compressed\n"
    )
    with pytest.raises(ValueError, match="binary_compressed is not supported"):
        read_cloud(tmp_path / "c.pcd")
    with pytest.raises(ValueError, match=r"can write .npy, .ply or .pcd"):
        write_cloud(tmp_path / "out.bin", POINTS)


@pytest.mark.parametrize("suffix", [".npy", ".ply", ".pcd"])
def test_map_coordinates_come_back_to_the_last_digit(tmp_path, suffix):
    car = np.random.default_rng(0).normal(size=(2048, 3)) + np.array([5e5, 5.4e6, 100.0])
    write_cloud(tmp_path / f"car{suffix}", car)
    back = read_cloud(tmp_path / f"car{suffix}")
    np.testing.assert_array_equal(back, car)
    assert len(np.unique(back[:, 1])) == 2048


def test_files_that_lie_about_themselves_are_named(tmp_path):
    png = tmp_path / "car.npy"
    png.write_bytes(b"\x89PNG\r\n\x1a\n" + bytes(100))
    with pytest.raises(ValueError, match=r"not a numpy \.npy file") as error:
        read_cloud(png)
    assert "allow_pickle" not in str(error.value)
    head = "VERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\nCOUNT 1 1 1\n"
    for points, message in (
        ("0", "says 0 points"),
        ("-5", "says -5 points"),
        ("3", "says 3 points, the file holds 2"),
    ):
        (tmp_path / "c.pcd").write_text(f"{head}POINTS {points}\nDATA ascii\n1 2 3\n4 5 6\n")
        with pytest.raises(ValueError, match=message):
            read_cloud(tmp_path / "c.pcd")
    # a data row that is short or not a number: named, without numpy's advice to its caller
    for body, message in (
        (
            "1 2 3\n4 5\n",
            r"data row 2 has 2 values where its fields \['x', 'y', 'z'\] \(COUNT 1 1 1\) take 3",
        ),
        ("1 2 3\n4 five 6\n", r"data row 2 holds 'five', not a number"),
    ):
        (tmp_path / "c.pcd").write_text(f"{head}POINTS 2\nDATA ascii\n{body}")
        with pytest.raises(ValueError, match=message) as error:
            read_cloud(tmp_path / "c.pcd")
        assert "usecols" not in str(error.value)
