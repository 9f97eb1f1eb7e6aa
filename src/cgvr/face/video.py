"""An MP4 preview of a lip-sync animation: the avatar's head, frame by frame, with the audio.

Rendered on the CPU (no GPU): the morphs are blended on the head's vertices, the Head joint's
idle rotation is applied by its skin weights (linear blend skinning for that one joint), and a
z-buffered rasterizer (Numba) draws Gouraud-shaded triangles at twice the size, averaged down
(anti-aliasing). Frames stream into imageio-ffmpeg's ffmpeg (H.264 + AAC) writing a temporary
file that is renamed on success: a failure never leaves a partial video.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path

import numpy as np

from cgvr.core.errors import InputError, MissingDependencyError
from cgvr.core.progress import ProgressFn, report
from cgvr.core.raster import rasterize
from cgvr.core.transforms import euler_to_matrix
from cgvr.face.avatar import Avatar, avatar_weights, load_avatar
from cgvr.face.profile import VisemeProfile
from cgvr.face.synth import FaceAnimation

BACKGROUND = (236, 234, 230)


class HeadRenderer:
    """Front orthographic drawings of the avatar's head at given morph weights and head turn.

    Only the vertices within the view are morphed and drawn, so a frame costs milliseconds.
    """

    def __init__(self, avatar: Avatar | None = None, size: int = 320, half: float = 0.13):
        if not 64 <= size <= 2048:
            raise InputError(f"the preview size must be 64–2048 pixels, got {size}")
        self.avatar = av = avatar or load_avatar()
        self.size = size
        names = av.skeleton.names
        self.pivot = av.joint_positions[names.index("Head")]
        self.centre = self.pivot + np.array([0.0, 0.06, 0.0])
        self.half = half
        pos = av.mesh.positions
        tri = av.mesh.triangles
        c = pos[tri].mean(1)
        keep = (np.abs(c[:, 0] - self.centre[0]) < 1.4 * half) & (
            np.abs(c[:, 1] - self.centre[1]) < 1.4 * half
        )
        used = np.unique(tri[keep])
        remap = np.full(len(pos), -1, dtype=np.int64)
        remap[used] = np.arange(len(used))
        self.tri = remap[tri[keep]].astype(np.int64)
        self.base = pos[used].astype(np.float64)
        self.deltas = np.stack([m.position_deltas[used] for m in av.mesh.morph_targets]).reshape(
            len(av.mesh.morph_targets), -1
        )
        self.colors = np.asarray(av.mesh.colors[used, :3], dtype=np.float64)
        head_w = np.zeros(len(used))
        if av.mesh.joints is not None and av.mesh.weights is not None:
            j, w = av.mesh.joints[used], av.mesh.weights[used]
            head_w = (w * (j == names.index("Head"))).sum(1)
        self.head_w = head_w
        self.light = np.array([0.3, 0.4, 1.0]) / np.linalg.norm([0.3, 0.4, 1.0])
        self.background = np.broadcast_to(np.array(BACKGROUND) / 255.0, (size, size, 3))

    def positions(self, weights: np.ndarray, head: np.ndarray | None = None) -> np.ndarray:
        """Morphed (and head-turned) view vertices for one frame's weights over all morphs."""
        w = np.asarray(weights, dtype=np.float64)
        on = np.flatnonzero(w)
        p = self.base + (w[on] @ self.deltas[on]).reshape(-1, 3)
        if head is not None and np.any(head):
            r = euler_to_matrix(np.asarray(head, dtype=np.float64), "XYZ", degrees=True)
            q = p - self.pivot
            p = p + self.head_w[:, None] * (q @ r.T - q)
        return p

    def render(self, weights: np.ndarray, head: np.ndarray | None = None) -> np.ndarray:
        """One frame (size, size, 3) uint8."""
        p = self.positions(weights, head)
        t = self.tri
        fn = np.cross(p[t[:, 1]] - p[t[:, 0]], p[t[:, 2]] - p[t[:, 0]])
        vn = np.zeros_like(p)
        for k in range(3):
            np.add.at(vn, t[:, k], fn)
        vn /= np.maximum(np.linalg.norm(vn, axis=1, keepdims=True), 1e-12)
        shade = 0.35 + 0.65 * np.clip(vn @ self.light, 0.0, 1.0)
        col = self.colors * shade[:, None]
        n = self.size
        scale = n / (2 * self.half)
        sx = n / 2 + (p[:, 0] - self.centre[0]) * scale
        sy = n / 2 - (p[:, 1] - self.centre[1]) * scale
        return rasterize(np.stack([sx, sy], 1), -p[:, 2], col, t, self.background, supersample=2)


def _umask() -> int:
    """The process umask, read without changing it where /proc allows (threads share it)."""
    with contextlib.suppress(OSError, ValueError):
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    return 0o022


def write_preview_mp4(
    path: str | os.PathLike[str],
    anim: FaceAnimation,
    profile: VisemeProfile,
    audio: str | os.PathLike[str] | None = None,
    *,
    size: int = 320,
    avatar: Avatar | None = None,
    progress: ProgressFn | None = None,
) -> Path:
    """The avatar's head speaking ``anim`` at its frame rate, with ``audio`` muxed in (AAC).

    ``audio`` is any file ffmpeg reads (WAV/FLAC/OGG); None writes a silent video.
    """
    try:
        import imageio_ffmpeg
    except ImportError as exc:  # pragma: no cover - a locked dependency
        raise MissingDependencyError("imageio-ffmpeg", "run `uv sync`") from exc
    out = Path(path)
    if out.suffix.lower() != ".mp4":
        raise InputError(f"{out}: the preview video must be an .mp4 file")
    if len(anim.times) == 0:
        raise InputError("the animation has no frames: nothing to preview")
    if audio is not None:
        from cgvr.core.audio import audio_info

        audio_info(audio)  # FileFormatError (exit 2 / HTTP 400) when it is not audio
    renderer = HeadRenderer(avatar, size)
    w = avatar_weights(anim, renderer.avatar, profile)
    out.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{out.stem}.", suffix=".part.mp4", dir=out.parent)
    os.close(fd)
    gen = None
    try:
        gen = imageio_ffmpeg.write_frames(
            tmp,
            (size, size),
            fps=float(anim.fps),
            quality=7,
            macro_block_size=16,
            ffmpeg_log_level="error",
            audio_path=None if audio is None else str(audio),
            audio_codec=None if audio is None else "aac",
            output_params=["-shortest"] if audio is not None else None,
        )
        gen.send(None)
        n = len(anim.times)
        for f in range(n):
            gen.send(renderer.render(w[f], anim.head[f]))
            if f % 10 == 0:
                report(progress, f / n, f"rendering frame {f + 1} of {n}")
        gen.close()
        Path(tmp).chmod(0o666 & ~_umask())
        Path(tmp).replace(out)
    except BaseException:
        if gen is not None:  # stop ffmpeg before removing what it wrote
            with contextlib.suppress(Exception):
                gen.close()
        Path(tmp).unlink(missing_ok=True)
        raise
    report(progress, 1.0, "preview written")
    return out


__all__ = ["HeadRenderer", "write_preview_mp4"]
