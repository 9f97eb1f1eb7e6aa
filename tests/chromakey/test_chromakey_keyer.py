"""The keyer against NumPy references, the truth of generated frames, and bad input."""

from __future__ import annotations

import itertools
import warnings

import numpy as np
import pytest

from cgvr.chromakey import synth
from cgvr.chromakey.keyer import (
    BLOCK,
    Keyer,
    KeySettings,
    NoKeyColorWarning,
    _pass_color,
    default_thresholds,
    estimate_key_color,
    estimate_plate,
    key_frame,
    rgb_to_ycbcr,
    temporal_smooth,
    upsample_grid,
    upsample_to,
)
from cgvr.chromakey.quality import sad
from cgvr.core.errors import InputError


def test_ycbcr_matches_the_bt601_definition() -> None:
    rgb = np.array([[255, 0, 0], [0, 255, 0], [0, 0, 255], [128, 128, 128]], np.float32)
    ycc = rgb_to_ycbcr(rgb)
    assert ycc[0] == pytest.approx([76.245, -43.02768, 127.5], abs=1e-3)
    assert ycc[1, 0] == pytest.approx(149.685, abs=1e-3)
    assert ycc[3, 1:] == pytest.approx([0, 0], abs=1e-3)  # grey has no chroma


def test_plate_upsampling_matches_the_bilinear_reference() -> None:
    rng = np.random.default_rng(2)
    grid = rng.uniform(0, 255, (5, 7, 3)).astype(np.float32)
    up = upsample_to(grid, 53, 37).astype(np.float32)
    err = np.abs(up - upsample_grid(grid, 53, 37))
    assert err.max() <= 1.5 and err.mean() < 0.5  # 8-bit rounding, fixed-point weights


def test_colour_kernel_unmixes_and_despills_like_the_formula() -> None:
    rng = np.random.default_rng(4)
    h, w = 20, 30
    frame = rng.integers(0, 256, (h, w, 3), dtype=np.uint8)
    B = rng.integers(0, 256, (h, w, 3), dtype=np.uint8)
    alpha = rng.uniform(0, 1, (h, w)).astype(np.float32)
    bg = rng.integers(0, 256, (h, w, 3), dtype=np.uint8)
    fg = np.empty((h, w, 3), np.uint8)
    out = np.empty((h, w, 3), np.uint8)
    _pass_color(frame, B, alpha, 1, 1, 1.0, bg, True, fg, out)
    P = np.clip(frame - (1 - alpha[..., None]) * B.astype(float), 0, 255 * alpha[..., None])
    P[..., 1] = np.minimum(P[..., 1], 0.5 * (P[..., 0] + P[..., 2]))  # "average" despill
    assert np.abs(fg.astype(float) - P).max() <= 1.01
    comp = np.clip(P + (1 - alpha[..., None]) * bg, 0, 255)
    assert np.abs(out.astype(float) - comp).max() <= 1.51


def test_key_colour_comes_from_the_border(visitor_frame) -> None:
    frame, _ = visitor_frame
    key, coverage = estimate_key_color(frame)
    plate = synth.plate_field(frame.shape[1], frame.shape[0])
    assert coverage > 0.9
    border_truth = np.median(
        np.concatenate([plate[:8].reshape(-1, 3), plate[-8:].reshape(-1, 3)]), axis=0
    )
    assert np.abs(key - border_truth).max() < 8


def test_clean_plate_follows_uneven_lighting(visitor_frame) -> None:
    frame, _ = visitor_frame
    h, w = frame.shape[:2]
    plate = estimate_plate(frame)
    truth = synth.plate_field(w, h)
    est = upsample_grid(plate.grid, w, h)
    # away from the visitor the plate is recovered to a few levels, though light varies by 30 %
    far = np.zeros((h, w), bool)
    far[:, : w // 4] = True
    far[:, -w // 4 :] = True
    assert np.abs(est[far] - truth[far]).mean() < 3.0
    assert truth[..., 1].max() - truth[..., 1].min() > 30
    assert 1.0 < plate.noise < 20.0


def test_matte_is_close_to_the_truth_on_the_generated_sample(visitor_frame) -> None:
    frame, truth = visitor_frame
    res = key_frame(frame)
    assert res.keyed and res.composite is None
    assert sad(res.alpha, truth) / truth.sum() * 1000 < 0.12  # < 12 % of the visitor's area
    assert np.abs(res.alpha - truth)[truth == 0].mean() < 0.01
    assert res.alpha[truth == 1].mean() > 0.97


def test_difference_method_is_a_usable_second_matte(visitor_frame) -> None:
    frame, truth = visitor_frame
    res = key_frame(frame, KeySettings(method="difference"))
    assert sad(res.alpha, truth) / truth.sum() * 1000 < 0.3
    assert res.alpha[truth == 1].mean() > 0.9


def test_user_similarity_overrides_the_measured_thresholds(visitor_frame) -> None:
    frame, _ = visitor_frame
    res = key_frame(frame, KeySettings(similarity=0.2, smoothness=0.1, unmix=False))
    assert res.t_lo == pytest.approx(51.0) and res.t_hi == pytest.approx(76.5)
    auto = key_frame(frame)
    assert (auto.t_lo, auto.t_hi) == pytest.approx(default_thresholds(auto.plate.noise))
    assert res.alpha.sum() < auto.alpha.sum()  # a wider similarity keys more away


def test_composite_over_a_background(visitor_frame) -> None:
    frame, truth = visitor_frame
    bg = np.zeros_like(frame)
    bg[..., 2] = 200
    res = key_frame(frame, background=bg)
    assert res.composite is not None
    # where the sheet was, the new background shows; no green is left anywhere strong
    assert np.abs(res.composite[truth == 0].astype(int) - bg[truth == 0]).mean() < 3
    g, r, b = (res.composite[..., i].astype(int) for i in (1, 0, 2))
    assert np.mean((g > r + 40) & (g > b + 40)) < 0.002


def test_despill_removes_green_from_the_edges(visitor_frame) -> None:
    frame, truth = visitor_frame
    edge = (truth > 0.3) & (truth < 1)
    spilled = key_frame(frame, KeySettings(despill="off")).foreground[edge].astype(float)
    clean = key_frame(frame).foreground[edge].astype(float)
    excess = lambda p: np.maximum(p[:, 1] - 0.5 * (p[:, 0] + p[:, 2]), 0).mean()  # noqa: E731
    assert excess(clean) < 0.05 * max(excess(spilled), 1e-6) + 0.5
    assert excess(spilled) > 2


def test_garbage_matte_erode_and_feather(visitor_frame) -> None:
    frame, _ = visitor_frame
    h, w = frame.shape[:2]
    base = key_frame(frame).alpha
    half = ((0, 0), (w / 2, 0), (w / 2, h), (0, h))
    left = key_frame(frame, KeySettings(garbage=half)).alpha
    assert left[:, w // 2 + 1 :].max() == 0 and left[:, : w // 2 - 1].sum() > 0
    eroded = key_frame(frame, KeySettings(erode=2)).alpha
    grown = key_frame(frame, KeySettings(erode=-2)).alpha
    assert eroded.sum() < base.sum() < grown.sum()
    soft = key_frame(frame, KeySettings(feather=3)).alpha
    n_soft = lambda a: int(((a > 0.05) & (a < 0.95)).sum())  # noqa: E731
    assert n_soft(soft) > 1.5 * n_soft(base)


def test_temporal_smoothing_calms_noise_but_follows_motion() -> None:
    v = synth.draw_visitor(320, 200, seed=2)
    frames = [synth.green_screen(v.rgb, v.alpha, seed=s, jpeg=None, noise=6) for s in range(6)]
    plain, smooth = Keyer(), Keyer(KeySettings(temporal=0.7))
    a_plain = [plain.key(f).alpha for f in frames]
    a_smooth = [smooth.key(f).alpha for f in frames]

    def flicker(seq: list[np.ndarray]) -> float:
        return float(np.mean([np.abs(b - a).mean() for a, b in itertools.pairwise(seq)]))

    assert flicker(a_smooth) < 0.8 * flicker(a_plain)
    # a big change (the visitor left) is followed at once, without a ghost
    prev = np.ones((10, 10), np.float32)
    assert temporal_smooth(prev, np.zeros((10, 10), np.float32), 0.9).max() < 1e-3


def test_no_green_warns_and_passes_the_frame_through() -> None:
    rng = np.random.default_rng(0)  # a beige gallery wall and a visitor, no sheet
    frame = np.clip(rng.normal((168, 150, 128), 6, (64, 96, 3)), 0, 255).astype(np.uint8)
    frame[20:60, 40:55] = (60, 40, 90)
    with pytest.warns(NoKeyColorWarning, match="no green"):
        res = Keyer().key(frame)
    assert not res.keyed and np.array_equal(res.foreground, frame)
    assert res.alpha.min() == 1.0


def test_given_key_colour_skips_the_estimate() -> None:
    frame = np.full((40, 60, 3), (200, 30, 30), np.uint8)  # a red sheet
    frame[10:30, 20:40] = (20, 20, 200)
    with warnings.catch_warnings():
        warnings.simplefilter("error", NoKeyColorWarning)
        res = Keyer(KeySettings(key_color=(200, 30, 30))).key(frame)
    assert res.alpha[15:25, 25:35].min() == 1.0 and res.alpha[:5].max() == 0.0


@pytest.mark.parametrize(
    ("settings", "message"),
    [
        (KeySettings(method="magic"), "method"),  # type: ignore[arg-type]
        (KeySettings(similarity=1.5), "similarity"),
        (KeySettings(spill=2.0), "spill"),
        (KeySettings(temporal=1.0), "temporal"),
        (KeySettings(garbage=((0, 0), (1, 1))), "three"),
        (KeySettings(key_color=(0, 300, 0)), "0–255"),
    ],
)
def test_bad_settings_say_what_is_wrong(settings: KeySettings, message: str) -> None:
    with pytest.raises(InputError, match=message):
        Keyer(settings)


def test_bad_frames_are_refused() -> None:
    with pytest.raises(InputError, match="RGB image"):
        key_frame(np.zeros((4, 4, 3), np.uint8))
    with pytest.raises(InputError, match="8-bit"):
        key_frame(np.zeros((20, 20, 3), np.float32))
    with pytest.raises(InputError, match="same size"):
        key_frame(np.zeros((20, 20, 3), np.uint8), background=np.zeros((10, 20, 3), np.uint8))


def test_block_grid_covers_odd_sizes() -> None:
    v = synth.draw_visitor(101, 67, seed=3)
    frame = synth.green_screen(v.rgb, v.alpha, jpeg=None)
    res = key_frame(frame)
    assert res.alpha.shape == (67, 101) and res.foreground.shape == (67, 101, 3)
    assert res.plate.grid.shape[:2] == (-(-67 // BLOCK), -(-101 // BLOCK))


# -- hard-edge sharpening ------------------------------------------------------------------


def _disc(n: int = 96, r: float = 24.0, ss: int = 8) -> np.ndarray:
    """An anti-aliased disc (area-sampled at ss×): a hard edge with its true coverage."""
    yy, xx = np.mgrid[0 : n * ss, 0 : n * ss]
    big = (((yy + 0.5) / ss - n / 2) ** 2 + ((xx + 0.5) / ss - n / 2) ** 2 <= r * r).astype(
        np.float32
    )
    return big.reshape(n, ss, n, ss).mean(axis=(1, 3))


def _chroma_blur(a: np.ndarray) -> np.ndarray:
    """What 4:2:0 does to an edge: 2×2 average, then linear upsampling back."""
    import cv2

    h, w = a.shape
    small = cv2.resize(a, (w // 2, h // 2), interpolation=cv2.INTER_AREA)
    return cv2.resize(small, (w, h), interpolation=cv2.INTER_LINEAR)


def test_sharpening_restores_a_hard_edge_blurred_by_chroma_subsampling() -> None:
    from cgvr.chromakey.keyer import sharpen_hard_edges

    truth = _disc()
    blurred = _chroma_blur(truth)
    sharp = sharpen_hard_edges(blurred)
    assert sad(sharp, truth) < 0.6 * sad(blurred, truth)
    # the outline does not move: the covered area stays the disc's (π r²) within 1 %
    assert sharp.sum() == pytest.approx(np.pi * 24.0**2, rel=0.01)
    assert blurred.sum() == pytest.approx(np.pi * 24.0**2, rel=0.01)


def test_sharpening_leaves_soft_edges_and_thin_strands_alone() -> None:
    from cgvr.chromakey.keyer import sharpen_hard_edges

    # a wide soft edge (fur, motion blur): 0 → 1 over 20 px
    ramp = np.tile(np.clip((np.arange(80, dtype=np.float32) - 30) / 20, 0, 1), (40, 1))
    assert np.array_equal(sharpen_hard_edges(ramp), ramp)
    # a hair strand, never opaque, on the clear sheet
    strand = np.zeros((40, 80), np.float32)
    strand[:, 40] = 0.3
    strand[:, 41] = 0.15
    assert np.array_equal(sharpen_hard_edges(strand), strand)
    # random fur-like texture next to the body: mixed pixels everywhere, untouched
    rng = np.random.default_rng(3)
    fur = rng.uniform(0.1, 0.9, (40, 80)).astype(np.float32)
    fur[:, :10] = 1.0
    fur[:, 70:] = 0.0
    assert np.array_equal(sharpen_hard_edges(fur), fur)


def _wide_blur(a: np.ndarray) -> np.ndarray:
    """A chroma band about as JPEG quality 70 leaves it: 4:2:0, then a Gaussian (σ 1.2 px)."""
    import cv2

    return cv2.GaussianBlur(_chroma_blur(a), (0, 0), 1.2)


def test_luma_judges_a_hard_edge_whose_chroma_band_is_too_wide() -> None:
    """A disc whose chroma matte is blurred over ~8 px (wider than the chroma-only test lets
    through) while its luma steps within a pixel: with the luma difference the edge is read
    as hard and sharpened; a disc whose *luma* is as soft (a real soft edge) is left alone."""
    from cgvr.chromakey.keyer import sharpen_hard_edges

    truth = _disc()
    blurred = _wide_blur(truth)
    assert np.array_equal(sharpen_hard_edges(blurred), blurred)  # too wide for chroma alone
    luma = (-80.0 * truth).astype(np.int16)  # a dark subject on the sheet: D = α·(F_Y - B_Y)
    sharp = sharpen_hard_edges(blurred, luma)
    assert sad(sharp, truth) < 0.6 * sad(blurred, truth)
    # the outline barely moves (a Gaussian pulls a curved edge's 0.5 crossing in a little)
    assert sharp.sum() == pytest.approx(np.pi * 24.0**2, rel=0.03)
    soft_luma = (-80.0 * blurred).astype(np.int16)  # luma as wide as chroma: a soft edge
    soft = sharpen_hard_edges(blurred, soft_luma)
    mixed = (blurred > 0.05) & (blurred < 0.95)
    assert np.abs(soft - blurred)[mixed].max() < 0.05


def test_faint_chroma_ringing_with_the_sheets_luma_is_cut() -> None:
    """Faint matte values 4–8 px beside a high-contrast opaque block (JPEG's chroma ringing)
    whose luma is the sheet's are capped at their luma-read alpha (0); a faint strand whose
    luma says it covers 20 % of the pixel keeps its value."""
    from cgvr.chromakey.keyer import sharpen_hard_edges

    a = np.zeros((60, 80), np.float32)
    a[:, :30] = 1.0
    a[:, 34:38] = 0.15  # ringing
    a[:, 40] = 0.2  # a strand
    luma = np.zeros(a.shape, np.int16)
    luma[:, :30] = -90
    luma[:, 40] = -18  # 0.2 × -90
    out = sharpen_hard_edges(a, luma)
    assert np.all(out[:, 34:38] == 0.0)
    assert np.allclose(out[:, 40], 0.2, atol=0.02)
    # without the luma nothing can tell them apart: both kept
    plain = sharpen_hard_edges(a)
    assert np.all(plain[:, 34:38] == 0.15) and np.all(plain[:, 40] == 0.2)


def test_the_chroma_band_is_measured_at_luma_hard_edges() -> None:
    """hard_band_share reads the chroma blur of the frame at the edges luma shows are hard:
    wider under a wider blur, the fixed limit where no edge is luma-hard (fur), and it
    grows with JPEG compression on keyed frames."""
    from cgvr.chromakey import synth
    from cgvr.chromakey.keyer import (
        HARD_BAND_MAX,
        Keyer,
        KeySettings,
        hard_band_share,
        key_frame,
    )

    truth = _disc()
    luma = (-80.0 * truth).astype(np.int16)
    narrow = hard_band_share(_chroma_blur(truth), luma)
    wide = hard_band_share(_wide_blur(truth), luma)
    assert narrow == HARD_BAND_MAX < wide
    assert hard_band_share(_wide_blur(truth), np.zeros_like(luma)) == HARD_BAND_MAX

    v = synth.draw_visitor(480, 300, seed=9)
    shares = []
    for q in (95, 80, 65):
        frame = synth.green_screen(v.rgb, v.alpha, seed=9, jpeg=q)
        k = Keyer(KeySettings())
        k.key(frame)
        shares.append(k._band_max)
    assert shares[0] < shares[1] < shares[2], shares
    assert key_frame(frame).alpha.shape == v.alpha.shape


def test_spill_on_an_opaque_rim_is_not_read_as_transparency(monkeypatch) -> None:
    """An opaque skin-coloured block whose outer 3 px carry bounce light from the sheet (20 %
    of the plate's colour added) on a flat sheet: the plain projection of C - B on F̂ - B
    reads the spill as transparency; solving for the spill term halves that error."""
    import cgvr.chromakey.keyer as keyer

    plate = np.array(synth.PLATE_RGB, np.float32)
    frame = np.empty((120, 200, 3), np.float32)
    frame[:] = plate
    skin = np.array((224, 178, 146), np.float32)
    frame[20:100, 50:150] = skin
    frame[20:100, 50:53] = np.minimum(skin + 0.2 * plate, 255)  # the spilled rim
    f8 = np.clip(frame + 0.5, 0, 255).astype(np.uint8)
    plain = KeySettings(sharpen=False)  # sharpening would hide the difference

    def rim_error() -> float:
        return float(1.0 - key_frame(f8, plain).alpha[30:90, 50:53].min())

    solved = rim_error()
    monkeypatch.setattr(keyer, "SPILL_RIDGE", 0.0)  # the plain projection
    projected = rim_error()
    assert projected > 0.04 and solved < 0.6 * projected, (solved, projected)


def test_a_stream_re_measures_the_plate_every_n_frames() -> None:
    # the same take twice: keyed every frame, and with the plate re-measured every 3rd frame;
    # then the light drops by a third at frame 4 (a lamp switched off)
    v = synth.draw_visitor(240, 150, seed=4)
    bright = synth.green_screen(v.rgb, v.alpha, seed=4)
    dim = synth.green_screen(v.rgb, v.alpha, plate_rgb=(32, 119, 48), seed=4)
    frames = [bright] * 4 + [dim] * 4
    every = Keyer(KeySettings(plate_every=1))
    third = Keyer(KeySettings(plate_every=3))
    got_every = [every.key(f) for f in frames]
    got_third = [third.key(f) for f in frames]
    # frames 0–3 share one sheet: a cached plate keys them exactly as a fresh one
    for a, b in zip(got_every[:4], got_third[:4], strict=True):
        assert np.array_equal(a.alpha, b.alpha)
    # frames 4 and 5 key the dim sheet against the bright plate (measured at frame 3) …
    assert got_third[4].plate is got_third[3].plate
    # … frame 6 re-measures it, and from then on it keys as well as keying every frame
    assert got_third[6].plate is not got_third[5].plate
    assert sad(got_third[7].alpha, v.alpha) == pytest.approx(sad(got_every[7].alpha, v.alpha))
    with pytest.raises(InputError, match="plate_every"):
        KeySettings(plate_every=0).checked()


@pytest.mark.parametrize("method", ["distance", "difference"])
def test_the_fused_last_pass_equals_the_separate_steps(method: str) -> None:
    # a garbage matte covering the whole frame changes nothing but forces the separate
    # steps (sharpen → garbage → temporal → colour); the default runs them as one pass
    frames, _ = synth.green_screen_sample(200, 120, frames=3, seed=2)
    bg = np.full_like(frames[0], 90)
    full = ((0, 0), (199, 0), (199, 119), (0, 119))
    fused = Keyer(KeySettings(method=method, temporal=0.5))
    steps = Keyer(KeySettings(method=method, temporal=0.5, garbage=full))
    for f in frames:
        a, b = fused.key(f, bg), steps.key(f, bg)
        # the same arithmetic, up to one float32 rounding (fastmath may fuse multiply-adds)
        assert np.abs(a.alpha - b.alpha).max() <= 2e-7
        for x, y in ((a.foreground, b.foreground), (a.composite, b.composite)):
            diff = np.abs(x.astype(int) - y.astype(int))
            assert diff.max() <= 1 and (diff > 0).mean() < 1e-3
