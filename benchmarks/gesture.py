"""Benchmark of cgvr.gesture: graph build and synthesis speed, annotation accuracy.

* graph build from 6 minutes of mocap (two 3-minute generated clips written as BVH; the
  automatic annotation, then the GMG of §3.2.1) — anchor: the issue's 10 s on 2 cores;
* synthesis for 60 s of speech (pitch accents every 0.4–1.6 s, the default graph) — anchor: the
  issue's 0.5 s;
* no pops: the peak hand speed in the transitions of that synthesis over the source clips'
  95th percentile — anchor: the issue's bound, 1;
* a naive posture-distance loop (one scipy Rotation pair at a time, as a straightforward
  implementation would do) run side by side with the vectorized one, on the same node pairs;
* automatic annotation vs the generator's exact phases: median boundary error (anchor 2 frames)
  and stroke recall (anchor 90 %).

ratio > 1: we are better. Run: ``uv run python benchmarks/gesture.py [--json] [--minutes M]``.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

import numpy as np


def _row(figure: str, unit: str, ours: float, anchor: str, value: float, lower: bool) -> dict:
    ours = round(float(ours), 4)
    ratio = (value / max(ours, 1e-9)) if lower else (ours / value)
    return {
        "figure": figure,
        "unit": unit,
        "ours": ours,
        "anchor": anchor,
        "anchor_value": value,
        "ratio": round(ratio, 3),
    }


def graph_build(minutes: float = 6.0) -> list[dict]:
    from cgvr.gesture import GraphParams, build_motion_graph, generate_database, load_database
    from cgvr.gesture.export import write_gesture_bvh

    half = minutes * 30.0
    dbs = [generate_database(s, half, seed=40 + k) for k, s in enumerate(("neutral", "aggressive"))]
    with tempfile.TemporaryDirectory() as d:
        paths = []
        for db in dbs:
            p = Path(d) / f"{db.name}.bvh"
            write_gesture_bvh(p, db.motion)
            paths.append(p)
        t0, c0 = time.perf_counter(), time.process_time()
        loaded = [load_database(p) for p in paths]  # no annotation file: automatic
        graph = build_motion_graph(loaded, GraphParams())
        full, full_cpu = time.perf_counter() - t0, time.process_time() - c0
    t0, c0 = time.perf_counter(), time.process_time()
    build_motion_graph(dbs, GraphParams())
    only, only_cpu = time.perf_counter() - t0, time.process_time() - c0
    n = len(graph.nodes)
    goal = 10.0 * minutes / 6.0
    g = "issue goal (2 cores)"
    return [
        _row(
            f"read + annotate + GMG from {minutes:g} min of BVH ({n} nodes), wall",
            "s",
            full,
            g,
            goal,
            True,
        ),
        _row(
            "  the same, CPU time of this process (wall grows on a busy machine)",
            "s",
            full_cpu,
            g,
            goal,
            True,
        ),
        _row(f"GMG build alone, {minutes:g} min annotated, wall", "s", only, g, goal, True),
        _row("  the same, CPU time", "s", only_cpu, g, goal, True),
    ]


def naive_distance(pairs: int = 4000) -> dict:
    """Vectorized posture distance vs a per-pair scipy loop, on the same pairs."""
    from scipy.spatial.transform import Rotation

    from cgvr.gesture import default_graph
    from cgvr.gesture.graph import posture_distance

    g = default_graph()
    w = g.params.weights_for(g.skeleton)
    rot = np.stack([g.motions[x.source].rotations[x.start] for x in g.nodes])
    n = len(rot)
    k = max(1, int(np.sqrt(pairs)))
    a, b = rot[: min(k, n)], rot[: min(k, n)]
    t0 = time.perf_counter()
    fast = posture_distance(a, b, w)
    ours = time.perf_counter() - t0
    t0 = time.perf_counter()
    slow = np.zeros_like(fast)
    for i in range(len(a)):
        ra = Rotation.from_quat(a[i])
        for j in range(len(b)):
            theta = (ra.inv() * Rotation.from_quat(b[j])).magnitude()
            slow[i, j] = np.sum(w * (theta / 2) ** 2)
    naive = time.perf_counter() - t0
    assert np.allclose(fast, slow, atol=1e-9)
    return _row(
        f"posture distances, {fast.size} pairs (same result)",
        "s",
        ours,
        "naive per-pair scipy loop, same process",
        round(naive, 4),
        True,
    )


def synthesis(seconds: float = 60.0) -> dict:
    from cgvr.gesture import default_graph, synthesize_from_accents

    g = default_graph()
    rng = np.random.default_rng(0)
    acc, t = [], 0.6
    while t < seconds - 0.5:
        acc.append((t, float(rng.uniform(0.1, 1.0))))
        t += rng.uniform(0.4, 1.6)
    synthesize_from_accents(g, acc[:3], 5.0)  # warm the tables
    t0 = time.perf_counter()
    anim = synthesize_from_accents(g, acc, seconds)
    ours = time.perf_counter() - t0
    return _row(
        f"synthesis, {seconds:g} s of speech ({len(acc)} accents, {len(anim.timeline)} gestures)",
        "s",
        ours,
        "issue goal (2 cores)",
        0.5 * seconds / 60.0,
        True,
    )


def no_pops(seconds: float = 60.0) -> dict:
    """The issue's "no pops" figure: the fastest hand speed in any transition window of a
    synthesis, over the 95th percentile of the hand speed inside the source clips (≤ 1)."""
    from cgvr.core.skeleton import world_positions
    from cgvr.gesture import default_graph, synthesize_from_accents

    def speed(m) -> np.ndarray:  # type: ignore[no-untyped-def]
        hands = [m.skeleton.index("LeftHand"), m.skeleton.index("RightHand")]
        p = world_positions(m)[:, hands]
        return np.linalg.norm(np.diff(p, axis=0), axis=-1).max(axis=1) * m.fps

    g = default_graph()
    p95 = np.percentile(np.concatenate([speed(m) for k, m in g.motions.items() if k != "rest"]), 95)
    rng = np.random.default_rng(1)
    acc, t = [], 0.6
    while t < seconds - 0.5:
        acc.append((t, float(rng.uniform(0.1, 1.0))))
        t += rng.uniform(0.4, 1.6)
    anim = synthesize_from_accents(g, acc, seconds)
    v = speed(anim.motion)
    frames: list[int] = []
    for p in anim.timeline:
        f0 = int(np.ceil((p.start_time - p.pad_frames / g.fps) * g.fps - 1e-6))
        frames += range(max(f0 - 1, 0), min(f0 + p.blend_frames, len(v)))
    peak = float(v[np.array(frames)].max() / p95)
    return _row(
        f"no pops: peak hand speed in {len(anim.timeline)} transitions / source p95",
        "x",
        peak,
        "issue bound (the source clips' 95th percentile)",
        1.0,
        True,
    )


def annotation_accuracy() -> list[dict]:
    from cgvr.gesture import annotate_motion, default_databases

    errs, hit, total = [], 0, 0
    for db in default_databases():
        found = annotate_motion(db.motion)
        det = np.array(sorted({x for gp in found for ph in gp.phases for x in (ph.start, ph.end)}))
        truth = sorted({x for gp in db.phrases for ph in gp.phases for x in (ph.start, ph.end)})
        errs += [float(np.abs(det - b).min()) for b in truth]
        strokes = [ph for gp in found for ph in gp.phases if ph.kind == "stroke"]
        hit += sum(any(s.start <= gp.apex <= s.end for s in strokes) for gp in db.phrases)
        total += len(db.phrases)
    return [
        _row(
            "automatic annotation: median phase-boundary error",
            "frames",
            float(np.median(errs)),
            "issue bound",
            2.0,
            True,
        ),
        _row(
            "automatic annotation: strokes found",
            "%",
            100.0 * hit / total,
            "issue bound",
            90.0,
            False,
        ),
    ]


def rows(minutes: float = 6.0, seconds: float = 60.0) -> list[dict]:
    return [
        *graph_build(minutes),
        synthesis(seconds),
        no_pops(seconds),
        naive_distance(),
        *annotation_accuracy(),
    ]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--minutes", type=float, default=6.0)
    ap.add_argument("--seconds", type=float, default=60.0)
    args = ap.parse_args()
    out = rows(args.minutes, args.seconds)
    if args.json:
        print(json.dumps(out, indent=2))
        return
    print(f"{'figure':<70} {'unit':>6} {'ours':>9} {'anchor':>9} {'ratio':>7}  anchor is")
    for r in out:
        print(
            f"{r['figure']:<70} {r['unit']:>6} {r['ours']:>9.4g} {r['anchor_value']:>9.4g} "
            f"{r['ratio']:>7.2f}  {r['anchor']}"
        )


if __name__ == "__main__":
    main()
