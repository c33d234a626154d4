"""AC3D meshes (.ac, and the .acc of TORCS-family racing games) as triangles.

AC3D is a text format: MATERIAL lines, then a tree of OBJECTs, each with its own vertices
(`numvert`), surfaces (`numsurf`, each a `SURF <flags>`, `mat` and `refs` lines) and a
placement in its parent (`rot`: a 3x3 matrix applied to row vectors, `loc`: a translation),
closed by `kids <n>` and its n children (read as TORCS reads its own files: each child takes
a line, and one that is not an OBJECT, or the file's end, stands for a missing child). A
surface's low four flag bits give its kind: 0 a polygon, 1 and 2 outlines (no area), 4 a
triangle strip (what TORCS's tools write). Polygons are fanned, strips split, and triangles
that repeat a vertex (a strip's joins) dropped. The result is in the file's own axes and
unit; `loading.load_vehicle_mesh` detects those as for any other format.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

POLYGON, STRIP = 0, 4  # the surface kinds with area; 1 (closed line) and 2 (line) have none


class _Lines:
    """The file's lines with a cursor; every error names the file and the line."""

    def __init__(self, path: Path, text: str):
        self.path, self.lines, self.at = path, text.split("\n"), 0

    def error(self, what: str) -> ValueError:
        return ValueError(f"{self.path}: line {self.at}: {what}")

    def words(self) -> list[str]:
        """The words of the next non-blank line."""
        while self.at < len(self.lines):
            words = self.lines[self.at].split()
            self.at += 1
            if words:
                return words
        raise ValueError(f"{self.path}: the file ends inside an object (truncated?)")

    def next(self) -> tuple[str, list[str]]:
        """The next non-blank line's first word and the rest of its words."""
        words = self.words()
        return words[0], words[1:]

    def done(self) -> bool:
        while self.at < len(self.lines) and not self.lines[self.at].strip():
            self.at += 1
        return self.at >= len(self.lines)

    def skip_characters(self, count: int) -> None:
        """Skips a `data` block: `count` characters, which may span lines."""
        while count > 0 and self.at < len(self.lines):
            count -= len(self.lines[self.at]) + 1
            self.at += 1

    def numbers(self, words: list[str], count: int, kind=float) -> list:
        try:
            values = [kind(w) for w in words[:count]]
        except ValueError:
            values = []
        if len(values) != count:
            raise self.error(f"expected {count} numbers, got {' '.join(words)!r}")
        return values


def _surface_triangles(kind: int, refs: list[int]) -> list[tuple[int, int, int]]:
    if kind == POLYGON:
        triangles = [(refs[0], refs[i], refs[i + 1]) for i in range(1, len(refs) - 1)]
    else:  # a strip: every other triangle is wound the other way
        triangles = [
            (refs[i], refs[i + 1], refs[i + 2]) if i % 2 == 0 else (refs[i + 1], refs[i], refs[i + 2])
            for i in range(len(refs) - 2)
        ]
    return [t for t in triangles if len(set(t)) == 3]


def _surfaces(lines: _Lines, count: int, vertex_count: int) -> list[tuple[int, int, int]]:
    triangles = []
    for _ in range(count):
        word, words = lines.next()
        if word != "SURF" or not words:
            raise lines.error(f"expected 'SURF <flags>', got {word!r}")
        try:
            flags = int(words[0], 0)
        except ValueError:
            raise lines.error(f"the surface flags {words[0]!r} are not a number") from None
        while True:
            word, words = lines.next()
            if word == "refs":
                break
            if word != "mat":
                raise lines.error(f"expected 'mat' or 'refs' in a surface, got {word!r}")
        (ref_count,) = lines.numbers(words, 1, int)
        refs = []
        for _ in range(ref_count):
            (index,) = lines.numbers(lines.words(), 1, int)
            if not 0 <= index < vertex_count:
                raise lines.error(f"the surface refers to vertex {index} of {vertex_count}")
            refs.append(index)
        if flags & 0xF in (POLYGON, STRIP):
            triangles.extend(_surface_triangles(flags & 0xF, refs))
    return triangles


def _object(
    lines: _Lines,
    parent_rot: np.ndarray,
    parent_loc: np.ndarray,
    vertices: list[np.ndarray],
    faces: list[np.ndarray],
    total: list[int],
) -> None:
    """Reads one OBJECT (its header line already read) and its children, appending their
    vertices in the file's frame and their triangles (indices into all vertices so far)."""
    rot, loc = np.eye(3), np.zeros(3)
    own_vertices, own_faces = np.zeros((0, 3)), []
    while True:
        word, words = lines.next()
        if word == "rot":
            rot = np.array(lines.numbers(words, 9), dtype=np.float64).reshape(3, 3)
        elif word == "loc":
            loc = np.array(lines.numbers(words, 3), dtype=np.float64)
        elif word == "numvert":
            (count,) = lines.numbers(words, 1, int)
            own_vertices = np.array(
                [lines.numbers(lines.words(), 3) for _ in range(count)], dtype=np.float64
            ).reshape(count, 3)
        elif word == "numsurf":
            (count,) = lines.numbers(words, 1, int)
            own_faces = _surfaces(lines, count, len(own_vertices))
        elif word == "data":
            (count,) = lines.numbers(words, 1, int)
            lines.skip_characters(count)
        elif word == "kids":
            (kids,) = lines.numbers(words, 1, int)
            world_rot, world_loc = rot @ parent_rot, loc @ parent_rot + parent_loc
            if len(own_faces):
                vertices.append(own_vertices @ world_rot + world_loc)
                faces.append(np.asarray(own_faces, dtype=np.int64).reshape(-1, 3) + total[0])
                total[0] += len(own_vertices)
            # TORCS's own loader takes a line per child and reads only those that are OBJECTs,
            # stopping at the file's end: some of its .acc files count children they lack
            for _ in range(kids):
                if lines.done():
                    break
                if lines.next()[0] == "OBJECT":
                    _object(lines, world_rot, world_loc, vertices, faces, total)
            return
        elif word in ("OBJECT", "MATERIAL"):
            raise lines.error(f"{word} before the object's 'kids' line")
        # name, texture, texrep, texoff, crease, url, subdiv and the rest: nothing to place


def read_ac3d(path: str | Path) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (v, 3) float64 in the file's frame and unit, and triangles (f, 3) int64, of every
    polygon and triangle strip in the file; ValueError naming the file (and the line) for one
    that is not AC3D or is cut short or malformed."""
    path = Path(path)
    text = path.read_bytes().decode("latin-1")
    if not text.startswith("AC3D"):
        raise ValueError(f"{path}: not an AC3D file (it does not start with 'AC3D')")
    lines = _Lines(path, text)
    lines.next()  # the header
    vertices, faces, total = [], [], [0]
    while not lines.done():
        word, _ = lines.next()
        if word == "OBJECT":
            _object(lines, np.eye(3), np.zeros(3), vertices, faces, total)
        elif word == "MAT":  # AC3D 8's multi-line material, up to its ENDMAT
            while lines.next()[0] != "ENDMAT":
                pass
        elif word != "MATERIAL":
            raise lines.error(f"expected MATERIAL or OBJECT, got {word!r}")
    if not faces:
        return np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64)
    return np.concatenate(vertices), np.concatenate(faces)
