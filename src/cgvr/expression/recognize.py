"""Images, video and webcam → faces → labels: the paper's Table 1 pipeline end to end.

:class:`Recognizer` holds the templates (the paper's method, optionally with learned per-point
weights) or the linear model, and classifies every face in a picture; :func:`process_video`
runs it frame by frame with temporal smoothing and writes the per-frame CSV and an MP4 with the
landmarks and the label drawn.
"""

from __future__ import annotations

import contextlib
import csv
import io
import os
import tempfile
from collections.abc import Iterator
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np

from cgvr.core.errors import FileFormatError, InputError
from cgvr.core.io import write_text_atomic
from cgvr.core.progress import ProgressFn, report
from cgvr.expression.classifiers import LinearModel, load_linear
from cgvr.expression.detect import detect_landmarks
from cgvr.expression.method import (
    CLASSES,
    Classification,
    Templates,
    classify,
    load_templates,
    margin_confidence,
    normalize_points,
)
from cgvr.expression.points import Landmarks

METHODS = ("template", "weighted", "linear")


def _data(name: str) -> Path:
    return Path(str(resources.files("cgvr.expression") / "data" / name))


def default_templates(points: str = "basic", *, weighted: bool = False) -> Templates:
    """The templates trained on the shipped generated set (``tools/build_expression_set.py``)."""
    return load_templates(_data(f"templates_{points}{'_weighted' if weighted else ''}.json"))


def default_linear() -> LinearModel:
    return load_linear(_data("linear.json"))


@dataclass
class FaceResult:
    landmarks: Landmarks
    result: Classification

    def to_dict(self) -> dict[str, object]:
        return {**self.result.to_dict(), "landmarks": self.landmarks.to_dict()}


class Recognizer:
    """Classify faces with one of :data:`METHODS` (``template`` = the paper's)."""

    def __init__(
        self,
        templates: Templates | None = None,
        *,
        method: str = "template",
        linear: LinearModel | None = None,
        points: str = "basic",
    ) -> None:
        if method not in METHODS:
            raise InputError(f"unknown method {method!r}; use one of {', '.join(METHODS)}")
        self.method = method
        if method == "linear":
            self.linear = linear or default_linear()
            self.templates = None
        else:
            self.templates = templates or default_templates(points, weighted=method == "weighted")
            if method == "template" and self.templates.weights is not None:
                self.templates = Templates(**{**self.templates.__dict__, "weights": None})
            if method == "weighted" and self.templates.weights is None:
                raise InputError("these templates have no learned weights: train with --weighted")
            self.linear = None

    @property
    def classes(self) -> tuple[str, ...]:
        return self.linear.classes if self.linear else self.templates.classes  # type: ignore[union-attr]

    def classify_points(self, points68: np.ndarray) -> Classification:
        if self.linear is not None:
            return self.linear.classify(normalize_points(points68))
        assert self.templates is not None
        return classify(points68, self.templates)

    def classify_image(
        self, image: np.ndarray, *, max_faces: int = 4, video: bool = False
    ) -> list[FaceResult]:
        """One result a face found (largest first); [] when there is none."""
        faces = detect_landmarks(image, max_faces=max_faces, video=video)
        return [FaceResult(f, self.classify_points(f.points)) for f in faces]


# ---------------------------------------------------------------- drawing

COLOURS = {
    "anger": (220, 50, 40), "disgust": (120, 160, 30), "fear": (150, 80, 200),
    "happiness": (250, 190, 30), "neutral": (180, 180, 180), "sadness": (60, 120, 220),
    "surprise": (240, 120, 200),
}  # fmt: skip


def draw_faces(
    image: np.ndarray, faces: list[FaceResult], labels: list[str] | None = None
) -> np.ndarray:
    """The picture with each face's points and its label drawn (RGB uint8)."""
    import cv2

    out = np.ascontiguousarray(np.asarray(image, dtype=np.uint8).copy())
    scale = max(out.shape[:2]) / 640.0
    for k, f in enumerate(faces):
        label = labels[k] if labels else f.result.label
        col = COLOURS.get(label, (255, 255, 255))
        r = max(1, round(2 * scale))
        for x, y in f.landmarks.points:
            if np.isfinite(x) and np.isfinite(y):
                cv2.circle(out, (round(x), round(y)), r, (0, 255, 120), -1, cv2.LINE_AA)
        if f.landmarks.box:
            x0, y0, x1, y1 = (round(v) for v in f.landmarks.box)
            cv2.rectangle(out, (x0, y0), (x1, y1), col, max(1, round(2 * scale)))
            text = f"{label} {f.result.confidence:.2f}"
            fs = 0.6 * scale
            (tw, th), _ = cv2.getTextSize(
                text, cv2.FONT_HERSHEY_SIMPLEX, fs, max(1, round(2 * scale))
            )
            ty = max(th + 4, y0 - 6)
            cv2.rectangle(out, (x0, ty - th - 4), (x0 + tw + 6, ty + 4), col, -1)
            cv2.putText(out, text, (x0 + 3, ty), cv2.FONT_HERSHEY_SIMPLEX, fs, (0, 0, 0),
                        max(1, round(2 * scale)), cv2.LINE_AA)  # fmt: skip
    return out


# ---------------------------------------------------------------- video


class Smoother:
    """Temporal smoothing of per-frame distances: an exponential moving average with weight
    ``alpha`` on the new frame; the smoothed label is the smallest smoothed distance."""

    def __init__(self, alpha: float = 0.4) -> None:
        if not 0 < alpha <= 1:
            raise InputError("smoothing alpha must be in (0, 1]")
        self.alpha = alpha
        self.state: np.ndarray | None = None

    def update(
        self, distances: dict[str, float] | None, classes: tuple[str, ...]
    ) -> tuple[str | None, float]:
        if distances is None:
            return (None, 0.0) if self.state is None else (classes[int(np.argmin(self.state))], 0.0)
        d = np.array([distances[c] for c in classes])
        self.state = d if self.state is None else self.alpha * d + (1 - self.alpha) * self.state
        return classes[int(np.argmin(self.state))], float(margin_confidence(self.state))


def open_video(
    path: str | os.PathLike[str],
) -> tuple[tuple[int, int, float, int | None], Iterator[np.ndarray]]:
    """(width, height, fps, frames) and an RGB frame iterator; FileFormatError if undecodable."""
    import imageio_ffmpeg

    p = Path(path)
    if not p.is_file():
        raise InputError(f"{p}: no such file")
    try:
        gen = imageio_ffmpeg.read_frames(str(p), pix_fmt="rgb24")
        meta = next(gen)
    except (OSError, RuntimeError, StopIteration, ValueError) as exc:
        msg = str(exc).splitlines()[0] if str(exc) else "no frames"
        raise FileFormatError(f"{p}: cannot decode this video ({msg})") from None
    w, h = (int(v) for v in meta["size"])
    fps = float(meta.get("fps") or 25.0)
    n = meta.get("nframes")
    n = n if isinstance(n, int) and 0 < n < 10**7 else None

    def frames() -> Iterator[np.ndarray]:
        try:
            for raw in gen:
                yield np.frombuffer(raw, np.uint8).reshape(h, w, 3)
        except (OSError, RuntimeError) as exc:
            raise FileFormatError(f"{p}: the video broke off while decoding ({exc})") from None
        finally:
            gen.close()

    return (w, h, fps, n), frames()


class Mp4Writer:
    """H.264 MP4 into a temp file beside the target, renamed into place on success only."""

    def __init__(self, path: str | os.PathLike[str], width: int, height: int, fps: float) -> None:
        import imageio_ffmpeg

        self.target = Path(path)
        if self.target.suffix.lower() not in (".mp4", ".m4v", ".mov"):
            raise InputError(f"{self.target.name}: write video as .mp4")
        if not self.target.parent.is_dir():
            raise InputError(f"{self.target.parent}: folder does not exist")
        fd, tmp = tempfile.mkstemp(
            prefix=f".{self.target.name}.", suffix=".mp4", dir=self.target.parent
        )
        os.close(fd)
        self.tmp = Path(tmp)
        self.size = (width + width % 2, height + height % 2)
        self._gen = imageio_ffmpeg.write_frames(
            str(self.tmp), self.size, fps=fps, codec="libx264", pix_fmt_in="rgb24",
            pix_fmt_out="yuv420p", quality=None, bitrate=None, macro_block_size=1,
            output_params=["-crf", "22", "-preset", "veryfast", "-movflags", "+faststart"],
        )  # fmt: skip
        self._gen.send(None)
        self.count = 0

    def write(self, rgb: np.ndarray) -> None:
        w, h = self.size
        if rgb.shape[:2] != (h, w):
            pad = np.zeros((h, w, 3), np.uint8)
            pad[: rgb.shape[0], : rgb.shape[1]] = rgb
            rgb = pad
        self._gen.send(np.ascontiguousarray(rgb))
        self.count += 1

    def close(self, ok: bool = True) -> None:
        with contextlib.suppress(Exception):
            self._gen.close()
        if ok and self.count:
            self.tmp.replace(self.target)
        else:
            self.tmp.unlink(missing_ok=True)


_END = object()


class Prefetch:
    """Read frames ahead in a thread (video decode / camera reads overlap the face mesh).

    A bounded queue of ``depth`` frames; an exception in the source is raised in the
    consumer at the frame where it happened; :meth:`close` stops the thread and closes the
    source (its ``close()``, e.g. the ffmpeg reader's)."""

    def __init__(self, source: Iterator[np.ndarray], depth: int = 4) -> None:
        import queue
        import threading

        self._source = source
        self._q: queue.Queue[object] = queue.Queue(depth)
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, name="expression-prefetch", daemon=True)
        self._thread.start()

    def _put(self, item: object) -> bool:
        import queue

        while not self._stop.is_set():
            try:
                self._q.put(item, timeout=0.1)
                return True
            except queue.Full:
                continue
        return False

    def _run(self) -> None:
        try:
            for frame in self._source:
                if not self._put(frame):
                    return
        except BaseException as exc:  # handed to the consumer
            self._put(exc)
            return
        self._put(_END)

    def __iter__(self) -> Iterator[np.ndarray]:
        while True:
            item = self._q.get()
            if item is _END:
                return
            if isinstance(item, BaseException):
                raise item
            yield item  # type: ignore[misc]

    def close(self) -> None:
        self._stop.set()
        self._thread.join(timeout=10)
        close = getattr(self._source, "close", None)
        if close is not None and not self._thread.is_alive():
            with contextlib.suppress(Exception):
                close()


class DrawWriter:
    """Draw the landmarks and labels and hand the frame to the MP4 encoder in a thread, so
    drawing and encoding overlap the next frame's face mesh; errors surface at the next
    :meth:`put` or at :meth:`finish`."""

    def __init__(self, writer: Mp4Writer, depth: int = 4) -> None:
        import queue
        import threading

        self.writer = writer
        self._q: queue.Queue[object] = queue.Queue(depth)
        self.error: BaseException | None = None
        self._thread = threading.Thread(target=self._run, name="expression-draw", daemon=True)
        self._thread.start()

    def _run(self) -> None:
        while True:
            item = self._q.get()
            if item is _END:
                return
            if self.error is not None:
                continue
            frame, faces, labels = item  # type: ignore[misc]
            try:
                self.writer.write(draw_faces(frame, faces, labels))
            except BaseException as exc:
                self.error = exc

    def put(self, frame: np.ndarray, faces: list[FaceResult], labels: list[str] | None) -> None:
        if self.error is not None:
            raise self.error
        self._q.put((frame, faces, labels))

    def finish(self, ok: bool) -> None:
        self._q.put(_END)
        self._thread.join()
        self.writer.close(ok and self.error is None)
        if ok and self.error is not None:
            raise self.error


def process_frames(
    frames: Iterator[np.ndarray],
    recognizer: Recognizer,
    *,
    fps: float = 25.0,
    total: int | None = None,
    csv_path: str | os.PathLike[str] | None = None,
    mp4_path: str | os.PathLike[str] | None = None,
    size: tuple[int, int] | None = None,
    alpha: float = 0.4,
    progress: ProgressFn | None = None,
    max_frames: int | None = None,
) -> dict[str, object]:
    """Classify every frame (largest face, MediaPipe tracking), smooth, write CSV / MP4.

    Three stages overlap: frames are read ahead in a thread (:class:`Prefetch`), the face
    mesh runs here, drawing and encoding run in another thread (:class:`DrawWriter`)."""
    smoother = Smoother(alpha)
    rows: list[list[object]] = []
    writer = DrawWriter(Mp4Writer(mp4_path, *size, fps)) if mp4_path and size else None
    counts = dict.fromkeys(CLASSES, 0)
    ok = False
    source = Prefetch(frames)
    try:
        for i, frame in enumerate(source):
            if max_frames is not None and i >= max_frames:
                break
            faces = recognizer.classify_image(frame, max_faces=1, video=True)
            f = faces[0] if faces else None
            label, conf = smoother.update(f.result.distances if f else None, recognizer.classes)
            if label:
                counts[label] += 1
            dist = [round(f.result.distances[c], 3) if f else "" for c in recognizer.classes]
            head = [i, round(i / fps, 4), int(f is not None), f.result.label if f else ""]
            rows.append([*head, label or "", round(conf, 4), *dist])
            if writer is not None:
                writer.put(frame, faces, [label] if f and label else None)
            report(progress, (i + 1) / total if total else 0.0, f"frame {i + 1}")
        ok = True
    finally:
        source.close()
        if writer is not None:
            writer.finish(ok)
    header = [
        "frame",
        "time",
        "face",
        "label",
        "smoothed",
        "confidence",
        *[f"d_{c}" for c in recognizer.classes],
    ]
    buf = io.StringIO()
    w = csv.writer(buf)
    w.writerow(header)
    w.writerows(rows)
    if csv_path:
        write_text_atomic(csv_path, buf.getvalue())
    with_face = sum(r[2] for r in rows)  # type: ignore[misc]
    return {
        "frames": len(rows),
        "frames_with_face": with_face,
        "labels": counts,
        "csv": buf.getvalue() if not csv_path else str(csv_path),
    }
