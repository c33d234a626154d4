"""Real car meshes from Debian's trigger-rally-data, for evaluation only (never training).

The package (GPL-2+ data) installs one zip, `/usr/share/games/trigger-rally/data.zip`,
holding `vehicles/<name>/<name>.obj` (the body), `<name>_wheel.obj` and `<name>.vehicle` (an
XML file that places the body and the four wheels) for nine cars: the cordo, evo and fox
bodies, each in three trims. The data is read from the installed package and never copied
into this project.

The game's axes are x right, y forward, z up; the body is its OBJ times the part's `scale`,
moved by the part's `pos`, and each wheel is the wheel OBJ scaled to the wheel's `radius`
and put at its `pos` (mirrored for the left side). The game's cars are smaller than the road
cars they stand for, so each is scaled uniformly to that car's length (LENGTHS); the result
is in the vehicle frame (x forward, y left, z up, metres, wheels on the ground at z = 0).
"""

from __future__ import annotations

import io
import os
import zipfile
from pathlib import Path
from xml.etree import ElementTree

import numpy as np

from scene.vehicles.loading import VehicleMesh

DATA_ZIP = Path("/usr/share/games/trigger-rally/data.zip")
ENV_VAR = "OCCBENCH_TRIGGER_RALLY_ZIP"  # another place for data.zip
BODIES = ("cordo", "evo", "fox")
TRIMS = ("kitcar", "super500", "wrc")
NAMES = tuple(f"{b}_{t}" for b in BODIES for t in TRIMS)
# m: the road cars the bodies are modelled on (a Seat Cordoba, a Mitsubishi Lancer Evolution,
# a VW Fox), for every trim
LENGTHS = {"cordo": 4.15, "evo": 4.35, "fox": 3.83}


def data_zip() -> Path:
    """Where trigger-rally's data.zip is; RuntimeError naming the fix when it is missing."""
    path = Path(os.environ.get(ENV_VAR, DATA_ZIP))
    if not path.is_file():
        raise RuntimeError(
            f"the trigger-rally meshes are missing: {path} does not exist "
            f"(apt-get install trigger-rally-data, or set {ENV_VAR} to its data.zip)"
        )
    return path


def available() -> bool:
    try:
        data_zip()
    except RuntimeError:
        return False
    return True


def _obj(data: bytes) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (v, 3) and triangles (f, 3) of an OBJ's text (polygons fanned)."""
    vertices, faces = [], []
    for line in io.StringIO(data.decode("utf-8", "replace")):
        head, _, rest = line.partition(" ")
        if head == "v":
            vertices.append([float(v) for v in rest.split()[:3]])
        elif head == "f":
            corner = [int(token.split("/")[0]) for token in rest.split()]
            corner = [c - 1 if c > 0 else len(vertices) + c for c in corner]
            faces += [(corner[0], corner[i], corner[i + 1]) for i in range(1, len(corner) - 1)]
    return np.array(vertices, dtype=np.float64), np.array(faces, dtype=np.int64)


def _triple(text: str) -> np.ndarray:
    return np.array([float(v) for v in text.split(",")])


def load_trigger_rally(name: str) -> VehicleMesh:
    """Car `name` (NAMES) in the vehicle frame, mesh id "trigger-rally:<name>"."""
    if name not in NAMES:
        raise ValueError(f"unknown trigger-rally car {name!r}; choose from {list(NAMES)}")
    folder = f"vehicles/{name}/"
    try:
        with zipfile.ZipFile(data_zip()) as archive:
            spec = ElementTree.fromstring(archive.read(folder + f"{name}.vehicle"))
            part = spec.find("part")
            body_v, body_f = _obj(archive.read(folder + part.get("model")))
            wheel_v, wheel_f = _obj(archive.read(folder + spec.find("genparams").get("wheelmodel")))
    except (KeyError, zipfile.BadZipFile, ElementTree.ParseError, AttributeError, TypeError) as error:
        raise ValueError(f"{data_zip()}: car {name!r} cannot be read ({error})") from None
    parts_v = [body_v * float(part.get("scale")) + _triple(part.get("pos"))]
    parts_f = [body_f]
    # the wheel OBJ's axle is its x axis; centre it, then scale it to each wheel's radius
    wheel_v = wheel_v - (wheel_v.max(axis=0) + wheel_v.min(axis=0)) / 2
    wheel_radius = float(np.abs(wheel_v[:, 1:]).max())
    count = len(parts_v[0])
    for wheel in part.findall("wheel"):
        pos = _triple(wheel.get("pos")) + _triple(part.get("pos"))
        scaled = wheel_v * (float(wheel.get("radius")) / wheel_radius)
        if pos[0] < 0:
            scaled = scaled * (-1.0, 1.0, 1.0)
        parts_v.append(scaled + pos)
        parts_f.append(wheel_f + count)
        count += len(scaled)
    game = np.concatenate(parts_v)
    faces = np.concatenate(parts_f)
    # game (x right, y forward, z up) -> vehicle (x forward, y left, z up): a rotation
    vertices = np.column_stack([game[:, 1], -game[:, 0], game[:, 2]])
    lo, hi = vertices.min(axis=0), vertices.max(axis=0)
    vertices = vertices - np.array([(lo[0] + hi[0]) / 2, (lo[1] + hi[1]) / 2, lo[2]])
    vertices *= LENGTHS[name.split("_")[0]] / (hi[0] - lo[0])
    return VehicleMesh(vertices, faces, f"trigger-rally:{name}")
