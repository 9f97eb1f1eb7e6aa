"""The upload store makes room by least recent use: a client still retrying its job (the studio
answered 503) keeps its upload while older, finished ones go (found by the load run: 50 clients
waiting out a full queue lost their uploads to newer ones)."""

from __future__ import annotations

import asyncio
import io
from pathlib import Path

import pytest
from starlette.datastructures import UploadFile

from cgvr.studio.uploads import UploadNotFound, UploadStore

BVH = (
    b"HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0 0\n  CHANNELS 3 Xposition Yposition Zposition\n"
    b"  End Site\n  {\n    OFFSET 0 1 0\n  }\n}\nMOTION\nFrames: 1\nFrame Time: 0.033\n0 0 0\n"
)


def _receive(store: UploadStore, name: str) -> str:
    up = asyncio.run(store.receive(UploadFile(io.BytesIO(BVH), filename=name), kinds={"bvh"}))
    return up.id


def test_the_least_recently_used_upload_goes_first(tmp_path: Path) -> None:
    store = UploadStore(tmp_path / "up", max_bytes=1 << 20, keep=2)
    waiting = _receive(store, "waiting.bvh")
    finished = _receive(store, "finished.bvh")
    store.get(waiting)  # the retrying client uses it again
    _receive(store, "new.bvh")  # the third one makes room
    assert store.get(waiting).client_name == "waiting.bvh"
    with pytest.raises(UploadNotFound, match="upload the file again"):
        store.get(finished)
    assert not (tmp_path / "up" / finished).exists()
