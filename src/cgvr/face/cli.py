"""``cgvr lipsync`` and ``cgvr face ...``: lip sync with emphatic visemes from the command line."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np

from cgvr.core.command import add_command, add_group, emit, log
from cgvr.core.errors import InputError
from cgvr.core.filejobs import add_file_command, given
from cgvr.core.io import write_bytes_atomic, write_text_atomic
from cgvr.core.progress import progress_bar
from cgvr.face.jobs import JOBS, check_params, copy_beside, lipsync_animation, write_lipsync

LIPSYNC = JOBS[0]

_EXT = {".json": "json", ".tsv": "tsv", ".xml": "xml", ".dat": "dat", ".csv": "csv", ".glb": "glb"}


def register(subparsers: argparse._SubParsersAction) -> None:
    p = add_file_command(
        subparsers,
        LIPSYNC,
        _lipsync,
        help="lip sync from speech: Rhubarb TSV/JSON/XML/DAT, per-frame CSV, or a glb",
        description="Facial animation from a recording (BodySpeech §3.3.3): timed phones become "
        "visemes (the 15 categories of Table 1) blended over each phone's start and end; vowels "
        "on a pitch accent are opened more or less by the accent's strength (Fig. 7).\n\n"
        "formats: json/tsv/xml/dat are Rhubarb Lip Sync's (A–H, X = silence), so Rhubarb "
        "integrations read them; csv = per-frame morph weights (ARKit names); weights = the "
        "same as JSON with Oculus viseme curves; glb = the generated face with the animation."
        "\n\nThe options are the `lipsync` file job's parameters (`cgvr batch lipsync` takes "
        "the same).\n\n"
        "examples:\n"
        "  cgvr lipsync talk.wav --transcript talk.txt -o talk.tsv\n"
        "  cgvr lipsync talk.wav -t 'hello there' --format json\n"
        "  cgvr lipsync talk.wav -t talk.txt --face-emphasis 0.4 -o talk.glb\n"
        "  cgvr lipsync talk.wav --textgrid talk.TextGrid -o talk.csv --preview talk.png\n"
        "  cgvr lipsync talk.wav -t talk.txt -o talk.json --preview talk.mp4\n"
        "  cgvr lipsync --sample -o sample.glb",
        input_metavar="audio",
        input_help="a WAV, FLAC or OGG recording",
        input_optional=True,
        flags={"transcript": ("-t",), "format": ("-f",)},
    )
    p.add_argument("--sample", action="store_true", help="use a generated sample sentence")
    p.add_argument("-o", "--output", type=Path, help="output file (format from its extension)")
    p.add_argument(
        "--preview",
        type=Path,
        help="OUT.mp4: the avatar's head speaking, with the audio (rendered on the CPU); "
        "OUT.png: a contact sheet of the mouth shapes used",
    )
    p.add_argument(
        "--preview-size", type=int, default=320, help="width = height of the video (pixels)"
    )

    face = add_group(
        subparsers,
        "face",
        help="viseme profiles and previews (BodySpeech §3.2.2)",
        description="The viseme model: 15 Table-1 categories as blendshape weights, emphatic "
        "vowel forms, Oculus and Rhubarb mappings. Lip sync itself is `cgvr lipsync`.",
    )
    q = add_command(
        face,
        "profile",
        _profile,
        help="print or write the viseme profile (edit it, pass it with --profile)",
        description="The default (or a given) profile as JSON.\n\nexamples:\n"
        "  cgvr face profile -o my_visemes.json\n  cgvr face profile --profile my.json --json",
    )
    q.add_argument("--profile", type=Path, help="check and print this profile instead")
    q.add_argument("-o", "--output", type=Path, help="write it here")
    q = add_command(
        face,
        "visemes",
        _visemes,
        help="a PNG contact sheet of every viseme and emphatic form",
        description="Draw the mouth at every viseme (and the low/high emphatic forms of the "
        "vowels) without a GPU.\n\nexamples:\n  cgvr face visemes -o visemes.png\n"
        "  cgvr face visemes --profile my.json -o mine.png",
    )
    q.add_argument("--profile", type=Path)
    q.add_argument("-o", "--output", type=Path, required=True, help="PNG file")
    q.add_argument("--model", choices=["avatar", "simple"], default="avatar")


def _sheet(frames: list, prof, model: str):  # type: ignore[no-untyped-def]
    """A contact sheet on the avatar (default) or the generated face."""
    from cgvr.face.mouth import contact_sheet, face_model

    if model == "avatar":
        from cgvr.face.avatar import load_avatar

        av = load_avatar()
        prof.check_morphs(av.morph_names)
        return contact_sheet(frames, av)
    return contact_sheet(frames, face_model(prof.blendshapes))


def _png(img) -> bytes:  # type: ignore[no-untyped-def]
    import io

    buf = io.BytesIO()
    img.save(buf, format="PNG")
    return buf.getvalue()


def _visemes(args: argparse.Namespace) -> None:
    from cgvr.face.profile import CATEGORY_NAMES, VOWEL_CATEGORIES, load_profile

    prof = load_profile(args.profile)
    frames = []
    for c, name in enumerate(CATEGORY_NAMES):
        frames.append((name, prof.viseme(c)))
        if c in VOWEL_CATEGORIES:
            frames.append((name + " low", prof.viseme(c, "low")))
            frames.append((name + " high", prof.viseme(c, "high")))
    sheet = _sheet(frames, prof, args.model)
    write_bytes_atomic(args.output, _png(sheet))
    emit(args, {"output": args.output, "cells": len(frames)}, f"wrote {args.output}")


def _profile(args: argparse.Namespace) -> None:
    from cgvr.face.profile import default_profile_dict, load_profile

    doc = load_profile(args.profile).raw if args.profile else default_profile_dict()
    text = json.dumps(doc, indent=2) + "\n"
    if args.output:
        write_text_atomic(args.output, text)
        emit(args, {"output": args.output}, f"wrote {args.output}")
    elif args.json:
        emit(args, doc, "")
    else:
        sys.stdout.write(text)


def _video(args: argparse.Namespace, anim, prof, audio: Path | None, syn) -> None:  # type: ignore[no-untyped-def]
    """The --preview .mp4: the avatar's head with the recording (or the sample) muxed in."""
    import tempfile

    from cgvr.core.audio import save_audio
    from cgvr.face.video import write_preview_mp4

    with tempfile.TemporaryDirectory(prefix="cgvr-preview-") as tmp:
        if audio is None and syn is not None:
            audio = Path(tmp) / "sample.wav"
            save_audio(audio, np.asarray(syn.audio), syn.sample_rate)
        with progress_bar("preview video") as bar:
            write_preview_mp4(args.preview, anim, prof, audio, size=args.preview_size, progress=bar)


def _lipsync(args: argparse.Namespace, params: dict) -> None:
    from cgvr.face.export import rhubarb_cues
    from cgvr.speech.cli import SAMPLE_TEXT

    if not given(args, "format"):
        params["format"] = _EXT.get(args.output.suffix.lower(), "tsv") if args.output else "tsv"
    fmt = params["format"]
    if fmt == "glb" and args.output is None:
        raise InputError("--format glb needs -o OUT.glb (a binary file is not printed)")
    if args.preview is not None and args.preview.suffix.lower() not in (".png", ".mp4"):
        raise InputError(f"--preview {args.preview}: give an .mp4 (video) or a .png (sheet)")
    if args.preview is not None and args.preview.suffix.lower() == ".mp4":
        if params["model"] != "avatar":
            raise InputError("--preview .mp4 shows the avatar: leave --model at 'avatar'")
        if not 64 <= args.preview_size <= 2048 or args.preview_size % 16:
            raise InputError(
                f"--preview-size must be a multiple of 16 in 64..2048, got {args.preview_size}"
            )
    check_params(params)
    if not args.sample and args.input is None:
        raise InputError("give an AUDIO file (WAV, FLAC or OGG), or --sample")
    with progress_bar("lipsync") as bar:
        if args.sample:
            from cgvr.speech.tts import synthesize

            syn = synthesize(SAMPLE_TEXT)
            analysis, anim, prof = lipsync_animation(
                (syn.audio, syn.sample_rate), params, bar, params["transcript"] or SAMPLE_TEXT
            )
            sound = "sample.wav"
        else:
            analysis, anim, prof = lipsync_animation(args.input, params, bar)
            sound = str(args.input)
    for w in analysis.notes + anim.warnings:
        log(f"warning: {w}")
    text = write_lipsync(anim, prof, params, args.output, sound)
    extra = None
    if fmt == "glb" and not args.sample and args.output is not None:
        extra = args.output.with_suffix(args.input.suffix.lower())
        copy_beside(args.input, extra)
    if fmt == "glb" and args.sample and args.output is not None:
        from cgvr.core.audio import save_audio

        extra = args.output.with_suffix(".wav")
        save_audio(extra, np.asarray(syn.audio), syn.sample_rate)
    if args.preview and args.preview.suffix.lower() == ".mp4":
        _video(args, anim, prof, None if args.sample else args.input, syn if args.sample else None)
    elif args.preview:
        used = sorted({v.category for v in anim.visemes})
        names = {v.category: v.name for v in anim.visemes}
        frames = [(names[c], prof.viseme(c)) for c in used]
        write_bytes_atomic(args.preview, _png(_sheet(frames, prof, params["model"])))
    cues = rhubarb_cues(anim)
    result = {
        "audio": sound,
        "format": fmt,
        "output": args.output,
        "audio_copy": extra,
        "preview": args.preview,
        "duration": round(anim.duration, 3),
        "frames": len(anim.times),
        "phones_source": analysis.phones_source,
        "accents": len(analysis.accents),
        "emphatic_vowels": sum(v.accent is not None for v in anim.visemes),
        "mouth_cues": [{"start": s, "end": e, "value": v} for s, e, v in cues],
        "warnings": analysis.notes + anim.warnings,
    }
    if args.json:
        emit(args, result, "")
    elif text is not None and args.output is None:
        sys.stdout.write(text)
    else:
        msg = (
            f"wrote {args.output} ({len(cues)} mouth cues, {len(anim.times)} frames, "
            f"{result['emphatic_vowels']} emphatic vowels)"
        )
        emit(args, result, msg)
