"""``cgvr bodyspeech AUDIO -o OUT.glb`` and ``cgvr bodyspeech-profile new|show|migrate``."""

from __future__ import annotations

import argparse
import json
from pathlib import Path
from typing import Any

from cgvr.bodyspeech.jobs import JOBS, OUTPUT_PARAMS, bodyspeech_params, generate_bodyspeech
from cgvr.core.command import add_command, add_group, emit, log
from cgvr.core.errors import InputError
from cgvr.core.filejobs import add_file_command
from cgvr.core.progress import progress_bar

BODYSPEECH = JOBS[0]


def register(subparsers: argparse._SubParsersAction) -> None:
    p = add_file_command(
        subparsers,
        BODYSPEECH,
        _bodyspeech,
        help="speech → gestures + emphatic face on the avatar, one glb (BodySpeech, paper 01)",
        description="The whole BodySpeech system (paper 01 §3): the recording's pitch accents "
        "(§3.3.1) select gestural phrases from a gesture motion graph and align their stroke "
        "apexes with the accents (§3.3.2); the phones become visemes, opened more on stressed "
        "vowels (§3.3.3). Body and face land on the default avatar in ONE glTF animation clip "
        "('bodyspeech'), so Blender and three.js play them together; the recording is copied "
        "beside the glb.\n\n"
        "The sliders of the paper's synthesis screen (§4, Fig. 9) are the options: "
        "--strength-threshold and --min-gap (fewer/more accents, so fewer/more gestures), "
        "--gesture-emphasis (stronger strokes) and --face-emphasis (wider jaw on stressed "
        "vowels), each emphasis in [-1, +1].\n\n"
        "examples:\n"
        "  cgvr bodyspeech talk.wav                # writes talk-bodyspeech.glb + talk.wav\n"
        "  cgvr bodyspeech talk.wav -t talk.txt -o talk.glb --bvh talk.bvh --face-csv f.csv\n"
        "  cgvr bodyspeech talk.wav -t 'the words' --gesture-emphasis 0.5 --face-emphasis 0.3\n"
        "  cgvr bodyspeech talk.wav --strength-threshold 0.3 --min-gap 0.2 --timeline t.json\n"
        "  cgvr bodyspeech talk.wav --profile mine.bsprofile -o talk.glb --plot talk.png\n"
        "  cgvr bodyspeech --sample -o sample.glb  # a generated sentence (espeak-ng)\n\n"
        "The options are the `bodyspeech` file job's parameters (`cgvr batch bodyspeech` "
        "takes the same).",
        input_metavar="audio",
        input_help="a WAV, FLAC or OGG recording",
        input_optional=True,
        omit=OUTPUT_PARAMS,
        flags={"transcript": ("-t",), "fallback": ("--fallback-recognition",)},
    )
    p.add_argument("--sample", action="store_true", help="use a generated sample sentence")
    p.add_argument(
        "-o", "--output", type=Path, help="the .glb to write (default: AUDIO-bodyspeech.glb here)"
    )
    s = p.add_argument_group("side outputs")
    s.add_argument("--bvh", type=Path, help="the body motion as BVH (CMU-named skeleton)")
    s.add_argument("--face-csv", type=Path, help="per-frame face morph weights as CSV")
    s.add_argument(
        "--timeline", type=Path, help="accents, placed gestures and costs, visemes (JSON)"
    )
    s.add_argument("--plot", type=Path, help="the Fig. 5-style picture with the gestures (PNG)")

    prof = add_group(
        subparsers,
        "bodyspeech-profile",
        help="BodySpeech profiles: gesture graph + visemes in one versioned file",
        description="A profile bundles the gesture motion graph (paper 01 §3.2.1, Fig. 8) and "
        "the viseme weights (§3.2.2): what the studio's 'New profile' tab saves and "
        "`cgvr bodyspeech --profile` loads.",
    )
    q = add_command(
        prof,
        "new",
        _new,
        help="make a profile from motion databases and a viseme profile",
        description="Build a gesture motion graph from the embedded databases and/or your BVH "
        "(annotated by a DB.gestures.json beside it, or automatically) and bundle it with the "
        "visemes. With neither --bvh, --database nor graph options the profile refers to the "
        "embedded default graph.\n\nexamples:\n"
        "  cgvr bodyspeech-profile new calm -o calm.bsprofile --database neutral\n"
        "  cgvr bodyspeech-profile new mine -o m.bsprofile --bvh a.bvh --bvh b.bvh --threshold .9\n"
        "  cgvr bodyspeech-profile new wide -o wide.bsprofile --visemes my.json --plot graph.png",
    )
    q.add_argument("name", help="the profile's name (letters, digits, _ . -; no spaces)")
    q.add_argument("-o", "--output", type=Path, required=True, help="the .bsprofile to write")
    q.add_argument(
        "--database",
        action="append",
        default=[],
        help="an embedded database by name (neutral, aggressive); repeatable",
    )
    q.add_argument(
        "--bvh", type=Path, action="append", default=[], help="a BVH database; repeatable"
    )
    q.add_argument("--threshold", type=float, help="similarity threshold s0 of transition edges")
    q.add_argument(
        "--joint-weights", type=Path, help="JSON {joint: weight} for the posture distance"
    )
    q.add_argument("--visemes", type=Path, help="a viseme profile JSON (`cgvr face profile -o`)")
    q.add_argument("--plot", type=Path, help="a PNG picture of the graph")
    q = add_command(prof, "show", _show, help="describe a profile (migrating older forms)")
    q.add_argument("profile", type=Path)
    q = add_command(
        prof,
        "migrate",
        _migrate,
        help="rewrite an older profile (a viseme JSON or a .gmg) as a current .bsprofile",
    )
    q.add_argument("profile", type=Path)
    q.add_argument("-o", "--output", type=Path, required=True)


def _check_out(path: Path | None, suffix: str, what: str) -> None:
    if path is not None and path.suffix.lower() != suffix:
        raise InputError(f"{what} must end in {suffix}, got {path.name}")


def _bodyspeech(args: argparse.Namespace, job_params: dict[str, Any]) -> None:
    from cgvr.bodyspeech.export import (
        write_audio_beside,
        write_bodyspeech_bvh,
        write_bodyspeech_glb,
        write_face_csv,
        write_timeline,
        write_timeline_png,
    )
    from cgvr.bodyspeech.pipeline import resolve_profile
    from cgvr.core.io import existing_file
    from cgvr.speech.cli import SAMPLE_TEXT

    if args.input is None and not args.sample:
        raise InputError("give an AUDIO file (WAV, FLAC or OGG), or --sample")
    if args.input is not None and args.sample:
        raise InputError("give an AUDIO file or --sample, not both")
    bodyspeech_params(job_params)
    out = args.output
    if out is None:
        stem = "sample" if args.sample else args.input.stem
        out = Path(f"{stem}-bodyspeech.glb")
    _check_out(out, ".glb", "-o")
    _check_out(args.bvh, ".bvh", "--bvh")
    _check_out(args.face_csv, ".csv", "--face-csv")
    _check_out(args.timeline, ".json", "--timeline")
    _check_out(args.plot, ".png", "--plot")
    for p in (out, args.bvh, args.face_csv, args.timeline, args.plot):
        if p is not None and not p.resolve().parent.is_dir():
            raise InputError(f"cannot write {p}: folder {p.parent} does not exist")
    profile = resolve_profile(job_params["profile"] or None)
    for note in profile.notes:
        log(f"note: {note}")
    with progress_bar("bodyspeech") as bar:
        if args.sample:
            from cgvr.speech import synthesize

            syn = synthesize(SAMPLE_TEXT)
            result = generate_bodyspeech(
                syn.audio, job_params, profile, bar, sample_rate=syn.sample_rate,
                transcript=job_params["transcript"] or SAMPLE_TEXT,
            )  # fmt: skip
            result.analysis.audio = "sample.wav"
            source = None
        else:
            source = existing_file(args.input)
            result = generate_bodyspeech(source, job_params, profile, bar)
        write_bodyspeech_glb(out, result)
    audio_copy = write_audio_beside(out, result, source)
    written = {"glb": out, "audio": audio_copy}
    if args.bvh:
        written["bvh"] = write_bodyspeech_bvh(args.bvh, result)
    if args.face_csv:
        written["face_csv"] = write_face_csv(args.face_csv, result)
    if args.timeline:
        written["timeline"] = write_timeline(args.timeline, result)
    if args.plot:
        written["plot"] = write_timeline_png(args.plot, result)
    for w in result.warnings:
        log(f"warning: {w}")
    summary = result.summary()
    doc = {
        "audio": result.analysis.audio,
        "outputs": written,
        **summary,
        "gesture_timeline": [g.to_dict() for g in result.placed],
        "warnings": result.warnings,
    }
    t = summary["timings"]
    human = (
        f"wrote {out} ({summary['duration']:.2f} s, {summary['frames']} frames: "
        f"{summary['accents']} pitch accents, {summary['gestures']} gestures, "
        f"{summary['emphatic_vowels']} emphatic vowels) and {audio_copy}\n"
        + "".join(f"wrote {p}\n" for k, p in written.items() if k not in ("glb", "audio"))
        + "time: "
        + ", ".join(f"{k} {v:.2f} s" for k, v in t.items())
    )
    emit(args, doc, human)


def _build_graph(args: argparse.Namespace) -> Any:
    from cgvr.bodyspeech.profile import _gesture

    gesture = _gesture()
    dbs = []
    if args.database:
        known = {db.name: db for db in gesture.default_databases()}
        for name in args.database:
            if name not in known:
                raise InputError(
                    f"no embedded database {name!r}; the embedded ones are {', '.join(known)}"
                )
            dbs.append(known[name])
    for path in args.bvh:
        dbs.append(gesture.load_database(path))
    kwargs: dict[str, Any] = {}
    if args.threshold is not None:
        kwargs["threshold"] = args.threshold
    if args.joint_weights is not None:
        from cgvr.core.io import read_text_limited

        try:
            weights = json.loads(read_text_limited(args.joint_weights, 1 << 20, what="JSON"))
        except json.JSONDecodeError as exc:
            raise InputError(f"{args.joint_weights}: not valid JSON ({exc})") from None
        if not isinstance(weights, dict) or not all(
            isinstance(v, int | float) and v >= 0 for v in weights.values()
        ):
            raise InputError(f"{args.joint_weights}: give an object {{joint: weight >= 0}}")
        kwargs["joint_weights"] = {str(k): float(v) for k, v in weights.items()}
    if not dbs and not kwargs:
        return None
    if not dbs:
        dbs = list(gesture.default_databases())
    with progress_bar("gesture graph") as bar:
        return gesture.build_motion_graph(dbs, gesture.GraphParams(**kwargs), progress=bar)


def _new(args: argparse.Namespace) -> None:
    from cgvr.bodyspeech.profile import check_name, make_profile, save_bodyspeech_profile
    from cgvr.face import load_profile

    check_name(args.name)
    _check_out(args.output, ".bsprofile", "-o")
    _check_out(args.plot, ".png", "--plot")
    visemes = load_profile(args.visemes) if args.visemes else None
    graph = _build_graph(args)
    prof = make_profile(args.name, graph, visemes,
                        sources=[*args.database, *[str(b) for b in args.bvh]])  # fmt: skip
    saved = save_bodyspeech_profile(prof, args.output)
    if args.plot:
        from cgvr.bodyspeech.profile import _gesture

        _gesture().plot_graph(saved.graph(), args.plot)
    doc = {"output": args.output, **saved.to_dict()}
    emit(args, doc, lambda: f"wrote {args.output}\n" + _describe(saved.to_dict()))


def _describe(d: dict) -> str:
    lines = [
        f"profile {d['name']} (format version {d['version']}, revision {d['revision']}, "
        f"saved {d['saved_at'] or 'never'})",
        f"gesture graph: {d['gesture']}"
        + (
            f" ({d['graph_bytes']} bytes, sha256 {d['graph_sha256'][:12]}…)"
            if d["graph_sha256"]
            else ""
        ),
        f"visemes: {d['blendshapes']} blendshapes",
    ]
    rep = d.get("graph_report") or {}
    if rep:
        lines.append(
            "graph: "
            + ", ".join(f"{k} {v}" for k, v in rep.items() if not isinstance(v, dict | list))
        )
    if d.get("sources"):
        lines.append("sources: " + ", ".join(d["sources"]))
    lines += [f"note: {n}" for n in d.get("notes", [])]
    return "\n".join(lines)


def _show(args: argparse.Namespace) -> None:
    from cgvr.bodyspeech.profile import read_bodyspeech_profile

    d = read_bodyspeech_profile(args.profile).to_dict()
    emit(args, d, lambda: _describe(d))


def _migrate(args: argparse.Namespace) -> None:
    from cgvr.bodyspeech.profile import read_bodyspeech_profile, save_bodyspeech_profile

    _check_out(args.output, ".bsprofile", "-o")
    prof = read_bodyspeech_profile(args.profile)
    notes = list(prof.notes)
    saved = save_bodyspeech_profile(prof, args.output)
    d = {"output": args.output, **saved.to_dict(), "migration": notes}
    emit(args, d, lambda: f"wrote {args.output}\n" + "\n".join(notes or ["already current"]))
