"""Image and video files at the edge: decode, encode, atomically.

Images through Pillow (PNG, JPEG, WebP, BMP); video through the FFmpeg binary of
imageio-ffmpeg (any container/codec FFmpeg decodes; H.264 MP4 out). Every writer produces the
whole file or nothing.
"""

from __future__ import annotations

import contextlib
import io
import os
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from cgvr.core.errors import FileFormatError, InputError, TooLargeError
from cgvr.core.io import existing_file, write_bytes_atomic

IMAGE_SUFFIXES = {".png", ".jpg", ".jpeg", ".webp", ".bmp"}
VIDEO_SUFFIXES = {".mp4", ".mov", ".mkv", ".webm", ".avi", ".m4v"}
MAX_PIXELS = 50_000_000


def _from_pil(im: object, where: str) -> np.ndarray:
    from PIL import Image

    assert isinstance(im, Image.Image)
    if im.width * im.height > MAX_PIXELS:
        raise InputError(f"{where}: {im.width}×{im.height} is larger than 50 megapixels")
    if im.mode != "RGB":
        im = im.convert("RGB")
    return np.ascontiguousarray(np.asarray(im, dtype=np.uint8))


_NO_MEMORY = (
    "{what}: decoding this image needs more memory than there is (a damaged file, or one "
    "whose chunks claim a huge size); use a smaller or undamaged PNG or JPEG"
)


def read_image(path: str | os.PathLike[str]) -> np.ndarray:
    """An image file as RGB uint8 (H, W, 3); FileFormatError when it is not one."""
    from PIL import Image, UnidentifiedImageError

    p = existing_file(path)
    try:
        with Image.open(p) as im:
            im.load()
            return _from_pil(im, str(p))
    except Image.DecompressionBombError as exc:
        raise TooLargeError(f"{p}: {exc}; use a smaller image") from None
    except MemoryError:  # a chunk that claims a huge length (fuzz/regressions/image/)
        raise TooLargeError(_NO_MEMORY.format(what=p)) from None
    except (UnidentifiedImageError, OSError, SyntaxError, ValueError) as exc:
        raise FileFormatError(f"cannot read this image ({exc}); use PNG or JPEG", path=p) from None


def decode_image(data: bytes, what: str = "image") -> np.ndarray:
    """Encoded image bytes (PNG/JPEG/WebP) → RGB uint8."""
    from PIL import Image, UnidentifiedImageError

    try:
        with Image.open(io.BytesIO(data)) as im:
            im.load()
            return _from_pil(im, what)
    except Image.DecompressionBombError as exc:
        raise TooLargeError(f"{what}: {exc}; use a smaller image") from None
    except MemoryError:
        raise TooLargeError(_NO_MEMORY.format(what=what)) from None
    except (UnidentifiedImageError, OSError, SyntaxError, ValueError) as exc:
        raise FileFormatError(f"{what} is not a readable PNG or JPEG image ({exc})") from None


def encode_image(
    rgb: np.ndarray, fmt: str = "png", *, quality: int = 90, alpha: np.ndarray | None = None
) -> bytes:
    """RGB (and optional alpha 0–1) → PNG or JPEG bytes."""
    import cv2

    img = np.ascontiguousarray(rgb[:, :, ::-1])
    if alpha is not None:
        a = np.clip(np.asarray(alpha, np.float32) * 255 + 0.5, 0, 255).astype(np.uint8)
        img = np.dstack([img, a])
    if fmt in ("jpg", "jpeg"):
        ok, buf = cv2.imencode(".jpg", img[:, :, :3], [cv2.IMWRITE_JPEG_QUALITY, int(quality)])
    else:
        ok, buf = cv2.imencode(".png", img, [cv2.IMWRITE_PNG_COMPRESSION, 3])
    if not ok:  # pragma: no cover - OpenCV encodes any uint8 image
        raise RuntimeError("image encoding failed")
    return buf.tobytes()


def write_image(
    path: str | os.PathLike[str], rgb: np.ndarray, alpha: np.ndarray | None = None
) -> None:
    """Write PNG (with alpha if given) or JPEG by the file's suffix, atomically."""
    suffix = Path(path).suffix.lower()
    if suffix not in (".png", ".jpg", ".jpeg"):
        raise InputError(f"cannot write {Path(path).name}: use a .png or .jpg output")
    fmt = "jpg" if suffix in (".jpg", ".jpeg") else "png"
    write_bytes_atomic(path, encode_image(rgb, fmt, alpha=None if fmt == "jpg" else alpha))


def write_gray(path: str | os.PathLike[str], values: np.ndarray) -> None:
    """A single-channel 8-bit PNG of values in [0, 1] (a matte), atomically."""
    import cv2

    if Path(path).suffix.lower() != ".png":
        raise InputError(f"cannot write {Path(path).name}: a matte is written as .png")
    a = np.clip(np.asarray(values, np.float32) * 255 + 0.5, 0, 255).astype(np.uint8)
    ok, buf = cv2.imencode(".png", a)
    assert ok
    write_bytes_atomic(path, buf.tobytes())


# -- video ---------------------------------------------------------------------------------


@dataclass(frozen=True)
class VideoInfo:
    width: int
    height: int
    fps: float
    frames: int | None


def open_video(path: str | os.PathLike[str]) -> tuple[VideoInfo, Iterator[np.ndarray]]:
    """Decode a video: its size and rate, and an iterator of RGB uint8 frames.

    A file FFmpeg cannot decode raises FileFormatError here, before any output is made.
    """
    import imageio_ffmpeg

    p = existing_file(path)
    try:
        gen = imageio_ffmpeg.read_frames(str(p), pix_fmt="rgb24")
        meta = next(gen)
    except (OSError, RuntimeError, StopIteration, ValueError) as exc:
        raise FileFormatError(
            f"cannot decode this video ({str(exc).splitlines()[0] if str(exc) else 'no frames'}); "
            "use an MP4/WebM/MOV file FFmpeg can read",
            path=p,
        ) from None
    w, h = (int(v) for v in meta["size"])
    fps = float(meta.get("fps") or 25.0)
    nframes = meta.get("nframes")
    duration = meta.get("duration")
    if not isinstance(nframes, int) or nframes <= 0 or nframes > 10**7:
        nframes = round(duration * fps) if duration else None

    def frames() -> Iterator[np.ndarray]:
        try:
            for raw in gen:
                yield np.frombuffer(raw, np.uint8).reshape(h, w, 3)
        except (OSError, RuntimeError) as exc:
            raise FileFormatError(f"the video broke off while decoding ({exc})", path=p) from None
        finally:
            gen.close()

    return VideoInfo(w, h, fps, nframes), frames()


class VideoWriter:
    """H.264 MP4 writer that renames into place only on :meth:`close` after success."""

    def __init__(self, path: str | os.PathLike[str], width: int, height: int, fps: float) -> None:
        import imageio_ffmpeg

        self.target = Path(path)
        if self.target.suffix.lower() not in (".mp4", ".m4v", ".mov", ".mkv"):
            raise InputError(f"cannot write {self.target.name}: use an .mp4 output for video")
        if not self.target.parent.is_dir():
            raise InputError(f"cannot write {self.target}: its folder does not exist")
        fd, tmp = tempfile.mkstemp(
            prefix=f".{self.target.name}.", suffix=self.target.suffix, dir=self.target.parent
        )
        os.close(fd)
        self.tmp = Path(tmp)
        w, h = width + width % 2, height + height % 2  # yuv420p needs even sizes
        self.size = (w, h)
        self._gen = imageio_ffmpeg.write_frames(
            str(self.tmp),
            (w, h),
            fps=fps,
            codec="libx264",
            pix_fmt_in="rgb24",
            pix_fmt_out="yuv420p",
            quality=None,
            bitrate=None,
            output_params=["-crf", "20", "-preset", "veryfast", "-movflags", "+faststart"],
            macro_block_size=1,
        )
        self._gen.send(None)
        self.count = 0

    def write(self, rgb: np.ndarray) -> None:
        w, h = self.size
        if rgb.shape[1] != w or rgb.shape[0] != h:
            pad = np.zeros((h, w, 3), np.uint8)
            pad[: rgb.shape[0], : rgb.shape[1]] = rgb[:h, :w]
            rgb = pad
        self._gen.send(np.ascontiguousarray(rgb))
        self.count += 1

    def close(self, ok: bool = True) -> None:
        with contextlib.suppress(Exception):
            self._gen.close()
        if ok and self.count > 0:
            self.tmp.replace(self.target)
        else:
            with contextlib.suppress(FileNotFoundError):
                self.tmp.unlink()


__all__ = [
    "IMAGE_SUFFIXES",
    "VIDEO_SUFFIXES",
    "VideoInfo",
    "VideoWriter",
    "decode_image",
    "encode_image",
    "open_video",
    "read_image",
    "write_gray",
    "write_image",
]
