"""``cgvr expression ...``: facial-expression recognition by adaptive templates (paper 08)."""

from __future__ import annotations

import argparse
from pathlib import Path
from typing import Any

import numpy as np

from cgvr.core.command import add_command, add_group, emit, log
from cgvr.core.errors import InputError
from cgvr.core.filejobs import add_file_command
from cgvr.core.progress import progress_bar
from cgvr.expression.jobs import JOBS, classify_picture, recognizer

CLASSIFY = JOBS[0]

VIDEO_SUFFIXES = {".mp4", ".m4v", ".mov", ".avi", ".mkv", ".webm"}

EXAMPLES = """\
examples:
  cgvr expression demo                                   # the shipped generated set, end to end
  cgvr expression classify me.jpg                        # label + the seven distances per face
  cgvr expression classify me.jpg --json -o me_marked.png
  cgvr expression classify talk.mp4 -o talk_marked.mp4 --csv talk.csv
  cgvr expression classify --webcam 0 --frames 300 --csv live.csv
  cgvr expression train faces/ -o templates.json --points full --weighted
  cgvr expression evaluate faces/ --templates templates.json --plot figs.png
  cgvr expression evaluate --adapt-on neutral            # adaptive templates on new people
  cgvr expression adapt my_frames/ --templates templates.json -o me.json
  cgvr expression classify me2.jpg --templates me.json

A labelled folder is faces/<expression>/*.jpg (anger disgust fear happiness neutral sadness
surprise), or a CSV with file,expression columns, or a generated set (labels.csv).
"""


def _recognizer(args: argparse.Namespace) -> Any:
    """The recognizer of `evaluate`'s model options (the `expression` job's, see
    :func:`cgvr.expression.jobs.recognizer`)."""
    return recognizer(
        {
            "method": args.method,
            "model": str(args.model) if getattr(args, "model", None) else "",
            "templates": str(args.templates) if args.templates else "",
            "points": args.points,
        }
    )


def _model_options(p: argparse.ArgumentParser) -> None:
    p.add_argument("--templates", type=Path, help="templates or adapted profile (default: shipped)")
    p.add_argument(
        "--method",
        choices=["template", "weighted", "linear"],
        default="template",
        help="template = the paper's equal-weight distances; weighted = learned "
        "per-point weights; linear = logistic regression on geometric features",
    )
    p.add_argument("--model", type=Path, help="linear model JSON (with --method linear)")
    p.add_argument(
        "--points",
        choices=["basic", "full"],
        default=None,
        help="basic = brows+eyes+mouth (TFEID setting); full = + chin and contour (JAFFE)",
    )


def register(subparsers: argparse._SubParsersAction) -> None:
    g = add_group(
        subparsers,
        "expression",
        help="facial-expression recognition by adaptive templates (paper 08)",
        description="Seven expressions from feature points: normalize on the eyes to 256×256, "
        "sum point distances to one template a class, nearest wins; adapt to a person.\n\n"
        + EXAMPLES,
    )
    p = add_file_command(
        g,
        CLASSIFY,
        _classify,
        name="classify",
        help="classify faces in images, a video or the webcam",
        description="Every face: label, confidence (margin), the seven distances and "
        "the 68 points.\n\nThe options are the `expression` file job's parameters (`cgvr batch "
        "expression` takes the same); -o draws the picture.\n\n" + EXAMPLES,
        input_metavar="inputs",
        input_help="images, a folder of images, or a video",
        input_many=True,
        omit=("draw",),  # -o names the drawn picture
    )
    p.add_argument(
        "--webcam",
        metavar="N|DEVICE|URL",
        help="read camera N (or a device path such as /dev/video2, or a stream URL that "
        "OpenCV opens, e.g. rtsp://…) instead of files",
    )
    p.add_argument("--frames", type=int, default=None, help="stop after this many frames")
    p.add_argument("-o", "--output", type=Path, help="annotated image (.png/.jpg) or video (.mp4)")
    p.add_argument("--csv", type=Path, help="per-frame CSV for video/webcam")
    p.add_argument(
        "--smooth",
        type=float,
        default=0.4,
        help="video: weight of the new frame in the moving average of distances (1 = no smoothing)",
    )

    p = add_command(
        g,
        "train",
        _train,
        help="train templates from labelled faces",
        description="Per-class mean of the normalized points (§3.3).\n\n" + EXAMPLES,
    )
    p.add_argument("data", type=Path, help="labelled folder, CSV or generated set")
    p.add_argument("-o", "--output", type=Path, required=True, help="templates .json")
    p.add_argument("--points", choices=["basic", "full"], default="basic")
    p.add_argument(
        "--source",
        choices=["detected", "truth", "annotation"],
        default="detected",
        help="landmarks from the detector, the generated ground truth, or .tem/.pts files",
    )
    p.add_argument("--weighted", action="store_true", help="also learn per-point weights")
    p.add_argument("--linear", type=Path, help="also fit the linear model and write it here")

    p = add_command(
        g,
        "evaluate",
        _evaluate,
        help="confusion matrix and per-class rates",
        description="Figs. 4–5 of the paper on labelled faces. Without --templates, "
        "trains on 70 %% of the identities and tests on the rest.\n\n" + EXAMPLES,
    )
    p.add_argument("data", type=Path, nargs="?", help="labelled set (default: the shipped one)")
    p.add_argument("--plot", type=Path, help="write Figs. 4–5 as PNG/SVG/PDF")
    p.add_argument("--source", choices=["detected", "truth", "annotation"], default="detected")
    p.add_argument("--seed", type=int, default=0, help="identity split seed")
    p.add_argument(
        "--adapt-on",
        metavar="EXPRESSION",
        help="the paper's adaptive templates on new people: adapt to each test person on "
        "their first frame of this expression (e.g. neutral), test on their other frames",
    )
    _model_options(p)

    p = add_command(
        g,
        "adapt",
        _adapt,
        help="adapt templates to one person (profile)",
        description="Refine the templates from a few labelled frames of one person: "
        "an identity shift for every class, then a MAP mean per shown class.\n\n" + EXAMPLES,
    )
    p.add_argument("frames", type=Path, help="the person's labelled frames (folder or CSV)")
    p.add_argument("-o", "--output", type=Path, required=True, help="profile .json")
    p.add_argument("--templates", type=Path, help="base templates (default: shipped)")
    p.add_argument("--points", choices=["basic", "full"], default="basic")
    p.add_argument(
        "--prior", type=float, default=2.0, help="weight of the base template, in frames"
    )
    p.add_argument("--name", default="", help="who the profile is for")
    p.add_argument("--source", choices=["detected", "truth", "annotation"], default="detected")

    p = add_command(
        g,
        "demo",
        _demo,
        help="run everything on the shipped generated set",
        description="Train on the shipped set's identities, test on held-out ones, "
        "compare the methods, show the adaptation gain.\n\n" + EXAMPLES,
    )
    p.add_argument("--plot", type=Path, help="Figs. 4–5 of the paper's method")
    p.add_argument("-o", "--output", type=Path, help="an annotated sample face (.png)")


def _samples(path: Path | None, source: str) -> list[Any]:
    from cgvr.expression import read_set, sample_dir

    with progress_bar("reading faces") as bar:
        s = read_set(path or sample_dir(), source=source, progress=bar)
    if not s:
        raise InputError(f"{path}: no face found in any labelled image")
    return s


def _classify(args: argparse.Namespace, params: dict[str, Any]) -> int:
    from cgvr.expression import draw_faces, process_frames
    from cgvr.expression.dataset import iter_images
    from cgvr.expression.recognize import open_video

    rec = recognizer(params)
    if args.webcam is not None:
        return _webcam(args, rec)
    inputs: list[Path] = args.input
    if not inputs:
        raise InputError("give an image, a folder, a video, or --webcam N")
    files = (
        [f for p in inputs for f in iter_images(p)]
        if all(p.suffix.lower() not in VIDEO_SUFFIXES for p in inputs)
        else list(inputs)
    )
    videos = [f for f in files if f.suffix.lower() in VIDEO_SUFFIXES]
    if videos:
        if len(files) != 1:
            raise InputError("give one video at a time")
        (w, h, fps, n), frames = open_video(videos[0])
        if args.output and args.output.suffix.lower() != ".mp4":
            raise InputError("-o for a video must be an .mp4")
        with progress_bar("classifying frames") as bar:
            res = process_frames(
                frames,
                rec,
                fps=fps,
                total=n,
                csv_path=args.csv,
                mp4_path=args.output,
                size=(w, h),
                alpha=args.smooth,
                progress=bar,
                max_frames=args.frames,
            )
        if not args.csv:
            res.pop("csv")
        emit(args, res, lambda: _video_text(res))
        return 0
    if not files:
        raise InputError(f"no images in {', '.join(map(str, inputs))}")
    if args.output and len(files) > 1:
        raise InputError("-o draws one image: give one input")
    out: list[dict[str, Any]] = []
    for f in files:
        img, faces, doc = classify_picture(f, rec, params["max_faces"], name=str(f))
        out.append(doc)
        if not faces:
            log(f"{f}: no face found")
        if args.output:
            _write_image(args.output, draw_faces(img, faces))
    if all(not o["faces"] for o in out):
        raise InputError(
            "no face found" + (f" in {files[0]}" if len(files) == 1 else " in any image")
        )
    result: Any = out[0] if len(out) == 1 else out
    emit(args, result, lambda: _image_text(out))
    return 0


def _write_image(path: Path, rgb: np.ndarray) -> None:
    import io

    from PIL import Image

    from cgvr.core.io import write_bytes_atomic

    fmt = {".png": "PNG", ".jpg": "JPEG", ".jpeg": "JPEG", ".webp": "WEBP"}.get(path.suffix.lower())
    if fmt is None:
        raise InputError(f"{path.name}: write the annotated image as .png, .jpg or .webp")
    buf = io.BytesIO()
    Image.fromarray(rgb).save(buf, fmt)
    write_bytes_atomic(path, buf.getvalue())


def _image_text(out: list[dict[str, Any]]) -> str:
    lines = []
    for o in out:
        if not o["faces"]:
            lines.append(f"{o['file']}: no face found")
        for k, f in enumerate(o["faces"]):
            d = "  ".join(f"{c} {v:.0f}" for c, v in f["distances"].items())
            lines.append(
                f"{o['file']} face {k + 1}: {f['label']} (confidence {f['confidence']:.2f})  {d}"
            )
    return "\n".join(lines)


def _video_text(res: dict[str, Any]) -> str:
    top = sorted(res["labels"].items(), key=lambda kv: -kv[1])
    share = ", ".join(f"{k} {v}" for k, v in top if v)
    n, k = res["frames"], res["frames_with_face"]
    return f"{n} frames, face in {k}; smoothed labels: {share or 'none'}"


def _webcam(args: argparse.Namespace, rec: Any) -> int:
    import cv2

    from cgvr.expression import process_frames

    source: int | str = int(args.webcam) if str(args.webcam).isdigit() else str(args.webcam)
    cap = cv2.VideoCapture(source)
    if not cap.isOpened():
        if isinstance(source, int):
            raise InputError(f"no camera {source} on this machine (is one connected?)")
        raise InputError(f"cannot open the camera or stream {source!r}")
    w, h = int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)), int(cap.get(cv2.CAP_PROP_FRAME_HEIGHT))
    fps = cap.get(cv2.CAP_PROP_FPS) or 30.0

    def frames() -> Any:
        while True:
            ok, bgr = cap.read()
            if not ok:
                return
            yield cv2.cvtColor(bgr, cv2.COLOR_BGR2RGB)

    log("reading the camera; Ctrl-C stops")
    try:
        res = process_frames(
            frames(),
            rec,
            fps=fps,
            csv_path=args.csv,
            mp4_path=args.output,
            size=(w, h),
            alpha=args.smooth,
            max_frames=args.frames,
        )
    except KeyboardInterrupt:
        log("stopped")
        return 0
    finally:
        cap.release()
    if not args.csv:
        res.pop("csv")
    emit(args, res, lambda: _video_text(res))
    return 0


def _train(args: argparse.Namespace) -> int:
    from cgvr.expression import (
        learn_point_weights,
        normalize_points,
        train_linear,
        train_templates,
        with_weights,
    )

    s = _samples(args.data, args.source)
    t = train_templates([(x.points, x.label) for x in s], points=args.points, source=args.source)
    q = normalize_points(np.stack([x.points for x in s]))
    if args.weighted:
        t = with_weights(t, learn_point_weights(q, [x.label for x in s], t))
    t.save(args.output)
    res: dict[str, Any] = {
        "templates": str(args.output),
        "point_set": t.point_set,
        "counts": t.counts,
        "weighted": t.weights is not None,
    }
    if args.linear:
        train_linear(q, [x.label for x in s]).save(args.linear)
        res["linear"] = str(args.linear)
    emit(
        args,
        res,
        lambda: (
            f"{args.output}: {t.point_set} templates from {len(s)} faces "
            + ", ".join(f"{c} {n}" for c, n in t.counts.items())
        ),
    )
    return 0


def _predict(rec: Any, samples: list[Any]) -> list[str]:
    from cgvr.expression import classify_many, normalize_points

    q = normalize_points(np.stack([x.points for x in samples]))
    if rec.linear is not None:
        return rec.linear.predict(q)
    return classify_many(q, rec.templates)[0]


def _evaluate(args: argparse.Namespace) -> int:
    from cgvr.expression import by_identity_split, evaluate, plot_evaluation

    s = _samples(args.data, args.source)
    note = ""
    if args.templates or args.model:
        rec, test = _recognizer(args), s
    else:
        train, test = by_identity_split(s, 0.3, args.seed)
        rec = _fit(train, args.method, args.points or "basic")
        n_tr, n_te = len({x.identity for x in train}), len({x.identity for x in test})
        note = f"trained on {n_tr} identities, tested on {n_te} others"
    if rec.templates is not None:
        missing = {x.label for x in test} - set(rec.templates.classes)
        if missing:
            raise InputError(f"the templates have no class for {', '.join(sorted(missing))}")
    if args.adapt_on:
        from cgvr.expression import evaluate_adaptive

        if rec.templates is None:
            raise InputError("--adapt-on adapts templates: use --method template or weighted")
        ev = evaluate_adaptive(
            rec.templates, test, shots=args.adapt_on, method=f"{args.method}, adapted"
        )
        note = (note + "; " if note else "") + (
            f"each test person adapted on their first {args.adapt_on} frame (not tested)"
        )
    else:
        ev = evaluate([x.label for x in test], _predict(rec, test), method=args.method)
    if args.plot:
        plot_evaluation(ev, args.plot)
    res = {**ev.to_dict(), "note": note}
    emit(args, res, lambda: ev.table() + (f"\n{note}" if note else ""))
    return 0


def _fit(train: list[Any], method: str, points: str) -> Any:
    from cgvr.expression import (
        Recognizer,
        learn_point_weights,
        normalize_points,
        train_linear,
        train_templates,
        with_weights,
    )

    q = normalize_points(np.stack([x.points for x in train]))
    labels = [x.label for x in train]
    if method == "linear":
        return Recognizer(method="linear", linear=train_linear(q, labels))
    t = train_templates(list(zip(q, labels, strict=True)), points=points, normalized=True)
    if method == "weighted":
        t = with_weights(t, learn_point_weights(q, labels, t))
    return Recognizer(t, method=method)


def _adapt(args: argparse.Namespace) -> int:
    from cgvr.expression import adapt_templates, default_templates, load_templates

    base = load_templates(args.templates) if args.templates else default_templates(args.points)
    s = _samples(args.frames, args.source)
    prof = adapt_templates(base, [(x.points, x.label) for x in s], prior=args.prior, name=args.name)
    prof.save(args.output)
    shift = float(
        np.mean(
            [np.linalg.norm(prof.means[c] - base.means[c], axis=1).mean() for c in base.classes]
        )
    )
    res = {
        "profile": str(args.output),
        "frames": prof.profile["frames"],
        "mean_shift_px": round(shift, 3),
    }
    emit(
        args,
        res,
        lambda: (
            f"{args.output}: adapted from {len(s)} frames, "
            f"templates moved {shift:.2f} px on average"
        ),
    )
    return 0


def _demo(args: argparse.Namespace) -> int:
    from cgvr.expression import (
        adapt_templates,
        by_identity_split,
        classify_many,
        draw_faces,
        evaluate,
        load_image,
        normalize_points,
        plot_evaluation,
    )

    s = _samples(None, "detected")
    train, test = by_identity_split(s, 0.3, 0)
    rows = {}
    evs = {}
    for m in ("template", "weighted", "linear"):
        rec = _fit(train, m, "basic")
        ev = evaluate([x.label for x in test], _predict(rec, test), method=m)
        evs[m] = ev
        rows[m] = {
            "accuracy": round(ev.accuracy, 4),
            "rates": {k: round(v, 3) for k, v in ev.rates.items()},
        }
    # adaptation: per held-out identity, adapt on one frame a class, test on the others
    base = _fit(train, "template", "basic").templates
    before = after = n = 0
    for ident in sorted({x.identity for x in test}):
        mine = [x for x in test if x.identity == ident]
        shots = {}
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
    adapt = {
        "before": round(before / max(n, 1), 4),
        "after": round(after / max(n, 1), 4),
        "faces": n,
    }
    from cgvr.expression import evaluate_adaptive

    ev_ad = evaluate_adaptive(base, test, shots="neutral", method="template, adapted on neutral")
    on_neutral = {
        "accuracy": round(ev_ad.accuracy, 4),
        "rates": {k: round(v, 3) for k, v in ev_ad.rates.items()},
        "faces": int(ev_ad.confusion.sum()),
    }
    if args.plot:
        plot_evaluation(evs["template"], args.plot)
    if args.output:
        from cgvr.expression import Recognizer

        img = load_image(test[0].file)
        _write_image(args.output, draw_faces(img, Recognizer(base).classify_image(img)))
    res = {
        "faces": len(s),
        "train": len(train),
        "test": len(test),
        "methods": rows,
        "adaptation": adapt,
        "adaptive_on_neutral": on_neutral,
    }

    def text() -> str:
        lines = [
            f"shipped generated set: {len(s)} faces; {len(train)} train / {len(test)} test "
            "(held-out identities)"
        ]
        lines.append(evs["template"].table())
        for m, r in rows.items():
            lines.append(f"{m:9s} accuracy {r['accuracy'] * 100:5.1f}%")
        lines.append(
            f"adaptation (one frame a class of a new person): {adapt['before'] * 100:.1f}% → "
            f"{adapt['after'] * 100:.1f}% on {n} faces"
        )
        lines.append(
            "adaptive templates, each new person adapted on one neutral frame (not tested):"
        )
        lines.append(ev_ad.table())
        return "\n".join(lines)

    emit(args, res, text)
    return 0


def doctor_checks() -> list[Any]:
    """`cgvr doctor`: the face mesh model inside the mediapipe wheel, and a camera."""
    from cgvr.core.doctor import Check

    try:
        import mediapipe
        from mediapipe.python.solutions import face_mesh  # noqa: F401

        ok, detail = True, f"mediapipe {mediapipe.__version__} (face mesh model in the wheel)"
    except Exception as exc:
        ok, detail = False, f"mediapipe does not import ({type(exc).__name__}): run `uv sync`"
    cams = sorted(Path("/dev").glob("video*"))
    return [
        Check(
            "MediaPipe face mesh", ok, detail, "cgvr expression classify/adapt on images and video"
        ),
        Check(
            "camera",
            bool(cams),
            ", ".join(map(str, cams)) or "no /dev/video*",
            "cgvr expression classify --webcam",
        ),
    ]
