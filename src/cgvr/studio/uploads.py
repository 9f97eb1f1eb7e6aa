"""Uploads: streamed to disk with a size limit, typed by content, never half-written.

Three layers keep a bad upload from hurting the studio:

* :class:`BodyLimitMiddleware` refuses a request body over the limit before it is parsed
  (``Content-Length``) or as soon as the streamed body passes it, so no huge request can fill
  memory or the disk;
* :func:`receive_upload` copies one uploaded file in chunks into a folder of ours under a safe
  name, checking its type by its first bytes (:func:`cgvr.core.io.sniff_format`), not by the
  name or the client's content type; on any refusal nothing is left behind;
* :class:`UploadStore` keeps uploads under random ids for follow-up requests (inspect first,
  convert later) and forgets old ones.
"""

from __future__ import annotations

import contextlib
import json
import secrets
import shutil
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Protocol, TypeVar

from fastapi import Depends, Request, UploadFile
from starlette.exceptions import HTTPException
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from cgvr.core.errors import CgvrError, InputError, TooLargeError, UnsupportedMediaError
from cgvr.core.io import MiB, atomic_write, safe_filename, sniff_format

T = TypeVar("T")

CHUNK = 1024 * 1024
#: Multipart framing and small form fields on top of the file itself.
MULTIPART_SLACK = 1 * MiB

#: Human names and the usual extension of the kinds :func:`sniff_format` returns.
KIND_NAMES = {
    "bvh": ("BVH", ".bvh"),
    "wav": ("WAV", ".wav"),
    "flac": ("FLAC", ".flac"),
    "ogg": ("OGG", ".ogg"),
    "mp3": ("MP3", ".mp3"),
    "glb": ("glTF binary (.glb)", ".glb"),
    "json": ("JSON", ".json"),
    "collada": ("COLLADA (.dae)", ".dae"),
    "xml": ("XML", ".xml"),
    "obj": ("OBJ", ".obj"),
    "ply": ("PLY", ".ply"),
    "png": ("PNG", ".png"),
    "jpeg": ("JPEG", ".jpg"),
    "gif": ("GIF", ".gif"),
    "bmp": ("BMP", ".bmp"),
    "webp": ("WebP", ".webp"),
    "mp4": ("MP4", ".mp4"),
    "webm": ("WebM", ".webm"),
    "csv": ("CSV", ".csv"),
}
#: Other extensions that are fine as they are for a kind.
_SAME_KIND = {"jpeg": {".jpeg", ".jpg"}, "json": {".json", ".gltf"}, "ogg": {".ogg", ".oga"}}


def kind_list(kinds: set[str] | frozenset[str]) -> str:
    """``{"wav", "flac"}`` → ``"FLAC or WAV"`` for messages."""
    names = sorted(KIND_NAMES.get(k, (k.upper(), ""))[0] for k in kinds)
    return names[0] if len(names) == 1 else ", ".join(names[:-1]) + " or " + names[-1]


@dataclass(frozen=True)
class Upload:
    """A file that arrived whole and of an accepted kind."""

    path: Path
    kind: str  # what sniff_format recognized
    size: int
    client_name: str  # the name the client sent, for messages only (never for paths)
    id: str = ""  # set by UploadStore


def _stored_name(client_name: str, kind: str) -> str:
    """A safe name whose extension matches the content (``take.txt`` holding BVH → ``.bvh``)."""
    name = safe_filename(client_name or "", default="upload")
    ext = KIND_NAMES.get(kind, ("", ""))[1]
    suffix = Path(name).suffix.lower()
    if ext and suffix != ext and suffix not in _SAME_KIND.get(kind, set()):
        stem = Path(name).stem if suffix and len(suffix) <= 6 else name
        name = safe_filename(stem + ext)
    return name


async def receive_upload(
    file: UploadFile,
    dest_dir: str | Path,
    *,
    kinds: set[str] | frozenset[str],
    max_bytes: int,
) -> Upload:
    """Save ``file`` into ``dest_dir`` if it is non-empty, small enough and of one of ``kinds``.

    Raises :class:`InputError` (400) for an empty file, :class:`UnsupportedMediaError` (415)
    naming the accepted kinds, :class:`TooLargeError` (413) as soon as ``max_bytes`` is passed.
    The file is written under a temporary name and renamed only when complete.
    """
    dest = Path(dest_dir)
    shown = (file.filename or "the upload").replace("\n", " ")[:120]
    if file.size is not None and file.size > max_bytes:
        raise _too_large(shown, max_bytes)
    head = await file.read(CHUNK)
    if not head:
        raise InputError(f"'{shown}' is empty (0 bytes); choose a file that has content")
    kind = sniff_format(head[:4096])
    if kind not in kinds:
        what = (
            f"a {KIND_NAMES[kind][0]} file"
            if kind in KIND_NAMES
            else "of a type cgvr does not know"
        )
        raise UnsupportedMediaError(
            f"'{shown}' is {what}, judging by its content; this takes {kind_list(kinds)} files"
        )
    assert kind is not None
    name = _stored_name(file.filename or "", kind)
    size = 0
    with atomic_write(dest / name, "wb") as out:
        chunk = head
        while chunk:
            size += len(chunk)
            if size > max_bytes:
                raise _too_large(shown, max_bytes)
            out.write(chunk)
            chunk = await file.read(CHUNK)
    return Upload(path=dest / name, kind=kind, size=size, client_name=file.filename or "")


def _too_large(shown: str, max_bytes: int) -> TooLargeError:
    return TooLargeError(
        f"'{shown}' is larger than the {max_bytes / MiB:.1f} MiB upload limit; use a smaller "
        "file, or start the studio with a higher limit"
    )


class UploadStore:
    """Uploaded files kept under random ids, so a later request can use one without resending.

    Each upload gets its own folder; beyond ``keep`` uploads the least recently used are
    removed, and any not used for ``ttl`` seconds. Using one (:meth:`get`) renews it, so a
    client still retrying its job (a busy studio answers 503) keeps its file while uploads of
    finished work make room.
    """

    def __init__(self, root: Path, *, max_bytes: int, keep: int = 64, ttl: float = 3600.0):
        self.root = Path(root)
        self.max_bytes = max_bytes
        self.keep = keep
        self.ttl = ttl
        self._items: dict[str, tuple[float, Upload]] = {}
        self._lock = threading.Lock()
        self.open()

    def open(self) -> None:
        """Make the folder (again: a restarted app starts with no uploads)."""
        with self._lock:
            self._items.clear()
        self.root.mkdir(parents=True, exist_ok=True)

    async def receive(
        self, file: UploadFile, *, kinds: set[str] | frozenset[str], max_bytes: int | None = None
    ) -> Upload:
        """Store ``file`` (see :func:`receive_upload`) and return it with its ``id``."""
        self.prune()
        upload_id = secrets.token_urlsafe(12)
        folder = self.root / upload_id
        folder.mkdir()
        try:
            up = await receive_upload(
                file, folder, kinds=kinds, max_bytes=max_bytes or self.max_bytes
            )
        except BaseException:
            shutil.rmtree(folder, ignore_errors=True)
            raise
        up = Upload(up.path, up.kind, up.size, up.client_name, id=upload_id)
        with self._lock:
            self._items[upload_id] = (time.time(), up)
        self.prune()  # at most ``keep``, this one (the newest) among them
        return up

    async def receive_checked(
        self,
        file: UploadFile,
        check: Callable[[Path], T],
        *,
        kinds: set[str] | frozenset[str],
        max_bytes: int | None = None,
    ) -> tuple[Upload, T]:
        """:meth:`receive`, then ``check(path)`` in a worker thread (parse it, read its header:
        so a bad file is refused now, not when a job uses it). Returns the upload and what
        ``check`` returned; if ``check`` raises, the upload is forgotten at once and the error
        goes on (an :class:`~cgvr.core.errors.InputError` is the client's 4xx)."""
        from starlette.concurrency import run_in_threadpool

        up = await self.receive(file, kinds=kinds, max_bytes=max_bytes)
        try:
            return up, await run_in_threadpool(check, up.path)
        except BaseException:
            self.discard(up.id)
            raise

    def get(self, upload_id: str, *, kinds: set[str] | frozenset[str] | None = None) -> Upload:
        """The upload with this id (404 if unknown or expired; 415 if not of ``kinds``)."""
        with self._lock:
            item = self._items.get(upload_id)
            if item is not None:
                self._items[upload_id] = (time.time(), item[1])  # recently used: kept longest
        if item is None or not item[1].path.is_file():
            raise UploadNotFound(
                f"no upload {upload_id!r}: it expired or the studio restarted; "
                "upload the file again"
            )
        up = item[1]
        if kinds is not None and up.kind not in kinds:
            raise UnsupportedMediaError(
                f"upload {upload_id!r} is a {KIND_NAMES.get(up.kind, (up.kind,))[0]} file; "
                f"this takes {kind_list(kinds)} files"
            )
        return up

    def discard(self, upload_id: str) -> None:
        """Forget an upload and delete its file."""
        with self._lock:
            self._items.pop(upload_id, None)
        shutil.rmtree(self.root / upload_id, ignore_errors=True)

    def prune(self) -> None:
        """Remove uploads beyond the ``keep`` most recently used, and those unused for ``ttl``."""
        now = time.time()
        with self._lock:
            ordered = sorted(self._items.items(), key=lambda kv: kv[1][0], reverse=True)
            gone = [
                k for i, (k, (t, _)) in enumerate(ordered) if i >= self.keep or now - t > self.ttl
            ]
            for k in gone:
                del self._items[k]
        for k in gone:
            shutil.rmtree(self.root / k, ignore_errors=True)


class UploadNotFound(CgvrError):
    """An unknown or expired upload id."""

    http_status = 404


def get_uploads(request: Request) -> UploadStore:
    """FastAPI dependency: the app's upload store (``Depends(get_uploads)``)."""
    return request.app.state.uploads


#: Route parameter type for pages: ``async def inspect(file: UploadFile, uploads: Uploads)``.
Uploads = Annotated[UploadStore, Depends(get_uploads)]


class _BodyTooLarge(HTTPException):
    def __init__(self, limit: int) -> None:
        super().__init__(
            status_code=413,
            detail=f"the request is larger than the {limit / MiB:.1f} MiB limit; "
            "send a smaller file, or start the studio with a higher limit",
        )


class BodyLimitMiddleware:
    """Refuse request bodies over ``max_body`` bytes before (or while) they are read.

    A declared ``Content-Length`` over the limit is answered 413 at once; a chunked body is
    counted as it streams and cut off when it passes the limit.
    """

    def __init__(self, app: ASGIApp, max_body: int) -> None:
        self.app = app
        self.max_body = max_body

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        declared = None
        for key, value in scope.get("headers", []):
            if key == b"content-length":
                with contextlib.suppress(ValueError):
                    declared = int(value)
        if declared is not None and declared > self.max_body:
            await _send_json(send, 413, _BodyTooLarge(self.max_body).detail)
            return
        seen = 0
        started = False

        async def limited_receive() -> Message:
            nonlocal seen
            message = await receive()
            if message["type"] == "http.request":
                seen += len(message.get("body", b""))
                if seen > self.max_body:
                    raise _BodyTooLarge(self.max_body)
            return message

        async def tracking_send(message: Message) -> None:
            nonlocal started
            if message["type"] == "http.response.start":
                started = True
            await send(message)

        try:
            await self.app(scope, limited_receive, tracking_send)
        except _BodyTooLarge as exc:
            if started:
                raise
            await _send_json(send, 413, exc.detail)


async def _send_json(send: Send, status: int, message: str) -> None:
    body = json.dumps({"error": message}).encode()
    await send(
        {
            "type": "http.response.start",
            "status": status,
            "headers": [
                (b"content-type", b"application/json"),
                (b"content-length", str(len(body)).encode()),
                (b"connection", b"close"),
            ],
        }
    )
    await send({"type": "http.response.body", "body": body})


__all__ = [
    "CHUNK",
    "KIND_NAMES",
    "MULTIPART_SLACK",
    "BodyLimitMiddleware",
    "Upload",
    "UploadNotFound",
    "UploadStore",
    "Uploads",
    "get_uploads",
    "kind_list",
    "receive_upload",
]


#: The recordings the studio's speech pages take (typed by content).
AUDIO_KINDS = frozenset({"wav", "flac", "ogg"})


async def receive_recording(
    uploads: UploadStore,
    file: UploadFile,
    *,
    max_seconds: float,
    verb: str,
    longer: str,
    allow_empty: bool = False,
) -> dict[str, object]:
    """Receive a recording, check it decodes and lasts at most ``max_seconds`` ("the studio
    ``verb`` up to …, ``longer``"); a refused one is forgotten at once. Returns the page's
    JSON: upload id, name, size, duration, sample rate."""
    from cgvr.core.audio import AudioInfo, audio_info

    def check(path: Path) -> AudioInfo:
        info = audio_info(path)
        if info.frames == 0 and not allow_empty:
            raise InputError("the recording is empty (0 samples)")
        if info.duration > max_seconds:
            raise InputError(
                f"the recording lasts {info.duration:.0f} s; the studio {verb} up to "
                f"{max_seconds:.0f} s ({longer})"
            )
        return info

    up, info = await uploads.receive_checked(file, check, kinds=AUDIO_KINDS)
    return {
        "upload": up.id,
        "name": up.client_name or up.path.name,
        "size": up.size,
        "duration": round(info.duration, 3),
        "sample_rate": info.sample_rate,
    }


@dataclass(frozen=True)
class ChosenRecording:
    """What a speech page's job runs on: an uploaded recording or the sample sentence.

    ``inputs`` are the files the job copies into its folder (the upload, none for the sample),
    ``src`` the upload's name there (``workdir / src``), ``shown`` the name the user knows it by
    and ``transcript`` the text to align (the sample's own text when none is given for it).
    """

    sample: bool
    inputs: list[Path]
    src: str
    shown: str
    transcript: str | None


class RecordingRequest(Protocol):
    """A speech page's job request: the sample sentence, or an audio upload and its text."""

    sample: bool
    upload: str | None
    transcript: str | None


def choose_recording(
    uploads: UploadStore, request: RecordingRequest, *, sample_text: str, refusal: str
) -> ChosenRecording:
    """The recording a job ``request`` names (``upload``: an audio upload's id) or the sample
    (whose text is ``sample_text`` unless the request gives one). Neither is refused with
    ``refusal`` (what to do); a blank transcript counts as none."""
    if not request.sample and not request.upload:
        raise InputError(refusal)
    text = (request.transcript or "").strip() or None
    if request.sample:
        return ChosenRecording(True, [], "", "sample", sample_text if text is None else text)
    up = uploads.get(request.upload or "", kinds=AUDIO_KINDS)
    return ChosenRecording(False, [up.path], up.path.name, up.client_name or up.path.name, text)
