"""Video in and out at the edge: decode with OpenCV's FFmpeg, encode H.264 with imageio-ffmpeg.

Reading refuses a file that does not decode (with a message); writing goes to a temporary file
renamed over the target only once the encoder finished, so a failure leaves no partial video.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import cv2
import numpy as np

from cgvr.core.errors import InputError, TooLargeError
from cgvr.core.io import existing_file


@dataclass
class VideoInfo:
    width: int
    height: int
    fps: float
    frames: int  # as the container says (0 when unknown, e.g. a camera)


def _first_frame(cap: cv2.VideoCapture, refusal: str) -> np.ndarray:
    """The capture's first frame; if it opens no frame, the capture is released and
    :class:`InputError` says ``refusal``."""
    ok = cap.isOpened()
    frame = None
    if ok:
        ok, frame = cap.read()
    if not ok or frame is None:
        cap.release()
        raise InputError(refusal)
    return frame


def open_video(path: str | Path) -> tuple[cv2.VideoCapture, VideoInfo]:
    """Open a video file; :class:`InputError` if it cannot be decoded."""
    p = existing_file(path)
    cap = cv2.VideoCapture(str(p))
    frame = _first_frame(
        cap, f"{p}: cannot decode this file as video; give an MP4/WebM/AVI video (H.264, VP8/9, "
        "MJPEG…)",
    )  # fmt: skip
    cap.set(cv2.CAP_PROP_POS_FRAMES, 0)
    fps = cap.get(cv2.CAP_PROP_FPS)
    info = VideoInfo(
        frame.shape[1],
        frame.shape[0],
        fps if 1 <= fps <= 1000 else 30.0,
        max(0, int(cap.get(cv2.CAP_PROP_FRAME_COUNT))),
    )
    return cap, info


def open_camera(index: int) -> tuple[cv2.VideoCapture, VideoInfo]:
    """Open camera ``index``; :class:`InputError` if there is none or it gives no frame."""
    cap = cv2.VideoCapture(int(index))
    frame = _first_frame(
        cap, f"camera {index} cannot be opened (no such device, or it is busy); check "
        "`ls /dev/video*`, close other programs using it, or give a video file instead",
    )  # fmt: skip
    fps = cap.get(cv2.CAP_PROP_FPS)
    return cap, VideoInfo(frame.shape[1], frame.shape[0], fps if 1 <= fps <= 240 else 30.0, 0)


def frames_of(cap: cv2.VideoCapture, limit: int | None = None) -> Iterator[np.ndarray]:
    """BGR frames until the end (or ``limit``)."""
    n = 0
    while limit is None or n < limit:
        ok, frame = cap.read()
        if not ok or frame is None:
            break
        n += 1
        yield frame


def read_frames(path: str | Path, limit: int | None = None) -> tuple[list[np.ndarray], VideoInfo]:
    """All frames of a (short) video file in memory."""
    cap, info = open_video(path)
    try:
        return list(frames_of(cap, limit)), info
    finally:
        cap.release()


class VideoWriter:
    """H.264 (yuv420p, browser-playable) MP4 writer; atomic: the file appears only on close()."""

    def __init__(self, path: str | Path, fps: float, size: tuple[int, int]) -> None:
        import imageio_ffmpeg

        self.path = Path(path)
        if not self.path.parent.is_dir():
            raise InputError(f"cannot write {self.path}: folder {self.path.parent} does not exist")
        fd, tmp = tempfile.mkstemp(
            prefix=f".{self.path.name}.", suffix=".part.mp4", dir=self.path.parent
        )
        os.close(fd)
        self.tmp = Path(tmp)
        w, h = size
        self.size = (w - w % 2, h - h % 2)
        self._gen = imageio_ffmpeg.write_frames(
            str(self.tmp),
            self.size,
            fps=fps,
            codec="libx264",
            pix_fmt_in="rgb24",
            pix_fmt_out="yuv420p",
            quality=6,
            macro_block_size=1,
            output_params=["-movflags", "+faststart"],
            ffmpeg_log_level="error",
        )
        self._gen.send(None)
        self.frames = 0

    def write(self, frame: np.ndarray) -> None:
        w, h = self.size
        rgb = cv2.cvtColor(frame[:h, :w], cv2.COLOR_BGR2RGB)
        self._gen.send(np.ascontiguousarray(rgb))
        self.frames += 1

    def close(self) -> None:
        self._gen.close()
        if self.frames == 0:
            self.abort()
            raise InputError("no frames were written")
        self.tmp.replace(self.path)

    def abort(self) -> None:
        with contextlib.suppress(Exception):
            self._gen.close()
        with contextlib.suppress(FileNotFoundError):
            self.tmp.unlink()

    def __enter__(self) -> VideoWriter:
        return self

    def __exit__(self, exc_type: object, exc: object, tb: object) -> None:
        if exc_type is None:
            self.close()
        else:
            self.abort()


def write_video(path: str | Path, frames: list[np.ndarray], fps: float = 30.0) -> None:
    """Write BGR frames as an H.264 MP4, atomically."""
    if not frames:
        raise InputError("no frames to write")
    with VideoWriter(path, fps, (frames[0].shape[1], frames[0].shape[0])) as out:
        for f in frames:
            out.write(f)


def read_image(path: str | Path) -> np.ndarray:
    """A BGR image from PNG/JPEG/BMP/WebP…; :class:`InputError` if it does not decode."""
    p = existing_file(path)
    try:
        data = np.fromfile(str(p), dtype=np.uint8)
        img = cv2.imdecode(data, cv2.IMREAD_COLOR) if data.size else None
    except MemoryError:  # a header that claims a huge size (as fuzz/regressions/image/)
        raise TooLargeError(
            f"{p}: decoding this image needs more memory than there is (a damaged file, or "
            "one that claims a huge size); give a smaller or undamaged PNG or JPEG"
        ) from None
    except cv2.error as exc:  # e.g. a header over OpenCV's pixel limit
        kind = TooLargeError if "validateInputImageSize" in exc.msg else InputError
        raise kind(f"{p}: OpenCV cannot decode this image ({exc.msg.strip()})") from None
    if img is None:
        raise InputError(f"{p}: not an image OpenCV can decode; give a PNG or JPEG file")
    return img


__all__ = [
    "VideoInfo",
    "VideoWriter",
    "frames_of",
    "open_camera",
    "open_video",
    "read_frames",
    "read_image",
    "write_video",
]
