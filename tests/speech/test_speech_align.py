"""Forced alignment and phone recognition against real recordings with reference TextGrids."""

from __future__ import annotations

import difflib
import os

import numpy as np
import pytest
from speech_helpers import reference_phones, reference_words

from cgvr.core.audio import load_audio
from cgvr.core.errors import InputError
from cgvr.speech import TranscriptMismatch, align_phonemes, g2p
from cgvr.speech.align import normalize_transcript

# 8.9 s of read speech (LJ Speech) and 26.7 s of unscripted monologue with pauses, fillers
# and the out-of-dictionary "yknow" (MFA test corpus); the benchmark sweeps every file.
FILES = ["LJ050-0278", "acoustic_corpus"]


def boundary_errors(ref, ours) -> np.ndarray:
    """|start and end differences| of phones matched by label sequence alignment."""
    sm = difflib.SequenceMatcher(a=[r[2] for r in ref], b=[p.phone for p in ours], autojunk=False)
    out = []
    for a, b, n in sm.get_matching_blocks():
        for k in range(n):
            out += [ours[b + k].start - ref[a + k][0], ours[b + k].end - ref[a + k][1]]
    return np.abs(np.array(out))


@pytest.fixture(scope="module")
def aligned(shared_data):
    out = {}
    for name in FILES:
        x, rate = load_audio(shared_data / "speech" / f"{name}.wav")
        lab = shared_data / "speech" / f"{name}.lab"
        grid = shared_data / "speech" / f"{name}.TextGrid"
        text = lab.read_text() if lab.exists() else " ".join(reference_words(grid))
        out[name] = (align_phonemes(x, rate, text), reference_phones(grid), text)
    return out


def test_phone_boundaries_match_the_reference_textgrids(aligned) -> None:
    pooled = []
    for name, (al, ref, _text) in aligned.items():
        err = boundary_errors(ref, al.phones)
        assert len(err) >= 1.6 * len(ref), f"{name}: too few phones matched"
        assert np.median(err) <= 0.025, name
        assert np.percentile(err, 90) <= 0.050, name
        pooled.append(err)
    allerr = np.concatenate(pooled)
    assert np.median(allerr) <= 0.025 and np.percentile(allerr, 90) <= 0.050


def test_long_file_with_fillers_and_unknown_words_aligns(aligned) -> None:
    al, _ref, text = aligned["acoustic_corpus"]
    assert al.source == "alignment"
    assert "yknow" in al.oov
    assert [w.text for w in al.words] == normalize_transcript(text)
    starts = [p.start for p in al.phones]
    assert starts == sorted(starts) and all(p.end > p.start for p in al.phones)


def test_g2p_gives_plausible_pronunciations() -> None:
    assert g2p("yknow")[-2:] == ["N", "OW"]
    assert g2p("blorfing")[0] == "B" and "NG" in g2p("blorfing")


def test_wrong_transcript_is_refused_or_falls_back(shared_data) -> None:
    x, rate = load_audio(shared_data / "speech" / "61-70968-0000.wav")
    with pytest.raises(TranscriptMismatch, match="does not match"):
        align_phonemes(x, rate, "hello")
    rec = align_phonemes(x, rate, "hello", fallback_to_recognition=True)
    assert rec.source.startswith("recognition") and len(rec.phones) > 20


def test_recognition_without_transcript_is_rough_but_real(shared_data) -> None:
    x, rate = load_audio(shared_data / "speech" / "61-70968-0000.wav")
    rec = align_phonemes(x, rate, None)
    assert rec.source == "recognition" and rec.words == []
    # the transcript's phones should mostly appear in order (rough: edit ratio, not equality)
    ref = ["HH", "IY", "B", "IH", "G", "AE", "N"]
    got = [p.phone for p in rec.phones]
    assert difflib.SequenceMatcher(a=ref, b=got[:15]).ratio() > 0.3
    assert 0 < rec.phones[0].start < rec.phones[-1].end <= 4.905


def test_empty_transcripts_are_input_errors() -> None:
    with pytest.raises(InputError, match="no words"):
        align_phonemes(np.zeros(16000) + 0.01, 16000, "!!! ...")


def test_long_recordings_are_cut_between_words() -> None:
    from cgvr.speech.align import FRAME_RATE, _chunks

    rng = np.random.default_rng(3)
    # 200 words of 0.2–0.6 s with gaps of 0–0.4 s (frames)
    spans, t = [], 10
    for _ in range(200):
        n = int(rng.integers(20, 60))
        spans.append((t, t + n - 1))
        t += n + int(rng.integers(0, 40))
    pieces = _chunks(spans, t + 20, target=8.0)
    assert pieces[0][0] == 0 and pieces[-1][1] == t + 20 and pieces[-1][3] == len(spans)
    for (a, b, i, j), nxt in zip(pieces, [*pieces[1:], None], strict=True):
        assert i < j and b - a <= 1.5 * 8.0 * FRAME_RATE + 1
        if nxt is not None:  # the cut lies in the gap between word j-1 and word j
            assert nxt[0] == b and nxt[2] == j
            assert spans[j - 1][1] < b <= spans[j][0]


def test_stretches_and_the_worker_keep_the_accuracy(shared_data, aligned) -> None:
    """acoustic_corpus (26.7 s) is aligned in stretches; with the worker the phones agree."""
    from cgvr.speech import workers

    al, ref, text = aligned["acoustic_corpus"]
    x, rate = load_audio(shared_data / "speech" / "acoustic_corpus.wav")
    par = align_phonemes(x, rate, text, parallel=True)
    assert workers._worker is not None and not workers._worker.broken
    err = boundary_errors(ref, par.phones)
    assert np.median(err) <= 0.025 and np.percentile(err, 90) <= 0.050
    assert [p.phone for p in par.phones] == [p.phone for p in al.phones]
    d = np.abs(np.array([p.start for p in par.phones]) - [p.start for p in al.phones])
    assert np.percentile(d, 95) <= 0.0101  # a frame on a few phones at most
    assert par.oov == al.oov == ["yknow"]


def test_the_worker_can_be_turned_off(monkeypatch) -> None:
    from cgvr.speech import workers

    cores = len(os.sched_getaffinity(0))
    assert workers.enabled(None, 60.0) == (cores >= 2)
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0})
    assert not workers.enabled(None, 60.0)  # one core: a second process only competes
    assert not workers.enabled(None, 5.0) and workers.enabled(True, 5.0)
    monkeypatch.setenv("CGVR_SPEECH_WORKERS", "0")
    assert not workers.enabled(True, 60.0) and workers.get(None, 60.0) is None


def test_long_recognition_is_cut_in_a_pause_and_halved_with_the_worker(shared_data) -> None:
    """Without a transcript a long recording is cut at its quietest moment near the middle; the
    first half is what recognizing that half alone gives (up to the decoder's running cepstral
    mean, which pocketsphinx carries from one utterance to the next), the worker's half is
    shifted to the recording's time, and together they cover the whole recording in order."""
    from cgvr.speech.align import (
        FRAME_RATE,
        _lock,
        _pcm16,
        _quiet_middle,
        _recognize_pcm,
        recognize_phones,
    )

    x, rate = load_audio(shared_data / "speech" / "acoustic_corpus.wav")
    pcm, duration = _pcm16(x, rate)
    cut = _quiet_middle(pcm)
    samples = np.frombuffer(pcm, dtype=np.int16).astype(np.float64)
    frame = samples[cut * 160 : cut * 160 + 160]
    n = len(samples) // 160
    loud = np.sqrt(np.mean(samples[: n * 160].reshape(n, 160) ** 2, axis=1))
    assert np.sqrt(np.mean(frame**2)) <= np.percentile(loud, 25)  # a pause, not speech
    assert abs(cut - len(loud) / 2) <= 2 * FRAME_RATE
    par = recognize_phones(x, rate, parallel=True)
    with _lock:
        head = _recognize_pcm(pcm[: cut * 320], 0, duration)
    first = [p.phone for p in par.phones if p.start < cut / FRAME_RATE]
    assert difflib.SequenceMatcher(a=[p.phone for p in head], b=first).ratio() > 0.8
    starts = [p.start for p in par.phones]
    assert starts == sorted(starts) and par.phones[-1].end <= duration
    assert any(p.start > duration - 3.0 for p in par.phones)  # the worker's half arrived
    # a synthetic recording with one silent gap: the cut falls inside it
    t = np.arange(int(24.0 * 16000)) / 16000
    tone = 0.3 * np.sin(2 * np.pi * 220 * t) * (np.abs(t - 12.7) > 0.25)
    cut = _quiet_middle(_pcm16(tone, 16000)[0])
    assert 12.45 <= cut / FRAME_RATE <= 12.95
