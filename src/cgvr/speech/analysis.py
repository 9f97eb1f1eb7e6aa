"""``analyze``: one call from a recording (and its text) to everything the animation needs."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from cgvr.core.audio import load_audio
from cgvr.core.errors import Cancelled, InputError
from cgvr.core.progress import ProgressFn, report, scaled
from cgvr.speech import workers
from cgvr.speech.align import align_phonemes
from cgvr.speech.prosody import (
    AccentParams,
    Prosody,
    as_mono,
    attach_words,
    extract_prosody,
    score_regions,
    select_accents,
)
from cgvr.speech.types import SpeechAnalysis


def analyze(
    audio: str | os.PathLike[str] | np.ndarray,
    transcript: str | None = None,
    params: AccentParams | None = None,
    *,
    sample_rate: int | None = None,
    recognize: bool = True,
    fallback_to_recognition: bool = False,
    progress: ProgressFn | None = None,
    parallel: bool | None = None,
) -> SpeechAnalysis:
    """Pitch accents (§3.3.1) and timed words/phones of a recording.

    ``audio`` is a file path (WAV/FLAC/OGG) or samples with ``sample_rate``. With
    ``transcript`` the phones come from forced alignment; without it, from phone recognition
    when ``recognize`` (rougher), else none. Accents carry the word and vowel they fall on.

    ``parallel`` (None: automatic for recordings ≥ 20 s on ≥ 2 cores with one idle; True
    forces it, False never; see :mod:`cgvr.speech.workers`) measures the prosody and
    half of the alignment in a worker process (:mod:`cgvr.speech.workers`) beside this one.
    The phones are those of a serial run up to a frame on a few of them (pocketsphinx keeps
    Gaussian-selection history from one utterance to the next).
    """
    p = (params or AccentParams()).checked()
    name = None
    if isinstance(audio, str | os.PathLike):
        name = Path(audio).name
        report(progress, 0.0, "reading the recording")
        samples, rate = load_audio(audio, mono=True)
        x = samples[:, 0].astype(np.float64)
    else:
        if sample_rate is None:
            raise InputError("analyze(samples) needs the sample_rate of the samples")
        x, rate = as_mono(audio), int(sample_rate)
    words, phones, source, notes = [], [], "none", []
    wanted = bool(transcript and transcript.strip()) or recognize
    pool = None
    if wanted and len(x) >= 0.1 * rate and float(np.max(np.abs(x), initial=0.0)) >= 1e-5:
        pool = workers.get(parallel, len(x) / rate)
    report(progress, 0.05, "pitch, intensity and glottal cycles")
    # With a transcript the worker measures the prosody while this process makes the rough
    # word pass; without one the worker starts on its part of the phone recognition instead.
    aligning = bool(transcript and transcript.strip())
    fut = workers.submit(pool if aligning else None, extract_prosody, x, rate, p)
    pros = None if fut is not None else extract_prosody(x, rate, p)
    al, failure = None, None
    if wanted and (pros is None or pros.voiced):
        try:
            al = align_phonemes(
                x,
                rate,
                transcript,
                fallback_to_recognition=fallback_to_recognition,
                progress=scaled(progress, 0.3, 0.95),
                parallel=pool is not None,
            )
        except Cancelled:
            raise
        except Exception as exc:  # re-raised below unless the audio holds no speech
            failure = exc
    if pros is None:
        pros = workers.result(fut) or extract_prosody(x, rate, p)
    if wanted and not pros.voiced:
        notes.append("no voiced speech found: no accents and no phones")
        al, failure = None, None
    if failure is not None:
        raise failure
    if al is not None:
        words, phones, source = al.words, al.phones, al.source
        if al.oov:
            notes.append("pronounced by grapheme-to-phoneme rules: " + ", ".join(al.oov))
        if source.startswith("recognition"):
            notes.append(
                "phones from phone recognition without a transcript: rougher than forced alignment"
            )
    result = accents_of(pros, p, words, phones, source, name=name, sample_rate=rate)
    result.notes.extend(notes)
    report(progress, 1.0, "done")
    return result


def accents_of(
    pros: Prosody,
    params: AccentParams,
    words: list | None = None,
    phones: list | None = None,
    source: str = "none",
    *,
    name: str | None = None,
    sample_rate: int = 0,
) -> SpeechAnalysis:
    """Score and select accents on measured prosody (cheap: re-run it when thresholds change)."""
    regions = score_regions(pros.voiced, pros.pauses, pros.duration, params)
    accents = attach_words(select_accents(regions, params), words or [], phones or [])
    return SpeechAnalysis(
        duration=pros.duration,
        sample_rate=sample_rate,
        pitch=pros.pitch,
        intensity=pros.intensity,
        cycles=pros.cycles,
        voiced=regions,
        pauses=pros.pauses,
        accents=accents,
        words=list(words or []),
        phones=list(phones or []),
        phones_source=source,
        pitch_range=pros.pitch_range,
        audio=name,
        params=params.to_dict(),
    )


__all__ = ["accents_of", "analyze"]
