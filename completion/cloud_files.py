"""Reading and writing a user's point clouds: .npy, .ply, .pcd and KITTI velodyne .bin.

read_cloud returns (n, 3) float64 x, y, z in the file's own units and frame:
- .npy: an (n, >=3) numeric array, the first three columns;
- .ply: the vertices of a point cloud or mesh (trimesh);
- .pcd: PCL's format, DATA ascii or binary with fields x, y, z (binary_compressed is refused);
- .bin: KITTI velodyne, float32 records of x, y, z, intensity.
Unreadable, empty or non-finite clouds raise ValueError naming the file.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from storage.atomic import written_whole

SUFFIXES = (".npy", ".ply", ".pcd", ".bin")
_PCD_TYPES = {(t, size): f"<{t.lower()}{size}" for t in "IU" for size in (1, 2, 4, 8)}
_PCD_TYPES.update({("F", 4): "<f4", ("F", 8): "<f8"})


def _read_pcd(path: Path) -> np.ndarray:
    raw = path.read_bytes()
    header: dict[str, list[str]] = {}
    offset = 0
    while True:
        end = raw.find(b"\n", offset)
        if end < 0:
            raise ValueError("the header has no DATA line")
        line = raw[offset:end].decode("ascii", errors="replace").strip()
        offset = end + 1
        if not line or line.startswith("#"):
            continue
        key, *values = line.split()
        header[key.upper()] = values
        if key.upper() == "DATA":
            break
    fields = header.get("FIELDS", [])
    if not {"x", "y", "z"} <= set(fields):
        raise ValueError(f"fields {fields} lack x, y and z")
    sizes = [int(v) for v in header.get("SIZE", [])]
    types = header.get("TYPE", [])
    counts = [int(v) for v in header.get("COUNT", ["1"] * len(fields))]
    points = (
        int(header.get("POINTS", [0])[0])
        if "POINTS" in header
        else (int(header["WIDTH"][0]) * int(header.get("HEIGHT", ["1"])[0]))
    )
    if points <= 0:
        raise ValueError(f"its header says {points} points")
    data = header["DATA"][0].lower()
    if data == "ascii":
        table = _ascii_table(raw[offset:], fields, counts)
        if len(table) != points:
            raise ValueError(f"its header says {points} points, the file holds {len(table)}")
        columns = np.cumsum([0, *counts])
        return np.stack([table[:, columns[fields.index(a)]] for a in "xyz"], axis=1)
    if data != "binary":
        raise ValueError(f"DATA {data} is not supported (save it as ascii or binary)")
    try:
        dtype = np.dtype(
            [(f, _PCD_TYPES[(t, s)], (c,)) for f, t, s, c in zip(fields, types, sizes, counts, strict=True)]
        )
    except (KeyError, ValueError) as error:
        raise ValueError(f"unsupported SIZE/TYPE/COUNT ({error})") from None
    if len(raw) - offset < points * dtype.itemsize:
        raise ValueError(f"the file ends before its {points} points")
    table = np.frombuffer(raw, dtype=dtype, count=points, offset=offset)
    return np.stack([table[a][:, 0] for a in "xyz"], axis=1).astype(np.float64)


def _ascii_table(body: bytes, fields: list[str], counts: list[int]) -> np.ndarray:
    """(rows, values) float64: an ascii PCD's data lines, each as many values as the header's
    fields and counts take. ValueError names the first row that is not (numpy's own error
    would point the user to an argument of its reader)."""
    values = sum(counts)
    rows = [line.split() for line in body.decode("ascii", errors="replace").splitlines() if line.strip()]
    for number, row in enumerate(rows, 1):
        if len(row) != values:
            raise ValueError(
                f"data row {number} has {len(row)} values where its fields {fields} "
                f"(COUNT {' '.join(map(str, counts))}) take {values}"
            )
    try:
        return np.array(rows, dtype=np.float64).reshape(len(rows), values)
    except ValueError:
        for number, row in enumerate(rows, 1):
            for value in row:
                try:
                    float(value)
                except ValueError:
                    raise ValueError(f"data row {number} holds {value!r}, not a number") from None
        raise


def read_cloud(path: str | Path) -> np.ndarray:
    """The (n, 3) points of the file (module docstring)."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in SUFFIXES:
        raise ValueError(f"{path}: unknown point cloud format {suffix!r}; use one of {SUFFIXES}")
    if not path.is_file():
        raise ValueError(f"{path}: no such file")
    if path.stat().st_size == 0:
        raise ValueError(f"{path}: the file is empty")
    try:
        if suffix == ".npy":
            if path.read_bytes()[:6] != b"\x93NUMPY":  # numpy's own error would suggest allow_pickle
                raise ValueError("it is not a numpy .npy file (no .npy header)")
            array = np.load(path, allow_pickle=False)
            if array.ndim != 2 or array.shape[1] < 3 or not np.issubdtype(array.dtype, np.number):
                raise ValueError(f"expected an (n, 3) numeric array, got {array.dtype} {array.shape}")
            points = array[:, :3]
        elif suffix == ".bin":
            raw = np.fromfile(path, dtype="<f4")
            if raw.size % 4:
                raise ValueError(f"{raw.size} floats is not a whole number of (x, y, z, intensity) records")
            points = raw.reshape(-1, 4)[:, :3]
        elif suffix == ".pcd":
            points = _read_pcd(path)
        else:
            import trimesh

            try:
                loaded = trimesh.load(path, process=False)
            except KeyError as missing:  # trimesh's reader of a vertex element without x, y or z
                raise ValueError(f"its vertices have no {missing} coordinate") from None
            points = np.asarray(getattr(loaded, "vertices", np.zeros((0, 3))))
    except ValueError as error:
        raise ValueError(f"{path}: cannot read the cloud: {error}") from None
    except Exception as error:  # the readers raise many kinds for broken files
        raise ValueError(f"{path}: cannot read the cloud ({type(error).__name__}: {error})") from None
    points = np.asarray(points, dtype=np.float64)
    if len(points) == 0:
        raise ValueError(f"{path}: the cloud has no points")
    if not np.isfinite(points).all():
        raise ValueError(f"{path}: the cloud has NaN or infinite coordinates")
    return points


def write_cloud(path: str | Path, points: np.ndarray) -> Path:
    """Writes (n, 3) points as .npy, .ply (binary doubles) or .pcd (ascii, 17 digits), at
    float64 precision (a car at map coordinates keeps its shape); whole or not at all."""
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".npy", ".ply", ".pcd"):
        raise ValueError(f"{path}: can write .npy, .ply or .pcd, not {suffix!r}")
    points = np.asarray(points, dtype=np.float64)
    with written_whole(path, suffix) as tmp:
        if suffix == ".npy":
            np.save(tmp, points)
        elif suffix == ".ply":  # doubles, so map coordinates keep every digit they came with
            header = (
                f"ply\nformat binary_little_endian 1.0\nelement vertex {len(points)}\n"
                "property double x\nproperty double y\nproperty double z\nend_header\n"
            )
            tmp.write_bytes(header.encode("ascii") + points.astype("<f8").tobytes())
        else:
            n = len(points)
            header = (
                "# .PCD v0.7\nVERSION 0.7\nFIELDS x y z\nSIZE 8 8 8\nTYPE F F F\nCOUNT 1 1 1\n"
                f"WIDTH {n}\nHEIGHT 1\nVIEWPOINT 0 0 0 1 0 0 0\nPOINTS {n}\nDATA ascii\n"
            )
            with open(tmp, "w") as f:
                f.write(header)
                np.savetxt(f, points, fmt="%.17g")  # every digit of a float64
    return path
