"""``cgvr gesture annotate|graph|synth|info``: BodySpeech gestures from the command line."""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from cgvr.core.command import add_command, add_group, emit, log
from cgvr.core.errors import InputError
from cgvr.core.io import read_text_limited, write_text_atomic
from cgvr.core.progress import progress_bar

_ANN_HELP = (
    "annotation thresholds (automatic annotation, when no DB.gestures.json or DB.gestures.csv is "
    "beside the BVH)"
)


def register(subparsers: argparse._SubParsersAction) -> None:
    g = add_group(
        subparsers,
        "gesture",
        help="BodySpeech gestures: annotate mocap, build a gesture motion graph, synthesize",
        description="Speech-driven beat gestures (BodySpeech §3.2.1, §3.3.2): gestural phrases "
        "from BVH mocap (annotation file or automatic annotation), a gesture motion graph "
        "(GMG), and gestures whose stroke apexes land on the pitch accents of a recording.\n\n"
        "Without --profile the embedded default database is used: a SYNTHETIC procedural "
        "beat-gesture library (neutral + aggressive, ~1 min each) on the default avatar.\n\n"
        "examples:\n"
        "  cgvr gesture synth talk.wav -o talk.glb --timeline talk.json\n"
        "  cgvr gesture annotate my.bvh --plot my.png\n"
        "  cgvr gesture graph my.bvh other.bvh -o mine.gmg --plot graph.png\n"
        "  cgvr gesture synth talk.wav --profile mine.gmg -o talk.bvh\n"
        "  cgvr gesture info mine.gmg",
    )
    p = add_command(
        g,
        "annotate",
        _annotate,
        help="find gestural phrases and their phases in a BVH; write DB.gestures.json",
        description="Automatic annotation of a BVH: hand speed minima and still stretches are "
        "phase boundaries, a phrase runs from leaving rest to returning, its stroke is the "
        "highest-effort movement, the hold the still stretch after it, the apex the stroke's "
        "point of maximum extension. Correct the file by hand (or in a spreadsheet: -o X.csv) "
        "if needed: `graph` and `synth` use it (found beside the BVH as DB.gestures.json or "
        "DB.gestures.csv).\n\n"
        "CSV: comment lines '# frames: N', '# fps: F', '# rest_frame: R', then the columns "
        "gesture_id,phase,start,end,apex — one row per phase; rows sharing a gesture_id form "
        "one gestural phrase; phase is preparation/stroke/hold/retraction; start/end are 0-based "
        "frames (end exclusive); apex (strokes only) the frame of maximum extension.\n\n"
        "examples:\n"
        "  cgvr gesture annotate talk.bvh                 # writes talk.gestures.json\n"
        "  cgvr gesture annotate talk.bvh -o talk.gestures.csv   # the same as CSV\n"
        "  cgvr gesture annotate talk.bvh -o fixed.json --plot talk.png --json\n"
        "  cgvr gesture annotate talk.bvh --stroke-speed 0.5 --still-speed 0.1",
    )
    p.add_argument("bvh", type=Path, help="a BVH motion-capture file")
    p.add_argument(
        "-o",
        "--output",
        type=Path,
        help="annotation file, .json or .csv (default DB.gestures.json)",
    )
    p.add_argument("--plot", type=Path, help="PNG of the hands' speed and the phases")
    p.add_argument("--force", action="store_true", help="overwrite an existing annotation file")
    p.add_argument(
        "--rest-frame",
        type=int,
        help="the frame that shows the rest pose (default: the hands' lowest still position)",
    )
    _annotate_args(p)

    p = add_command(
        g,
        "graph",
        _graph,
        help="build a gesture motion graph profile (.gmg) from BVH databases",
        description="The GMG of §3.2.1: GPs (and every stroke as its own 'only stroke' GP) "
        "as nodes, original edges between consecutive GPs, transition edges where the "
        "joint-angle posture distance between a GP's end and another's start is below s0, "
        "optimal blend lengths, the largest strongly connected component. Prints the "
        "paper tool's graph information.\n\n"
        "examples:\n"
        "  cgvr gesture graph neutral.bvh aggressive.bvh -o talk.gmg\n"
        "  cgvr gesture graph my.bvh -o my.gmg --threshold 0.3 --plot graph.png\n"
        '  cgvr gesture graph my.bvh -o my.gmg --joint-weights weights.json   # {"Head": 0.5}\n'
        "  cgvr gesture graph --default -o default.gmg --json",
    )
    p.add_argument("bvh", type=Path, nargs="*", help="BVH databases (one skeleton)")
    p.add_argument("-o", "--output", type=Path, required=True, help="the profile (.gmg)")
    p.add_argument("--default", action="store_true", help="include the embedded databases")
    p.add_argument("--threshold", "-s", type=float, default=None, help="s0 (default 0.08)")
    p.add_argument("--joint-weights", type=Path, help="JSON {joint name: weight}")
    p.add_argument("--plot", type=Path, help="PNG picture of the graph")
    p.add_argument("--no-reuse", action="store_true", help="do not add strokes as GPs")
    _annotate_args(p)

    p = add_command(
        g,
        "synth",
        _synth,
        help="gestures for a speech recording: out.bvh or out.glb (the avatar)",
        description="Pitch accents of AUDIO (cgvr.speech) drive a walk on the GMG (§3.3.2): "
        "for each accent the cheapest reachable GP by C = C_smooth + C_emphasis + C_time, "
        "warped so its stroke apex lands on the accent minus a random anticipation, blended "
        "into the stream; starts and ends at rest. --timeline writes which GP went where.\n\n"
        "examples:\n"
        "  cgvr gesture synth talk.wav -o talk.glb\n"
        "  cgvr gesture synth talk.wav -t talk.txt -o talk.bvh --timeline talk.json --plot t.png\n"
        "  cgvr gesture synth talk.wav --profile my.gmg --gesture-emphasis 0.3 --seed 7 -o a.glb\n"
        "  cgvr gesture synth --accents accents.json --duration 12 -o a.bvh",
    )
    p.add_argument("audio", type=Path, nargs="?", help="a WAV, FLAC or OGG recording")
    p.add_argument("-o", "--output", type=Path, required=True, help="out.bvh or out.glb")
    p.add_argument("--profile", type=Path, help="a .gmg profile (default: the embedded one)")
    p.add_argument("--transcript", "-t", help="the spoken text, or a text file holding it")
    p.add_argument("--gesture-emphasis", type=float, default=0.0, help="-1..+1, added to accents")
    p.add_argument("--seed", type=int, default=0, help="seed of the anticipation draws")
    p.add_argument(
        "--time-cost",
        choices=["paper", "deviation"],
        default="paper",
        help="Eq. 2's normalized warp (paper) or |w - 1| (deviation: no warp is cheapest)",
    )
    p.add_argument("--timeline", type=Path, help="write the timeline JSON here")
    p.add_argument("--plot", type=Path, help="PNG of accents and placed gestures")
    p.add_argument(
        "--accents", type=Path, help="JSON [[time, strength], ...] instead of analysing AUDIO"
    )
    p.add_argument("--duration", type=float, help="seconds (with --accents and no AUDIO)")

    p = add_command(
        g,
        "info",
        _info,
        help="graph information of a profile (or of the embedded default)",
        description="Nodes, edges and GPs (initial/final), branching factor and threshold — "
        "what the paper's tool shows under 'Graph information'.\n\n"
        "examples:\n  cgvr gesture info\n  cgvr gesture info my.gmg --json",
    )
    p.add_argument("profile", type=Path, nargs="?", help="a .gmg profile")


def _annotate_args(p: argparse.ArgumentParser) -> None:
    from cgvr.gesture.annotate import AnnotateParams

    d = AnnotateParams()
    grp = p.add_argument_group(_ANN_HELP)
    grp.add_argument("--hands", default=",".join(d.hands), help="hand joints, comma-separated")
    grp.add_argument("--still-speed", type=float, default=d.still_speed, help="m/s")
    grp.add_argument("--stroke-speed", type=float, default=d.stroke_speed, help="m/s")
    grp.add_argument("--rest-distance", type=float, default=d.rest_distance, help="m")
    grp.add_argument("--min-hold", type=float, default=d.min_hold, help="s")
    grp.add_argument("--smooth", type=float, default=d.smooth, help="frames (Gaussian sigma)")


def _ann_params(args: argparse.Namespace):  # type: ignore[no-untyped-def]
    from cgvr.gesture.annotate import AnnotateParams

    hands = tuple(h.strip() for h in str(args.hands).split(",") if h.strip())
    return AnnotateParams(
        hands=hands,
        still_speed=args.still_speed,
        stroke_speed=args.stroke_speed,
        rest_distance=args.rest_distance,
        min_hold=args.min_hold,
        smooth=args.smooth,
    )


def _check_png(path: Path | None) -> None:
    if path is not None and path.suffix.lower() != ".png":
        raise InputError(f"{path}: plots are PNG; give a name ending in .png")


def _annotate(args: argparse.Namespace) -> None:
    from cgvr.core.exchange.bvh import read_bvh
    from cgvr.gesture.annotate import annotation_path_for, make_database, write_annotation

    _check_png(args.plot)
    params = _ann_params(args)
    out = args.output or annotation_path_for(args.bvh)
    if out.suffix.lower() not in (".json", ".csv"):
        raise InputError(
            f"{out}: the annotation file is JSON or CSV; give a name ending in .json or .csv"
        )
    if args.output is None and out.exists() and not args.force:
        raise InputError(
            f"{out} exists (it may hold hand corrections); pass --force to overwrite it or "
            "-o to write elsewhere"
        )
    motion = read_bvh(args.bvh)
    rest = None
    if args.rest_frame is not None:
        if not 0 <= args.rest_frame < motion.num_frames:
            raise InputError(
                f"--rest-frame {args.rest_frame} is outside the BVH's frames "
                f"0..{motion.num_frames - 1}"
            )
        from cgvr.gesture.annotate import rest_from_frame

        rest = rest_from_frame(motion, args.rest_frame)
    db = make_database(args.bvh.stem, motion, None, params, rest, str(args.bvh))
    if args.rest_frame is not None:
        db.meta["rest_frame"] = args.rest_frame
    rest_frame = db.meta.get("rest_frame")
    write_annotation(out, db.phrases, motion.num_frames, motion.fps, args.bvh.name, rest_frame)
    log(f"wrote {out}")
    if args.plot is not None:
        from cgvr.gesture.plot import plot_annotation

        plot_annotation(
            motion,
            db.phrases,
            args.plot,
            params,
            title=f"{args.bvh.name}: {len(db.phrases)} gestural phrases",
        )
        log(f"wrote {args.plot}")
    counts = dict.fromkeys(("preparation", "stroke", "hold", "retraction"), 0)
    for gp in db.phrases:
        for ph in gp.phases:
            counts[ph.kind] += 1
    result = {
        "bvh": str(args.bvh),
        "annotation": str(out),
        "frames": motion.num_frames,
        "fps": round(motion.fps, 4),
        "phrases": len(db.phrases),
        "phases": counts,
        "rest_frame": rest_frame,
        "strengths": [round(gp.strength, 3) for gp in db.phrases],
    }
    emit(
        args,
        result,
        lambda: (
            f"{args.bvh.name}: {len(db.phrases)} gestural phrases in {motion.num_frames} frames "
            f"({counts['stroke']} strokes, {counts['hold']} holds) → {out}"
        ),
    )


def _graph(args: argparse.Namespace) -> None:
    from cgvr.gesture.annotate import load_database
    from cgvr.gesture.generate import default_databases
    from cgvr.gesture.graph import GraphParams, build_motion_graph, graph_report, save_profile

    _check_png(args.plot)
    if not args.bvh and not args.default:
        raise InputError("give one or more BVH databases, or --default for the embedded one")
    weights = None
    if args.joint_weights is not None:
        try:
            weights = json.loads(read_text_limited(args.joint_weights, 1024 * 1024))
        except json.JSONDecodeError as exc:
            raise InputError(
                f'{args.joint_weights}: not JSON ({exc.msg}); expected {{"JointName": weight, ...}}'
            ) from None
        if not isinstance(weights, dict):
            raise InputError(f"{args.joint_weights}: expected a JSON object {{joint: weight}}")
        try:
            weights = {str(k): float(v) for k, v in weights.items()}
        except (TypeError, ValueError):
            raise InputError(f"{args.joint_weights}: every weight must be a number") from None
    kw = {} if args.threshold is None else {"threshold": args.threshold}
    params = GraphParams(joint_weights=weights, reuse_strokes=not args.no_reuse, **kw)
    ann = _ann_params(args)
    dbs = default_databases() if args.default else []
    for path in args.bvh:
        dbs.append(load_database(path, params=ann))
        log(f"{path}: {len(dbs[-1].phrases)} gestural phrases ({dbs[-1].meta.get('annotation')})")
    with progress_bar("building the gesture motion graph") as bar:
        graph = build_motion_graph(dbs, params, progress=bar)
    if args.output.suffix.lower() != ".gmg":
        raise InputError(f"{args.output}: profiles are .gmg files; give a name ending in .gmg")
    save_profile(graph, args.output)
    log(f"wrote {args.output}")
    if args.plot is not None:
        from cgvr.gesture.graph import plot_graph

        plot_graph(graph, args.plot)
        log(f"wrote {args.plot}")
    rep = graph_report(graph) | {"profile": str(args.output)}
    emit(args, rep, lambda: _report_text(rep))


def _report_text(rep: dict) -> str:
    return (
        f"Graph information (s0 = {rep['threshold']:g}):\n"
        f"  Initial GP: {rep['gps_initial']:<6} Initial edges: {rep['edges_initial']}\n"
        f"  Final GP:   {rep['gps_final']:<6} Final edges:   {rep['edges_final']}\n"
        f"  nodes {rep['nodes']} (with rest), only-stroke GPs {rep['only_stroke_gps']}, "
        f"branching factor {rep['branching_factor']:.2f}, sources {', '.join(rep['sources'])}"
    )


def _read_accents(path: Path) -> list[tuple[float, float]]:
    try:
        doc = json.loads(read_text_limited(path, 16 * 1024 * 1024))
    except json.JSONDecodeError as exc:
        raise InputError(f"{path}: not JSON ({exc.msg})") from None
    if isinstance(doc, dict) and "accents" in doc:  # a `cgvr speech accents --json` result
        doc = [[a.get("time"), a.get("strength")] for a in doc["accents"]]
    try:
        out = [(float(t), float(s)) for t, s in doc]
    except (TypeError, ValueError):
        raise InputError(
            f"{path}: expected [[time, strength], ...] or the JSON of `cgvr speech accents`"
        ) from None
    return out


def _synth(args: argparse.Namespace) -> None:
    from cgvr.gesture.graph import default_graph, load_profile
    from cgvr.gesture.synth import SynthesisParams, synthesize_from_accents

    _check_png(args.plot)
    suffix = args.output.suffix.lower()
    if suffix not in (".bvh", ".glb"):
        raise InputError(f"{args.output}: write .bvh or .glb")
    params = SynthesisParams(
        gesture_emphasis=args.gesture_emphasis, seed=args.seed, time_cost=args.time_cost
    )
    graph = load_profile(args.profile) if args.profile is not None else None
    if args.accents is not None:
        accents = _read_accents(args.accents)
        duration = args.duration
        if args.audio is not None:
            from cgvr.core.audio import audio_info

            info = audio_info(args.audio)
            duration = info.frames / info.sample_rate
        if duration is None:
            raise InputError("--accents needs AUDIO or --duration SECONDS")
        words = None
    else:
        if args.audio is None:
            raise InputError("give an AUDIO file (WAV, FLAC or OGG), or --accents with --duration")
        from cgvr.speech import analyze

        transcript = _transcript(args.transcript)
        with progress_bar("analyzing speech") as bar:
            analysis = analyze(args.audio, transcript, recognize=False, progress=bar)
        accents = [(a.time, a.strength) for a in analysis.accents]
        duration = analysis.duration
        words = {round(a.time, 4): a.word for a in analysis.accents}
    if graph is None:
        graph = default_graph()
    with progress_bar("placing gestures") as bar:
        anim = synthesize_from_accents(graph, accents, float(duration), params, progress=bar)
    _write_motion(args.output, anim.motion, graph)
    log(f"wrote {args.output}")
    doc = anim.timeline_dict()
    if words:
        for g in doc["gestures"]:
            g["word"] = words.get(round(g["accent_time"], 4))
    doc["audio"] = None if args.audio is None else str(args.audio)
    doc["profile"] = None if args.profile is None else str(args.profile)
    if args.timeline is not None:
        write_text_atomic(args.timeline, json.dumps(doc, indent=1) + "\n")
        log(f"wrote {args.timeline}")
    if args.plot is not None:
        from cgvr.gesture.plot import plot_timeline

        plot_timeline(anim, args.plot)
        log(f"wrote {args.plot}")
    result = {
        "output": str(args.output),
        "duration": round(float(duration), 4),
        "accents": len(accents),
        "gestures": len(anim.timeline),
        "skipped": len(anim.skipped),
        "frames": anim.motion.num_frames,
        "timeline": doc if args.timeline is None else str(args.timeline),
    }
    emit(
        args,
        result,
        lambda: (
            f"{len(anim.timeline)} gestures for {len(accents)} pitch accents over "
            f"{float(duration):.2f} s ({len(anim.skipped)} skipped) → {args.output}"
        ),
    )


def _transcript(value: str | None) -> str | None:
    if value is None:
        return None
    p = Path(value)
    if len(value) < 4096 and "\n" not in value and p.suffix and p.is_file():
        return read_text_limited(p, 16 * 1024 * 1024, what="transcript")
    if p.suffix.lower() in {".txt", ".lab"} and " " not in value:
        raise InputError(f"{value}: no such transcript file; check the path")
    return value


def _write_motion(path: Path, motion, graph) -> None:  # type: ignore[no-untyped-def]
    from cgvr.gesture.export import write_gesture_bvh, write_gesture_glb

    if path.suffix.lower() == ".bvh":
        write_gesture_bvh(path, motion)
    else:
        write_gesture_glb(path, motion)


def _info(args: argparse.Namespace) -> None:
    from cgvr.gesture.graph import default_graph, graph_report, load_profile

    graph = load_profile(args.profile) if args.profile is not None else default_graph()
    rep = graph_report(graph) | {"profile": str(args.profile) if args.profile else "default"}
    emit(args, rep, lambda: _report_text(rep))
