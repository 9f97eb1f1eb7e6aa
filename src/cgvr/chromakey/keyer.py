"""The keyer: green-screen frame → soft matte, despilled foreground, composite.

The paper (§III.B, §IV) keys the visitor in front of a green sheet with a commercial keyer
(ROBUSKEY LIVE). This module is our open replacement. Per frame:

1. **Key colour** from the frame border (:func:`estimate_key_color`), where the sheet is; the
   user may give it instead.
2. **Clean plate** (:func:`estimate_plate`): the sheet's colour *at every pixel*, a smooth field
   fitted at 1/8 resolution by normalized convolution over pixels of the key's chromaticity.
   Uneven lighting (a vignette, a lamp on one side) changes the sheet's brightness, not its
   chromaticity, so keying against the local plate instead of one global colour keeps the
   matte clean in dark corners. The same pass measures the sheet's noise.
3. **Soft matte** (method ``"distance"``): distance to the local plate in YCbCr with luma
   down-weighted (shadows on the sheet stay transparent), thresholds set from the measured
   noise (``similarity`` and ``smoothness`` as OBS's chroma key, derived automatically unless
   given). Between the thresholds the matte is solved from the compositing equation
   ``C = αF + (1-α)B`` by projecting ``C - B`` on ``F̂ - B``, with ``F̂`` the colour of the
   nearest confident foreground (normalized convolution at 1/4 resolution): a mixed pixel's
   alpha is exact under the model instead of a ramp of the distance, which is what makes thin
   hair and subjects that wear something green-ish come out right. Spill — light bounced off
   the sheet onto the subject's rim — adds a share ``σ`` of the sheet's colour to an opaque
   pixel, ``C - B = α(F̂ - B) + σB``; the projection alone reads that as transparency, so the
   two unknowns are solved together (a ridge on ``σ`` keeps dark subjects, where the two
   directions nearly coincide, on the plain projection).
   4:2:0 video and JPEG carry chroma at half resolution (and JPEG rings it beside edges),
   so the band is then refined with luma, which is at full resolution, as the guide of a
   guided filter (:func:`guided_refine`), and hard outlines are restored
   (:func:`sharpen_hard_edges`): an outline is judged hard from its luma wherever the
   subject's luma differs from the sheet's, and elsewhere against the chroma band that this
   frame's luma-hard outlines show (:func:`hard_band_share`, the frame's own measure of its
   compression: wider under a harsher JPEG, never widened for fur); faint values beside a
   high-contrast outline whose luma is the sheet's are JPEG's ringing and are capped at the
   alpha their luma gives.
   Method ``"difference"`` is the Keylight/Vlahos colour-difference matte
   ``α = 1 - (K - max(others)) / (K_B - max(others_B))`` against the same local plate.
4. **Matte clean-up**: garbage matte (polygon), erosion/dilation, feather, and temporal
   smoothing for video (:class:`Keyer` keeps the previous matte).
5. **Spill suppression and un-mixing**: the premultiplied foreground is ``C - (1-α)B`` (the
   sheet's own contribution removed exactly on edges), then the key channel is limited to the
   average (or max) of the other two ("despill").

Hot loops are fused Numba kernels over the uint8 frame in float32 (parallel over rows, GIL
released). Per frame, one classify pass puts every pixel in one of three classes (sheet,
between, confident) and records, for each run of ``SPAN`` pixels of a row, the largest class:
the later passes (unmixing, refinement, sharpening, temporal, colour) work on the runs that
hold anything but sheet — the transition band and the subject, a small share of a frame —
and the rest is filled as blocks (alpha 0, the background). The clean plate is reused for
``plate_every`` frames, scratch arrays from frame to frame.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import Literal

import cv2
import numba as nb
import numpy as np

from cgvr.core.errors import InputError

#: Block size of the low-resolution plate and foreground-colour grids.
BLOCK = 8
#: Block size and blur (in blocks) of the nearest-foreground colour grid.
FG_BLOCK, FG_SIGMA = 4, 2.0
#: Spill-aware unmixing: ridge on the spill term (× |B|²) and its largest share of B.
SPILL_RIDGE, SPILL_MAX = 1.0, 0.3
#: Hard-edge sharpening: window radius for "opaque and clear both near", radius and largest
#: share of mixed pixels for "a thin band", and the contrast gain about alpha = 0.5.
HARD_R, HARD_BAND_R, HARD_BAND_MAX, HARD_GAIN = 4, 6, 0.37, 2.0
#: What counts as a mixed pixel for "a thin band".
HARD_MIX = (0.05, 0.95)
#: Hard edges read from luma (:func:`sharpen_hard_edges`): the subject-sheet luma contrast
#: (0–255) from which luma is trusted, the largest share of luma-mixed pixels (luma-read
#: alpha in LUMA_MIX) of a thin band; faint values near opaque pixels of FAINT_CONTRAST or
#: more within FAINT_R pixels are capped at their luma-read alpha when under FAINT_MAX.
LUMA_EDGE_CONTRAST, LUMA_BAND_MAX, LUMA_MIX = 35.0, 0.3, (0.1, 0.9)
FAINT_CONTRAST, FAINT_R, FAINT_MAX = 25.0, 9, 0.3
#: The chroma band of this frame's hard edges (:func:`hard_band_share`): the quantile of
#: the chroma-mixed share at luma-hard edges that sets the chroma-only edges' limit, the
#: limit's ceiling, the share of candidates that must be luma-hard for it to be measured
#: (a furry subject has too few), and every how many rows it is sampled.
BAND_QUANTILE, BAND_CAP, BAND_MIN_SHARE, BAND_STEP = 0.9, 0.6, 0.25, 4
#: Luma weight in the YCbCr distance: shadows on the sheet change luma, not chroma.
LUMA_WEIGHT = 0.3
#: Luma weight when unmixing: luma is at full resolution in 4:2:0 video, chroma is not.
UNMIX_LUMA_WEIGHT = 0.3
#: Sheet noise → transparent threshold, and the width (× t_lo) over which alpha fades in.
NOISE_GAIN, RAMP = 1.15, 0.5
#: Angle between C - B and F - B (as cosines) over which the unmixed alpha is trusted.
COS_LO, COS_HI = 0.80, 0.95

Method = Literal["distance", "difference"]
Despill = Literal["average", "max", "off"]


class NoKeyColorWarning(UserWarning):
    """The frame has no key-coloured border: it is passed through unkeyed."""


@dataclass(frozen=True)
class KeySettings:
    """What the user can set; ``None`` means "measure it from the frame".

    * ``key_color``: RGB 0–255 of the sheet (default: from the frame border).
    * ``similarity`` / ``smoothness``: as OBS's chroma key, in units of the full 0–255 YCbCr
      range divided by 255: distance below ``similarity`` is transparent, above
      ``similarity + smoothness`` opaque (default: from the sheet's measured noise).
    * ``unmix``: solve mixed pixels from the compositing equation (else a linear ramp).
    * ``spill``: despill strength 0–1; ``despill``: ``"average"`` limits the key channel to
      the mean of the other two, ``"max"`` to their maximum (gentler), ``"off"``.
    * ``erode``: pixels (negative dilates); ``feather``: Gaussian sigma in pixels.
    * ``garbage``: polygon ``[(x, y), ...]`` in pixels; outside it is always transparent.
    * ``temporal``: 0–1, weight of the previous frame's matte where it barely changed.
    * ``plate_every``: a :class:`Keyer` re-measures the clean plate every this many frames
      of a stream (1: every frame).
    * ``sharpen``: sharpen hard edges that chroma subsampling blurred
      (:func:`sharpen_hard_edges`); soft edges (hair, fur) are left alone.
    * ``guided``: refine the transition band with a luma-guided filter
      (:func:`guided_refine`): luma is at full resolution in 4:2:0 video, chroma is not.
    """

    method: Method = "distance"
    key_color: tuple[float, float, float] | None = None
    similarity: float | None = None
    smoothness: float | None = None
    unmix: bool = True
    spill: float = 1.0
    despill: Despill = "average"
    erode: int = 0
    feather: float = 0.0
    garbage: tuple[tuple[float, float], ...] | None = None
    temporal: float = 0.0
    sharpen: bool = True
    guided: bool = True
    plate_every: int = 4

    def checked(self) -> KeySettings:
        """Self, or an InputError naming the bad setting and its range."""
        if self.method not in ("distance", "difference"):
            raise InputError(f"method {self.method!r} is unknown; use 'distance' or 'difference'")
        if self.despill not in ("average", "max", "off"):
            raise InputError(f"despill {self.despill!r} is unknown; use average, max or off")
        if self.key_color is not None:
            kc = tuple(float(c) for c in self.key_color)
            if len(kc) != 3 or not all(0 <= c <= 255 for c in kc):
                raise InputError("key colour must be three values 0–255 (R, G, B)")
        for name, lo, hi in (("similarity", 0.0, 1.0), ("smoothness", 0.0, 1.0)):
            v = getattr(self, name)
            if v is not None and not (lo <= v <= hi and math.isfinite(v)):
                raise InputError(f"{name} {v} is outside {lo}–{hi}")
        if not 0 <= self.spill <= 1:
            raise InputError(f"spill strength {self.spill} is outside 0–1")
        if not 0 <= self.temporal < 1:
            raise InputError(f"temporal smoothing {self.temporal} is outside 0–1 (exclusive)")
        if not -50 <= self.erode <= 50:
            raise InputError(f"erode {self.erode} px is outside -50–50")
        if not 0 <= self.feather <= 50:
            raise InputError(f"feather {self.feather} px is outside 0–50")
        if not (isinstance(self.plate_every, int) and 1 <= self.plate_every <= 1000):
            raise InputError(f"plate_every {self.plate_every!r} is outside 1–1000 frames")
        if self.garbage is not None and len(self.garbage) < 3:
            raise InputError("a garbage matte needs at least three polygon points")
        return self


@dataclass
class Plate:
    """The sheet as measured in one frame.

    ``grid``: (gh, gw, 3) float32 RGB of the clean plate at 1/BLOCK resolution; ``key``: the
    key colour (RGB); ``noise``: robust spread of the weighted YCbCr distance of sheet pixels
    to the plate (0–255 units); ``coverage``: fraction of the border that is sheet.
    """

    grid: np.ndarray
    key: np.ndarray
    noise: float
    coverage: float
    key_channel: int


@dataclass
class KeyResult:
    """One keyed frame: ``alpha`` (H, W) float32 in [0, 1]; ``foreground`` (H, W, 3) uint8
    premultiplied and despilled; ``composite`` when a background was given; thresholds used."""

    alpha: np.ndarray
    foreground: np.ndarray
    composite: np.ndarray | None
    plate: Plate | None
    t_lo: float
    t_hi: float
    keyed: bool = True
    warnings: list[str] = field(default_factory=list)


# -- colour --------------------------------------------------------------------------------

_YCC = np.array(
    [
        [0.299, 0.587, 0.114],
        [-0.168736, -0.331264, 0.5],
        [0.5, -0.418688, -0.081312],
    ],
    dtype=np.float32,
)


def rgb_to_ycbcr(rgb: np.ndarray) -> np.ndarray:
    """BT.601 full-range YCbCr of RGB (any shape ``(..., 3)``), Cb/Cr centred on 0."""
    return np.asarray(rgb, dtype=np.float32) @ _YCC.T


def weighted_distance(a: np.ndarray, b: np.ndarray, luma_weight: float = LUMA_WEIGHT) -> np.ndarray:
    """The keyer's colour distance of RGB ``a`` to ``b`` (0–255 units), NumPy reference."""
    d = rgb_to_ycbcr(np.asarray(a, np.float32) - np.asarray(b, np.float32))
    return np.sqrt(luma_weight * d[..., 0] ** 2 + d[..., 1] ** 2 + d[..., 2] ** 2)


def _as_frame(frame: np.ndarray) -> np.ndarray:
    f = np.asarray(frame)
    if f.ndim != 3 or f.shape[2] not in (3, 4) or f.shape[0] < 8 or f.shape[1] < 8:
        raise InputError(
            f"a frame must be an RGB image at least 8×8 pixels, not an array of shape {f.shape}"
        )
    if f.dtype != np.uint8:
        raise InputError(f"a frame must hold 8-bit pixels, not {f.dtype}")
    return np.ascontiguousarray(f[:, :, :3])


def _border(frame: np.ndarray, frac: float = 0.04) -> np.ndarray:
    h, w = frame.shape[:2]
    b = max(2, round(min(h, w) * frac))
    parts = [frame[:b].reshape(-1, 3), frame[-b:].reshape(-1, 3)]
    parts += [frame[b:-b, :b].reshape(-1, 3), frame[b:-b, -b:].reshape(-1, 3)]
    px = np.concatenate(parts).astype(np.float32)
    step = max(1, len(px) // 40000)  # enough for medians, cheap at 1080p
    return px[::step]


def estimate_key_color(frame: np.ndarray) -> tuple[np.ndarray, float]:
    """The sheet's colour from the frame border and the fraction of the border it covers.

    The border is where the sheet shows (the visitor stands in the middle and touches at most
    the bottom edge). Pixels whose dominant channel is green (or blue, for a blue screen) by a
    clear margin are the candidates; their median is the key. Raises InputError when fewer than
    15 % of border pixels qualify (no sheet in view).
    """
    f = _as_frame(frame)
    px = _border(f)
    out = None
    for ch in (1, 2):  # green first, then blue
        others = [c for c in range(3) if c != ch]
        margin = px[:, ch] - np.maximum(px[:, others[0]], px[:, others[1]])
        ok = (margin > 18) & (px[:, ch] > 40)
        cov = float(ok.mean())
        if cov >= 0.15 and (out is None or cov > out[1]):
            out = (np.median(px[ok], axis=0).astype(np.float32), cov)
    if out is None:
        raise InputError(
            "no green (or blue) sheet found at the frame's border; film the visitor in front "
            "of the chroma-key sheet, or give the key colour"
        )
    return out


def estimate_plate(frame: np.ndarray, key: Sequence[float] | None = None) -> Plate:
    """Clean plate and noise of the sheet (step 2 of the module docstring)."""
    f = _as_frame(frame)
    if key is None:
        key_rgb, coverage = estimate_key_color(f)
    else:
        key_rgb, coverage = np.asarray(key, np.float32), 1.0
    h, w = f.shape[:2]
    gh, gw = max(2, -(-h // BLOCK)), max(2, -(-w // BLOCK))
    small = cv2.resize(f, (gw, gh), interpolation=cv2.INTER_AREA).astype(np.float32)
    # Sheet pixels: the key's chromaticity (direction in RGB), any brightness from 25 % to 2×.
    kn = key_rgb / max(float(np.linalg.norm(key_rgb)), 1e-3)
    norms = np.linalg.norm(small, axis=2) + 1e-3
    cosang = (small @ kn) / norms
    kl = float(np.linalg.norm(key_rgb))
    sheet = (cosang > 0.985) & (norms > 0.25 * kl) & (norms < 2.0 * kl)
    # Erode the sheet mask: blocks that straddle an edge are mixtures, not sheet.
    sheet = cv2.erode(sheet.astype(np.uint8), np.ones((3, 3), np.uint8)).astype(bool)
    m = sheet.astype(np.float32)
    if m.sum() < 4:
        grid = np.broadcast_to(key_rgb, small.shape).astype(np.float32).copy()
    else:
        # two box passes ≈ a Gaussian of sigma ≈ size/8, at any radius in constant time
        k = max(3, int(2.45 * max(gh, gw) / 8.0) | 1)

        def smooth(x: np.ndarray) -> np.ndarray:
            once = cv2.blur(x, (k, k), borderType=cv2.BORDER_REPLICATE)
            return cv2.blur(once, (k, k), borderType=cv2.BORDER_REPLICATE)

        wsum = smooth(m)
        grid = smooth(small * m[:, :, None]) / np.maximum(wsum, 1e-6)[:, :, None]
        low = wsum < 1e-3
        grid[low] = key_rgb
        # Where the sheet is measured, trust it; elsewhere the smooth fill.
        grid = np.where(sheet[:, :, None], 0.5 * small + 0.5 * grid, grid).astype(np.float32)
    plate = Plate(
        grid=np.ascontiguousarray(grid),
        key=key_rgb,
        noise=0.0,
        coverage=coverage,
        key_channel=int(np.argmax(key_rgb)),
    )
    plate.noise = _measure_noise(f, plate)
    return plate


def _measure_noise(f: np.ndarray, plate: Plate) -> float:
    """99th percentile of the sheet's distance to the plate on the border (0–255 units)."""
    h, w = f.shape[:2]
    b = max(2, round(min(h, w) * 0.04))
    # ~12 000 samples on a lattice over the top and bottom bands are plenty for a percentile
    sy = max(1, round(math.sqrt(2 * b * w / 12000)))
    ys = np.r_[0:b:sy, h - b : h : sy]
    xs = np.arange(0, w, max(1, (len(ys) * w) // 12000))
    yy, xx = (g.ravel() for g in np.meshgrid(ys, xs, indexing="ij"))
    B = _sample_grid_np(plate.grid, xx, yy, w, h)
    d = weighted_distance(f[yy, xx], B)
    near = d < np.quantile(d, 0.7) * 3 + 4  # drop the visitor's feet touching the bottom
    d = d[near]
    return float(np.quantile(d, 0.99)) if d.size else 4.0


def _sample_grid_np(grid: np.ndarray, x: np.ndarray, y: np.ndarray, w: int, h: int) -> np.ndarray:
    gh, gw = grid.shape[:2]
    gx = np.clip((x + 0.5) * gw / w - 0.5, 0, gw - 1)
    gy = np.clip((y + 0.5) * gh / h - 0.5, 0, gh - 1)
    x0 = np.minimum(gx.astype(np.int64), gw - 2)
    y0 = np.minimum(gy.astype(np.int64), gh - 2)
    fx = (gx - x0)[:, None]
    fy = (gy - y0)[:, None]
    top = grid[y0, x0] * (1 - fx) + grid[y0, x0 + 1] * fx
    bot = grid[y0 + 1, x0] * (1 - fx) + grid[y0 + 1, x0 + 1] * fx
    return (top * (1 - fy) + bot * fy).astype(np.float32)


def upsample_grid(grid: np.ndarray, w: int, h: int) -> np.ndarray:
    """The grid bilinearly sampled at every full-resolution pixel (NumPy reference)."""
    yy, xx = np.mgrid[0:h, 0:w]
    return _sample_grid_np(grid, xx.ravel(), yy.ravel(), w, h).reshape(h, w, -1)


def default_thresholds(noise: float) -> tuple[float, float]:
    """``(t_lo, t_hi)`` from the sheet's noise: transparent below, opaque above (0–255)."""
    t_lo = NOISE_GAIN * noise + 1.5
    return t_lo, t_lo + max(2.5 * t_lo, 24.0)


# -- Numba kernels -------------------------------------------------------------------------

# float32 constants: a Python float literal would promote the kernels' arithmetic to float64
_KR, _KG, _KB = np.float32(0.299), np.float32(0.587), np.float32(0.114)
_CB_R, _CB_G, _HALF = np.float32(-0.168736), np.float32(-0.331264), np.float32(0.5)
_CR_G, _CR_B = np.float32(-0.418688), np.float32(-0.081312)


def upsample_to(grid: np.ndarray, w: int, h: int) -> np.ndarray:
    """A low-resolution grid at full resolution, uint8, bilinear (pixel centres aligned).

    The plate is smooth, so 8 bits (±0.5 level) lose nothing the sheet's noise would not;
    OpenCV's SIMD resize is far cheaper than interpolating inside every kernel.
    """
    g8 = np.clip(grid + 0.5, 0, 255).astype(np.uint8)
    return cv2.resize(g8, (w, h), interpolation=cv2.INTER_LINEAR)


#: Pixels a run of a row: the classify pass records each run's largest class, so the later
#: passes skip runs that are all sheet (most of a frame) with one branch and a block copy.
SPAN = 16


@nb.njit(parallel=True, nogil=True, cache=True, fastmath=True)
def _pass_classify(frame2, plate2, wy, lo2, hi2, cls, spans, dl):  # type: ignore[no-untyped-def]
    """Class of every pixel by its weighted YCbCr distance ``d`` to the local plate (step 3):
    0 sheet (``d ≤ t_lo``), 2 confident foreground (``d ≥ t_hi``), 1 between; compared as
    squares (no square root, no float image written). ``spans[y, s]``: the largest class in
    pixels ``s·SPAN … (s+1)·SPAN - 1`` of row ``y``. ``frame2``/``plate2``: the images as
    rows of bytes (a branch-free loop over a flat row is what the compiler vectorizes).
    ``dl``: the luma difference ``Y(C) - Y(B)`` (int16, truncated), what the sharpening
    reads to tell a hard outline from fur."""
    h, w = cls.shape
    for y in nb.prange(h):
        frow = frame2[y]
        prow = plate2[y]
        crow = cls[y]
        drow = dl[y]
        for x in range(w):
            r = np.float32(frow[3 * x]) - np.float32(prow[3 * x])
            g = np.float32(frow[3 * x + 1]) - np.float32(prow[3 * x + 1])
            b = np.float32(frow[3 * x + 2]) - np.float32(prow[3 * x + 2])
            yy = _KR * r + _KG * g + _KB * b
            cb = _CB_R * r + _CB_G * g + _HALF * b
            cr = _HALF * r + _CR_G * g + _CR_B * b
            d2 = wy * yy * yy + cb * cb + cr * cr
            crow[x] = np.uint8(d2 > lo2) + np.uint8(d2 >= hi2)
            drow[x] = np.int16(yy)
        for s in range(spans.shape[1]):
            m = np.uint8(0)
            for x in range(s * SPAN, min(w, (s + 1) * SPAN)):
                m = max(m, crow[x])
            spans[y, s] = m


@nb.njit(parallel=True, nogil=True, cache=True)
def _block_sums_spans(frame, ero, spans, block, fg):  # type: ignore[no-untyped-def]
    """Per block: sum of the colours (0..2) of interior pixels (``ero == 2``: confident
    within the erosion radius) and their count (3), skipping blocks whose rows' runs hold no
    confident pixel."""
    h, w = frame.shape[0], frame.shape[1]
    for by in nb.prange(fg.shape[0]):
        y0, y1 = by * block, min(h, (by + 1) * block)
        for bx in range(fg.shape[1]):
            s = (bx * block) // SPAN
            any2 = False
            for y in range(y0, y1):
                any2 |= spans[y, s] == 2
            s0 = 0
            s1 = 0
            s2 = 0
            n = 0
            if any2:
                for y in range(y0, y1):
                    for x in range(bx * block, min(w, (bx + 1) * block)):
                        if ero[y, x] == 2:
                            s0 += frame[y, x, 0]
                            s1 += frame[y, x, 1]
                            s2 += frame[y, x, 2]
                            n += 1
            fg[by, bx, 0] = s0
            fg[by, bx, 1] = s1
            fg[by, bx, 2] = s2
            fg[by, bx, 3] = n


@nb.njit(parallel=True, nogil=True, cache=True, fastmath=True)
def _pass_alpha(
    frame,
    plate,
    cls,
    ero,
    spans,
    wy,
    fhat,
    t_lo,
    t_hi,
    wp,
    unmix,
    cos_lo,
    cos_hi,  # type: ignore[no-untyped-def]
    ramp_w,
    ridge,
    smax,
    alpha,
):
    """Soft matte: interior 1, sheet (class 0) 0; between, unmixed from C = aF + (1-a)B.

    Only the transition band (class 1, and confident pixels within the erosion radius of
    it) is computed at full resolution, from its own pixel; runs of sheet are filled."""
    h, w = frame.shape[0], frame.shape[1]
    span = t_hi - t_lo
    for y in nb.prange(h):
        brow = plate[y]
        gh, gw = fhat.shape[0], fhat.shape[1]
        gy = min(max((y + 0.5) * gh / h - 0.5, 0.0), gh - 1.0)
        y0 = min(int(gy), gh - 2)
        fy = gy - y0
        for sx in range(spans.shape[1]):
            xa = sx * SPAN
            xb = min(w, xa + SPAN)
            if spans[y, sx] == 0:  # all sheet: alpha 0, written here (in parallel)
                for x in range(xa, xb):
                    alpha[y, x] = 0.0
                continue
            for x in range(xa, xb):
                c = cls[y, x]
                if c == 0:
                    alpha[y, x] = 0.0
                    continue
                if ero[y, x] == 2:
                    alpha[y, x] = 1.0
                    continue
                r = np.float32(frame[y, x, 0]) - np.float32(brow[x, 0])
                g = np.float32(frame[y, x, 1]) - np.float32(brow[x, 1])
                b = np.float32(frame[y, x, 2]) - np.float32(brow[x, 2])
                yy = _KR * r + _KG * g + _KB * b
                cb = _CB_R * r + _CB_G * g + _HALF * b
                cr = _HALF * r + _CR_G * g + _CR_B * b
                d = np.sqrt(wy * yy * yy + cb * cb + cr * cr)
                a = (d - t_lo) / span
                if not unmix:
                    alpha[y, x] = min(max(a, 0.0), 1.0)
                    continue
                # F̂ sampled bilinearly from its grid, for mixed pixels only (a thin set)
                gx = min(max((x + 0.5) * gw / w - 0.5, 0.0), gw - 1.0)
                x0 = min(int(gx), gw - 2)
                fx = gx - x0
                w00 = (1.0 - fx) * (1.0 - fy)
                w01 = fx * (1.0 - fy)
                w10 = (1.0 - fx) * fy
                w11 = fx * fy
                fs = (
                    w00 * fhat[y0, x0, 3]
                    + w01 * fhat[y0, x0 + 1, 3]
                    + w10 * fhat[y0 + 1, x0, 3]
                    + w11 * fhat[y0 + 1, x0 + 1, 3]
                )
                if fs > 12:
                    fr = (
                        w00 * fhat[y0, x0, 0]
                        + w01 * fhat[y0, x0 + 1, 0]
                        + w10 * fhat[y0 + 1, x0, 0]
                        + w11 * fhat[y0 + 1, x0 + 1, 0]
                    )
                    fg_ = (
                        w00 * fhat[y0, x0, 1]
                        + w01 * fhat[y0, x0 + 1, 1]
                        + w10 * fhat[y0 + 1, x0, 1]
                        + w11 * fhat[y0 + 1, x0 + 1, 1]
                    )
                    fb = (
                        w00 * fhat[y0, x0, 2]
                        + w01 * fhat[y0, x0 + 1, 2]
                        + w10 * fhat[y0 + 1, x0, 2]
                        + w11 * fhat[y0 + 1, x0 + 1, 2]
                    )
                    # C - B and F - B in weighted YCbCr
                    br = np.float32(brow[x, 0])
                    bg = np.float32(brow[x, 1])
                    bb = np.float32(brow[x, 2])
                    r = np.float32(frame[y, x, 0]) - br
                    g = np.float32(frame[y, x, 1]) - bg
                    b = np.float32(frame[y, x, 2]) - bb
                    r2 = fr - br
                    g2 = fg_ - bg
                    b2 = fb - bb
                    y1 = 0.299 * r + 0.587 * g + 0.114 * b
                    u1 = -0.168736 * r - 0.331264 * g + 0.5 * b
                    v1 = 0.5 * r - 0.418688 * g - 0.081312 * b
                    y2 = 0.299 * r2 + 0.587 * g2 + 0.114 * b2
                    u2 = -0.168736 * r2 - 0.331264 * g2 + 0.5 * b2
                    v2 = 0.5 * r2 - 0.418688 * g2 - 0.081312 * b2
                    den = wp * y2 * y2 + u2 * u2 + v2 * v2
                    if den > t_hi * t_hi:
                        dot = wp * y1 * y2 + u1 * u2 + v1 * v2
                        p = dot / den
                        if ridge > 0.0:
                            yb = 0.299 * br + 0.587 * bg + 0.114 * bb
                            ub = -0.168736 * br - 0.331264 * bg + 0.5 * bb
                            vb = 0.5 * br - 0.418688 * bg - 0.081312 * bb
                            uv = wp * y2 * yb + u2 * ub + v2 * vb
                            vv = wp * yb * yb + ub * ub + vb * vb
                            vc = wp * y1 * yb + u1 * ub + v1 * vb
                            vr = vv * (1.0 + ridge)
                            det = den * vr - uv * uv
                            if det > 1e-6:
                                sg = (den * vc - uv * dot) / det
                                if sg > smax:
                                    sg = smax
                                if sg > 0.0:
                                    p = (dot - sg * uv) / den
                                    y1 -= sg * yb
                                    u1 -= sg * ub
                                    v1 -= sg * vb
                                    dot = wp * y1 * y2 + u1 * u2 + v1 * v2
                        n1 = math.sqrt(wp * y1 * y1 + u1 * u1 + v1 * v1)
                        cosang = dot / (math.sqrt(den) * n1 + 1e-6)
                        # trust the projection when C - B points along F - B
                        tr = (cosang - cos_lo) / (cos_hi - cos_lo)
                        if tr > 1.0:
                            tr = 1.0
                        if tr > 0.0:
                            # near t_lo the distance is mostly sheet noise: fade it in
                            ramp = (d - t_lo) / (ramp_w * t_lo + 1e-3)
                            if ramp < 1.0:
                                p *= ramp
                            if a > 1.0:
                                a = 1.0
                            a = tr * p + (1.0 - tr) * a
                if a < 0.0:
                    a = 0.0
                elif a > 1.0:
                    a = 1.0
                alpha[y, x] = a


@nb.njit(parallel=True, nogil=True, cache=True, fastmath=True)
def _pass_difference(frame, plate, key_ch, alpha):  # type: ignore[no-untyped-def]
    """Keylight/Vlahos colour difference against the local plate (raw, not clipped)."""
    h, w = frame.shape[0], frame.shape[1]
    o1 = (key_ch + 1) % 3
    o2 = (key_ch + 2) % 3
    for y in nb.prange(h):
        row = plate[y]
        for x in range(w):
            sb = float(row[x, key_ch]) - max(float(row[x, o1]), float(row[x, o2]))
            s = float(frame[y, x, key_ch]) - max(float(frame[y, x, o1]), float(frame[y, x, o2]))
            if sb < 1.0:
                sb = 1.0
            alpha[y, x] = 1.0 - s / sb


@nb.njit(inline="always")
def _despill(k, o1, o2, mode, strength):  # type: ignore[no-untyped-def]
    limit = 0.5 * (o1 + o2) if mode == 1 else max(o1, o2)
    if k > limit:
        k -= strength * (k - limit)
    return k


@nb.njit(inline="always", fastmath=True)
def _color_px(frame, plate, y, x, a, key_ch, mode, strength, background, has_bg, fg, out):  # type: ignore[no-untyped-def]
    if a <= 0.0:
        fg[y, x, 0] = 0
        fg[y, x, 1] = 0
        fg[y, x, 2] = 0
        if has_bg:
            out[y, x, 0] = background[y, x, 0]
            out[y, x, 1] = background[y, x, 1]
            out[y, x, 2] = background[y, x, 2]
        return
    k = np.float32(1.0) - a
    lim = np.float32(255.0) * a
    r = min(max(np.float32(frame[y, x, 0]) - k * np.float32(plate[y, x, 0]), 0.0), lim)
    g = min(max(np.float32(frame[y, x, 1]) - k * np.float32(plate[y, x, 1]), 0.0), lim)
    b = min(max(np.float32(frame[y, x, 2]) - k * np.float32(plate[y, x, 2]), 0.0), lim)
    if mode > 0:
        if key_ch == 1:
            g = _despill(g, r, b, mode, strength)
        elif key_ch == 2:
            b = _despill(b, r, g, mode, strength)
        else:
            r = _despill(r, g, b, mode, strength)
    fg[y, x, 0] = np.uint8(r + 0.5)
    fg[y, x, 1] = np.uint8(g + 0.5)
    fg[y, x, 2] = np.uint8(b + 0.5)
    if has_bg:
        out[y, x, 0] = np.uint8(min(r + k * background[y, x, 0], 255.0) + 0.5)
        out[y, x, 1] = np.uint8(min(g + k * background[y, x, 1], 255.0) + 0.5)
        out[y, x, 2] = np.uint8(min(b + k * background[y, x, 2], 255.0) + 0.5)


@nb.njit(parallel=True, nogil=True, cache=True, fastmath=True)
def _pass_color(frame, plate, alpha, key_ch, mode, strength, background, has_bg, fg, out):  # type: ignore[no-untyped-def]
    """Premultiplied foreground C - (1-a)B, despilled; composite over ``background``."""
    for y in nb.prange(frame.shape[0]):
        for x in range(frame.shape[1]):
            _color_px(
                frame, plate, y, x, alpha[y, x], key_ch, mode, strength, background, has_bg, fg, out
            )


@nb.njit(parallel=True, nogil=True, cache=True, fastmath=True)
def _pass_finish(  # type: ignore[no-untyped-def]
    a, dl, spans, sharpen, r, rb, fmax, gain, mlo, mhi, lp, fr, prev, pspans, weight, has_prev,
    track, frame, plate, key_ch, mode, strength, background, has_bg, alpha, fg, out,
):  # fmt: skip
    """Sharpening, temporal smoothing and colour in one pass over the frame (no garbage
    matte, erosion or feather in between): the same values as the three passes in turn.

    A run that is sheet in this frame (``spans == 0``) and was clear in the previous one
    (``pspans == 0``) is alpha 0 through every step, which is most of a frame: its steps are
    skipped, ``out`` (with ``has_bg``) gets the background there and ``alpha`` and ``fg``
    are left as they are (the caller gives zeroed arrays: fresh ``np.zeros`` pages that are
    never written stay the kernel's shared zero page, for us and for whoever reads them).
    ``track``: keep the final matte in ``prev`` (in place: each pixel reads its own previous
    value only) and which runs of it are non-zero in ``pspans``, for the next frame."""
    for y in nb.prange(a.shape[0]):
        w = a.shape[1]
        for s in range(spans.shape[1]):
            xa = s * SPAN
            xb = min(w, xa + SPAN)
            if spans[y, s] == 0 and (not has_prev or pspans[y, s] == 0):
                if track:
                    pspans[y, s] = 0
                if has_bg:  # alpha 0: the background shows
                    for x in range(xa, xb):
                        out[y, x, 0] = background[y, x, 0]
                        out[y, x, 1] = background[y, x, 1]
                        out[y, x, 2] = background[y, x, 2]
                continue
            nonzero = False
            for x in range(xa, xb):
                v = (
                    _sharp_px(a, dl, y, x, r, rb, fmax, gain, mlo, mhi, lp, fr)
                    if sharpen
                    else a[y, x]
                )
                if has_prev:
                    v = _temporal_px(v, prev[y, x], weight)
                if track:
                    prev[y, x] = v
                nonzero |= v > 0.0
                alpha[y, x] = v
                _color_px(
                    frame, plate, y, x, v, key_ch, mode, strength, background, has_bg, fg, out
                )
            if track:
                pspans[y, s] = 1 if nonzero else 0


# -- the keyer -----------------------------------------------------------------------------

_DESPILL_MODE = {"off": 0, "average": 1, "max": 2}


def _garbage_mask(polygon: Sequence[Sequence[float]], w: int, h: int) -> np.ndarray:
    mask = np.zeros((h, w), np.uint8)
    pts = np.round(np.asarray(polygon, np.float64)).astype(np.int32).reshape(-1, 1, 2)
    cv2.fillPoly(mask, [pts], 1)
    return mask.astype(bool)


def _foreground_colors(fg: np.ndarray) -> np.ndarray:
    """Normalized convolution of the interior block sums: F̂ (0..2) and its support (3)."""
    out = np.ascontiguousarray(
        cv2.GaussianBlur(fg, (0, 0), FG_SIGMA, borderType=cv2.BORDER_REPLICATE)
    )
    _normalize_support(out, np.float32(0.02 * FG_BLOCK * FG_BLOCK))
    return out


@nb.njit(nogil=True, cache=True)
def _normalize_support(out, full):  # type: ignore[no-untyped-def]
    """In place: colour sums (0..2) divided by their weight (3), and the weight as a
    support 0..255 (``full`` weight and more: 255), in float32 as NumPy does it."""
    for y in range(out.shape[0]):
        for x in range(out.shape[1]):
            wsum = out[y, x, 3]
            d = max(wsum, np.float32(1e-6))
            out[y, x, 0] /= d
            out[y, x, 1] /= d
            out[y, x, 2] /= d
            out[y, x, 3] = np.float32(255.0) * min(wsum / full, np.float32(1.0))


class Keyer:
    """A keyer for a stream of frames (keeps the previous matte for temporal smoothing).

    ``key(frame, background)`` → :class:`KeyResult`. The plate is re-measured every
    ``plate_every`` frames (cameras change exposure, slowly; the sheet does not move), the key
    colour is fixed after the first frame unless given.
    """

    def __init__(self, settings: KeySettings | None = None) -> None:
        self.settings = (settings or KeySettings()).checked()
        self._prev: np.ndarray | None = None
        self._plate: tuple[Plate, np.ndarray] | None = None  # the plate and it at full size
        self._plate_age = 0
        self._garbage: np.ndarray | None = None
        # scratch reused frame to frame (never returned): pixel classes, their erosion,
        # the runs' classes, and the runs of the previous matte that are non-zero
        self._scratch: dict[str, np.ndarray] = {}
        self._pspans: np.ndarray | None = None
        self._band_max: float | None = None  # hard_band_share of the plate's frame
        self._key: np.ndarray | None = (
            None
            if self.settings.key_color is None
            else np.asarray(self.settings.key_color, np.float32)
        )

    def reset(self) -> None:
        """Forget the previous frame (a new visitor, a new take)."""
        self._prev = None
        self._pspans = None
        self._plate = None
        self._band_max = None
        if self.settings.key_color is None:
            self._key = None

    def key(self, frame: np.ndarray, background: np.ndarray | None = None) -> KeyResult:
        s = self.settings
        f = _as_frame(frame)
        h, w = f.shape[:2]
        bg = None
        if background is not None:
            bg = np.asarray(background)
            if bg.shape[:2] != (h, w) or bg.ndim != 3 or bg.dtype != np.uint8:
                raise InputError(
                    f"the background is {bg.shape[1]}×{bg.shape[0]} but the frame is {w}×{h}; "
                    "give images of the same size (or resize the background)"
                )
            bg = np.ascontiguousarray(bg[:, :, :3])
        cached = self._plate
        fresh = cached is None or self._plate_age >= s.plate_every - 1
        if not fresh and cached is not None and cached[1].shape[:2] == (h, w):
            plate, B = cached
            self._plate_age += 1
        else:
            plate, B = None, None
        try:
            fresh_plate = plate is None
            if plate is None:
                plate = estimate_plate(f, self._key)
                B = upsample_to(plate.grid, w, h)
                self._plate, self._plate_age = (plate, B), 0
        except InputError as exc:
            warnings.warn(
                f"{exc}; the frame is passed through unkeyed", NoKeyColorWarning, stacklevel=2
            )
            alpha = np.ones((h, w), np.float32)
            return KeyResult(
                alpha,
                f.copy(),
                f.copy() if bg is not None else None,
                None,
                0.0,
                0.0,
                keyed=False,
                warnings=[str(exc)],
            )
        if self._key is None:
            self._key = plate.key
        t_lo, t_hi = default_thresholds(plate.noise)
        if s.similarity is not None:
            t_lo = s.similarity * 255.0
            t_hi = t_lo + max(1e-3, 255.0 * (s.smoothness if s.smoothness is not None else 0.08))
        elif s.smoothness is not None:
            t_hi = t_lo + max(1e-3, 255.0 * s.smoothness)

        alpha = np.empty((h, w), np.float32)
        assert B is not None
        # no garbage matte, erosion or feather: the last three steps run as one pass
        fused = s.garbage is None and s.erode == 0 and s.feather <= 0
        band_max = HARD_BAND_MAX
        if s.method == "distance":
            ns = -(-w // SPAN)
            cls = self._buffer("cls", (h, w), np.uint8)
            ero = self._buffer("ero", (h, w), np.uint8)
            spans = self._buffer("spans", (h, ns), np.uint8)
            dl = self._buffer("dl", (h, w), np.int16)
            _pass_classify(
                f.reshape(h, -1), B.reshape(h, -1), np.float32(LUMA_WEIGHT),
                np.float32(t_lo * t_lo), np.float32(t_hi * t_hi), cls, spans, dl,
            )  # fmt: skip
            # interior: confident (class 2) everywhere within r, i.e. the erosion is 2
            r = max(3, round(min(h, w) / 150))
            cv2.erode(cls, cv2.getStructuringElement(cv2.MORPH_RECT, (2 * r + 1,) * 2), dst=ero)
            nby, nbx = max(2, -(-h // FG_BLOCK)), max(2, -(-w // FG_BLOCK))
            fg_grid = np.empty((nby, nbx, 4), np.float32)
            _block_sums_spans(f, ero, spans, FG_BLOCK, fg_grid)
            F = _foreground_colors(fg_grid)
            # every pixel is written by the pass, runs of sheet as 0 (a kept buffer when the
            # steps that follow make their own arrays, a new one when it may be returned)
            alpha = (
                self._buffer("raw", (h, w), np.float32) if fused else np.empty((h, w), np.float32)
            )
            _pass_alpha(
                f, B, cls, ero, spans, np.float32(LUMA_WEIGHT), F, t_lo, t_hi,
                UNMIX_LUMA_WEIGHT, bool(s.unmix), COS_LO, COS_HI, RAMP, SPILL_RIDGE, SPILL_MAX,
                alpha,
            )  # fmt: skip
            if s.guided and s.unmix:
                refined = self._buffer("guided", (h, w), np.float32) if fused else None
                alpha = guided_refine(alpha, f, spans, refined)
            if s.sharpen:
                # the frame's chroma blur, measured with the plate (a stream's compression
                # does not change from frame to frame; its light, which the plate follows,
                # sets the luma contrast the measure reads)
                if fresh_plate or self._band_max is None:
                    self._band_max = hard_band_share(alpha, dl, spans)
                band_max = self._band_max
            if s.sharpen and not fused:
                alpha = sharpen_hard_edges(alpha, dl, band_max)
        else:
            _pass_difference(f, B, plate.key_channel, alpha)
            # clip black/white from the noise of the raw matte on the sheet
            lo = max(0.04, 1.15 * float(np.quantile(_border_values(alpha), 0.99)))
            hi = 0.92 if s.smoothness is None else min(1.0, lo + s.smoothness * 4)
            if s.similarity is not None:
                lo = s.similarity * 4
            np.subtract(alpha, lo, out=alpha)
            np.multiply(alpha, 1.0 / max(hi - lo, 1e-3), out=alpha)
            np.clip(alpha, 0.0, 1.0, out=alpha)
            t_lo, t_hi = lo, hi
        fg = np.empty((h, w, 3), np.uint8)
        out = np.empty((h, w, 3), np.uint8) if bg is not None else np.empty((1, 1, 3), np.uint8)
        if fused:
            ns = -(-w // SPAN)
            if s.method == "distance":
                spans = self._scratch["spans"]
            else:  # the colour-difference matte has no classes: no run is skipped
                spans = self._buffer("spans", (h, ns), np.uint8)
                spans.fill(1)
            track = s.temporal > 0
            prev = self._prev
            has_prev = track and prev is not None and prev.shape == alpha.shape
            if track and not has_prev:
                prev = np.zeros((h, w), np.float32)
                self._pspans = np.zeros((h, ns), np.uint8)
            pspans = self._pspans if track else None
            if pspans is None:
                pspans = np.zeros((1, 1), np.uint8)
            # skipped runs are alpha 0, no foreground (left zero), the background shows
            final = np.zeros_like(alpha)
            fg = np.zeros((h, w, 3), np.uint8)
            if bg is not None:
                out = np.empty_like(bg)  # every pixel written by the pass
            dl = self._scratch["dl"] if s.method == "distance" else np.zeros((1, 1), np.int16)
            _pass_finish(
                alpha, dl, spans, s.sharpen and s.method == "distance", HARD_R, HARD_BAND_R,
                np.float32(band_max), np.float32(HARD_GAIN),
                np.float32(HARD_MIX[0]), np.float32(HARD_MIX[1]), _luma_params(), FAINT_R,
                prev if prev is not None else alpha, pspans, np.float32(s.temporal), has_prev,
                track, f, B, plate.key_channel, _DESPILL_MODE[s.despill], np.float32(s.spill),
                bg if bg is not None else out, bg is not None, final, fg, out,
            )  # fmt: skip
            if track:
                self._prev = prev  # updated in place by the pass: no copy
            return KeyResult(final, fg, out if bg is not None else None, plate, t_lo, t_hi)
        alpha = self._clean(alpha, w, h)
        _pass_color(
            f,
            B,
            alpha,
            plate.key_channel,
            _DESPILL_MODE[s.despill],
            np.float32(s.spill),
            bg if bg is not None else out,
            bg is not None,
            fg,
            out,
        )
        return KeyResult(alpha, fg, out if bg is not None else None, plate, t_lo, t_hi)

    def _buffer(self, name: str, shape: tuple[int, int], dtype: type) -> np.ndarray:
        """A scratch array kept between frames (re-made when the frame size changes)."""
        buf = self._scratch.get(name)
        if buf is None or buf.shape != shape:
            buf = self._scratch[name] = np.empty(shape, dtype)
        return buf

    def _clean(self, alpha: np.ndarray, w: int, h: int) -> np.ndarray:
        """Garbage matte, erosion/dilation, feather, temporal smoothing (step 4)."""
        s = self.settings
        if s.garbage is not None:
            if self._garbage is None or self._garbage.shape != (h, w):
                self._garbage = _garbage_mask(s.garbage, w, h)
            alpha[~self._garbage] = 0.0
        if s.erode:
            r = abs(s.erode)
            kernel = cv2.getStructuringElement(cv2.MORPH_ELLIPSE, (2 * r + 1, 2 * r + 1))
            op = cv2.erode if s.erode > 0 else cv2.dilate
            alpha = op(alpha, kernel)
        if s.feather > 0:
            alpha = cv2.GaussianBlur(alpha, (0, 0), s.feather)
        if s.temporal > 0:
            prev = self._prev
            if prev is not None and prev.shape == alpha.shape:
                alpha = temporal_smooth(prev, alpha, s.temporal)
            self._prev = alpha.copy()
        return np.ascontiguousarray(alpha, dtype=np.float32)


def _border_values(a: np.ndarray) -> np.ndarray:
    h, w = a.shape
    b = max(2, round(min(h, w) * 0.04))
    return np.concatenate([a[:b].ravel(), a[:, :b].ravel(), a[:, -b:].ravel()])


#: Luma-guided refinement of the band: window radius, and the regularizer ε (luma² units).
GUIDE_R, GUIDE_EPS = 2, 64.0
#: Faint values (below GUIDE_LOW) are also checked over a wider window (radius GUIDE_RL);
#: what is left below GUIDE_CLIP is compression noise, not a strand: 0.
GUIDE_LOW, GUIDE_RL, GUIDE_CLIP, GUIDE_CLIP_C = 0.3, 5, 0.06, 0.5


def guided_refine(
    alpha: np.ndarray,
    frame: np.ndarray,
    spans: np.ndarray | None = None,
    out: np.ndarray | None = None,
) -> np.ndarray:
    """Edge-aware upsampling of the chroma-limited matte, in the transition band only.

    4:2:0 video and JPEG carry chroma at half resolution, so a matte read from chroma is a
    blurred (and, in a JPEG, block-ringing) version of the true one, while luma is sharp.
    A guided filter (He, Sun & Tang) with luma ``I`` as the guide fits ``α ≈ a·I + b`` in a
    ``(2·GUIDE_R+1)²`` window around each mixed pixel, ``a = cov(I, α) / (var I + ε)``, and
    evaluates it at the pixel's own luma: a thin dark strand comes back one pixel wide and
    the ring of chroma bleed beside an edge falls to the sheet's luma, i.e. to 0. Where the
    window's luma is flat (a green-ish garment as bright as the sheet: the edge is in chroma
    only), ``var I ≪ ε`` and the raw matte is kept: the result is ``c·q + (1-c)·α`` with
    ``c = var I / (var I + ε)``. Only mixed pixels (strictly between 0 and 1) are touched;
    ``spans`` (from the classify pass) skips runs of pure sheet. A faint value is also
    fitted over a wider window (every other pixel of it) and the lower estimate kept: JPEG's
    chroma ringing a few pixels beside a strong edge has the sheet's luma. What is left
    under ``GUIDE_CLIP`` is 0. ``out``: a buffer to write into (every pixel is written).
    """
    a = np.ascontiguousarray(alpha, np.float32)
    f = np.ascontiguousarray(frame[:, :, :3])
    h, w = a.shape
    if spans is None:
        spans = np.ones((h, -(-w // SPAN)), np.uint8)
    luma = cv2.cvtColor(f, cv2.COLOR_RGB2GRAY)
    if out is None:
        out = np.empty_like(a)  # every pixel is written
    _guided(
        a,
        luma,
        spans,
        GUIDE_R,
        np.float32(GUIDE_EPS),
        np.float32(GUIDE_LOW),
        GUIDE_RL,
        np.float32(GUIDE_CLIP),
        np.float32(GUIDE_CLIP_C),
        out,
    )
    return out


@nb.njit(inline="always", fastmath=True)
def _guided_px(a, luma, y, x, r, eps, step):  # type: ignore[no-untyped-def]
    """The guided-filter estimate at (y, x) from its (2r+1)² window (every ``step``-th
    row and column of it), and ``c``."""
    h, w = a.shape
    lo = max(0, y - r)
    hi = min(h, y + r + 1)
    x0 = max(0, x - r)
    x1 = min(w, x + r + 1)
    n = np.float32(0.0)
    si = np.float32(0.0)
    sp = np.float32(0.0)
    sii = np.float32(0.0)
    sip = np.float32(0.0)
    for yy in range(lo, hi, step):
        for xx in range(x0, x1, step):
            i_ = np.float32(luma[yy, xx])
            p = a[yy, xx]
            n += np.float32(1.0)
            si += i_
            sp += p
            sii += i_ * i_
            sip += i_ * p
    mi = si / n
    mp = sp / n
    var = max(sii / n - mi * mi, np.float32(0.0))
    k = (sip / n - mi * mp) / (var + eps)
    return mp + k * (np.float32(luma[y, x]) - mi), var / (var + eps)


@nb.njit(parallel=True, nogil=True, cache=True, fastmath=True)
def _guided(a, luma, spans, r, eps, low, rl, clip, clip_c, out):  # type: ignore[no-untyped-def]
    h, w = a.shape
    for y in nb.prange(h):
        for s in range(spans.shape[1]):
            if spans[y, s] == 0:  # pure sheet in this row's run: alpha 0
                for x in range(s * SPAN, min(w, (s + 1) * SPAN)):
                    out[y, x] = 0.0
                continue
            for x in range(s * SPAN, min(w, (s + 1) * SPAN)):
                v = a[y, x]
                if not (0.0 < v < 1.0):  # clear and opaque pixels are kept
                    out[y, x] = v
                    continue
                q, c = _guided_px(a, luma, y, x, r, eps, 1)
                q = c * q + (np.float32(1.0) - c) * v
                edge = False
                if v < low and rl > r:
                    # a faint value: JPEG ringing beside a strong edge reads as one; a wide
                    # window reaches the edge, and where its luma says "sheet" it is lowered
                    q2, c2 = _guided_px(a, luma, y, x, rl, eps, 2)
                    q2 = c2 * q2 + (np.float32(1.0) - c2) * v
                    q = min(q, q2)
                    edge = c2 > clip_c
                if edge and q < clip:  # what is left beside the edge is ringing: 0
                    q = np.float32(0.0)
                out[y, x] = min(max(q, np.float32(0.0)), np.float32(1.0))


def luma_difference(frame: np.ndarray, plate: np.ndarray) -> np.ndarray:
    """``Y(C) - Y(B)`` (BT.601 luma of the frame minus that of the clean plate at full
    resolution), int16 truncated as the classify pass writes it: the channel a 4:2:0 stream
    keeps at full resolution, which :func:`sharpen_hard_edges` reads."""
    d = np.asarray(frame, np.float32)[..., :3] - np.asarray(plate, np.float32)[..., :3]
    return (d @ _YCC[0]).astype(np.int16)


def _luma_params() -> np.ndarray:
    return np.array(
        [LUMA_EDGE_CONTRAST, LUMA_BAND_MAX, LUMA_MIX[0], LUMA_MIX[1], FAINT_CONTRAST, FAINT_MAX],
        np.float32,
    )


def sharpen_hard_edges(
    alpha: np.ndarray, luma_diff: np.ndarray | None = None, band_max: float | None = None
) -> np.ndarray:
    """Undo the blur that 4:2:0 chroma subsampling puts on *hard* matte edges.

    Camera streams and JPEGs carry chroma at half resolution, so a subject's sharp outline
    comes out of a chroma keyer as a 3–4 px ramp (the pixel just outside the edge picks up a
    quarter of the subject's chroma, the one just inside a quarter of the sheet's). Where the
    transition is that narrow — fully opaque and fully clear pixels both within ``HARD_R``
    pixels, and mixed pixels a thin line (under ``HARD_BAND_MAX`` of a ``2·HARD_BAND_R+1``
    window) — the matte is a blurred step, and a contrast gain about 0.5 restores it without
    moving the edge (the 0.5 crossing stays put). Hair and fur have wide bands of mixed
    pixels and strands that never reach opaque, so they are not touched.

    With ``luma_diff`` (:func:`luma_difference`; the keyer passes the classify pass's), the
    edge's width is read from luma, which compression leaves at full resolution, wherever
    the subject's luma differs from the sheet's by ``LUMA_EDGE_CONTRAST`` or more: under
    JPEG the *chroma* band of a hard outline widens (quantization rings it 3–9 px out) and
    would pass for fur, while its luma still steps within a pixel or two. By the compositing
    equation a pixel's luma difference is ``α·(F_Y - B_Y)``, so ``D / D_F`` (``D_F``: the
    mean over the opaque pixels within ``HARD_R``) is the pixel's luma-read alpha; the edge
    is hard when under ``LUMA_BAND_MAX`` of the window is luma-mixed. A faint value (under
    ``FAINT_MAX``) near opaque pixels of strong luma contrast (``FAINT_CONTRAST``, within
    ``FAINT_R``) is capped at its luma-read alpha: chroma ringing on the sheet has the
    sheet's luma, a real strand the luma its coverage gives it.

    ``band_max``: the limit on the chroma-mixed share for edges luma cannot judge (default
    ``HARD_BAND_MAX``; the keyer passes :func:`hard_band_share`'s measure of the frame).
    """
    a = np.ascontiguousarray(alpha, np.float32)
    out = np.empty_like(a)
    dl = (
        np.zeros((1, 1), np.int16)
        if luma_diff is None
        else np.ascontiguousarray(luma_diff, np.int16)
    )
    if luma_diff is not None and dl.shape != a.shape:
        raise InputError(f"luma difference {dl.shape} and matte {a.shape} differ in size")
    fmax = HARD_BAND_MAX if band_max is None else band_max
    _sharpen(
        a, dl, HARD_R, HARD_BAND_R, np.float32(fmax), np.float32(HARD_GAIN),
        np.float32(HARD_MIX[0]), np.float32(HARD_MIX[1]), _luma_params(), FAINT_R, out,
    )  # fmt: skip
    return out


def hard_band_share(
    alpha: np.ndarray, luma_diff: np.ndarray, spans: np.ndarray | None = None
) -> float:
    """How wide this frame's chroma band is at edges that luma shows are hard.

    Compression blurs chroma by an amount the frame itself shows: at an outline whose luma
    steps within a pixel or two (the test of :func:`sharpen_hard_edges`), the width of the
    chroma matte's band is the blur, not the subject. The ``BAND_QUANTILE`` of the
    chroma-mixed share over those edges (every ``BAND_STEP``-th row) is then the limit for
    edges luma cannot judge (a red sleeve as bright as the sheet): a band no wider than the
    frame's known hard edges is a blurred hard edge too. Clamped to ``HARD_BAND_MAX`` …
    ``BAND_CAP``; ``HARD_BAND_MAX`` when under ``BAND_MIN_SHARE`` of the candidate pixels
    are luma-hard (fur and hair: the band there is the subject's own).
    """
    a = np.ascontiguousarray(alpha, np.float32)
    dl = np.ascontiguousarray(luma_diff, np.int16)
    h, w = a.shape
    if dl.shape != a.shape:
        raise InputError(f"luma difference {dl.shape} and matte {a.shape} differ in size")
    if spans is None:
        spans = np.ones((h, -(-w // SPAN)), np.uint8)
    bins = 64
    hist = np.zeros((-(-h // BAND_STEP), bins + 1), np.int32)
    _band_stats(
        a, dl, spans, HARD_R, HARD_BAND_R, np.float32(HARD_MIX[0]), np.float32(HARD_MIX[1]),
        _luma_params(), BAND_STEP, hist,
    )  # fmt: skip
    counts = hist.sum(axis=0)
    hard = counts[:bins]
    n_hard = int(hard.sum())
    if n_hard < max(50, BAND_MIN_SHARE * int(counts[bins])):
        return HARD_BAND_MAX
    k = int(np.searchsorted(np.cumsum(hard), BAND_QUANTILE * n_hard))
    share = (k + 1) / bins  # the bin's upper edge
    return float(min(max(share, HARD_BAND_MAX), BAND_CAP))


@nb.njit(parallel=True, nogil=True, cache=True, fastmath=True)
def _band_stats(a, dl, spans, r, rb, mlo, mhi, lp, step, hist):  # type: ignore[no-untyped-def]
    """Per sampled row: a histogram of the chroma-mixed share at luma-hard candidate pixels
    (columns 0..bins-1), and the number of candidates (opaque and clear near: last column)."""
    h, w = a.shape
    bins = hist.shape[1] - 1
    win = np.float32((2 * rb + 1) * (2 * rb + 1))
    for i in nb.prange(hist.shape[0]):
        y = i * step
        for s in range(spans.shape[1]):
            if spans[y, s] == 0:
                continue
            for x in range(s * SPAN, min(w, (s + 1) * SPAN)):
                v = a[y, x]
                if not (0.0 < v < 1.0):
                    continue
                if not _between_opaque_and_clear(a, y, x, r):
                    continue
                hist[i, bins] += 1
                df = _opaque_luma(a, dl, y, x, r, 2)
                if not abs(df) > lp[0]:
                    continue
                inv = np.float32(1.0) / df
                nl = 0
                nc = 0
                for dy in range(-rb, rb + 1):
                    yy = min(max(y + dy, 0), h - 1)
                    for dx in range(-rb, rb + 1):
                        xx = min(max(x + dx, 0), w - 1)
                        t = np.float32(dl[yy, xx]) * inv
                        nl += lp[2] < t < lp[3]
                        u = a[yy, xx]
                        nc += mlo <= u <= mhi
                if nl >= lp[1] * win:
                    continue
                hist[i, min(int(nc / win * bins), bins - 1)] += 1


@nb.njit(inline="always", fastmath=True)
def _between_opaque_and_clear(a, y, x, r):  # type: ignore[no-untyped-def]
    """Whether opaque (> 0.99) and clear (< 0.01) pixels both lie within ``r`` of (y, x)
    (outside the frame ignored): an edge, not a soft region."""
    h, w = a.shape
    opaque = False
    clear = False
    for yy in range(max(0, y - r), min(h, y + r + 1)):
        for xx in range(max(0, x - r), min(w, x + r + 1)):
            u = a[yy, xx]
            opaque |= u > 0.99
            clear |= u < 0.01
        if opaque and clear:
            return True
    return False


@nb.njit(inline="always", fastmath=True)
def _sharp_px(a, dl, y, x, r, rb, fmax, gain, mlo, mhi, lp, fr):  # type: ignore[no-untyped-def]
    """Alpha at (y, x) after :func:`sharpen_hard_edges`: only mixed pixels are looked at (a
    thin set at any resolution): opaque and clear within ``r`` (outside the frame ignored),
    and the share of mixed pixels within ``rb`` (edges replicated) — luma-mixed where the
    luma contrast ``lp[0]`` allows (``dl`` the frame's size), else chroma-mixed. ``lp``:
    contrast, band share, luma-mixed range (2), faint contrast, faint limit; ``fr``: the
    faint pixels' window radius."""
    h, w = a.shape
    v = a[y, x]
    if not (0.0 < v < 1.0):
        return v
    luma = dl.shape[0] == h and dl.shape[1] == w
    out = v
    df = np.float32(0.0)
    if _between_opaque_and_clear(a, y, x, r):
        df = _opaque_luma(a, dl, y, x, r, 2) if luma else np.float32(0.0)
        strong = luma and abs(df) > lp[0]
        n = 0
        hard = True
        if strong:
            inv = np.float32(1.0) / df
            limit = lp[1] * (2 * rb + 1) * (2 * rb + 1)
            llo = lp[2]
            lhi = lp[3]
            for dy in range(-rb, rb + 1):
                yy = min(max(y + dy, 0), h - 1)
                for dx in range(-rb, rb + 1):
                    xx = min(max(x + dx, 0), w - 1)
                    t = np.float32(dl[yy, xx]) * inv
                    if llo < t < lhi:
                        n += 1
                if n >= limit:  # luma changes over a wide band: a soft edge
                    hard = False
                    break
        else:
            limit = fmax * (2 * rb + 1) * (2 * rb + 1)
            for dy in range(-rb, rb + 1):
                yy = min(max(y + dy, 0), h - 1)
                for dx in range(-rb, rb + 1):
                    xx = min(max(x + dx, 0), w - 1)
                    u = a[yy, xx]
                    if mlo <= u <= mhi:
                        n += 1
                if n >= limit:  # a wide band of mixed pixels: a soft edge
                    hard = False
                    break
        if hard:
            out = min(max((v - 0.5) * gain + 0.5, 0.0), 1.0)
    if luma and 0.0 < out < lp[5]:
        # a faint value: capped at the alpha its luma gives, where opaque pixels of strong
        # luma contrast are near (chroma ringing on the sheet has the sheet's luma); the
        # wide window is read at every third row and column (the near one, when it found
        # contrast enough, stands for it)
        if not abs(df) > lp[4]:
            df = _opaque_luma(a, dl, y, x, fr, 3)
        if abs(df) > lp[4]:
            out = min(out, max(np.float32(dl[y, x]) / df, np.float32(0.0)))
    return out


@nb.njit(inline="always", fastmath=True)
def _opaque_luma(a, dl, y, x, r, step):  # type: ignore[no-untyped-def]
    """Mean luma difference of the opaque pixels (alpha > 0.99) within ``r`` of (y, x),
    every ``step``-th row and column (0 when there are none)."""
    h, w = a.shape
    dsum = np.float32(0.0)
    nop = 0
    for yy in range(max(0, y - r), min(h, y + r + 1), step):
        for xx in range(max(0, x - r), min(w, x + r + 1), step):
            if a[yy, xx] > 0.99:
                dsum += np.float32(dl[yy, xx])
                nop += 1
    return dsum / nop if nop > 0 else np.float32(0.0)


@nb.njit(parallel=True, nogil=True, cache=True, fastmath=True)
def _sharpen(a, dl, r, rb, fmax, gain, mlo, mhi, lp, fr, out):  # type: ignore[no-untyped-def]
    for y in nb.prange(a.shape[0]):
        for x in range(a.shape[1]):
            out[y, x] = _sharp_px(a, dl, y, x, r, rb, fmax, gain, mlo, mhi, lp, fr)


def temporal_smooth(prev: np.ndarray, cur: np.ndarray, weight: float) -> np.ndarray:
    """Blend with the previous matte where it changed little (noise), not where it moved.

    The blend weight falls off as exp(-(Δ/0.15)²): flicker of a few percent is averaged away,
    a moving arm (Δ near 1) follows at once without a ghost.
    """
    out = np.empty(cur.shape, np.float32)
    _temporal(
        np.ascontiguousarray(prev, np.float32),
        np.ascontiguousarray(cur, np.float32),
        np.float32(weight),
        out,
    )
    return out


@nb.njit(inline="always", fastmath=True)
def _temporal_px(c, p, weight):  # type: ignore[no-untyped-def]
    d = c - p
    if d == 0.0:  # the sheet and the body's interior: nothing to blend
        return c
    q = d * np.float32(1.0 / 0.15)
    return c - weight * np.exp(-q * q) * d


@nb.njit(parallel=True, nogil=True, cache=True, fastmath=True)
def _temporal(prev, cur, weight, out):  # type: ignore[no-untyped-def]
    for y in nb.prange(cur.shape[0]):
        for x in range(cur.shape[1]):
            out[y, x] = _temporal_px(cur[y, x], prev[y, x], weight)


def warm_up() -> None:
    """Compile the keyer's Numba kernels (or load them from their on-disk cache) by keying
    one small generated frame: a cold compile takes tens of seconds on a loaded machine, and
    a live kiosk should pay it before the first visitor, not during."""
    from cgvr.chromakey.synth import draw_visitor, green_screen

    v = draw_visitor(160, 96, seed=0)
    frame = green_screen(v.rgb, v.alpha, seed=0)
    k = Keyer(KeySettings(temporal=0.4))
    for _ in range(2):  # the second frame takes the temporal path
        k.key(frame, frame)


def key_frame(
    frame: np.ndarray,
    settings: KeySettings | None = None,
    background: np.ndarray | None = None,
) -> KeyResult:
    """Key one frame (a fresh :class:`Keyer`)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NoKeyColorWarning)
        return Keyer(settings).key(frame, background)


def matte(frame: np.ndarray, settings: KeySettings | None = None) -> np.ndarray:
    """The soft matte of one frame, (H, W) float32 in [0, 1]."""
    return key_frame(frame, settings).alpha


def with_key(settings: KeySettings | None, key_color: Sequence[float] | None) -> KeySettings:
    """Settings with ``key_color`` replaced (None keeps them)."""
    base = settings or KeySettings()
    if key_color is None:
        return base
    return replace(base, key_color=tuple(float(c) for c in key_color))  # type: ignore[arg-type]


__all__ = [
    "BLOCK",
    "KeyResult",
    "KeySettings",
    "Keyer",
    "NoKeyColorWarning",
    "Plate",
    "default_thresholds",
    "estimate_key_color",
    "estimate_plate",
    "guided_refine",
    "hard_band_share",
    "key_frame",
    "luma_difference",
    "matte",
    "rgb_to_ycbcr",
    "sharpen_hard_edges",
    "temporal_smooth",
    "upsample_grid",
    "warm_up",
    "weighted_distance",
    "with_key",
]
