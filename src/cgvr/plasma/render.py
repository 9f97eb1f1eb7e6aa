"""The paper's four renderings (§3, Figs. 2, 4, 5, 7, 8; Table 3) as a CPU splatting renderer.

``charge``: textured billboards coloured by charge (white +, blue −, Fig. 4), alpha-blended back
to front. ``energy``: the same billboards coloured by kinetic energy (Eq. 2), brighter = faster
(Figs. 2, 5). ``sphere``: sphere impostors with per-pixel depth and shading, depth-tested, no
blending (Fig. 7). ``sprite``: additive point sprites whose size scales with 1/distance (Fig. 8).

Speed (Table 3's offline counterpart): the image is cut into horizontal bands, particles are
binned to the bands they touch (keeping the back-to-front order), and the bands are splatted in
parallel with no write races. The sprite's Gaussian is separable, so a particle costs two short
rows of exponentials instead of one per pixel; the exposure curve is a lookup table; the last
pass writes uint8 directly; accumulation buffers are kept per thread between frames.
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass

import numba as nb
import numpy as np

from cgvr.core.errors import InputError
from cgvr.plasma.sim import KERNEL_LOCK, PlasmaState, kinetic_energy

METHODS = ("charge", "energy", "sphere", "sprite")
POSITIVE = np.array([1.0, 1.0, 1.0], np.float32)
NEGATIVE = np.array([0.22, 0.45, 1.0], np.float32)
SPRITE_POSITIVE = np.array([1.0, 0.55, 0.95], np.float32)
SPRITE_NEGATIVE = np.array([0.35, 0.55, 1.0], np.float32)
#: Rows per band of the parallel splatter.
BAND = 16
#: Entries of the exposure lookup table over [0, LUT_RANGE).
LUT_SIZE = 8192
LUT_RANGE = 8.0
EXPOSURE = 1.6

_buffers = threading.local()


@dataclass(frozen=True)
class Camera:
    """A perspective camera orbiting the origin: distance (in sphere radii), yaw/pitch degrees."""

    distance: float = 3.0
    yaw: float = 30.0
    pitch: float = 20.0
    fov: float = 45.0
    particle_size: float = 0.015

    def validate(self) -> Camera:
        if not (math.isfinite(self.distance) and self.distance > 0):
            raise InputError(f"camera distance must be positive, got {self.distance}")
        if not (0 < self.fov < 170):
            raise InputError(f"field of view must be in (0, 170) degrees, got {self.fov}")
        if not (math.isfinite(self.particle_size) and self.particle_size > 0):
            raise InputError(f"particle size must be positive, got {self.particle_size}")
        return self


def _project(pos: np.ndarray, cam: Camera, radius: float, w: int, h: int):
    """Screen x, y (pixels), view depth and pixel radius of each particle."""
    yaw, pitch = math.radians(cam.yaw), math.radians(cam.pitch)
    cy, sy, cp, sp = math.cos(yaw), math.sin(yaw), math.cos(pitch), math.sin(pitch)
    x = pos[:, 0] * cy - pos[:, 2] * sy
    z0 = pos[:, 0] * sy + pos[:, 2] * cy
    y = pos[:, 1] * cp - z0 * sp
    z = pos[:, 1] * sp + z0 * cp
    depth = cam.distance * radius - z
    f = 0.5 * h / math.tan(math.radians(cam.fov) / 2)
    safe = np.maximum(depth, 1e-6)
    px = (0.5 * w + f * x / safe).astype(np.float32)
    py = (0.5 * h - f * y / safe).astype(np.float32)
    pr = (f * cam.particle_size * radius / safe).astype(np.float32)
    return px, py, depth.astype(np.float32), pr


@nb.njit(inline="always")
def _rows(py, r, top, bottom):  # pragma: no cover - inlined into the numba kernels
    """Pixel rows [y0, y1) a splat of radius ``r`` centred at row ``py`` covers, cut to
    [top, bottom) (the image, or one band of it)."""
    return max(int(py - r), top), min(int(py + r) + 1, bottom)


@nb.njit(inline="always")
def _footprint(px, py, r, w, top, bottom):  # pragma: no cover - inlined into the numba kernels
    """Pixel box x0, x1, y0, y1 of a splat of radius ``r`` at (px, py): columns cut to the
    image, rows to [top, bottom)."""
    x0 = max(int(px - r), 0)
    x1 = min(int(px + r) + 1, w)
    y0, y1 = _rows(py, r, top, bottom)
    return x0, x1, y0, y1


@nb.njit(inline="always")
def _bands(py, r, depth, h, band):  # pragma: no cover - inlined into the numba kernels
    """Bands [b0, b1) of ``band`` rows that a splat overlaps (none when it is behind the camera
    or off the image)."""
    if depth <= 0:
        return 0, 0
    y0, y1 = _rows(py, r, 0, h)
    if y1 <= y0:
        return 0, 0
    return y0 // band, (y1 - 1) // band + 1


@nb.njit(inline="always")
def _unit_u8(v):  # pragma: no cover - inlined into the numba kernels
    """A [0, 1] intensity (clipped) as uint8, rounded."""
    return np.uint8(min(max(v, 0.0), 1.0) * 255.0 + 0.5)


@nb.njit(cache=True)
def _bin_bands(py, rad, depth, order, h, band):  # pragma: no cover - numba
    """Particles (in ``order``) listed per band of rows they overlap: CSR (start, items)."""
    nb_ = (h + band - 1) // band
    start = np.zeros(nb_ + 1, np.int64)
    for k in range(order.shape[0]):
        i = order[k]
        b0, b1 = _bands(py[i], rad[i], depth[i], h, band)
        for b in range(b0, b1):
            start[b + 1] += 1
    for b in range(nb_):
        start[b + 1] += start[b]
    fill = start[:-1].copy()
    items = np.empty(start[-1], np.int64)
    for k in range(order.shape[0]):
        i = order[k]
        b0, b1 = _bands(py[i], rad[i], depth[i], h, band)
        for b in range(b0, b1):
            items[fill[b]] = i
            fill[b] += 1
    return start, items


@nb.njit(parallel=True, fastmath=True, cache=True)
def _over(img, out, px, py, rad, col, start, items, opacity, band):  # pragma: no cover
    """Billboards alpha-blended back to front (a = opacity·(1 − d²)²), band by band; then the
    band is written to ``out`` as uint8."""
    h, w = img.shape[0], img.shape[1]
    for b in nb.prange(start.shape[0] - 1):
        r0 = b * band
        r1 = min(r0 + band, h)
        img[r0:r1] = 0.0
        for k in range(start[b], start[b + 1]):
            i = items[k]
            r = rad[i]
            x0, x1, y0, y1 = _footprint(px[i], py[i], r, w, r0, r1)
            inv = 1.0 / (r * r)
            c0 = col[i, 0]
            c1 = col[i, 1]
            c2 = col[i, 2]
            for yy in range(y0, y1):
                dy = yy + 0.5 - py[i]
                for xx in range(x0, x1):
                    dx = xx + 0.5 - px[i]
                    d2 = (dx * dx + dy * dy) * inv
                    if d2 < 1.0:
                        t = 1.0 - d2
                        a = opacity * t * t
                        img[yy, xx, 0] += (c0 - img[yy, xx, 0]) * a
                        img[yy, xx, 1] += (c1 - img[yy, xx, 1]) * a
                        img[yy, xx, 2] += (c2 - img[yy, xx, 2]) * a
        for yy in range(r0, r1):
            for xx in range(w):
                for c in range(3):
                    out[yy, xx, c] = _unit_u8(img[yy, xx, c])


@nb.njit(parallel=True, fastmath=True, cache=True)
def _add(img, out, px, py, rad, col, start, items, gain, lut, lut_scale, band):  # pragma: no cover
    """Additive Gaussian sprites, gain·exp(−4d²) inside the disc: separable, so each particle
    evaluates two rows of exponentials; then the exposure LUT writes uint8."""
    h, w = img.shape[0], img.shape[1]
    nlut = lut.shape[0]
    for b in nb.prange(start.shape[0] - 1):
        r0 = b * band
        r1 = min(r0 + band, h)
        img[r0:r1] = 0.0
        wx = np.empty(2 * w + 2, np.float32)
        dx2 = np.empty(2 * w + 2, np.float32)
        for k in range(start[b], start[b + 1]):
            i = items[k]
            r = rad[i]
            x0, x1, y0, y1 = _footprint(px[i], py[i], r, w, r0, r1)
            inv = 1.0 / (r * r)
            for xx in range(x0, x1):
                dx = (xx + 0.5 - px[i]) ** 2 * inv
                dx2[xx - x0] = dx
                wx[xx - x0] = math.exp(-4.0 * dx)
            c0 = col[i, 0] * gain
            c1 = col[i, 1] * gain
            c2 = col[i, 2] * gain
            for yy in range(y0, y1):
                dy2 = (yy + 0.5 - py[i]) ** 2 * inv
                if dy2 >= 1.0:
                    continue
                wy = math.exp(-4.0 * dy2)
                for xx in range(x0, x1):
                    s = xx - x0
                    a = wy * wx[s] if dx2[s] + dy2 < 1.0 else 0.0
                    img[yy, xx, 0] += c0 * a
                    img[yy, xx, 1] += c1 * a
                    img[yy, xx, 2] += c2 * a
        for yy in range(r0, r1):
            for xx in range(w):
                for c in range(3):
                    idx = min(int(img[yy, xx, c] * lut_scale), nlut - 1)
                    out[yy, xx, c] = lut[max(idx, 0)]


@nb.njit(parallel=True, fastmath=True, cache=True)
def _spheres(
    img, zbuf, out, px, py, rad, depth, col, world_r, start, items, band
):  # pragma: no cover
    """Sphere impostors: per-pixel normal, Lambert + Blinn shading, depth test; uint8 out."""
    h, w = img.shape[0], img.shape[1]
    lx, ly, lz = -0.4, 0.6, 0.69
    for b in nb.prange(start.shape[0] - 1):
        r0 = b * band
        r1 = min(r0 + band, h)
        img[r0:r1] = 0.0
        zbuf[r0:r1] = np.inf
        for k in range(start[b], start[b + 1]):
            i = items[k]
            r = rad[i]
            x0, x1, y0, y1 = _footprint(px[i], py[i], r, w, r0, r1)
            for yy in range(y0, y1):
                ny = -(yy + 0.5 - py[i]) / r
                for xx in range(x0, x1):
                    nx = (xx + 0.5 - px[i]) / r
                    d2 = nx * nx + ny * ny
                    if d2 >= 1.0:
                        continue
                    nz = math.sqrt(1.0 - d2)
                    z = depth[i] - nz * world_r
                    if z >= zbuf[yy, xx]:
                        continue
                    zbuf[yy, xx] = z
                    lam = max(nx * lx + ny * ly + nz * lz, 0.0)
                    hz = nz * 0.85 + (nx * lx + ny * ly) * 0.3
                    spec = max(hz, 0.0) ** 24 * 0.35
                    for c in range(3):
                        img[yy, xx, c] = min(col[i, c] * (0.18 + 0.82 * lam) + spec, 1.0)
        for yy in range(r0, r1):
            for xx in range(w):
                for c in range(3):
                    out[yy, xx, c] = _unit_u8(img[yy, xx, c])


def _exposure_lut() -> np.ndarray:
    """uint8 of 1 − e^{−exposure·x} over [0, LUT_RANGE): additive light saturates smoothly."""
    lut = getattr(_buffers, "lut", None)
    if lut is None:
        x = (np.arange(LUT_SIZE) + 0.5) * (LUT_RANGE / LUT_SIZE)
        lut = (np.clip(1.0 - np.exp(-EXPOSURE * x), 0.0, 1.0) * 255.0 + 0.5).astype(np.uint8)
        lut[0] = 0
        _buffers.lut = lut
    return lut


def _scratch(h: int, w: int) -> tuple[np.ndarray, np.ndarray]:
    """This thread's float32 image and depth buffers for an h x w frame (kept between frames)."""
    key = (h, w)
    if getattr(_buffers, "key", None) != key:
        _buffers.img = np.empty((h, w, 3), np.float32)
        _buffers.zbuf = np.empty((h, w), np.float32)
        _buffers.key = key
    return _buffers.img, _buffers.zbuf


def energy_colours(energy: np.ndarray) -> np.ndarray:
    """A heat ramp (dark red → orange → white) whose brightness rises with kinetic energy."""
    e = np.asarray(energy, dtype=np.float64)
    scale = float(np.percentile(e, 99)) if e.size else 1.0
    t = np.clip(e / scale, 0.0, 1.0) if scale > 0 else np.zeros_like(e)
    t = np.sqrt(t)
    r = np.clip(0.25 + 1.5 * t, 0, 1)
    g = np.clip(0.05 + 1.5 * (t - 0.25), 0, 1)
    b = np.clip(0.05 + 2.0 * (t - 0.55), 0, 1)
    return np.stack([r, g, b], axis=1).astype(np.float32)


def charge_colours(charges: np.ndarray) -> np.ndarray:
    """White for positive charges, blue for negative (Fig. 4)."""
    return np.where(np.asarray(charges)[:, None] > 0, POSITIVE, NEGATIVE).astype(np.float32)


def render(
    state: PlasmaState,
    method: str = "sprite",
    camera: Camera | None = None,
    size: tuple[int, int] = (640, 480),
    *,
    radius: float = 1.0,
    centre: np.ndarray | None = None,
) -> np.ndarray:
    """Render ``state`` with one of :data:`METHODS`; returns a (height, width, 3) uint8 image.

    ``radius`` is the scene's size (camera distance and particle size are in its units) and
    ``centre`` the point the camera orbits (the origin: the spherical container's centre)."""
    if method not in METHODS:
        raise InputError(f"unknown render method {method!r}; choose one of {', '.join(METHODS)}")
    cam = (camera or Camera()).validate()
    w, h = int(size[0]), int(size[1])
    if not (8 <= w <= 8192 and 8 <= h <= 8192):
        raise InputError(f"image size must be 8..8192 pixels each way, got {w}x{h}")
    pos = state.positions if centre is None else state.positions - np.asarray(centre)
    px, py, depth, pr = _project(pos, cam, radius, w, h)
    img, zbuf = _scratch(h, w)
    out = np.empty((h, w, 3), np.uint8)
    if method in ("charge", "energy"):
        col = (
            charge_colours(state.charges)
            if method == "charge"
            else energy_colours(kinetic_energy(state))
        )
        rad = np.maximum(pr, np.float32(0.75))
        order = np.argsort(-depth, kind="stable").astype(np.int64)
        start, items = _bin_bands(py, rad, depth, order, h, BAND)
        with KERNEL_LOCK:
            _over(img, out, px, py, rad, col, start, items, np.float32(0.85), BAND)
    elif method == "sphere":
        rad = np.maximum(pr, np.float32(0.75))
        order = np.arange(state.n, dtype=np.int64)
        start, items = _bin_bands(py, rad, depth, order, h, BAND)
        with KERNEL_LOCK:
            _spheres(
                img, zbuf, out, px, py, rad, depth, charge_colours(state.charges),
                np.float32(cam.particle_size * radius), start, items, BAND,
            )  # fmt: skip
    else:
        col = np.where(state.charges[:, None] > 0, SPRITE_POSITIVE, SPRITE_NEGATIVE).astype(
            np.float32
        )
        rad = np.maximum(pr * np.float32(2.0), np.float32(1.0))
        order = np.arange(state.n, dtype=np.int64)
        start, items = _bin_bands(py, rad, depth, order, h, BAND)
        with KERNEL_LOCK:
            _add(
                img, out, px, py, rad, col, start, items, np.float32(0.35), _exposure_lut(),
                np.float32(LUT_SIZE / LUT_RANGE), BAND,
            )  # fmt: skip
    return out


__all__ = ["METHODS", "Camera", "charge_colours", "energy_colours", "render"]
