"""Atomic writes and the dataset folder's manifest."""

import stat

import pytest

from storage.atomic import written_whole
from storage.dataset_layout import FORMAT, MANIFEST, manifest_text, read_manifest, shard_path


def test_a_file_appears_whole_and_readable_or_the_old_one_stays(tmp_path):
    path = tmp_path / "out.txt"
    with written_whole(path) as tmp:
        assert tmp.parent == tmp_path and tmp != path
        tmp.write_text("first")
    assert path.read_text() == "first" and stat.S_IMODE(path.stat().st_mode) == 0o644
    with pytest.raises(RuntimeError), written_whole(path) as tmp:
        tmp.write_text("half")
        raise RuntimeError("the writer failed")
    assert path.read_text() == "first" and sorted(p.name for p in tmp_path.iterdir()) == ["out.txt"]


def test_the_manifest_round_trips_and_names_what_is_wrong(tmp_path):
    (tmp_path / MANIFEST).write_text(manifest_text({"samples": 3}, [2, 0, 1]))
    assert read_manifest(tmp_path) == ({"samples": 3}, [0, 1, 2])
    assert shard_path(tmp_path, 7).name == "shard-00007.npz"
    for text, message in [
        ("{", "Expecting property name"),
        ("[1, 2]", "not a JSON object"),
        ("[" * 100_000, "nested too deeply"),
        ('{"format": "other", "config": {}, "shards": []}', f"format 'other', expected '{FORMAT}'"),
        (f'{{"format": "{FORMAT}", "config": {{}}}}', "'shards'"),
    ]:
        (tmp_path / MANIFEST).write_text(text)
        with pytest.raises(ValueError, match=f"{MANIFEST}: not a readable dataset manifest .*{message}"):
            read_manifest(tmp_path)
    (tmp_path / MANIFEST).unlink()
    with pytest.raises(ValueError, match="No such file"):
        read_manifest(tmp_path)
