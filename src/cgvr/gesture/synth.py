"""Speech-driven gesture synthesis (BodySpeech §3.3.2, Fig. 6, Eqs. 1–2).

The walk starts at the rest node and takes the pitch accents in order. For each accent it draws
an anticipation ``T_a`` in [-0.03, 0.22] s (seeded) and evaluates the GPs one edge away from the
current node (a breadth-first search: when none of them fits the warp bounds it looks two edges
away, through the rest node, which can be held as long as needed). Each candidate is warped so
that its stroke apex lands on ``t - T_a``: an "only stroke" GP warps its stroke, a "gestural
phrase" only its non-stroke phases (the stroke keeps its timing), by the warping factor
``w = original length / target length``; its cost is Eq. 1,
``C = C_smooth (edge weight) + C_emphasis (|accent strength - GP strength|) + C_time`` with
Eq. 2 ``C_time = w' if min < w < max else p`` (``w'`` = ``w`` mapped from [min, max] to [0, 1];
0.8–1.2 for gestural phrases, 0.9–1.1 for only strokes, p = 10); an only-stroke GP's strength is
recomputed after warping (its kinetic energy scales with ``w²``). The cheapest is concatenated
to the previous by linear blending over the edge's blend length with the start–end scheme
(slerp of every joint's rotation) — over the previous clip's last L frames, or, when the warp
cannot reach the accent and the previous pose must be held, from that held pose; the next GP's
first pose held for the edge's pad frames (both as the graph checked them for pops). Accents
too close for any GP skip the weaker of the two,
long gaps go through rest, and the animation ends at rest; what was skipped is reported.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import asdict, dataclass, field

import numpy as np

from cgvr.core.errors import InputError
from cgvr.core.progress import ProgressFn, report
from cgvr.core.skeleton import Motion
from cgvr.core.transforms import FloatArray, quat_slerp
from cgvr.gesture.annotate import normalize_energy
from cgvr.gesture.graph import MotionGraph

CASES = ("only_stroke", "gestural_phrase")


@dataclass(frozen=True)
class SynthesisParams:
    """Parameters of the synthesis (defaults are the paper's).

    * ``gesture_emphasis`` — added to every accent strength, in [-1, 1] (the paper's slider,
      §4: the result clipped to [0, 1]). Each accent's target strength is monotone in it, but
      the chosen strokes are not, strictly: selection is greedy along the walk (Eq. 1 also
      weighs the edge and the warp), so a stronger GP chosen for one accent changes the current
      node, the timing and hence the candidates of every later accent (and which accents are
      skipped). The mean chosen stroke strength rises with the emphasis (rank correlation
      ≥ 0.9 over the slider, tested), with small dips where accents saturate at 1;
    * ``seed`` — of the anticipation draws (the result is deterministic for a seed);
    * ``anticipation`` — the window of ``T_a`` (s);
    * ``penalty`` — ``p`` of Eq. 2;
    * ``phrase_warp``/``stroke_warp`` — (min, max) of ``w`` for the two cases;
    * ``rest_hold`` — the shortest stay at rest between two gestures (s);
    * ``via_rest`` — let the search go through the rest node when no direct candidate fits;
    * ``max_hold`` — how long the end pose of a GP may be held before the next one (s);
    * ``retract_time`` — blend to rest where the graph has no edge to it (s);
    * ``time_cost`` — ``"paper"``: Eq. 2's ``w'``, ``w`` mapped linearly from [min, max] to
      [0, 1] (so slowing down is cheaper than speeding up); ``"deviation"``: ``|w - 1|`` scaled
      by the wider side of the bounds (no warp costs 0).
    """

    gesture_emphasis: float = 0.0
    seed: int = 0
    anticipation: tuple[float, float] = (-0.03, 0.22)
    penalty: float = 10.0
    phrase_warp: tuple[float, float] = (0.8, 1.2)
    stroke_warp: tuple[float, float] = (0.9, 1.1)
    rest_hold: float = 0.2
    via_rest: bool = True
    max_hold: float = 0.8
    retract_time: float = 0.6
    time_cost: str = "paper"

    def __post_init__(self) -> None:
        e = float(self.gesture_emphasis)
        if not (np.isfinite(e) and -1.0 <= e <= 1.0):
            raise InputError(f"gesture emphasis must be in [-1, 1], got {self.gesture_emphasis}")
        lo, hi = self.anticipation
        if not lo <= hi:
            raise InputError(
                f"anticipation window must be (min, max) with min <= max, got {lo, hi}"
            )
        for name in ("phrase_warp", "stroke_warp"):
            a, b = getattr(self, name)
            if not 0 < a < 1 < b:
                raise InputError(f"{name} must be (min, max) with 0 < min < 1 < max, got {a, b}")
        if self.penalty <= 0 or self.rest_hold < 0 or self.max_hold < 0:
            raise InputError("penalty must be > 0; rest_hold and max_hold >= 0")
        if self.retract_time <= 0:
            raise InputError("retract_time must be > 0")
        if self.time_cost not in ("paper", "deviation"):
            raise InputError(f"time_cost must be 'paper' or 'deviation', got {self.time_cost!r}")

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass
class PlacedGesture:
    """One GP placed on the timeline, with what the selection computed for it."""

    accent_time: float
    accent_strength: float  # the accent's strength after the gesture emphasis
    apex_time: float
    gp: str
    case: str
    warp: float
    cost_smooth: float
    cost_emphasis: float
    cost_time: float
    start_time: float
    end_time: float
    blend_frames: int
    anticipation: float = 0.0
    target_time: float = 0.0  # accent_time - anticipation
    gp_strength: float = 0.0  # after warping for only strokes
    node: int = -1
    via_rest: bool = False
    candidates: int = 0
    hold_before: float = 0.0  # seconds the previous pose was held before this GP
    pad_frames: int = 0  # frames of this GP's first pose held inside the blend window

    @property
    def cost(self) -> float:
        return self.cost_smooth + self.cost_emphasis + self.cost_time

    def to_dict(self) -> dict:
        d = {k: (round(v, 5) if isinstance(v, float) else v) for k, v in asdict(self).items()}
        d["cost"] = round(self.cost, 5)
        return d


@dataclass
class GestureAnimation:
    """The synthesized body motion and its timeline."""

    motion: Motion
    timeline: list[PlacedGesture]
    skipped: list[dict]
    duration: float = 0.0
    rests: list[tuple[float, float]] = field(default_factory=list)
    params: SynthesisParams = field(default_factory=SynthesisParams)

    def timeline_dict(self) -> dict:
        """JSON-ready: one entry per placed gesture, the skipped accents, the rest stretches."""
        return {
            "duration": round(self.duration, 4),
            "fps": round(self.motion.fps, 6),
            "frames": self.motion.num_frames,
            "params": self.params.to_dict(),
            "gestures": [g.to_dict() for g in self.timeline],
            "skipped": self.skipped,
            "rests": [[round(a, 4), round(b, 4)] for a, b in self.rests],
        }


# ----------------------------------------------------------------------------- node tables


@dataclass
class _Tables:
    start: np.ndarray
    end: np.ndarray
    pre: np.ndarray  # frames before the stroke
    apex: np.ndarray  # apex offset inside the stroke (frames)
    slen: np.ndarray
    post: np.ndarray
    only: np.ndarray
    strength: np.ndarray
    energy: np.ndarray
    rest_blend: np.ndarray  # blend frames of node -> rest (max_blend where there is no edge)
    succ_ptr: np.ndarray
    succ_dst: np.ndarray
    succ_w: np.ndarray
    succ_blend: np.ndarray
    succ_pad: np.ndarray


def _tables(graph: MotionGraph) -> _Tables:
    cached = graph.__dict__.get("_synth_tables")
    if cached is not None and cached[0] == len(graph.edges):
        return cached[1]
    n = len(graph.nodes)
    start = np.array([x.start for x in graph.nodes])
    end = np.array([x.end for x in graph.nodes])
    pre, apex, slen, post = (np.zeros(n, dtype=np.int64) for _ in range(4))
    for k, x in enumerate(graph.nodes):
        s = x.stroke
        if s is None:
            continue
        pre[k] = s.start - x.start
        apex[k] = (s.apex if s.apex is not None else s.end - 1) - s.start
        slen[k] = s.end - s.start
        post[k] = x.end - s.end
    only = np.array([x.only_stroke for x in graph.nodes])
    strength = np.array([x.strength for x in graph.nodes])
    energy = np.array([x.energy for x in graph.nodes])
    src = np.array([e.src for e in graph.edges], dtype=np.int64)
    order = np.argsort(src, kind="stable")
    dst = np.array([e.dst for e in graph.edges], dtype=np.int64)[order]
    w = np.array([e.weight for e in graph.edges])[order]
    bl = np.array([e.blend_frames for e in graph.edges], dtype=np.int64)[order]
    pd = np.array([e.pad_frames for e in graph.edges], dtype=np.int64)[order]
    ptr = np.searchsorted(src[order], np.arange(n + 1))
    rest_blend = np.full(n, max(1, round(graph.params.max_blend * graph.fps)))
    into_rest = dst == graph.rest_index
    rest_blend[src[order][into_rest]] = bl[into_rest]
    t = _Tables(
        start, end, pre, apex, slen, post, only, strength, energy, rest_blend, ptr, dst, w, bl, pd
    )
    graph.__dict__["_synth_tables"] = (len(graph.edges), t)
    return t


@dataclass
class _Seg:
    node: int
    knots_t: np.ndarray  # output times of the source positions knots_x
    knots_x: np.ndarray
    blend: int
    end: float  # output time at which the segment ends
    hold: bool = False  # the rest node: a still pose, any duration

    @property
    def start(self) -> float:
        return float(self.knots_t[0])


@dataclass
class _Choice:
    node: int
    t0: float
    w: float
    case: str
    apex_time: float
    end: float
    blend: int
    c_smooth: float
    c_emph: float
    c_time: float
    strength: float
    candidates: int
    hold: float = 0.0
    pad: int = 0


def _evaluate(
    graph: MotionGraph,
    tb: _Tables,
    cur: int,
    base: float,
    room: float,
    prev_room: int,
    target: float,
    strength: float,
    duration: float,
    params: SynthesisParams,
    extra_smooth: float = 0.0,
    overlap: bool = True,
) -> _Choice | str:
    """Evaluate the successors of ``cur`` for one accent; the cheapest in-bounds choice, or a
    string saying why none fits.

    A candidate may start from ``base`` (minus its blend when ``overlap``: start–end blending
    over the end of the previous clip) up to ``room`` seconds later (the previous pose held).
    """
    dt = 1.0 / graph.fps
    a, b = tb.succ_ptr[cur], tb.succ_ptr[cur + 1]
    cand = tb.succ_dst[a:b]
    keep = cand != graph.rest_index
    cand = cand[keep]
    if cand.size == 0:
        return "the current gesture has no successor"
    smooth = tb.succ_w[a:b][keep] + extra_smooth
    only = tb.only[cand]
    pre, ap, slen, post = tb.pre[cand], tb.apex[cand], tb.slen[cand], tb.post[cand]
    lead = np.where(only, ap, pre + ap)  # frames from the clip start to the apex, unwarped
    # start-end blending over the edge's blend length L: the window covers the last L frames of
    # the previous clip (or its held last pose, when it has fewer) and at most half of this
    # clip's lead to the apex (the apex is never blended); the rest of the window is this
    # clip's first pose, held ("pad")
    blend = tb.succ_blend[a:b][keep]
    # the edge's pad: frames the graph found the blend needs to stay below the recordings' hand
    # speeds (GraphEdge.pad_frames, see cgvr.gesture.graph.safe_transitions)
    pad = np.maximum(tb.succ_pad[a:b][keep], blend - lead // 2)
    if overlap:
        # the window overlaps the previous clip's last L frames, as the graph checked it for
        # pops; a previous clip with fewer free frames is held at its end pose instead
        seg0 = base - np.where(blend <= prev_room, blend, 0) * dt
    else:
        seg0 = np.full(cand.shape, base)
    earliest = seg0 + pad * dt
    num = np.where(only, ap, pre) * dt
    lo = np.where(only, params.stroke_warp[0], params.phrase_warp[0])
    hi = np.where(only, params.stroke_warp[1], params.phrase_warp[1])

    def warp_at(t0: np.ndarray) -> np.ndarray:
        den = target - t0 - np.where(only, 0, ap) * dt
        with np.errstate(divide="ignore", invalid="ignore"):
            w = np.where(den > 1e-9, num / np.where(den > 1e-9, den, 1.0), np.inf)
        exact = np.abs(den - num) < 1e-9
        w = np.where(exact, 1.0, w)
        return np.where((num <= 0) & ~exact, np.inf, w)

    natural = target - lead * dt  # the start that puts the apex on the target unwarped
    if overlap:
        # blend over the previous clip's end and let the warp align the apex; only when the warp
        # cannot (the apex would come too early) hold the previous clip's last pose and blend
        # from that still pose after it ended (both are the windows the graph checked for pops)
        w = warp_at(earliest)
        hold_start = base + pad * dt
        late = (natural > earliest) & ~((lo < w) & (w < hi))
        t0 = np.where(late, np.clip(natural, hold_start, hold_start + room), earliest)
    else:  # from a still pose (rest): wait there as long as needed
        t0 = np.clip(natural, earliest, earliest + room)
    w = warp_at(t0)
    inb = (lo < w) & (w < hi)
    wc = np.clip(np.where(np.isfinite(w), w, hi), lo, hi)
    if params.time_cost == "paper":  # Eq. 2: w normalized from [min, max] to [0, 1]
        w_norm = (wc - lo) / (hi - lo)
    else:
        w_norm = np.abs(wc - 1.0) / np.maximum(1.0 - lo, hi - 1.0)
    c_time = np.where(inb, w_norm, params.penalty)
    wf = np.where(np.isfinite(w) & (w > 0), w, 1.0)
    st = np.where(
        only,
        normalize_energy(tb.energy[cand] * wf * wf, *graph.energy_range),
        tb.strength[cand],
    )
    c_emph = np.abs(strength - st)
    length = np.where(only, slen * dt / wf, (pre + post) * dt / wf + slen * dt)
    end = t0 + length
    fits_end = end + tb.rest_blend[cand] * dt <= duration + 1e-9
    ok = inb & fits_end
    if not ok.any():
        if not inb.any():
            too_fast = ~np.isfinite(w) | (w >= hi)  # the apex cannot come that early
            if too_fast.all():
                return "too close to the previous gesture for any gestural phrase"
            return "too far from the previous gesture for the warp bounds"
        return "too close to the end of the audio"
    cost = smooth + c_emph + c_time
    cost = np.where(ok, cost, np.inf)
    k = int(np.argmin(cost))
    j = int(cand[k])
    apex_time = (
        float(t0[k] + (pre[k] / wf[k] + ap[k]) * dt)
        if not only[k]
        else float(t0[k] + ap[k] * dt / wf[k])
    )
    return _Choice(
        j,
        float(t0[k]),
        float(w[k]),
        CASES[0] if only[k] else CASES[1],
        apex_time,
        float(end[k]),
        int(blend[k]),
        float(smooth[k]),
        float(c_emph[k]),
        float(c_time[k]),
        float(st[k]),
        int(cand.size),
        hold=float(max(t0[k] - pad[k] * dt - base, 0.0)),
        pad=int(pad[k]),
    )


def _segment(graph: MotionGraph, choice: _Choice) -> _Seg:
    node = graph.nodes[choice.node]
    dt = 1.0 / graph.fps
    xs = [float(node.start)]
    ts = [choice.t0]
    if choice.pad:
        xs.insert(0, float(node.start))
        ts.insert(0, choice.t0 - choice.pad * dt)
    for ph in node.phases:
        scale = 1.0 / choice.w if (node.only_stroke or ph.kind != "stroke") else 1.0
        xs.append(ph.end)
        ts.append(ts[-1] + (ph.end - ph.start) * dt * scale)
    return _Seg(choice.node, np.array(ts), np.array(xs, dtype=float), choice.blend, ts[-1])


def synthesize_from_accents(
    graph: MotionGraph,
    accents: Sequence[tuple[float, float]],
    duration: float,
    params: SynthesisParams = SynthesisParams(),
    progress: ProgressFn | None = None,
) -> GestureAnimation:
    """Gestures for pitch accents given as ``(time s, strength 0..1)`` over ``duration`` s."""
    duration = float(duration)
    if not (np.isfinite(duration) and duration > 0):
        raise InputError(f"duration must be a positive number of seconds, got {duration}")
    try:
        acc = sorted((float(t), float(s)) for t, s in accents)
    except (TypeError, ValueError):
        raise InputError("accents must be (time, strength) pairs of numbers") from None
    for t, s in acc:
        if not (np.isfinite(t) and np.isfinite(s)):
            raise InputError("accent times and strengths must be finite numbers")
    rng = np.random.default_rng(params.seed)
    antic = rng.uniform(params.anticipation[0], params.anticipation[1], size=len(acc))
    tb = _tables(graph)
    fps = graph.fps
    dt = 1.0 / fps
    rest = graph.rest_index
    hold_frames = max(1, round(params.rest_hold * fps))
    retract = max(1, round(params.retract_time * fps))
    segs: list[_Seg] = [_Seg(rest, np.array([0.0]), np.array([0.0]), 0, 0.0, hold=True)]
    placed: list[PlacedGesture] = []
    skipped: list[dict] = []
    # the walk's state: current node, when its clip ends, whether it is the rest (any
    # duration), frames of it free for the next blend
    state: tuple[int, float, bool, int] = (rest, 0.0, True, 10**6)
    history: list[tuple] = []

    def attempt(st: tuple[int, float, bool, int], k: int) -> tuple | str:
        cur, ready, elastic, room = st
        t, s = acc[k]
        s_used = float(np.clip(s + params.gesture_emphasis, 0.0, 1.0))
        target = t - antic[k]
        if elastic:
            res = _evaluate(
                graph, tb, cur, ready, np.inf, room, target, s_used, duration, params, overlap=False
            )
        else:
            res = _evaluate(
                graph, tb, cur, ready, params.max_hold, room, target, s_used, duration, params
            )
        pre_segs: list = []
        via = False
        if isinstance(res, str) and params.via_rest and not elastic:
            # breadth-first, one level deeper: through the rest node
            e = graph.edge(cur, rest)
            L1 = e.blend_frames if e is not None else max(retract, int(tb.rest_blend[cur]))
            w1 = e.weight if e is not None else 1.0
            r_ready = ready + (L1 + hold_frames) * dt
            res2 = _evaluate(
                graph,
                tb,
                rest,
                r_ready,
                np.inf,
                10**6,
                target,
                s_used,
                duration,
                params,
                extra_smooth=w1,
                overlap=False,
            )
            if not isinstance(res2, str):
                pre_segs = [
                    ("hold", ready + L1 * dt),
                    _Seg(rest, np.array([ready]), np.array([0.0]), L1, 0.0, hold=True),
                ]
                res, via = res2, True
            elif e is None and res2.startswith("too close to the end"):
                res = res2
        if isinstance(res, str):
            return res
        seg = _segment(graph, res)
        hold = res.hold
        if via:
            hold = res.t0 - (ready + L1 * dt)
        else:
            pre_segs = [("hold", res.t0 + (res.blend - res.pad) * dt)]
        pg = PlacedGesture(
            t,
            s_used,
            res.apex_time,
            graph.nodes[res.node].name,
            res.case,
            res.w,
            res.c_smooth,
            res.c_emph,
            res.c_time,
            res.t0,
            res.end,
            res.blend,
            float(antic[k]),
            float(target),
            res.strength,
            res.node,
            via,
            res.candidates,
            float(max(hold, 0.0)),
            res.pad,
        )
        frames_len = round((res.end - res.t0) * fps)
        room = max(1, frames_len - max(res.blend - res.pad, 0))
        return [*pre_segs, seg], pg, (res.node, res.end, False, room)

    def apply(result: tuple) -> None:
        nonlocal state
        new_segs, pg, new_state = result
        history.append((state, len(segs), len(placed), _seg_state(segs[-1])))
        for sg in new_segs:
            if isinstance(sg, tuple):  # hold the current clip's last pose until then
                _extend(segs[-1], sg[1])
            else:
                if segs[-1].hold and segs[-1].end < sg.start + sg.blend * dt:
                    _extend(segs[-1], sg.start + sg.blend * dt)
                segs.append(sg)
        if segs[-2].hold:
            segs[-2].end = segs[-1].start + segs[-1].blend * dt
        placed.append(pg)
        state = new_state

    for k, (t, s) in enumerate(acc):
        report(progress, k / max(len(acc), 1), "placing gestures")
        if not 0.0 <= t <= duration:
            skipped.append({"accent_time": t, "accent_strength": s, "reason": "outside the audio"})
            continue
        res = attempt(state, k)
        if isinstance(res, str) and placed and res.startswith("too close to the previous"):
            prev = placed[-1]
            s_used = float(np.clip(s + params.gesture_emphasis, 0.0, 1.0))
            if s_used > prev.accent_strength:  # skip the weaker of the two
                old_state, nseg, npl, seg_state = history[-1]
                del segs[nseg:]
                _restore(segs[-1], seg_state)
                alt = attempt(old_state, k)
                if isinstance(alt, str):  # put the previous one back
                    pass
                else:
                    history.pop()
                    del placed[npl:]
                    state = old_state
                    skipped.append(
                        {
                            "accent_time": prev.accent_time,
                            "accent_strength": prev.accent_strength,
                            "reason": "weaker than the next accent, which is too close",
                        }
                    )
                    apply(alt)
                    continue
                # re-apply the previous placement exactly as it was
                redo = attempt(old_state, _index_of(acc, prev.accent_time))
                history.pop()
                del placed[npl:]
                state = old_state
                apply(redo)  # type: ignore[arg-type]
        if isinstance(res, str):
            skipped.append({"accent_time": t, "accent_strength": s, "reason": res})
            continue
        apply(res)
    # end at rest: hold the last pose, blend to the rest pose, stay there
    cur, ready, elastic, _room = state
    if not elastic:
        L = int(tb.rest_blend[cur])
        e = graph.edge(cur, rest)
        if e is None:
            L = max(L, retract)
        _extend(segs[-1], ready + L * dt)
        segs.append(_Seg(rest, np.array([ready]), np.array([0.0]), L, duration, hold=True))
    else:
        segs[-1].end = duration
    report(progress, 0.9, "blending")
    motion = _render(graph, segs, duration)
    rests = [(s.start, min(s.end, duration)) for s in segs if s.hold]
    report(progress, 1.0, "done")
    skipped.sort(key=lambda d: d["accent_time"])
    return GestureAnimation(motion, placed, skipped, duration, rests, params)


def _index_of(acc: list[tuple[float, float]], t: float) -> int:
    return next(i for i, a in enumerate(acc) if a[0] == t)


def _seg_state(sg: _Seg) -> tuple:
    return (sg.end, sg.knots_t.copy(), sg.knots_x.copy())


def _restore(sg: _Seg, st: tuple) -> None:
    sg.end, sg.knots_t, sg.knots_x = st[0], st[1], st[2]


def _extend(sg: _Seg, until: float) -> None:
    """Hold ``sg``'s last pose until ``until`` (a knot at its end position)."""
    if sg.hold:
        sg.end = max(sg.end, until)
        return
    if until > sg.end + 1e-9:
        sg.knots_t = np.append(sg.knots_t, until)
        sg.knots_x = np.append(sg.knots_x, sg.knots_x[-1])
        sg.end = until


def synthesize_gestures(
    graph: MotionGraph,
    analysis: object,
    params: SynthesisParams = SynthesisParams(),
    progress: ProgressFn | None = None,
) -> GestureAnimation:
    """Gestures for a :class:`cgvr.speech.SpeechAnalysis`: its pitch accents over its duration.

    No accents gives the rest pose (with the database's stillness) for the whole duration.
    """
    accents = getattr(analysis, "accents", None)
    duration = getattr(analysis, "duration", None)
    if accents is None or duration is None:
        raise InputError("synthesize_gestures needs a SpeechAnalysis (accents and duration)")
    return synthesize_from_accents(
        graph, [(a.time, a.strength) for a in accents], float(duration), params, progress
    )


# ----------------------------------------------------------------------------- rendering


def _sample(m: Motion, x: FloatArray, lo: int, hi: int) -> tuple[FloatArray, FloatArray]:
    """Rotations ``(n, J, 4)`` and root translations ``(n, 3)`` at fractional frames ``x``."""
    x = np.clip(x, lo, hi - 1)
    i0 = np.floor(x).astype(np.int64)
    i1 = np.minimum(i0 + 1, hi - 1)
    f = (x - i0)[:, None]
    rot = quat_slerp(m.rotations[i0], m.rotations[i1], f)
    root = (1 - f) * m.translations[i0, 0] + f * m.translations[i1, 0]
    return rot, root


def _render(graph: MotionGraph, segs: list[_Seg], duration: float) -> Motion:
    fps = graph.fps
    n = max(1, round(duration * fps))
    sk = graph.skeleton
    rot = np.zeros((n, sk.num_joints, 4))
    root = np.zeros((n, 3))
    times = np.arange(n) / fps
    filled = 0  # frames [0, filled) hold content
    for k, sg in enumerate(segs):
        node = graph.nodes[sg.node]
        m = graph.motions[node.source]
        f0 = int(np.ceil(sg.start * fps - 1e-6))
        f1 = min(n, int(np.ceil(sg.end * fps - 1e-6)))
        if k == len(segs) - 1:
            f1 = n
        f0 = max(f0, 0)
        if f1 <= f0:
            continue
        t = times[f0:f1]
        if sg.hold:  # the rest clip (a still pose or an idle loop) on the global clock
            x = node.start + np.mod(np.round(t * fps), node.end - node.start)
        else:
            x = np.interp(t, sg.knots_t, sg.knots_x)
        r, p = _sample(m, x, node.start, node.end)
        if k > 0 and f0 < filled:  # root path continues from where the previous left it
            p[:, [0, 2]] += root[f0, [0, 2]] - p[0, [0, 2]]
        blend = min(sg.blend, max(0, filled - f0))
        if k > 0 and blend > 0:
            u = np.arange(1, blend + 1) / (blend + 1)
            alpha = (u * u * (3 - 2 * u))[:, None]  # smooth weights: no velocity kink at the ends
            r[:blend] = quat_slerp(rot[f0 : f0 + blend], r[:blend], alpha)
            p[:blend] = (1 - alpha) * root[f0 : f0 + blend] + alpha * p[:blend]
        rot[f0:f1] = r
        root[f0:f1] = p
        filled = max(filled, f1)
    if filled < n:  # nothing reached the end: hold the last frame
        rot[filled:] = rot[filled - 1]
        root[filled:] = root[filled - 1]
    trans = np.broadcast_to(sk.offsets, (n, sk.num_joints, 3)).copy()
    trans[:, 0] = root
    return Motion(sk, 1.0 / fps, rot, trans)


__all__ = [
    "CASES",
    "GestureAnimation",
    "PlacedGesture",
    "SynthesisParams",
    "synthesize_from_accents",
    "synthesize_gestures",
]
