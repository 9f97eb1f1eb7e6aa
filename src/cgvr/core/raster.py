"""A small CPU triangle rasterizer: z-buffer, Gouraud colours, box-filtered supersampling.

For pictures made without a GPU (the lip-sync preview video, planet renders, the generated
training faces of the expression system, AR objects over video frames). Lighting is the
caller's: colours arrive per vertex, already shaded. Numba runs the per-pixel loop; the rest
is NumPy.
"""

from __future__ import annotations

import numba
import numpy as np


@numba.njit(cache=True, nogil=True)
def _fill(
    xy: np.ndarray,
    depth: np.ndarray,
    colour: np.ndarray,
    tris: np.ndarray,
    image: np.ndarray,
    zbuf: np.ndarray,
    cull_back: bool,
) -> None:  # pragma: no cover - compiled
    """Triangles into ``image`` (H, W, 3 float32) where nearer than ``zbuf`` (smaller = nearer)."""
    h, w = zbuf.shape
    for t in range(tris.shape[0]):
        i0, i1, i2 = tris[t, 0], tris[t, 1], tris[t, 2]
        x0, y0 = xy[i0, 0], xy[i0, 1]
        x1, y1 = xy[i1, 0], xy[i1, 1]
        x2, y2 = xy[i2, 0], xy[i2, 1]
        area = (x1 - x0) * (y2 - y0) - (x2 - x0) * (y1 - y0)
        if abs(area) < 1e-12 or (cull_back and area > 0.0):
            continue
        xmin = max(int(np.floor(min(x0, min(x1, x2)))), 0)
        xmax = min(int(np.ceil(max(x0, max(x1, x2)))), w - 1)
        ymin = max(int(np.floor(min(y0, min(y1, y2)))), 0)
        ymax = min(int(np.ceil(max(y0, max(y1, y2)))), h - 1)
        if xmin > xmax or ymin > ymax:
            continue
        inv = 1.0 / area
        for py in range(ymin, ymax + 1):
            fy = py + 0.5
            for px in range(xmin, xmax + 1):
                fx = px + 0.5
                b0 = ((x1 - fx) * (y2 - fy) - (x2 - fx) * (y1 - fy)) * inv
                b1 = ((x2 - fx) * (y0 - fy) - (x0 - fx) * (y2 - fy)) * inv
                b2 = 1.0 - b0 - b1
                if b0 < 0.0 or b1 < 0.0 or b2 < 0.0:
                    continue
                z = b0 * depth[i0] + b1 * depth[i1] + b2 * depth[i2]
                if z >= zbuf[py, px]:
                    continue
                zbuf[py, px] = z
                for ch in range(3):
                    image[py, px, ch] = (
                        b0 * colour[i0, ch] + b1 * colour[i1, ch] + b2 * colour[i2, ch]
                    )


def rasterize(
    xy: np.ndarray,
    depth: np.ndarray,
    colour: np.ndarray,
    tris: np.ndarray,
    background: np.ndarray,
    *,
    supersample: int = 2,
    cull_back: bool = False,
) -> np.ndarray:
    """Draw triangles over ``background`` and return uint8 RGB (H, W, 3).

    ``background``: (H, W, 3) floats in 0..1 (or anything broadcasting to it, e.g. one RGB
    colour together with a shape given by a full-size array); ``xy``: vertex positions in
    output pixels, x right and y down, pixel (i, j) covering [j, j+1) × [i, i+1);
    ``depth``: larger = farther; ``colour``: (N, 3) floats in 0..1, shaded per vertex.
    ``supersample`` s draws at s× resolution and averages s×s blocks (antialiased edges).
    ``cull_back`` skips triangles wound clockwise as the viewer sees them (glTF and OpenGL
    call counter-clockwise the front).
    """
    bg = np.asarray(background, dtype=np.float32)
    if bg.ndim != 3 or bg.shape[2] != 3:
        raise ValueError(f"background must be (H, W, 3), got shape {bg.shape}")
    h, w = bg.shape[:2]
    s = max(1, int(supersample))
    big = np.ascontiguousarray(np.repeat(np.repeat(bg, s, axis=0), s, axis=1))
    zbuf = np.full((h * s, w * s), np.inf, dtype=np.float32)
    _fill(
        np.ascontiguousarray(np.asarray(xy) * s, dtype=np.float32),
        np.ascontiguousarray(depth, dtype=np.float32),
        np.ascontiguousarray(colour, dtype=np.float32),
        np.ascontiguousarray(tris, dtype=np.int32),
        big,
        zbuf,
        bool(cull_back),
    )
    img = big.reshape(h, s, w, s, 3).mean(axis=(1, 3)) if s > 1 else big
    return (np.clip(img, 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8)


__all__ = ["rasterize"]
