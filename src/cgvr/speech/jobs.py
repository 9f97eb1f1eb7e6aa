"""The speech file jobs for ``cgvr batch``: ``accents`` and ``phones`` (see cgvr.core.filejobs)."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from cgvr.core.command import to_jsonable
from cgvr.core.filejobs import FileJob, Param
from cgvr.core.io import write_text_atomic
from cgvr.core.progress import ProgressFn

AUDIO_SUFFIXES = (".wav", ".flac", ".ogg")

TRANSCRIPT = Param(
    "transcript",
    str,
    "",
    "the spoken text, or a UTF-8 text file holding it (per item: a manifest column)",
    per_item=True,
    text_or_file=True,
)
FALLBACK = Param(
    "fallback",
    bool,
    False,
    "when the transcript does not match the audio, use phone recognition instead of failing",
)
ACCENT_PARAMS = (
    Param("strength_threshold", float, 0.45, "candidates need this fraction of the maximum",
          minimum=0.0, maximum=1.0),
    Param("min_gap", float, 0.3, "of accents closer than this (s) keep the stronger", minimum=0.0),
    Param("pause_reward", float, 0.3, "extra strength for the voiced region before a pause",
          minimum=0.0),
    Param("pitch_weight", float, 1.0, "weight of normalized pitch", minimum=0.0),
    Param("intensity_weight", float, 1.0, "weight of normalized intensity", minimum=0.0),
    Param("pitch_floor", float, None, "Hz (default: estimated for the speaker)", minimum=10.0),
    Param("pitch_ceiling", float, None, "Hz (default: estimated for the speaker)", minimum=20.0),
)  # fmt: skip


def accent_params(params: dict[str, Any]):  # type: ignore[no-untyped-def]
    """The :class:`~cgvr.speech.AccentParams` named in a job's parameters."""
    from cgvr.speech.prosody import AccentParams

    return AccentParams(**{p.name: params[p.name] for p in ACCENT_PARAMS}).checked()


def _transcript(params: dict[str, Any]) -> str | None:
    text = str(params.get("transcript") or "").strip()
    return text or None


def load_speech(audio: Path) -> tuple[np.ndarray, int]:
    """A recording as mono float32 samples and its rate; an empty file is an empty signal (its
    result is empty, not an error). Long recordings are refused from the header (core.audio)."""
    from cgvr.core.audio import audio_info, load_audio

    info = audio_info(audio)
    if info.frames == 0:
        return np.zeros(0, dtype=np.float32), info.sample_rate
    samples, rate = load_audio(audio, mono=True)
    return samples[:, 0], rate


def compute_accents(
    x: np.ndarray,
    rate: int,
    params: dict[str, Any],
    progress: ProgressFn | None = None,
    transcript: str | None = None,
):  # type: ignore[no-untyped-def]
    """Pitch accents (§3.3.1) + timed words/phones of mono samples with the job's parameters
    (``transcript`` overrides the parameter: `--sample` speaks its own text)."""
    from cgvr.speech.analysis import analyze

    return analyze(
        x,
        transcript or _transcript(params),
        accent_params(params),
        sample_rate=rate,
        recognize=params["recognize"],
        fallback_to_recognition=params["fallback"],
        progress=progress,
    )


def accents_document(result: Any) -> Any:
    """What ``STEM.accents.json`` holds and `cgvr speech accents --json` prints."""
    return to_jsonable(result.to_dict())


def write_json(path: Path, doc: Any) -> Path:
    write_text_atomic(path, json.dumps(to_jsonable(doc), indent=2) + "\n")
    return path


def run_accents(
    audio: Path, params: dict[str, Any], out_stem: Path, progress: ProgressFn | None = None
) -> list[Path]:
    """Pitch accents (§3.3.1) + timed words/phones of one recording → ``STEM.accents.json``
    (the document `cgvr speech accents --json` prints)."""
    x, rate = load_speech(audio)
    result = compute_accents(x, rate, params, progress)
    result.audio = audio.name
    return [write_json(Path(f"{out_stem}.accents.json"), accents_document(result))]


def compute_phones(
    x: np.ndarray,
    rate: int,
    params: dict[str, Any],
    progress: ProgressFn | None = None,
    transcript: str | None = None,
):  # type: ignore[no-untyped-def]
    """Timed words and phones (forced alignment, or recognition without a transcript)."""
    from cgvr.speech.align import align_phonemes

    return align_phonemes(
        x, rate, transcript or _transcript(params), fallback_to_recognition=params["fallback"],
        progress=progress,
    )  # fmt: skip


def phones_document(al: Any, name: str, duration: float) -> dict[str, Any]:
    """What ``STEM.phones.json`` holds and `cgvr speech phones --json` prints."""
    return {
        "audio": name,
        "duration": round(duration, 4),
        "source": al.source,
        "words": [w.to_dict() for w in al.words],
        "phones": [p.to_dict() for p in al.phones],
        "g2p_words": al.oov,
    }


def write_phones_textgrid(path: Path, al: Any, duration: float) -> Path:
    """The alignment as a Praat TextGrid (tiers ``words`` and ``phones``, ARPAbet)."""
    from cgvr.speech.textgrid import write_textgrid

    write_textgrid(
        path,
        {
            "words": [(w.start, w.end, w.text) for w in al.words],
            "phones": [(p.start, p.end, p.phone) for p in al.phones],
        },
        duration,
    )
    return path


def run_phones(
    audio: Path, params: dict[str, Any], out_stem: Path, progress: ProgressFn | None = None
) -> list[Path]:
    """Timed words and phones → ``STEM.phones.json`` and ``STEM.TextGrid`` (ARPAbet tiers)."""
    x, rate = load_speech(audio)
    al = compute_phones(x, rate, params, progress)
    duration = len(x) / rate
    js = write_json(Path(f"{out_stem}.phones.json"), phones_document(al, audio.name, duration))
    return [js, write_phones_textgrid(Path(f"{out_stem}.TextGrid"), al, duration)]


def warm_speech() -> None:
    """A batch worker's warm-up: the analysis modules and the alignment decoder, built with the
    settings the speech helper process warms (cgvr.speech.workers._serve: the first beam's
    decoder), 0.4–1.5 s otherwise paid by each worker's first item."""
    from cgvr.speech import align, analysis, prosody  # noqa: F401

    with align._lock:
        align._decoder(bestpath=False)


JOBS = [
    FileJob(
        "accents",
        "pitch accents (time, strength, word, vowel) and timed phones of a recording",
        run_accents,
        AUDIO_SUFFIXES,
        (".accents.json",),
        (
            TRANSCRIPT,
            *ACCENT_PARAMS,
            Param("recognize", bool, True, "without a transcript, recognize phones (slower)"),
            FALLBACK,
        ),
        system="speech",
        warmup=warm_speech,
    ),
    FileJob(
        "phones",
        "timed words and phones (forced alignment, or recognition without a transcript)",
        run_phones,
        AUDIO_SUFFIXES,
        (".phones.json", ".TextGrid"),
        (TRANSCRIPT, FALLBACK),
        system="speech",
        warmup=warm_speech,
    ),
]
