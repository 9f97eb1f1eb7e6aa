"""Matte quality against the true alpha, side by side with the real FFmpeg ``chromakey`` +
``despill`` at its best sweep settings (per image and metric), on green-screen frames made
from known-alpha foregrounds with uneven light, spill, noise and JPEG."""

from __future__ import annotations

import numpy as np
import pytest
from scipy import ndimage

from cgvr.chromakey import synth
from cgvr.chromakey.keyer import KeySettings, key_frame
from cgvr.chromakey.quality import (
    ffmpeg_best,
    ffmpeg_chromakey,
    gradient_error,
    mse,
    sad,
    scores,
)

SIMS = (0.04, 0.06, 0.08, 0.1, 0.13, 0.18, 0.25)
BLENDS = (0.0, 0.02, 0.05, 0.1, 0.18)


def test_metrics_against_brute_force() -> None:
    rng = np.random.default_rng(0)
    a, t = rng.uniform(0, 1, (30, 40)), rng.uniform(0, 1, (30, 40))
    assert sad(a, t) == pytest.approx(
        sum(abs(x - y) for x, y in zip(a.ravel(), t.ravel(), strict=True)) / 1000
    )
    assert mse(a, t) == pytest.approx(
        np.mean([(x - y) ** 2 for x, y in zip(a.ravel(), t.ravel(), strict=True)])
    )
    assert gradient_error(t, t) == 0.0
    # the gradient magnitude is scipy's Gaussian-derivative one (σ = 1.4)
    from cgvr.chromakey.quality import _grad_mag

    img = ndimage.gaussian_filter(rng.uniform(0, 1, (60, 70)), 2)
    ref = ndimage.gaussian_gradient_magnitude(img, 1.4, mode="nearest")
    assert np.allclose(_grad_mag(img)[8:-8, 8:-8], ref[8:-8, 8:-8], atol=1e-3)
    assert gradient_error(img, np.zeros_like(img)) == pytest.approx(
        (_grad_mag(img) ** 2).sum() / 1000
    )


def test_ffmpeg_anchor_runs_one_process_per_sweep(visitor_frame) -> None:
    frame, truth = visitor_frame
    alphas = ffmpeg_chromakey(frame, synth.PLATE_RGB, [(0.01, 0.0), (0.3, 0.1)])
    assert len(alphas) == 2 and alphas[0].shape == truth.shape
    assert alphas[0].mean() > alphas[1].mean()  # a wider similarity keys more away


@pytest.fixture(scope="module")
def hard_cases(lemur) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    fg, a = lemur
    f2, a2 = synth.add_greenish_object(fg, a)
    v = synth.draw_visitor(480, 300, greenish=True, seed=2)
    return {
        "lemur, dim uneven light": (synth.green_screen(fg, a, lighting=0.55, noise=4, seed=5), a),
        "lemur, holding green-ish things": (synth.green_screen(f2, a2, seed=6), a2),
        "visitor, green-ish scarf and bag": (synth.green_screen(v.rgb, v.alpha, seed=2), v.alpha),
    }


def test_automatic_matte_beats_ffmpeg_at_its_best(hard_cases) -> None:
    for name, (frame, truth) in hard_cases.items():
        ours = scores(key_frame(frame).alpha, truth)
        best = ffmpeg_best(frame, truth, synth.PLATE_RGB, SIMS, BLENDS).best
        for metric in ("sad", "mse", "gradient"):
            assert ours[metric] < 0.9 * best[metric], (name, metric, ours, best)


def test_hard_edged_visitor_not_seen_in_tuning_beats_ffmpeg() -> None:
    # a visitor (seed) the settings were not tuned on: hard, anti-aliased outlines through a
    # 4:2:0 JPEG, where a binary key has the advantage on SAD
    v = synth.draw_visitor(480, 300, seed=21)
    frame = synth.green_screen(v.rgb, v.alpha, seed=21)
    ours = scores(key_frame(frame).alpha, v.alpha)
    # the part of the sweep where FFmpeg's best lies on these frames (a 720p sweep is slow)
    best = ffmpeg_best(frame, v.alpha, synth.PLATE_RGB, SIMS[1:5], BLENDS[:4]).best
    for metric in ("sad", "mse", "gradient"):
        assert ours[metric] < 0.95 * best[metric], (metric, ours, best)


def test_what_closes_the_gap_on_hard_edges(visitor_frame, monkeypatch) -> None:
    """Each of the two mechanisms lowers SAD against the truth on its own cause."""
    import cgvr.chromakey.keyer as keyer

    frame, truth = visitor_frame
    both = sad(key_frame(frame).alpha, truth)
    no_sharpen = sad(key_frame(frame, KeySettings(sharpen=False)).alpha, truth)
    monkeypatch.setattr(keyer, "SPILL_RIDGE", 0.0)  # 0 = the plain projection
    no_spill = sad(key_frame(frame).alpha, truth)
    assert both < 0.8 * no_sharpen, (both, no_sharpen)
    assert both < 0.97 * no_spill, (both, no_spill)


def test_a_fixed_threshold_key_fails_on_green_ish_subjects(hard_cases) -> None:
    frame, truth = hard_cases["lemur, holding green-ish things"]
    fixed = ffmpeg_chromakey(frame, synth.PLATE_RGB, [(0.1, 0.05)])[0]
    ours = key_frame(frame).alpha
    assert sad(fixed, truth) > 4 * sad(ours, truth)


def test_a_1280x720_visitor_beats_ffmpeg() -> None:
    """The condition that lost SAD before the band's luma-guided refinement: a 720p frame
    (a wider spill rim, 4:2:0 blur on long outlines and hair). A visitor not seen in tuning."""
    v = synth.draw_visitor(1280, 720, seed=21)
    frame = synth.green_screen(v.rgb, v.alpha, seed=21)
    ours = scores(key_frame(frame).alpha, v.alpha)
    # the part of the sweep where FFmpeg's best lies on these frames (a 720p sweep is slow)
    best = ffmpeg_best(frame, v.alpha, synth.PLATE_RGB, SIMS[1:5], BLENDS[:4]).best
    for metric in ("sad", "mse", "gradient"):
        assert ours[metric] < 0.95 * best[metric], (metric, ours, best)


def test_jpeg_quality_70_beats_ffmpeg_on_every_metric() -> None:
    """JPEG quality 70 rings chroma several pixels beside edges and blurs it over a wider
    band than the frame's 4:2:0 alone: the edges are judged from luma, the chroma-only ones
    against the band the frame's own hard edges show (a visitor not seen in tuning)."""
    v = synth.draw_visitor(640, 400, seed=21)
    frame = synth.green_screen(v.rgb, v.alpha, seed=21, jpeg=70)
    ours = scores(key_frame(frame).alpha, v.alpha)
    off = scores(key_frame(frame, KeySettings(guided=False)).alpha, v.alpha)
    best = ffmpeg_best(frame, v.alpha, synth.PLATE_RGB, SIMS, BLENDS).best
    for metric in ("sad", "mse", "gradient"):
        assert ours[metric] < 0.95 * best[metric], (metric, ours, best)
    assert ours["sad"] < 0.9 * off["sad"], (ours, off)


def test_what_wins_jpeg_each_mechanism_on_its_own(monkeypatch) -> None:
    """The three luma-read mechanisms of the sharpening each lower SAD on a JPEG 70 frame:
    luma-judged hard edges, the faint-value cap, and the frame's measured chroma band."""
    import cgvr.chromakey.keyer as keyer

    v = synth.draw_visitor(640, 400, seed=33)
    frame = synth.green_screen(v.rgb, v.alpha, seed=33, jpeg=70)
    both = sad(key_frame(frame).alpha, v.alpha)
    for name, value in (
        ("LUMA_EDGE_CONTRAST", 1e9),  # luma never judges an edge (nor measures the band)
        ("FAINT_MAX", 0.0),  # no faint value is capped
        ("BAND_MIN_SHARE", 2.0),  # the band is never measured: the fixed limit
    ):
        with monkeypatch.context() as m:
            m.setattr(keyer, name, value)
            without = sad(key_frame(frame).alpha, v.alpha)
        assert both < 0.95 * without, (name, both, without)
