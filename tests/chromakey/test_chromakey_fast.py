"""The per-frame pipeline's fast paths against plain references: the classify pass (classes
and the runs it lets later passes skip), the luma-guided refinement of the band against a
brute-force guided filter, and a stream keyed with skipped runs equal to one without."""

from __future__ import annotations

import numpy as np
import pytest

import cgvr.chromakey.keyer as keyer
from cgvr.chromakey import synth
from cgvr.chromakey.keyer import (
    GUIDE_EPS,
    GUIDE_R,
    LUMA_WEIGHT,
    SPAN,
    Keyer,
    KeySettings,
    _pass_classify,
    guided_refine,
    weighted_distance,
)


def test_classify_pass_equals_thresholding_the_numpy_distance() -> None:
    rng = np.random.default_rng(7)
    h, w = 41, 70  # not a multiple of SPAN: the last run is short
    frame = rng.integers(0, 256, (h, w, 3), dtype=np.uint8)
    plate = rng.integers(0, 256, (h, w, 3), dtype=np.uint8)
    plate[:, :35] = frame[:, :35]  # a sheet half: class 0 there
    t_lo, t_hi = 20.0, 60.0
    cls = np.empty((h, w), np.uint8)
    spans = np.empty((h, -(-w // SPAN)), np.uint8)
    dl = np.empty((h, w), np.int16)
    _pass_classify(
        frame.reshape(h, -1), plate.reshape(h, -1), np.float32(LUMA_WEIGHT),
        np.float32(t_lo**2), np.float32(t_hi**2), cls, spans, dl,
    )  # fmt: skip
    d = weighted_distance(frame, plate)
    ref = (d > t_lo).astype(np.uint8) + (d >= t_hi)
    near = (np.abs(d - t_lo) < 1e-3) | (np.abs(d - t_hi) < 1e-3)  # float32 rounding
    assert np.array_equal(cls[~near], ref[~near])
    for s in range(spans.shape[1]):
        assert np.array_equal(spans[:, s], cls[:, s * SPAN : (s + 1) * SPAN].max(axis=1))
    assert (spans[:, :2] == 0).all() and (spans[:, -1] > 0).all()


def _guided_reference(a: np.ndarray, luma: np.ndarray, r: int, eps: float) -> np.ndarray:
    """He et al.'s guided filter, one window per mixed pixel, in float64 by brute force."""
    h, w = a.shape
    out = a.astype(np.float64).copy()
    for y in range(h):
        for x in range(w):
            if not 0 < a[y, x] < 1:
                continue
            win = (slice(max(0, y - r), y + r + 1), slice(max(0, x - r), x + r + 1))
            i, p = luma[win].astype(np.float64), a[win].astype(np.float64)
            var = i.var()
            k = ((i * p).mean() - i.mean() * p.mean()) / (var + eps)
            q = p.mean() + k * (luma[y, x] - i.mean())
            c = var / (var + eps)
            out[y, x] = np.clip(c * q + (1 - c) * a[y, x], 0, 1)
    return out


def test_guided_refinement_equals_the_brute_force_filter(monkeypatch) -> None:
    rng = np.random.default_rng(5)
    h, w = 30, 40
    # a dark subject on a bright sheet, its matte blurred as 4:2:0 chroma would blur it
    truth = np.zeros((h, w), np.float32)
    truth[:, 18:] = 1.0
    frame = np.empty((h, w, 3), np.uint8)
    frame[:] = (50, 180, 70)
    frame[:, 18:] = (60, 50, 40)
    frame = np.clip(frame + rng.normal(0, 2, frame.shape), 0, 255).astype(np.uint8)
    blurred = truth.copy()
    blurred[:, 15:21] = np.linspace(0.1, 0.9, 6, dtype=np.float32)
    monkeypatch.setattr(keyer, "GUIDE_LOW", 0.0)  # the plain filter: no wide window
    monkeypatch.setattr(keyer, "GUIDE_CLIP", 0.0)
    got = guided_refine(blurred, frame)
    import cv2

    luma = cv2.cvtColor(frame, cv2.COLOR_RGB2GRAY)
    ref = _guided_reference(blurred, luma, GUIDE_R, GUIDE_EPS)
    assert np.abs(got - ref).max() < 1e-3
    # and it does its job: the luma step brings the blurred ramp back toward the edge
    assert np.abs(got - truth).sum() < 0.8 * np.abs(blurred - truth).sum()


def test_guided_refinement_keeps_a_chroma_only_edge() -> None:
    # a green-ish subject as bright as the sheet: luma is flat, the matte is kept as it is
    h, w = 20, 30
    frame = np.full((h, w, 3), (60, 170, 80), np.uint8)
    frame[:, 15:] = (150, 132, 40)
    lum = frame.astype(np.float32) @ np.array([0.299, 0.587, 0.114], np.float32)
    assert np.ptp(lum) < 1
    a = np.zeros((h, w), np.float32)
    a[:, 13:17] = (0.2, 0.4, 0.6, 0.8)
    a[:, 17:] = 1
    assert np.abs(guided_refine(a, frame) - a).max() < 0.05


@pytest.mark.parametrize("temporal", [0.0, 0.5])
def test_skipped_runs_key_a_stream_as_the_full_passes_do(temporal: float) -> None:
    """A waving visitor: every run marked skippable (sheet now, clear before) keyed as the
    separate full-frame steps key it (a garbage matte over the whole frame forces them)."""
    frames, _ = synth.green_screen_sample(320, 200, frames=4, seed=3)
    bg = np.full_like(frames[0], 77)
    full = ((0, 0), (319, 0), (319, 199), (0, 199))
    fast = Keyer(KeySettings(temporal=temporal))
    steps = Keyer(KeySettings(temporal=temporal, garbage=full))
    for f in frames:
        a, b = fast.key(f, bg), steps.key(f, bg)
        assert np.abs(a.alpha - b.alpha).max() <= 2e-7
        assert np.abs(a.composite.astype(int) - b.composite).max() <= 1
        sheet = a.alpha == 0
        assert sheet.mean() > 0.5 and np.array_equal(a.composite[sheet], bg[sheet])
        assert not a.foreground[sheet].any()
