"""The web viewer served from a real recording, and screenshots of it where Chromium is installed."""

import shutil
import socket
import urllib.request

import pytest

from experiments import viewer
from experiments.cli import main


@pytest.fixture(scope="module")
def recording(tmp_path_factory):
    import rerun as rr

    path = tmp_path_factory.mktemp("rec") / "points.rrd"
    stream = rr.RecordingStream("occbench-test")
    stream.save(str(path))
    stream.log("points", rr.Points3D([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0]]), static=True)
    stream.flush()
    stream.disconnect()
    return path


def _closed(port: int) -> bool:
    with socket.socket() as s:
        return s.connect_ex(("127.0.0.1", port)) != 0


def test_serve_web_answers_with_the_viewer_and_stops_with_the_block(recording):
    with viewer.serve_web(recording) as url:
        assert url.startswith("http://127.0.0.1:") and "url=rerun%2Bhttp" in url
        page = urllib.request.urlopen(url, timeout=10).read().decode()
        assert "Rerun" in page and "<html" in page.lower()
        port = int(url.split(":")[2].split("/")[0])
    assert _closed(port)  # the server (and the binary behind rerun's wrapper) is gone


def test_a_busy_port_and_a_missing_browser_are_named(recording, monkeypatch):
    with socket.socket() as busy:
        busy.bind(("127.0.0.1", 0))
        busy.listen()
        port = busy.getsockname()[1]
        with (
            pytest.raises(ValueError, match=f"port {port} is already in use"),
            viewer.serve_web(recording, port),
        ):
            pass
    monkeypatch.setenv("PATH", "/nonexistent")
    with pytest.raises(ValueError, match="no Chromium browser found"):
        viewer.browser_command()


def test_view_check_without_the_rerun_command_says_how_to_get_it(recording, tmp_path, monkeypatch, capsys):
    import sys

    # a Python with no rerun beside it, and none on PATH
    monkeypatch.setattr(sys, "executable", str(tmp_path / "python"))
    monkeypatch.setenv("PATH", "/nonexistent")
    assert main(["view", str(recording), "--check"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "the rerun command is missing: pip install rerun-sdk" in err


def test_view_refuses_a_screenshot_into_a_missing_folder(recording, tmp_path, capsys):
    assert main(["view", str(recording), "--screenshot", str(tmp_path / "no" / "x.png")]) == 2
    assert "its folder does not exist" in capsys.readouterr().err


@pytest.mark.skipif(not any(shutil.which(b) for b in viewer.BROWSERS), reason="no Chromium installed")
def test_a_screenshot_shows_the_rendered_viewer(recording, tmp_path):
    import numpy as np
    from PIL import Image

    png = tmp_path / "shot.png"
    assert (
        main(["view", str(recording), "--screenshot", str(png), "--wait", "12", "--size", "800", "500"]) == 0
    )
    image = np.asarray(Image.open(png).convert("RGB"))
    assert image.shape == (500, 800, 3)
    assert len(np.unique(image.reshape(-1, 3), axis=0)) > 50  # the viewer's UI, not a blank page
