"""UploadStore.receive_checked (a file refused by its check leaves nothing behind) and
choose_recording (what a speech page's job runs on: the sample or an audio upload)."""

from __future__ import annotations

import asyncio
import io
from dataclasses import dataclass
from pathlib import Path

import pytest
from fastapi import UploadFile
from starlette.datastructures import Headers

from cgvr.core.errors import InputError, UnsupportedMediaError
from cgvr.studio.uploads import UploadNotFound, UploadStore, choose_recording

BVH = b"HIERARCHY\nROOT Hips\n{\n  OFFSET 0 0 0\n}\n"
WAV = b"RIFF\x24\x00\x00\x00WAVEfmt " + b"\x00" * 40


def _file(name: str, data: bytes) -> UploadFile:
    return UploadFile(io.BytesIO(data), filename=name, headers=Headers({}))


def _stored(store: UploadStore) -> list[Path]:
    return sorted(p for p in store.root.rglob("*") if p.is_file())


def test_a_passing_check_keeps_the_upload_and_returns_its_answer(tmp_path: Path) -> None:
    store = UploadStore(tmp_path, max_bytes=1 << 20)
    up, size = asyncio.run(
        store.receive_checked(_file("a.bvh", BVH), lambda p: p.stat().st_size, kinds={"bvh"})
    )
    assert size == len(BVH) and store.get(up.id).path.read_bytes() == BVH


def test_a_failing_check_forgets_the_upload_and_passes_the_error_on(tmp_path: Path) -> None:
    store = UploadStore(tmp_path, max_bytes=1 << 20)
    seen: list[Path] = []

    def check(path: Path) -> None:
        seen.append(path)
        assert path.read_bytes() == BVH  # the check reads the stored file
        raise InputError("no frames in this BVH")

    with pytest.raises(InputError, match="no frames"):
        asyncio.run(store.receive_checked(_file("a.bvh", BVH), check, kinds={"bvh"}))
    assert seen and not seen[0].exists() and _stored(store) == []
    upload_id = seen[0].parent.name
    with pytest.raises(UploadNotFound):
        store.get(upload_id)
    # a refused type never reaches the check
    with pytest.raises(UnsupportedMediaError):
        asyncio.run(store.receive_checked(_file("a.bvh", WAV), check, kinds={"bvh"}))
    assert len(seen) == 1 and _stored(store) == []


@dataclass
class _Request:
    sample: bool = False
    upload: str | None = None
    transcript: str | None = None


def test_choose_recording(tmp_path: Path) -> None:
    store = UploadStore(tmp_path, max_bytes=1 << 20)
    kw = {"sample_text": "The sample.", "refusal": "upload a recording, or use the sample"}
    with pytest.raises(InputError, match=r"^upload a recording, or use the sample$"):
        choose_recording(store, _Request(), **kw)
    s = choose_recording(store, _Request(sample=True, transcript="  "), **kw)
    assert (s.sample, s.inputs, s.src, s.shown, s.transcript) == (
        True,
        [],
        "",
        "sample",
        "The sample.",
    )
    s = choose_recording(store, _Request(sample=True, transcript=" Other words "), **kw)
    assert s.transcript == "Other words"
    wav = asyncio.run(store.receive(_file("my talk.wav", WAV), kinds={"wav"}))
    bvh = asyncio.run(store.receive(_file("a.bvh", BVH), kinds={"bvh"}))
    r = choose_recording(store, _Request(upload=wav.id, transcript=""), **kw)
    assert (r.sample, r.inputs, r.src, r.shown, r.transcript) == (
        False, [wav.path], wav.path.name, "my talk.wav", None,
    )  # fmt: skip
    with pytest.raises(UnsupportedMediaError, match="BVH"):
        choose_recording(store, _Request(upload=bvh.id), **kw)
    with pytest.raises(UploadNotFound):
        choose_recording(store, _Request(upload="gone"), **kw)
