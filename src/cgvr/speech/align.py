"""Timed phones from audio: forced alignment with pocketsphinx 5, or phone recognition.

Replaces the paper's SAPI step (§4; §3.3.1 end: "a sequence of phonemes with its type
definition and timestamps"). With a transcript, pocketsphinx's en-US acoustic model aligns the
words (pass 1, a grammar of the transcript) and then their phones (pass 2). Words missing from
CMUdict get pronunciations from espeak-ng's letter-to-sound rules (grapheme to phoneme), so an
unknown word such as "yknow" aligns instead of failing. Without a transcript pocketsphinx's
phone language model recognizes phones; that is rougher (no lexicon constrains it).

Boundary refinement: pocketsphinx reports frame indices at 100 frames/s, where frame *f* spans
samples [f·160, f·160 + 410) at 16 kHz. A boundary between frames f−1 and f lies midway between
their window centres, i.e. at f·10 ms + (window/2 − hop/2) ≈ f·10 ms + 7.8 ms; we place it there
instead of at the frame's first sample, which removes the aligner's systematic early bias.

Long recordings (over 12 s): a rough word pass (every third frame scored) finds the pauses
between words, the recording is cut there into ~8-s stretches (:func:`_chunks`), and each
stretch gets the full two passes on its own — the words and phones are those of whole-file
alignment (same beams, same model) at a fraction of pass 2's cost, which grows faster than the
length. Half of the stretches may go to a worker process (:mod:`cgvr.speech.workers`); a cut
that turns out to lie inside speech is re-aligned across (:func:`_repair_cuts`).
"""

from __future__ import annotations

import functools
import os
import re
import threading
from collections.abc import Iterable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cgvr.core.audio import resample
from cgvr.core.errors import InputError, MissingDependencyError
from cgvr.core.progress import ProgressFn, report
from cgvr.speech.phones import SILENCE, espeak_to_arpabet_list, strip_stress
from cgvr.speech.prosody import _check_length, as_mono
from cgvr.speech.types import Phone, Word

#: What pocketsphinx's en-US model was trained on.
RECOGNIZER_RATE = 16_000
FRAME_RATE = 100
#: Window 0.025625 s, hop 0.01 s: a frame boundary sits (window − hop)/2 after the frame start.
BOUNDARY_OFFSET = (0.025625 - 0.01) / 2
_NOISE = {"<s>", "</s>", "<sil>", "[NOISE]", "+NSN+", "+SPN+", "+UH+", "+UM+", "++NOISE++"}
_lock = threading.Lock()


class TranscriptMismatch(InputError):
    """The transcript does not fit the audio (alignment failed or scores far below recognition)."""


@dataclass
class Alignment:
    """Words and phones with times; ``source`` is "alignment" or "recognition"."""

    words: list[Word]
    phones: list[Phone]
    source: str
    oov: list[str] = field(default_factory=list)  # words given pronunciations by G2P
    score_per_frame: float = 0.0


def normalize_transcript(text: str) -> list[str]:
    """Words of a transcript: lower case, punctuation dropped, apostrophes and hyphens kept."""
    if not isinstance(text, str):
        raise InputError("the transcript must be text")
    text = text.replace("\u2019", "'").lower()
    words = re.findall(r"[^\W_]+(?:['\-][^\W_]+)*", text)
    return [w.strip("'-") for w in words if w.strip("'-")]


def _model() -> tuple[str, str, str]:
    try:
        import pocketsphinx
    except ImportError:
        raise MissingDependencyError("pocketsphinx", "run `uv sync`") from None
    base = pocketsphinx.get_model_path()
    return (
        f"{base}/en-us/en-us",
        f"{base}/en-us/cmudict-en-us.dict",
        f"{base}/en-us/en-us-phone.lm.bin",
    )


_decoders: dict[tuple, object] = {}


def _decoder(**extra):  # type: ignore[no-untyped-def]
    """A pocketsphinx decoder for these options, built once per process.

    It starts with an empty dictionary: :func:`_lexicon` adds the words of each transcript
    (CMUdict's entries, else G2P) as they come. Loading all of CMUdict into each decoder takes
    0.4 s at best (over 1.5 s on a busy machine), more than aligning a short clip.
    Callers hold ``_lock``: a decoder is used by one alignment at a time.
    """
    from pocketsphinx import Decoder

    key = tuple(sorted(extra.items()))
    if key not in _decoders:
        hmm, _, _ = _model()
        # No dither here: _pcm16 dithers the samples itself (seeded, so every stretch of a
        # recording gets the same noise whichever process or call aligns it).
        _decoders[key] = Decoder(
            hmm=hmm,
            dict=os.devnull,
            samprate=RECOGNIZER_RATE,
            loglevel="FATAL",
            dither=False,
            **extra,
        )
    return _decoders[key]


@functools.cache
def _cmudict_text() -> str:
    return Path(_model()[1]).read_text(encoding="utf-8")


#: CMUdict entries already looked up: word → [(offset in the file, name, ARPAbet), …] ([] when
#: the word is not in CMUdict). A long recording's stretches and passes then scan once.
_cmudict_found: dict[str, list[tuple[int, str, str]]] = {}


def cmudict_entries(words: Iterable[str]) -> list[tuple[str, str]]:
    """CMUdict's ``(name, ARPAbet)`` entries for ``words``, every variant (``read``,
    ``read(2)``) in the dictionary's order; words not looked up before are found in one pass
    over the file."""
    wanted = set(words)
    new = sorted(wanted - _cmudict_found.keys(), key=len, reverse=True)
    if new:
        pattern = re.compile(
            r"^(" + "|".join(map(re.escape, new)) + r")(\(\d+\))? ([^\n]+)$", re.MULTILINE
        )
        for w in new:
            _cmudict_found[w] = []
        for m in pattern.finditer(_cmudict_text()):
            _cmudict_found[m[1]].append((m.start(), m[1] + (m[2] or ""), m[3].strip()))
    found = sorted(e for w in wanted for e in _cmudict_found[w])
    return [(name, pron) for _, name, pron in found]


def _pcm16(samples: np.ndarray, sample_rate: int) -> tuple[bytes, float]:
    x = as_mono(samples)
    _check_length(len(x), sample_rate)
    if sample_rate != RECOGNIZER_RATE:
        x = resample(x.astype(np.float32), sample_rate, RECOGNIZER_RATE).astype(np.float64)
    peak = float(np.max(np.abs(x), initial=0.0))
    if peak > 1.0:
        x = x / peak
    # Dither (±1 LSB triangular, seeded): digital silence (exact zeros, as synthesized speech
    # has in its pauses) gives log-energies of -inf that can leave the aligner with no path.
    rng = np.random.default_rng(1)
    tpdf = rng.random(len(x)) - rng.random(len(x))
    v = np.clip(np.rint(np.clip(x, -1, 1) * 32766 + tpdf), -32768, 32767)
    return v.astype(np.int16).tobytes(), len(x) / RECOGNIZER_RATE


def g2p(word: str) -> list[str]:
    """ARPAbet pronunciation of any word from espeak-ng's letter-to-sound rules."""
    from cgvr.speech.tts import text_to_phonemes

    phones = espeak_to_arpabet_list(text_to_phonemes(word))
    return phones or ["AH"]


#: Pronunciations this process gave words by G2P (decoders are cached, so remember them;
#: a worker process is handed the caller's, so both align the same phones).
_g2p_added: dict[str, str] = {}


def _lexicon(decoder, words: list[str]) -> list[str]:  # type: ignore[no-untyped-def]
    """Give the decoder every word of ``words`` it lacks: all CMUdict variants, else a G2P
    pronunciation; return the ones added by G2P now."""
    missing = [w for w in dict.fromkeys(words) if decoder.lookup_word(w) is None]
    entries = cmudict_entries(missing)
    known = {name.split("(")[0] for name, _ in entries}
    added = []
    for w in missing:
        if w not in known:
            if w not in _g2p_added:
                _g2p_added[w] = " ".join(g2p(w))
            entries.append((w, _g2p_added[w]))
            added.append(w)
    for k, (name, pron) in enumerate(entries):
        decoder.add_word(name, pron, k == len(entries) - 1)
    return added


def _run(decoder, pcm: bytes) -> None:  # type: ignore[no-untyped-def]
    decoder.start_utt()
    decoder.process_raw(pcm, full_utt=True)
    decoder.end_utt()


def _t(frame: int, duration: float) -> float:
    return float(min(max(frame / FRAME_RATE + BOUNDARY_OFFSET, 0.0), duration))


def _t0(frame: int, duration: float) -> float:
    return 0.0 if frame <= 0 else _t(frame, duration)


def align_phonemes(
    samples: np.ndarray,
    sample_rate: int,
    transcript: str | None = None,
    *,
    fallback_to_recognition: bool = False,
    min_score: float = -40.0,
    progress: ProgressFn | None = None,
    parallel: bool | None = None,
) -> Alignment:
    """Words and phones of a recording (any rate; resampled to 16 kHz inside).

    With ``transcript``: forced alignment (see the module notes). A transcript that cannot be
    aligned raises :class:`TranscriptMismatch`, or falls back to phone recognition when
    ``fallback_to_recognition`` is set; so does one whose acoustic score per frame (pocketsphinx
    log units over the whole recording) is below ``min_score`` — natural speech that matches
    its text scores about -10 to -20, synthetic speech about -35, a wrong text -50 — or that
    leaves over 30 % of the loud frames outside its words (text missing). Without a
    transcript: phone recognition.

    Recordings over 12 s are aligned in stretches cut between words (:func:`_chunks`);
    ``parallel`` (None: automatic, see :mod:`cgvr.speech.workers`) lets a worker process
    align half of them.
    """
    pcm, duration = _pcm16(samples, sample_rate)
    if duration < 0.05:
        return Alignment([], [], "none")
    if transcript is None or not transcript.strip():
        report(progress, 0.1, "recognizing phones (no transcript)")
        return _recognize(pcm, duration, parallel)
    words = normalize_transcript(transcript)
    if not words:
        raise InputError("the transcript has no words; give the text that is spoken")
    from cgvr.speech import workers

    pool = workers.get(parallel, duration)
    with _lock:
        try:
            result = _force_align(pcm, duration, words, progress, min_score, pool)
        except TranscriptMismatch:
            if not fallback_to_recognition:
                raise
            result = None
    if result is None:
        rec = _recognize(pcm, duration, parallel)
        rec.source = "recognition (the transcript did not match)"
        return rec
    return result


#: Pass-1 beams: pocketsphinx's defaults, then wide beams when they find no path.
_BEAMS: tuple[dict, ...] = ({}, {"beam": 1e-80, "wbeam": 1e-60, "pbeam": 1e-80})
#: Recordings longer than this (s) get their phones aligned chunk by chunk (see _chunks).
CHUNK_SECONDS = 8.0
_MISMATCH = (
    "the transcript could not be aligned to the audio: check that it is the text spoken "
    "in this recording, or ask for phone recognition instead (--fallback)"
)


def _is_noise(name: str) -> bool:
    return name in _NOISE or name.startswith("+") or name.startswith("[")


@dataclass
class _Piece:
    """Aligned words and phones of one stretch of audio, times in seconds of the recording."""

    words: list[tuple[float, float, str]]
    phones: list[Phone]
    score: int
    frames: int


def _two_pass(
    pcm: bytes, words: list[str], offset: int, duration: float, beams: tuple[dict, ...] = _BEAMS
) -> _Piece | None:
    """Word alignment (pass 1) then phone/state alignment (pass 2) of ``pcm``.

    ``offset`` is the frame of the recording where ``pcm`` starts; None when no beam finds a
    path through all the words.
    """
    text = " ".join(words)
    for opts in beams:
        d = _decoder(bestpath=False, **opts)
        _lexicon(d, words)
        d.set_align_text(text)
        _run(d, pcm)
        hyp = d.hyp()
        if hyp is None or not hyp.hypstr.strip():
            continue
        d.set_alignment()
        _run(d, pcm)
        al = d.get_alignment()
        if al is None:
            continue
        out_words, out_phones, score, frames = [], [], 0, 0
        for w in al:
            for ph in w:
                score += ph.score
                frames += ph.duration
        for w in al:
            name = re.sub(r"\(\d+\)$", "", w.name)
            if _is_noise(name):
                continue
            a, b = offset + w.start, offset + w.start + w.duration
            out_words.append((_t0(a, duration), _t(b, duration), name))
            for ph in w:
                label = strip_stress(ph.name)
                if label == SILENCE:
                    continue
                a, b = offset + ph.start, offset + ph.start + ph.duration
                out_phones.append(Phone(_t0(a, duration), _t(b, duration), label))
        if len(out_words) != len(words) or not out_phones:
            continue
        return _Piece(out_words, out_phones, score, frames)
    return None


#: The word pass that only places the cuts scores every third frame (``-ds 3``): half the
#: cost, and its word edges stay within a few frames of the full pass where there are pauses.
_ROUGH = {"ds": 3}


def _word_frames(pcm: bytes, words: list[str]) -> list[tuple[int, int]] | None:
    """A rough pass 1 over the whole recording: (first, last) frame of every transcript word."""
    text = " ".join(words)
    for opts in (_ROUGH, {**_ROUGH, **_BEAMS[1]}):
        d = _decoder(bestpath=False, **opts)
        _lexicon(d, words)
        d.set_align_text(text)
        _run(d, pcm)
        if d.hyp() is None:
            continue
        spans = [
            (s.start_frame, s.end_frame)
            for s in d.seg()
            if not _is_noise(re.sub(r"\(\d+\)$", "", s.word))
        ]
        if len(spans) == len(words):
            return spans
    return None


def _chunks(
    spans: list[tuple[int, int]], n_frames: int, target: float = CHUNK_SECONDS
) -> list[tuple[int, int, int, int]]:
    """Cut a recording between words into stretches of about ``target`` seconds.

    Pass 2 (state alignment) costs grow faster than the length of the utterance (66 s in one
    piece: 4.3 s; in 8-s pieces: 1.0 s), so long recordings are cut. Each cut lies in the
    middle of the longest inter-word gap (a pause where there is one) among the word
    boundaries 0.6–1.5 × ``target`` after the previous cut, so no word is split and the
    aligner sees each stretch with its own silence around it. Returns ``(first frame, end
    frame, first word, end word)`` per stretch.
    """
    t = int(target * FRAME_RATE)
    out = []
    cut, w0 = 0, 0
    while n_frames - cut > 1.5 * t:
        best = None
        for i in range(w0, len(spans) - 1):
            g0, g1 = spans[i][1] + 1, spans[i + 1][0]
            mid = (g0 + g1) // 2
            if mid - cut < 0.6 * t:
                continue
            if mid - cut > 1.5 * t:
                break
            key = (g1 - g0, -abs(mid - cut - t))
            if best is None or key > best[0]:
                best = (key, mid, i + 1)
        if best is None:  # one very long word: keep the rest whole
            break
        out.append((cut, best[1], w0, best[2]))
        cut, w0 = best[1], best[2]
    out.append((cut, n_frames, w0, len(spans)))
    return out


def _align_pieces(
    pcm: bytes, words: list[str], pieces: list[tuple[int, int, int, int]], duration: float
) -> list[_Piece | None]:
    """Two-pass alignment of each stretch (frames and words as :func:`_chunks` gives them)."""
    hop = 2 * RECOGNIZER_RATE // FRAME_RATE  # bytes a frame (16-bit samples)
    return [_two_pass(pcm[a * hop : b * hop], words[i:j], a, duration) for a, b, i, j in pieces]


def _align_pieces_locked(
    pcm: bytes,
    words: list[str],
    pieces: list[tuple[int, int, int, int]],
    duration: float,
    prons: dict[str, str] | None = None,
) -> list[_Piece | None]:
    """:func:`_align_pieces` for a worker process, with the caller's G2P pronunciations."""
    with _lock:
        for w, pron in (prons or {}).items():
            _g2p_added.setdefault(w, pron)
        return _align_pieces(pcm, words, pieces, duration)


def _repair_cuts(
    pcm: bytes,
    words: list[str],
    pieces: list[tuple[int, int, int, int]],
    result: list[_Piece],
    duration: float,
) -> list[_Piece | None]:
    """Re-align across a cut that the full alignment shows inside speech.

    The rough word pass can misplace a gap; when the words on both sides of a cut touch it
    (within one frame: speech runs through it) the two stretches are merged and aligned again
    as one.
    """
    bad = set()
    for k in range(len(pieces) - 1):
        c = pieces[k][1]
        if result[k].words[-1][1] >= _t(c - 1, duration) and result[k + 1].words[0][0] <= _t(
            c + 1, duration
        ):
            bad.add(k)
    if not bad:
        return list(result)
    out: list[_Piece | None] = []
    k = 0
    while k < len(pieces):
        j = k
        while j in bad:
            j += 1
        if j == k:
            out.append(result[k])
        else:
            a, _b, i0, _i1 = pieces[k]
            _a, b, _j0, j1 = pieces[j]
            out += _align_pieces(pcm, words, [(a, b, i0, j1)], duration)
        k = j + 1
    return out


def _force_align(
    pcm: bytes,
    duration: float,
    words: list[str],
    progress: ProgressFn | None,
    min_score: float = -40.0,
    pool: object | None = None,
) -> Alignment:
    n_frames = len(pcm) // (2 * RECOGNIZER_RATE // FRAME_RATE)
    result: list[_Piece | None] = [None]
    if duration > 1.5 * CHUNK_SECONDS:
        report(progress, 0.1, "aligning words")
        spans = _word_frames(pcm, words)
        if spans is not None:
            pieces = _chunks(spans, n_frames)
            report(progress, 0.5, f"aligning phones in {len(pieces)} stretches")
            result = _run_pieces(pcm, words, pieces, duration, pool)
            if all(r is not None for r in result):
                result = _repair_cuts(pcm, words, pieces, result, duration)  # type: ignore[arg-type]
    if any(r is None for r in result):
        # short, or a stretch found no path: the whole recording in one piece
        report(progress, 0.3, "aligning words and phones")
        result = [_two_pass(pcm, words, 0, duration)]
    if result[0] is None:
        raise TranscriptMismatch(_MISMATCH)
    pieces_ok = [r for r in result if r is not None]
    out_words = [
        Word(s, e, words[k] if words[k] == name else name)
        for k, (s, e, name) in enumerate(w for r in pieces_ok for w in r.words)
    ]
    out_phones = [p for r in pieces_ok for p in r.phones]
    score = sum(r.score for r in pieces_ok)
    frames = sum(r.frames for r in pieces_ok)
    oov = [w for w in dict.fromkeys(words) if w in _g2p_added]
    per_frame = score / max(frames, 1)
    unexplained = _speech_in_silence(pcm, out_phones)
    if unexplained > 0.3:
        raise TranscriptMismatch(
            f"the transcript does not match the audio: {unexplained:.0%} of the speech is "
            "left outside its words (is the text complete?); give the whole text spoken "
            "in this recording, or ask for phone recognition instead (--fallback)"
        )
    if per_frame < min_score:
        raise TranscriptMismatch(
            f"the transcript does not match the audio (acoustic score {per_frame:.1f} per "
            f"frame, below {min_score:.0f}; matching speech scores about -10 to -35): check "
            "that it is the text spoken in this recording, or ask for phone recognition "
            "instead (--fallback)"
        )
    return Alignment(out_words, out_phones, "alignment", oov, per_frame)


def _run_pieces(
    pcm: bytes,
    words: list[str],
    pieces: list[tuple[int, int, int, int]],
    duration: float,
    pool: object | None,
) -> list[_Piece | None]:
    """Align the stretches here, or half of them in ``pool``'s worker while this process
    does the other half (pocketsphinx holds the GIL, so threads would not help)."""
    if pool is None or len(pieces) < 2:
        return _align_pieces(pcm, words, pieces, duration)
    from cgvr.speech import workers

    # the worker takes the later stretches (it may still be measuring prosody first)
    k = (len(pieces) + 1) // 2
    prons = {w: _g2p_added[w] for w in words if w in _g2p_added}
    fut = workers.submit(pool, _align_pieces_locked, pcm, words, pieces[k:], duration, prons)
    head = _align_pieces(pcm, words, pieces[:k], duration)
    rest = workers.result(fut)
    if rest is None:  # the worker could not do it: do its part here
        rest = _align_pieces(pcm, words, pieces[k:], duration)
    return head + rest


def _speech_in_silence(pcm: bytes, phones: list[Phone]) -> float:
    """Fraction of loud 10 ms frames (within 30 dB of the loudest) that no phone covers."""
    x = np.frombuffer(pcm, dtype=np.int16).astype(np.float64)
    hop = RECOGNIZER_RATE // FRAME_RATE
    n = len(x) // hop
    if n == 0:
        return 0.0
    e = 10 * np.log10((x[: n * hop].reshape(n, hop) ** 2).mean(axis=1) + 1.0)
    loud = e > e.max() - 30.0
    covered = np.zeros(n, dtype=bool)
    for p in phones:
        covered[int(p.start * FRAME_RATE) : int(np.ceil(p.end * FRAME_RATE))] = True
    return float((loud & ~covered).sum() / max(loud.sum(), 1))


def recognize_phones(
    samples: np.ndarray, sample_rate: int, *, parallel: bool | None = None
) -> Alignment:
    """Phones without a transcript, by pocketsphinx's phone language model (rougher).

    A long recording is cut in two at its quietest moment near the middle and the second half
    is recognized by the worker process (``parallel``, as in :func:`align_phonemes`).
    """
    pcm, duration = _pcm16(samples, sample_rate)
    return _recognize(pcm, duration, parallel)


def _recognize(pcm: bytes, duration: float, parallel: bool | None) -> Alignment:
    from cgvr.speech import workers

    pool = workers.get(parallel, duration)
    hop = 2 * RECOGNIZER_RATE // FRAME_RATE  # bytes a frame (16-bit samples)
    cut = _quiet_middle(pcm, RECOGNIZE_HERE) if pool is not None else 0
    fut = workers.submit(pool, _recognize_locked, pcm[cut * hop :], cut, duration)
    with _lock:
        phones = _recognize_pcm(pcm[: cut * hop] if fut is not None else pcm, 0, duration)
    if fut is not None:
        rest = workers.result(fut)
        if rest is None:  # the worker failed: do it here
            with _lock:
                rest = _recognize_pcm(pcm[cut * hop :], cut, duration)
        phones += rest
    return Alignment([], phones, "recognition")


#: The share of a long recording this process recognizes (the worker takes the rest; without a
#: transcript :func:`cgvr.speech.analysis.analyze` measures the prosody here, so the two halves
#: start together: 66 s in 2.4-2.5 s end to end, 3.7-3.9 s with the prosody in the worker).
RECOGNIZE_HERE = 0.5


def _quiet_middle(pcm: bytes, at: float = 0.5) -> int:
    """The quietest 10-ms frame (energy smoothed over 100 ms) within 2 s of the fraction ``at``
    of the recording: where cutting it in two changes least of what the recognizer hears."""
    hop = RECOGNIZER_RATE // FRAME_RATE
    x = np.frombuffer(pcm, dtype=np.int16).astype(np.float32)
    n = len(x) // hop
    energy = np.convolve((x[: n * hop].reshape(n, hop) ** 2).mean(axis=1), np.ones(10), "same")
    mid = int(n * at)
    lo, hi = max(mid - 2 * FRAME_RATE, 1), min(mid + 2 * FRAME_RATE, n - 1)
    return int(lo + np.argmin(energy[lo:hi]))


def _recognize_pcm(pcm: bytes, offset: int, duration: float) -> list[Phone]:
    """Recognized phones of ``pcm``, which starts at frame ``offset`` of the recording.
    Callers hold ``_lock``."""
    _, _, phone_lm = _model()
    d = _decoder(allphone=phone_lm, lw=2.0, pip=0.3, beam=1e-20, pbeam=1e-20)
    _run(d, pcm)
    phones = []
    for seg in d.seg():
        label = strip_stress(seg.word)
        if label == SILENCE or label.startswith("+") or label in _NOISE:
            continue
        a, b = offset + seg.start_frame, offset + seg.end_frame + 1
        phones.append(Phone(_t0(a, duration), _t(b, duration), label))
    return phones


def _recognize_locked(pcm: bytes, offset: int, duration: float) -> list[Phone]:
    """:func:`_recognize_pcm` for the worker process."""
    with _lock:
        return _recognize_pcm(pcm, offset, duration)


__all__ = [
    "BOUNDARY_OFFSET",
    "RECOGNIZER_RATE",
    "Alignment",
    "TranscriptMismatch",
    "align_phonemes",
    "g2p",
    "normalize_transcript",
    "recognize_phones",
]
