"""Odd frame sizes and MP4 (H.264 codes 2x2 chroma blocks): a clear 400 / exit 2 up front,
never a job that fails with an internal error or a CLI "internal failure"."""

from __future__ import annotations

import numpy as np
import pytest
from fastapi.testclient import TestClient

from cgvr.studio.app import create_app

ODD = {"n": 64, "steps": 4, "every": 1, "width": 101, "height": 495}  # schemathesis's request


def test_ffmpeg_itself_refuses_odd_sizes(tmp_path) -> None:
    """The reference: what the check stands in for really fails in libx264."""
    import imageio_ffmpeg

    gen = imageio_ffmpeg.write_frames(
        str(tmp_path / "odd.mp4"), (101, 495), macro_block_size=1, ffmpeg_log_level="quiet"
    )
    gen.send(None)
    with pytest.raises(OSError):
        for _ in range(30):
            gen.send(np.zeros((495, 101, 3), np.uint8))
        gen.close()


@pytest.fixture(scope="module")
def client():
    with TestClient(create_app()) as c:
        yield c


@pytest.mark.parametrize(
    "size", [(101, 495), (100, 495), (101, 494)], ids=["both", "height", "width"]
)
def test_studio_refuses_odd_mp4_sizes(client: TestClient, size: tuple[int, int]) -> None:
    before = client.get("/api/jobs").json()
    r = client.post("/api/plasma/video", json={**ODD, "width": size[0], "height": size[1]})
    assert r.status_code == 400, r.text
    msg = r.json()["error"]
    assert "even width and height" in msg
    assert f"{size[0] - size[0] % 2}x{size[1] - size[1] % 2}" in msg
    assert client.get("/api/jobs").json() == before  # no job was started


def test_cli_refuses_odd_mp4_size(tmp_path, capsys) -> None:
    from cgvr.cli import main

    out = tmp_path / "odd.mp4"
    code = main(["plasma", "run", "--n", "64", "--steps", "4", "--every", "1",
                 "--size", "101x495", "-o", str(out)])  # fmt: skip
    err = capsys.readouterr().err
    assert code == 2, err
    assert "even width and height" in err and "--size 100x494" in err
    assert "Traceback" not in err and "internal" not in err
    assert not list(tmp_path.iterdir())


def test_cli_odd_size_png_still_works(tmp_path, capsys) -> None:
    from PIL import Image

    from cgvr.cli import main

    out = tmp_path / "odd.png"
    code = main(["plasma", "run", "--n", "64", "--steps", "2", "--size", "101x49", "-o", str(out)])
    assert code == 0, capsys.readouterr().err
    assert Image.open(out).size == (101, 49)
