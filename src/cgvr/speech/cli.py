"""``cgvr speech ...``: pitch accents, timed phones and text to speech from the command line."""

from __future__ import annotations

import argparse
import csv
import io
import json
import sys
from pathlib import Path

import numpy as np

from cgvr.core.audio import save_audio
from cgvr.core.command import add_command, add_group, emit, log
from cgvr.core.errors import InputError
from cgvr.core.filejobs import add_file_command
from cgvr.core.io import read_text_limited, write_text_atomic
from cgvr.core.progress import progress_bar
from cgvr.speech.jobs import (
    JOBS,
    accent_params,
    accents_document,
    compute_accents,
    compute_phones,
    load_speech,
    phones_document,
    write_json,
    write_phones_textgrid,
)

ACCENTS, PHONES = (next(j for j in JOBS if j.name == n) for n in ("accents", "phones"))

#: The sentence ``--sample`` speaks (generated with espeak-ng, never a copied recording).
SAMPLE_TEXT = (
    "Speaking avatars need gestures. This system finds the pitch accents in any speech, "
    "and the strongest ones drive the biggest movements."
)


def register(subparsers: argparse._SubParsersAction) -> None:
    speech = add_group(
        subparsers,
        "speech",
        help="pitch accents, timed phones and text to speech (BodySpeech, paper 01 §3.3.1)",
        description="Speech analysis for speaking avatars: pitch accents (time + strength) from "
        "glottal cycles, pitch and intensity (Praat), timed words and phones (pocketsphinx), "
        "and text to speech with exact phoneme times (espeak-ng).",
    )
    p = add_file_command(
        speech,
        ACCENTS,
        _accents,
        help="detect pitch accents (time, strength 0..1, word, vowel)",
        description="Detect pitch accents as in BodySpeech §3.3.1: nuclei of voiced regions "
        "scored by normalized pitch + intensity, a reward before pauses, then the strength "
        "threshold and the minimum gap. The options are the `accents` file job's parameters "
        "(`cgvr batch accents` takes the same, as --params key=value).\n\nexamples:\n"
        "  cgvr speech accents talk.wav --transcript 'the text that is spoken'\n"
        "  cgvr speech accents talk.wav --transcript talk.txt --json\n"
        "  cgvr speech accents talk.wav --strength-threshold 0.6 --min-gap 0.4 --plot fig5.png\n"
        "  cgvr speech accents --sample --plot sample.png   # a generated sentence",
        input_metavar="audio",
        input_help="a WAV, FLAC or OGG recording",
        input_optional=True,
        flags={"transcript": ("-t",)},
        negations={"recognize": "--no-phones"},
    )
    _sample_arg(p)
    p.add_argument("--csv", action="store_true", help="print the accents as CSV")
    p.add_argument("--plot", type=Path, help="draw the paper's Fig. 5 into this PNG")

    p = add_file_command(
        speech,
        PHONES,
        _phones,
        help="timed words and phones (forced alignment, or recognition without a transcript)",
        description="Words and phones with start/end times. With a transcript: forced "
        "alignment with pocketsphinx (unknown words get grapheme-to-phoneme pronunciations). "
        "Without one: phone recognition, which is rougher. The options are the `phones` file "
        "job's parameters (`cgvr batch phones` writes STEM.phones.json and STEM.TextGrid)."
        "\n\nexamples:\n"
        "  cgvr speech phones talk.wav --transcript talk.txt -o talk.TextGrid\n"
        "  cgvr speech phones talk.wav --transcript 'hello there' -o talk.json\n"
        "  cgvr speech phones talk.wav --json          # recognition, no transcript",
        input_metavar="audio",
        input_help="a WAV, FLAC or OGG recording",
        input_optional=True,
        flags={"transcript": ("-t",)},
    )
    _sample_arg(p)
    p.add_argument(
        "-o", "--output", type=Path, help="write .TextGrid (tiers words, phones; ARPAbet) or .json"
    )

    p = add_command(
        speech,
        "say",
        _say,
        help="text to speech with espeak-ng; phoneme and word times",
        description="Speak a text with espeak-ng and write the audio; every phoneme comes with "
        "its exact start and end time.\n\nexamples:\n"
        "  cgvr speech say 'Hello there, how are you?' -o hello.wav\n"
        "  cgvr speech say 'Hello there' -o hello.wav --phones hello.json --voice en-gb "
        "--rate 140",
    )
    p.add_argument("text", help="the text to speak (or @FILE to read a UTF-8 text file)")
    p.add_argument("-o", "--output", type=Path, required=True, help="output .wav/.flac/.ogg")
    p.add_argument("--phones", type=Path, help="also write the phoneme/word events as JSON")
    p.add_argument("--voice", default="en-us", help="espeak-ng voice (en-us, en-gb, en-us+f3…)")
    p.add_argument("--rate", type=int, default=160, help="speaking rate, words per minute")


def _sample_arg(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--sample", action="store_true", help="use a generated sample sentence instead of AUDIO"
    )


def read_transcript(value: str | None) -> str | None:
    """``value`` itself, or the text of the file it names (UTF-8, refused otherwise)."""
    if value is None:
        return None
    p = Path(value)
    if len(value) < 4096 and "\n" not in value and p.suffix and p.is_file():
        return read_text_limited(p, 16 * 1024 * 1024, what="transcript")
    if p.suffix.lower() in {".txt", ".lab"} and " " not in value:
        raise InputError(f"{value}: no such transcript file; check the path")
    return value


def _load(args: argparse.Namespace, params: dict) -> tuple[np.ndarray, int, str | None, str]:
    """The samples, rate, transcript and name the command works on: AUDIO (as the file job
    loads it) or the generated sample sentence."""
    transcript = str(params.get("transcript") or "").strip() or None
    if args.sample:
        from cgvr.speech.tts import synthesize

        syn = synthesize(SAMPLE_TEXT)
        return syn.audio, syn.sample_rate, transcript or SAMPLE_TEXT, "sample (espeak-ng)"
    if args.input is None:
        raise InputError("give an AUDIO file (WAV, FLAC or OGG), or --sample")
    x, rate = load_speech(args.input)
    return x, rate, transcript, args.input.name


def _accents(args: argparse.Namespace, params: dict) -> None:
    if args.json and args.csv:
        raise InputError("choose one of --json and --csv")
    accent_params(params)
    if args.plot is not None and args.plot.suffix.lower() != ".png":
        raise InputError(f"{args.plot}: --plot writes a PNG; give a name ending in .png")
    x, rate, transcript, name = _load(args, params)
    with progress_bar("analyzing speech") as bar:
        result = compute_accents(x, rate, params, bar, transcript)
    result.audio = name
    if args.plot is not None:
        from cgvr.speech.plot import save_figure

        save_figure(args.plot, result, x, rate)
        log(f"wrote {args.plot}")
    for note in result.notes:
        log(f"note: {note}")
    if args.csv:
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(["time", "strength", "word", "vowel"])
        for a in result.accents:
            w.writerow([f"{a.time:.4f}", f"{a.strength:.4f}", a.word or "", a.vowel or ""])
        sys.stdout.write(buf.getvalue())
        return

    def human() -> str:
        lines = [
            f"{name}: {result.duration:.2f} s, {len(result.accents)} pitch accent(s), "
            f"phones from {result.phones_source}"
        ]
        lines += [
            f"  {a.time:8.3f} s  strength {a.strength:4.2f}  {a.word or '-':<16} {a.vowel or '-'}"
            for a in result.accents
        ]
        return "\n".join(lines)

    emit(args, accents_document(result), human)


def _phones(args: argparse.Namespace, params: dict) -> None:
    out = args.output
    if out is not None and out.suffix.lower() not in {".textgrid", ".json"}:
        raise InputError(f"{out}: write .TextGrid or .json")
    x, rate, transcript, name = _load(args, params)
    with progress_bar("aligning phones") as bar:
        al = compute_phones(x, rate, params, bar, transcript)
    duration = len(x) / rate
    doc = phones_document(al, name, duration)
    if al.source.startswith("recognition"):
        log("note: phones from phone recognition without a transcript: rougher than alignment")
    if out is not None:
        if out.suffix.lower() == ".json":
            write_json(out, doc)
        else:
            write_phones_textgrid(out, al, duration)
        log(f"wrote {out}")
    emit(
        args,
        doc,
        lambda: "\n".join(
            [f"{name}: {len(al.words)} word(s), {len(al.phones)} phone(s) ({al.source})"]
            + [f"  {p.start:8.3f} {p.end:8.3f}  {p.phone}" for p in al.phones]
        ),
    )


def _say(args: argparse.Namespace) -> None:
    from cgvr.speech.tts import synthesize

    text = args.text
    if text.startswith("@"):
        text = read_text_limited(text[1:], 1024 * 1024, what="text")
    if args.output.suffix.lower() not in {".wav", ".flac", ".ogg"}:
        raise InputError(f"{args.output}: write .wav, .flac or .ogg audio")
    if args.phones is not None and args.phones.suffix.lower() != ".json":
        raise InputError(f"{args.phones}: --phones writes JSON; give a name ending in .json")
    syn = synthesize(text, args.voice, args.rate)
    if not len(syn.audio):
        raise InputError("espeak-ng produced no audio for this text; give words to speak")
    save_audio(args.output, syn.audio, syn.sample_rate)
    doc = {"output": str(args.output), **syn.to_dict()}
    if args.phones is not None:
        write_text_atomic(args.phones, json.dumps(syn.to_dict(), indent=2) + "\n")
    emit(
        args,
        doc,
        lambda: (
            f"wrote {args.output}: {syn.duration:.2f} s, "
            f"{len(syn.words)} word(s), {len(syn.phonemes)} phoneme(s) at {syn.sample_rate} Hz"
        ),
    )
