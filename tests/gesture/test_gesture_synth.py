"""Synthesis (§3.3.2): apexes on the accents, no pops at transitions, Eq. 1–2 bookkeeping
against a brute-force loop, determinism, rest at both ends, graceful gaps, bad input."""

from __future__ import annotations

import numpy as np
import pytest

from cgvr.core.errors import InputError
from cgvr.core.skeleton import world_positions
from cgvr.core.transforms import quat_angle, quat_slerp
from cgvr.gesture import (
    GraphParams,
    SynthesisParams,
    build_motion_graph,
    default_graph,
    generate_database,
    synthesize_from_accents,
    synthesize_gestures,
)

FPS = 30


def _accents(seed: int, duration: float, lo: float = 0.5, hi: float = 2.0) -> list:
    rng = np.random.default_rng(seed)
    out, t = [], 0.7
    while t < duration - 0.5:
        out.append((t, float(rng.uniform(0.1, 1.0))))
        t += rng.uniform(lo, hi)
    return out


@pytest.fixture(scope="module")
def anim():  # type: ignore[no-untyped-def]
    return synthesize_from_accents(default_graph(), _accents(3, 40.0), 40.0)


def _source_position(graph, node, pose: np.ndarray, lo: float, hi: float) -> float:  # type: ignore[no-untyped-def]
    """The fractional source frame (step 0.05) whose slerped pose best matches ``pose``."""
    m = graph.motions[node.source]
    arms = [graph.skeleton.index(n) for n in ("LeftArm", "LeftForeArm", "RightArm", "RightForeArm")]
    xs = np.arange(lo, hi, 0.05)
    i0 = np.floor(xs).astype(int)
    f = (xs - i0)[:, None]
    q = quat_slerp(m.rotations[i0][:, arms], m.rotations[i0 + 1][:, arms], f)
    d = np.sum(quat_angle(q, pose[arms][None]) ** 2, axis=1)
    return float(xs[np.argmin(d)])


def test_stroke_apexes_land_on_accent_minus_anticipation(anim) -> None:  # type: ignore[no-untyped-def]
    g = default_graph()
    assert len(anim.timeline) >= 15
    checked = 0
    for p in anim.timeline:
        lo, hi = (0.9, 1.1) if p.case == "only_stroke" else (0.8, 1.2)
        assert lo < p.warp < hi  # placed gestures are in bounds
        assert p.target_time == pytest.approx(p.accent_time - p.anticipation)
        assert -0.03 <= p.anticipation <= 0.22
        node = g.nodes[p.node]
        st = node.stroke
        scale = p.warp if p.case == "only_stroke" else 1.0  # source frames per output frame
        ft = p.target_time * FPS
        # independent of the bookkeeping: which source frame does the output show 1 and 2
        # frames before the target? The stroke moves fast there, so the match is sharp.
        for back in (1, 2):
            f = round(ft) - back
            if f - p.start_time * FPS < p.blend_frames + 1:
                continue  # inside the blend window
            x = _source_position(g, node, anim.motion.rotations[f], st.start, st.apex + 0.99)
            expected = st.apex - (ft - f) * scale
            assert abs(x - expected) <= 1.0, (p.gp, back, x, expected)
            checked += 1
    assert checked >= 20


def _hand_speed(motion) -> np.ndarray:  # type: ignore[no-untyped-def]
    sk = motion.skeleton
    hands = [sk.index("LeftHand"), sk.index("RightHand")]
    p = world_positions(motion)[:, hands]
    return np.linalg.norm(np.diff(p, axis=0), axis=-1).max(axis=1) * motion.fps


def _transition_speeds(graph, anim) -> tuple[np.ndarray, float, int]:  # type: ignore[no-untyped-def]
    """Hand speeds in every transition window of ``anim`` (each blend window, one frame either
    side, and every blend into rest) and the 95th percentile of the hand speed inside the
    source clips, both measured here from world positions."""
    src = [_hand_speed(m) for k, m in graph.motions.items() if k != "rest"]
    p95 = float(np.percentile(np.concatenate(src), 95))
    fps = graph.fps
    v = _hand_speed(anim.motion)
    frames: list[int] = []
    for p in anim.timeline:
        f0 = int(np.ceil((p.start_time - p.pad_frames / fps) * fps - 1e-6))
        frames += range(max(f0 - 1, 0), min(f0 + p.blend_frames, len(v)))
    for a, _ in anim.rests[1:]:  # into rest: the held pose blends to the rest pose
        f = int(np.ceil(a * fps))
        frames += range(max(f - 1, 0), min(f + round(0.6 * fps), len(v)))
    return v[np.array(frames, dtype=int)], p95, len(frames)


def test_no_pops_at_transitions(anim) -> None:  # type: ignore[no-untyped-def]
    """The issue's criterion, strictly: the hand speed at every frame of every transition is no
    higher than the 95th percentile of the hand speed inside the source clips."""
    g = default_graph()
    v, p95, n = _transition_speeds(g, anim)
    assert n > 100
    assert v.max() <= p95, (v.max(), p95, int((v > p95).sum()))
    assert g.stats["edges_unsafe"] >= 0 and g.stats["hand_speed_bound"] == pytest.approx(p95)


@pytest.mark.parametrize("seed", [4, 7])
def test_no_pops_for_other_accent_patterns(seed: int) -> None:
    g = default_graph()
    a = synthesize_from_accents(g, _accents(seed, 30.0, 0.4, 1.6), 30.0, SynthesisParams(seed=seed))
    v, p95, n = _transition_speeds(g, a)
    assert n > 60 and v.max() <= p95


def test_no_pops_on_the_real_cmu_clips(shared_data) -> None:  # type: ignore[no-untyped-def]
    """The same criterion on a graph of the real CMU clips (automatic annotation)."""
    from cgvr.gesture import load_database

    mocap = shared_data / "mocap"
    paths = [mocap / "cmu_18_08_explain_hand_gestures_excerpt_30fps.bvh", mocap / "141_16.bvh"]
    g = build_motion_graph([load_database(p) for p in paths], GraphParams(threshold=0.3))
    acc = _accents(11, 20.0, 0.6, 1.8)
    a = synthesize_from_accents(g, acc, 20.0, SynthesisParams(seed=2))
    assert len(a.timeline) >= 5
    v, p95, n = _transition_speeds(g, a)
    assert n > 30 and v.max() <= p95, (v.max(), p95)


def _brute_force(
    graph,
    cur: int,
    base: float,
    hold_room: float,
    prev_room: int,
    target: float,
    strength: float,
    duration: float,
    overlap: bool,
):  # type: ignore[no-untyped-def]
    """Eq. 1–2 for every successor, one at a time in plain Python."""
    dt = 1 / graph.fps
    lo_e, hi_e = graph.energy_range
    rest = graph.rest_index
    best = None
    rows = []
    for e in graph.successors(cur):
        if e.dst == rest:
            continue
        n = graph.nodes[e.dst]
        st = n.stroke
        pre, ap = st.start - n.start, st.apex - st.start
        lead = ap if n.only_stroke else pre + ap
        blend = e.blend_frames
        pad = max(e.pad_frames, blend - lead // 2)  # the first pose held inside the window
        seg0 = base - (blend if blend <= prev_room else 0) * dt if overlap else base
        earliest = seg0 + pad * dt
        mn, mx = (0.9, 1.1) if n.only_stroke else (0.8, 1.2)

        def warp(t0: float, n=n, ap=ap, pre=pre) -> float:  # type: ignore[no-untyped-def]
            num = ap * dt if n.only_stroke else pre * dt
            den = target - t0 if n.only_stroke else target - t0 - ap * dt
            if abs(den - num) < 1e-9:
                return 1.0
            if den <= 1e-9 or num <= 0:
                return float("inf")
            return num / den

        natural = target - lead * dt
        if not overlap:
            t0 = min(max(natural, earliest), earliest + hold_room)
        elif natural > earliest and not mn < warp(earliest) < mx:  # hold after the end
            t0 = min(max(natural, base + pad * dt), base + pad * dt + hold_room)
        else:
            t0 = earliest
        w = warp(t0)
        c_time = (w - mn) / (mx - mn) if mn < w < mx else 10.0
        wf = w if np.isfinite(w) and w > 0 else 1.0
        if n.only_stroke:  # recomputed after warping: energy ~ speed^2 ~ w^2, log min-max
            s = (np.log(n.energy * wf * wf) - np.log(lo_e)) / (np.log(hi_e) - np.log(lo_e))
            s = min(max(s, 0.0), 1.0)
        else:
            s = n.strength
        c_emph = abs(strength - s)
        length = (
            (st.end - st.start) * dt / wf
            if n.only_stroke
            else ((n.end - n.start - (st.end - st.start)) * dt / wf + (st.end - st.start) * dt)
        )
        back = graph.edge(e.dst, rest)
        into_rest = back.blend_frames if back else round(graph.params.max_blend * graph.fps)
        ok = mn < w < mx and t0 + length + into_rest * dt <= duration + 1e-9
        row = (e.weight + c_emph + c_time, n.name, w, e.weight, c_emph, c_time, t0)
        rows.append(row)
        if ok and (best is None or row[0] < best[0]):
            best = row
    return best, rows


def test_cost_bookkeeping_matches_a_brute_force_evaluation() -> None:
    db = generate_database("neutral", 16.0, seed=21)
    g = build_motion_graph([db], GraphParams(threshold=0.3))
    params = SynthesisParams(seed=5)
    acc = [(1.4, 0.7), (2.9, 0.3)]
    anim = synthesize_from_accents(g, acc, 8.0, params)
    antic = np.random.default_rng(5).uniform(-0.03, 0.22, size=2)
    first = anim.timeline[0]
    best, rows = _brute_force(g, g.rest_index, 0.0, np.inf, 10**6, 1.4 - antic[0], 0.7, 8.0, False)
    assert len(rows) == first.candidates
    assert best[1] == first.gp
    assert first.warp == pytest.approx(best[2])
    assert (first.cost_smooth, first.cost_emphasis, first.cost_time) == pytest.approx(best[3:6])
    assert first.start_time == pytest.approx(best[6])
    assert first.cost == pytest.approx(min(r[0] for r in rows if r[1] == best[1]))
    second = anim.timeline[1]
    if not second.via_rest:  # from a GP: start–end blending, a hold of up to max_hold
        frames = round((first.end_time - first.start_time) * g.fps)
        room = frames - max(first.blend_frames - first.pad_frames, 0)
        best2, _ = _brute_force(
            g, first.node, first.end_time, params.max_hold, room, 2.9 - antic[1], 0.3, 8.0, True
        )
        assert best2[1] == second.gp
        assert (second.cost_smooth, second.cost_emphasis, second.cost_time) == pytest.approx(
            best2[3:6]
        )


def test_deviation_time_cost_prefers_unwarped_gestures() -> None:
    g = default_graph()
    acc = _accents(6, 30.0)
    paper = synthesize_from_accents(g, acc, 30.0)
    dev = synthesize_from_accents(g, acc, 30.0, SynthesisParams(time_cost="deviation"))
    for p in dev.timeline:
        lo, hi = (0.9, 1.1) if p.case == "only_stroke" else (0.8, 1.2)
        assert p.cost_time == pytest.approx(abs(p.warp - 1) / max(1 - lo, hi - 1))
    for p in paper.timeline:
        lo, hi = (0.9, 1.1) if p.case == "only_stroke" else (0.8, 1.2)
        assert p.cost_time == pytest.approx((p.warp - lo) / (hi - lo))
    mean = lambda a: np.mean([abs(p.warp - 1) for p in a.timeline])  # noqa: E731
    assert mean(dev) <= mean(paper)


def test_deterministic_for_a_seed() -> None:
    g = default_graph()
    acc = _accents(9, 15.0)
    a = synthesize_from_accents(g, acc, 15.0, SynthesisParams(seed=4))
    b = synthesize_from_accents(g, acc, 15.0, SynthesisParams(seed=4))
    c = synthesize_from_accents(g, acc, 15.0, SynthesisParams(seed=5))
    assert np.array_equal(a.motion.rotations, b.motion.rotations)
    assert a.timeline_dict() == b.timeline_dict()
    assert [p.anticipation for p in a.timeline] != [p.anticipation for p in c.timeline]


def _rest_at(g, frames: np.ndarray) -> np.ndarray:  # type: ignore[no-untyped-def]
    """The rest clip (the idle loop) at output frames ``frames``."""
    rest = g.motions["rest"].rotations
    return rest[np.mod(frames, len(rest))]


def test_starts_and_ends_at_rest_and_lasts_the_audio(anim) -> None:  # type: ignore[no-untyped-def]
    g = default_graph()
    m = anim.motion
    assert m.num_frames == round(40.0 * FPS) and m.fps == pytest.approx(FPS)
    ends = np.array([0, m.num_frames - 1])
    assert quat_angle(m.rotations[ends], _rest_at(g, ends)).max() < 1e-9
    assert m.skeleton is g.skeleton
    tl = anim.timeline_dict()
    need = {
        "accent_time",
        "accent_strength",
        "apex_time",
        "gp",
        "case",
        "warp",
        "cost_smooth",
        "cost_emphasis",
        "cost_time",
    }
    assert all(need <= set(x) for x in tl["gestures"])
    assert {x["case"] for x in tl["gestures"]} <= {"only_stroke", "gestural_phrase"}


def test_no_accents_is_rest_or_idle_not_an_error() -> None:
    g = default_graph()
    a = synthesize_from_accents(g, [], 3.0)
    assert a.timeline == [] and a.skipped == []
    assert a.motion.num_frames == 90
    frames = np.arange(90)
    assert quat_angle(a.motion.rotations, _rest_at(g, frames)).max() < 1e-9
    # the default rest is an idle loop: it moves a little (not a frozen pose), never much
    head = g.skeleton.index("Head")
    sway = np.degrees(quat_angle(a.motion.rotations[:, head], a.motion.rotations[:1, head]))
    assert 0.05 < sway.max() < 5.0


def test_accents_too_close_skip_the_weaker_and_say_why() -> None:
    g = default_graph()
    a = synthesize_from_accents(g, [(2.0, 0.3), (2.12, 0.9), (2.2, 0.5)], 5.0)
    assert len(a.timeline) == 1 and a.timeline[0].accent_time == 2.12
    reasons = {s["accent_time"]: s["reason"] for s in a.skipped}
    assert set(reasons) == {2.0, 2.2}
    assert "weaker" in reasons[2.0] and "too close" in reasons[2.2]


def test_distant_accents_go_through_rest_or_holds() -> None:
    g = default_graph()
    a = synthesize_from_accents(g, [(1.0, 0.5), (9.0, 0.5), (17.0, 0.8)], 20.0)
    assert len(a.timeline) == 3 and not a.skipped
    assert len(a.rests) >= 3  # start, between, end


def test_gesture_emphasis_raises_or_lowers_chosen_strengths() -> None:
    g = default_graph()
    acc = [(t, 0.5) for t, _ in _accents(2, 30.0)]
    hi = synthesize_from_accents(g, acc, 30.0, SynthesisParams(gesture_emphasis=1.0))
    lo = synthesize_from_accents(g, acc, 30.0, SynthesisParams(gesture_emphasis=-1.0))
    assert all(p.accent_strength == 1.0 for p in hi.timeline)
    assert all(p.accent_strength == 0.0 for p in lo.timeline)
    assert (
        np.mean([p.gp_strength for p in hi.timeline])
        > np.mean([p.gp_strength for p in lo.timeline]) + 0.2
    )


def test_from_a_speech_analysis() -> None:
    from cgvr.speech import analyze, synthesize

    syn = synthesize("Listen to me, this is really important, and we will do it together.")
    analysis = analyze(syn.audio, None, sample_rate=syn.sample_rate, recognize=False)
    assert analysis.accents
    a = synthesize_gestures(default_graph(), analysis)
    assert a.duration == pytest.approx(analysis.duration)
    assert a.motion.num_frames == round(analysis.duration * FPS)
    assert len(a.timeline) + len(a.skipped) == len(analysis.accents)
    assert len(a.timeline) >= 1


@pytest.mark.parametrize(
    "kwargs",
    [
        {"gesture_emphasis": 1.5},
        {"anticipation": (0.3, 0.1)},
        {"phrase_warp": (1.1, 1.2)},
        {"penalty": 0},
    ],
)
def test_bad_parameters(kwargs: dict) -> None:
    with pytest.raises(InputError):
        SynthesisParams(**kwargs)


def test_bad_accents_and_duration() -> None:
    g = default_graph()
    with pytest.raises(InputError, match="duration"):
        synthesize_from_accents(g, [(1.0, 0.5)], 0.0)
    with pytest.raises(InputError, match="finite"):
        synthesize_from_accents(g, [(float("nan"), 0.5)], 3.0)
    with pytest.raises(InputError, match="SpeechAnalysis"):
        synthesize_gestures(g, object())
    out = synthesize_from_accents(g, [(9.0, 0.5)], 3.0)  # outside the audio: reported
    assert out.skipped[0]["reason"] == "outside the audio"


def test_gesture_emphasis_raises_the_chosen_stroke_strength() -> None:
    """−0.8 < 0 < +0.8 in mean chosen GP strength, and a rank correlation ≥ 0.9 between the
    slider and that mean over the whole range (strict monotonicity is not what Eq. 1's greedy
    walk gives, see SynthesisParams)."""
    from scipy.stats import spearmanr

    g = default_graph()
    acc = _accents(1, 30.0)
    levels = np.linspace(-1, 1, 9)
    mean = []
    for e in levels:
        a = synthesize_from_accents(g, acc, 30.0, SynthesisParams(gesture_emphasis=float(e)))
        mean.append(np.mean([p.gp_strength for p in a.timeline]))
        for p in a.timeline:  # the paper's slider: accent strength + emphasis, clipped to [0, 1]
            raw = next(s for t, s in acc if t == p.accent_time)
            assert p.accent_strength == pytest.approx(min(max(raw + e, 0.0), 1.0))
    at = dict(zip(np.round(levels, 2).tolist(), mean, strict=True))
    assert at[-0.75] < at[0.0] < at[0.75]
    assert spearmanr(levels, mean).statistic >= 0.9
