"""Expression benchmark (paper 08): landmarks, recognition, adaptation, speed.

    uv run python benchmarks/expression.py             # table
    uv run python benchmarks/expression.py --json      # the same rows as one JSON list
    uv run python benchmarks/expression.py --quick     # small sizes (what the tests run)

* Landmarks: MediaPipe's points (mapped to the canonical 68) vs the London set's hand-placed
  FRL points of the same meaning, mean error ÷ inter-ocular distance, per group. Anchor: the
  mean-shape baseline (the London mean shape placed by the detected eye centres), so the ratio
  says how much the detector adds over "a face is a face".
* Recognition: a freshly generated set (identities not in the shipped sample), train on 70 %
  of the identities, test on the others; per-class rates of the paper's method against the
  paper's reported floor (60 %), overall for the three classifiers against the paper's mid-range
  (75 %).
* London photos (real): neutral vs happiness with the generated templates (two classes), and
  seven-way after adapting to each person from their neutral photo alone.
* Adaptation: on each held-out generated identity, adapt from one frame a class, test on its
  other frames; anchor = the same frames before adaptation.
* Speed: detection + classification at 640×480 (video tracking mode and per-image mode); anchor =
  the issue's 30 fps goal.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np

from cgvr.expression import (
    CLASSES,
    GROUPS,
    Recognizer,
    Templates,
    adapt_templates,
    by_identity_split,
    classify,
    classify_many,
    default_templates,
    evaluate,
    evaluate_adaptive,
    generate_set,
    interocular,
    learn_point_weights,
    london_set,
    normalize_points,
    read_set,
    train_linear,
    train_templates,
    with_weights,
)

SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "data"


def row(
    figure: str, unit: str, ours: float, anchor: str, anchor_value: float, higher_better: bool
) -> dict[str, Any]:
    if higher_better:
        ratio = ours / anchor_value if anchor_value else float("inf")
    else:
        ratio = anchor_value / ours if ours else float("inf")
    return {
        "figure": figure,
        "unit": unit,
        "ours": round(float(ours), 4),
        "anchor": anchor,
        "anchor_value": round(float(anchor_value), 4),
        "ratio": round(float(ratio), 3),
    }


def landmark_rows(shared: Path) -> list[dict[str, Any]]:
    det = {s.identity: s.points for s in london_set(shared) if s.label == "neutral"}
    ann = {s.identity: s.points for s in london_set(shared, source="annotation")}
    keys = sorted(set(det) & set(ann))
    # mean-shape baseline: the other faces' mean annotated shape, placed on this face's detected
    # eye centres by the same similarity transform the method uses
    from cgvr.expression.method import similarity_to_frame

    norm_ann = {k: normalize_points(ann[k]) for k in keys}
    ours_e, base_e = [], []
    for k in keys:
        mean = np.nanmean([norm_ann[j] for j in keys if j != k], axis=0)
        m = similarity_to_frame(det[k])
        inv = np.linalg.inv(np.vstack([m, [0, 0, 1]]))[:2]
        placed = mean @ inv[:, :2].T + inv[:, 2]
        iod = interocular(ann[k])
        ours_e.append(np.linalg.norm(det[k] - ann[k], axis=1) / iod)
        base_e.append(np.linalg.norm(placed - ann[k], axis=1) / iod)
    o, b = np.array(ours_e), np.array(base_e)
    rows = []
    for g in ("brows", "eyes", "mouth", "contour", "nose"):
        ix = [i for i in GROUPS[g] if np.isfinite(o[:, i]).all()]
        rows.append(
            row(
                f"landmark error, London {g} ({len(ix)} pts, 12 faces)",
                "IOD",
                o[:, ix].mean(),
                "mean-shape baseline",
                b[:, ix].mean(),
                False,
            )
        )
    ok = np.isfinite(o[0])
    rows.append(
        row(
            "landmark error, London all mapped points",
            "IOD",
            o[:, ok].mean(),
            "mean-shape baseline",
            b[:, ok].mean(),
            False,
        )
    )
    return rows


def recognition_rows(
    samples: list[Any], tables: list[str] | None = None
) -> tuple[list[dict[str, Any]], Templates, list[Any]]:
    """Per-class rates on held-out identities (split seed 0, 30 % of the identities): the
    paper's templates as trained, and adapted to each new person on one neutral frame
    (:func:`evaluate_adaptive`; that frame is not tested). ``tables`` receives the confusion
    matrices."""
    train, test = by_identity_split(samples, 0.3, 0)
    qtr = normalize_points(np.stack([s.points for s in train]))
    qte = normalize_points(np.stack([s.points for s in test]))
    ltr = [s.label for s in train]
    truth = [s.label for s in test]
    rows = []
    t = train_templates(list(zip(qtr, ltr, strict=True)), points="basic", normalized=True)
    ev = evaluate(truth, classify_many(qte, t)[0])
    n_id = len({s.identity for s in test})
    for c in CLASSES:
        rows.append(
            row(
                f"rate {c}, paper's method, {n_id} held-out identities",
                "%",
                100 * ev.rates[c],
                "paper's floor (60-90 %)",
                60.0,
                True,
            )
        )
    ad = evaluate_adaptive(t, test, shots="neutral", method="template, adapted on 1 neutral frame")
    for c in CLASSES:
        rows.append(
            row(
                f"rate {c}, paper's adaptive templates (1 neutral frame a person), {n_id} held-out",
                "%",
                100 * ad.rates[c],
                "paper's floor (60-90 %)",
                60.0,
                True,
            )
        )
    if tables is not None:
        tables += [ev.table(), ad.table()]
    tw = with_weights(t, learn_point_weights(qtr, ltr, t))
    tf = train_templates(list(zip(qtr, ltr, strict=True)), points="full", normalized=True)
    lin = train_linear(qtr, ltr)
    overall = {
        "templates basic (paper, TFEID set)": ev.accuracy,
        "templates full (paper, JAFFE set)": evaluate(truth, classify_many(qte, tf)[0]).accuracy,
        "templates + learned point weights": evaluate(truth, classify_many(qte, tw)[0]).accuracy,
        "linear model on geometric features": evaluate(truth, lin.predict(qte)).accuracy,
    }
    for name, acc in overall.items():
        rows.append(row(f"overall rate, {name}", "%", 100 * acc, "paper's mid-range", 75.0, True))
    rows.append(
        row(
            "worst class rate, paper's method",
            "%",
            100 * min(ev.rates.values()),
            "paper's floor",
            60.0,
            True,
        )
    )
    rows.append(
        row(
            "worst class rate, paper's adaptive templates (1 neutral frame a person)",
            "%",
            100 * min(ad.rates.values()),
            "paper's floor",
            60.0,
            True,
        )
    )
    rows.append(
        row(
            f"overall rate, adaptive templates (1 neutral frame a person, {int(ad.confusion.sum())}"
            " faces)",
            "%",
            100 * ad.accuracy,
            "paper's mid-range",
            75.0,
            True,
        )
    )
    return rows, t, test


def adaptation_rows(base: Templates, test: list[Any]) -> list[dict[str, Any]]:
    before = after = n = 0
    for ident in sorted({x.identity for x in test}):
        mine = [x for x in test if x.identity == ident]
        shots: dict[str, Any] = {}
        for x in mine:
            shots.setdefault(x.label, x)
        rest = [x for x in mine if shots.get(x.label) is not x]
        if not rest:
            continue
        prof = adapt_templates(base, [(x.points, x.label) for x in shots.values()])
        q = normalize_points(np.stack([x.points for x in rest]))
        before += sum(a == x.label for a, x in zip(classify_many(q, base)[0], rest, strict=True))
        after += sum(a == x.label for a, x in zip(classify_many(q, prof)[0], rest, strict=True))
        n += len(rest)
    return [
        row(
            f"adapted rate, new identities (1 frame a class, {n} test faces)",
            "%",
            100 * after / max(n, 1),
            "same faces before adaptation",
            100 * before / max(n, 1),
            True,
        )
    ]


def london_rows(shared: Path, base: Templates) -> list[dict[str, Any]]:
    s = london_set(shared)
    y = [x.label for x in s]
    q = normalize_points(np.stack([x.points for x in s]))
    two = Templates(
        base.point_set,
        base.indices,
        {c: base.means[c] for c in ("happiness", "neutral")},
        base.counts,
    )
    acc2 = float(np.mean(np.array(classify_many(q, two)[0]) == y))
    neu = {x.identity: x for x in s if x.label == "neutral"}
    smi = {x.identity: x for x in s if x.label == "happiness"}
    ids = sorted(set(neu) & set(smi))
    raw7 = np.mean([classify(smi[i].points, base).label == "happiness" for i in ids])
    ad7 = np.mean(
        [
            classify(smi[i].points, adapt_templates(base, [(neu[i].points, "neutral")])).label
            == "happiness"
            for i in ids
        ]
    )
    return [
        row(
            f"London real photos, neutral vs happiness ({len(s)} photos)",
            "%",
            100 * acc2,
            "paper's floor",
            60.0,
            True,
        ),
        row(
            f"London smiles → happiness, 7 classes, adapted on own neutral ({len(ids)} people)",
            "%",
            100 * ad7,
            "same, not adapted",
            100 * raw7,
            True,
        ),
    ]


def _test_frame(samples: list[Any], shift: int = 0) -> np.ndarray:
    """A 640×480 frame with one generated face (300 px) on a grey background."""
    import cv2

    from cgvr.expression import load_image

    img = load_image(samples[0].file)
    frame = np.zeros((480, 640, 3), np.uint8) + 90
    x = 170 + shift
    frame[90:390, x : x + 300] = cv2.resize(img, (300, 300))
    return frame


def _cpu() -> float:
    """CPU seconds of this process, all threads (MediaPipe's calculator threads included)."""
    return time.process_time()


def speed_rows(
    samples: list[Any], seconds: float, modes: tuple[bool, ...] = (True, False)
) -> list[dict[str, Any]]:
    """Wall fps and CPU ms a frame, detection + classification on a 640×480 frame.

    Wall fps depends on the machine's load (2 shared cores here); CPU ms a frame does not:
    1000 / CPU ms is the frame rate one free core sustains."""
    frame = _test_frame(samples)
    rows = []
    for video in modes:
        rec = Recognizer(default_templates("basic"))
        rec.classify_image(frame, max_faces=1, video=video)  # warm up (graph + model load)
        n, t0, c0 = 0, time.perf_counter(), _cpu()
        while time.perf_counter() - t0 < seconds:
            out = rec.classify_image(frame, max_faces=1, video=video)
            n += 1
        wall = time.perf_counter() - t0
        cpu_ms = 1000 * (_cpu() - c0) / n
        assert out, "the benchmark frame lost its face"
        mode = "video (tracking)" if video else "per image (detector every frame)"
        rows.append(
            row(f"fps, detect + classify 640×480, {mode}", "fps", n / wall, "issue's goal", 30.0,
                True)
        )  # fmt: skip
        rows.append(
            row(f"CPU ms a frame, detect + classify 640×480, {mode}", "ms", cpu_ms,
                "30 fps budget (1 core)", 1000 / 30, False)
        )  # fmt: skip
    return rows


def profile_rows(samples: list[Any], frames: int = 60) -> list[dict[str, Any]]:
    """CPU ms a frame of each stage of the video path (640×480, tracking mode)."""
    from cgvr.expression import detect as det
    from cgvr.expression import draw_faces
    from cgvr.expression.method import classify as classify_points
    from cgvr.expression.recognize import Mp4Writer, open_video

    frame = _test_frame(samples)
    rec = Recognizer(default_templates("basic"))
    faces = rec.classify_image(frame, max_faces=1, video=True)
    mesh = det._face_mesh(False, 1)
    lut = det.intensity_lut(frame)
    work = det.normalize_intensity(frame, lut)
    res = mesh.process(work)
    lm = res.multi_face_landmarks[0].landmark
    pts68 = faces[0].landmarks.points

    def cpu_ms(fn: Any, n: int = frames) -> float:
        c0 = _cpu()
        for _ in range(n):
            fn()
        return 1000 * (_cpu() - c0) / n

    with tempfile.TemporaryDirectory() as tmp:
        w = Mp4Writer(Path(tmp) / "v.mp4", 640, 480, 30.0)
        for k in range(frames):
            w.write(_test_frame(samples, (k % 20) - 10))
        w.close()
        _, it = open_video(Path(tmp) / "v.mp4")
        c0 = _cpu()
        n = sum(1 for _ in it)
        decode = 1000 * (_cpu() - c0) / max(n, 1)
    stages = {
        "intensity table (every 15th frame in video)": cpu_ms(lambda: det.intensity_lut(frame)),
        "intensity lookup": cpu_ms(lambda: det.normalize_intensity(frame, lut)),
        "face mesh (MediaPipe, tracking)": cpu_ms(lambda: mesh.process(work)),
        "468 points → array → canonical 68": cpu_ms(
            lambda: np.fromiter((v for p in lm for v in (p.x, p.y)), np.float64, 936)
        ),
        "normalize + seven template distances": cpu_ms(
            lambda: classify_points(pts68, rec.templates)
        ),
        "draw points + label": cpu_ms(lambda: draw_faces(frame, faces)),
        "video decode (pipe read; ffmpeg runs in its own process)": decode,
    }
    return [
        row(f"profile, CPU ms a frame: {k}", "ms", v, "30 fps budget (1 core)", 1000 / 30, False)
        for k, v in stages.items()
    ]


def video_rows(samples: list[Any], frames: int = 150) -> list[dict[str, Any]]:
    """A 640×480 MP4 end to end: decode → face mesh → classify → smooth → draw → encode MP4 +
    CSV (:func:`process_frames`, the three stages overlapped), wall fps and CPU ms a frame
    (this process + the ffmpeg decoder and encoder processes)."""
    import resource

    from cgvr.expression import process_frames
    from cgvr.expression.recognize import Mp4Writer, open_video

    with tempfile.TemporaryDirectory() as tmp:
        src = Path(tmp) / "in.mp4"
        w = Mp4Writer(src, 640, 480, 30.0)
        for k in range(frames):
            w.write(_test_frame(samples, round(20 * np.sin(k / 10))))
        w.close()
        rec = Recognizer(default_templates("basic"))
        rec.classify_image(_test_frame(samples), max_faces=1, video=True)  # warm up
        ch0 = resource.getrusage(resource.RUSAGE_CHILDREN)
        (wd, ht, fps, _), it = open_video(src)
        t0, c0 = time.perf_counter(), _cpu()
        res = process_frames(it, rec, fps=fps, csv_path=Path(tmp) / "f.csv",
                             mp4_path=Path(tmp) / "out.mp4", size=(wd, ht))  # fmt: skip
        wall = time.perf_counter() - t0
        cpu = _cpu() - c0
        ch1 = resource.getrusage(resource.RUSAGE_CHILDREN)
        child = (ch1.ru_utime + ch1.ru_stime) - (ch0.ru_utime + ch0.ru_stime)
    k = int(res["frames"])
    assert k == frames and int(res["frames_with_face"]) >= frames * 0.9
    return [
        row("fps, 640×480 MP4 → labels + CSV + annotated MP4 (end to end)", "fps", k / wall,
            "issue's goal", 30.0, True),
        row("CPU ms a frame, MP4 end to end (ours + ffmpeg decode/encode)", "ms",
            1000 * (cpu + child) / k, "30 fps budget (1 core)", 1000 / 30, False),
    ]  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawTextHelpFormatter)
    ap.add_argument("--json", action="store_true", help="rows as one JSON list")
    ap.add_argument("--quick", action="store_true", help="small sizes")
    ap.add_argument("--identities", type=int, default=40, help="generated identities")
    ap.add_argument("--data", type=Path, default=SHARED)
    a = ap.parse_args(argv)
    ids = 6 if a.quick else a.identities
    with tempfile.TemporaryDirectory() as tmp:
        t0 = time.perf_counter()
        info = generate_set(tmp, a.data, identities=ids, per_class=2, seed=7)
        gen_s = time.perf_counter() - t0
        samples = read_set(tmp)
        rows = [
            row(
                f"generated set: MediaPipe finds the face ({info['faces']} renders)",
                "%",
                100 * float(info["detection_rate"]),
                "every render",
                100.0,
                True,
            )
        ]
        tables: list[str] = []
        rec_rows, base, test = recognition_rows(samples, tables)
        rows += rec_rows
        rows += adaptation_rows(base, test)
        rows += london_rows(a.data, default_templates("basic"))
        rows += landmark_rows(a.data)
        rows += speed_rows(samples, 1.0 if a.quick else 4.0)
        rows += profile_rows(samples, 20 if a.quick else 100)
        rows += video_rows(samples, 30 if a.quick else 150)
    rows.append(
        row(
            "render + detect a generated face",
            "s",
            gen_s / info["faces"],
            "—",
            gen_s / info["faces"],
            False,
        )
    )
    if a.json:
        json.dump(rows, sys.stdout, indent=1)
        sys.stdout.write("\n")
        return 0
    import os

    w = max(len(r["figure"]) for r in rows)
    print(f"1-minute load {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores; "
          f"generated set seed 7, {ids} identities, split seed 0")  # fmt: skip
    print(f"{'figure'.ljust(w)}  {'ours':>9}  {'anchor':>9}  ratio  unit  anchor is")
    for r in rows:
        print(
            f"{r['figure'].ljust(w)}  {r['ours']:9.3f}  {r['anchor_value']:9.3f}  "
            f"{r['ratio']:5.2f}  {r['unit']:4s}  {r['anchor']}"
        )
    for t in tables:
        print()
        print(t)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
