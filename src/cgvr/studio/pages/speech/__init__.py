"""Studio page "Speech": pitch accents (paper 01 §3.3.1, Fig. 5) and timed phones.

Upload a recording (or use the generated sample sentence), give its text, and the analysis job
measures glottal cycles, pitch, intensity, pauses and aligns the phones. The two thresholds of
the paper are sliders: moving one re-selects the accents on the cached measurements (no new
signal analysis), so the plot and the accent table follow at once.
"""

from __future__ import annotations

import json
import secrets
import threading
from collections import OrderedDict
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from fastapi import APIRouter, Query, UploadFile
from fastapi.responses import Response
from pydantic import BaseModel, Field

from cgvr.core.audio import load_audio, save_audio
from cgvr.core.errors import CgvrError
from cgvr.core.io import safe_filename, write_text_atomic
from cgvr.core.progress import ProgressFn, scaled
from cgvr.speech import (
    AccentParams,
    Prosody,
    SpeechAnalysis,
    accents_of,
    align_phonemes,
    extract_prosody,
    synthesize,
)
from cgvr.speech.plot import render_figure
from cgvr.speech.textgrid import write_textgrid
from cgvr.studio.jobs import Jobs
from cgvr.studio.registry import StudioPage
from cgvr.studio.uploads import Uploads, choose_recording, receive_recording

#: Recordings longer than this are refused by the page (the CLI takes up to an hour).
MAX_SECONDS = 600.0
MAX_TRANSCRIPT = 100_000
PEAK_COLUMNS = 1600
CACHE_SIZE = 8
SAMPLE_TEXT = (
    "Speaking avatars need gestures. This system finds the pitch accents in any speech, "
    "and the strongest ones drive the biggest movements."
)

#: What a job request without a recording is told.
REFUSAL = "choose a recording to upload, or analyze the sample sentence"

router = APIRouter()


@dataclass
class _Entry:
    prosody: Prosody
    words: list
    phones: list
    source: str
    samples: np.ndarray
    rate: int
    name: str


class AnalysisNotFound(CgvrError):
    """An analysis id that expired or never existed."""

    http_status = 404


_cache: OrderedDict[str, _Entry] = OrderedDict()
_lock = threading.Lock()


def _remember(entry: _Entry) -> str:
    key = secrets.token_urlsafe(9)
    with _lock:
        _cache[key] = entry
        while len(_cache) > CACHE_SIZE:
            _cache.popitem(last=False)
    return key


def _recall(key: str) -> _Entry:
    with _lock:
        entry = _cache.get(key)
    if entry is None:
        raise AnalysisNotFound(
            f"no analysis {key!r}: it expired or the studio restarted; analyze the audio again"
        )
    return entry


class Thresholds(BaseModel):
    """The accent-selection parameters the sliders set."""

    strength_threshold: float = Field(default=0.45, ge=0, le=1)
    min_gap: float = Field(default=0.3, ge=0, le=10)
    pause_reward: float = Field(default=0.3, ge=0, le=10)
    pitch_weight: float = Field(default=1.0, ge=0, le=10)
    intensity_weight: float = Field(default=1.0, ge=0, le=10)

    def params(self, base: dict | None = None) -> AccentParams:
        mine = {k: getattr(self, k) for k in Thresholds.model_fields}
        fields = {**(base or {}), **mine}
        return AccentParams(**fields).checked()


class AnalyzeRequest(Thresholds):
    """What to analyze: an upload id, or the generated sample."""

    upload: str | None = None
    sample: bool = False
    transcript: str | None = Field(default=None, max_length=MAX_TRANSCRIPT)
    fallback: bool = False
    pitch_floor: float | None = Field(default=None, ge=30, le=600)
    pitch_ceiling: float | None = Field(default=None, ge=60, le=1500)


def _peaks(x: np.ndarray, columns: int = PEAK_COLUMNS) -> dict[str, list[float]]:
    n = len(x)
    if n == 0:
        return {"min": [0.0], "max": [0.0]}
    columns = max(1, min(columns, n))
    edges = np.linspace(0, n, columns + 1).astype(np.int64)
    return {
        "min": np.round(np.minimum.reduceat(x, edges[:-1]), 4).tolist(),
        "max": np.round(np.maximum.reduceat(x, edges[:-1]), 4).tolist(),
    }


def _curve(c, step: int = 1) -> dict[str, list]:  # type: ignore[no-untyped-def]
    t = c.times[::step]
    v = c.values[::step]
    return {
        "times": np.round(t, 4).tolist(),
        "values": [None if not np.isfinite(a) else round(float(a), 2) for a in v],
    }


def _accents(entry: _Entry, params: AccentParams) -> SpeechAnalysis:
    """The pitch accents of a kept analysis at ``params`` (the sliders' values)."""
    return accents_of(
        entry.prosody,
        params,
        entry.words,
        entry.phones,
        entry.source,
        name=entry.name,
        sample_rate=entry.rate,
    )


def _selection(entry: _Entry, params: AccentParams) -> dict[str, Any]:
    result = _accents(entry, params)
    return {
        "accents": [a.to_dict() | {"word_index": a.word_index} for a in result.accents],
        "voiced": [v.to_dict() for v in result.voiced],
        "params": params.to_dict(),
    }


def _view(key: str, entry: _Entry, params: AccentParams) -> dict[str, Any]:
    p = entry.prosody
    step = max(1, len(p.pitch.times) // 3000)
    return {
        "analysis": key,
        "name": entry.name,
        "duration": round(p.duration, 4),
        "sample_rate": entry.rate,
        "pitch_range": [round(p.pitch_range[0], 1), round(p.pitch_range[1], 1)],
        "peaks": _peaks(entry.samples),
        "pitch": _curve(p.pitch, step),
        "intensity": _curve(p.intensity, step),
        "pauses": [z.to_dict() for z in p.pauses],
        "words": [w.to_dict() for w in entry.words],
        "phones": [ph.to_dict() for ph in entry.phones],
        "phones_source": entry.source,
        **_selection(entry, params),
    }


@router.post("/upload")
async def upload_audio(file: UploadFile, uploads: Uploads) -> dict[str, Any]:
    """Upload a recording (WAV, FLAC or OGG; typed by content) and check that it decodes."""
    return await receive_recording(
        uploads, file, max_seconds=MAX_SECONDS, verb="analyzes",
        longer="use `cgvr speech accents` for longer files, up to 1 h", allow_empty=True,
    )  # fmt: skip


@router.post("/analyze")
def analyze_job(body: AnalyzeRequest, uploads: Uploads, jobs: Jobs) -> dict[str, str]:
    """Start the analysis job: prosody + phones; outputs Fig. 5 PNG, JSON and TextGrid."""
    base = body.params({"pitch_floor": body.pitch_floor, "pitch_ceiling": body.pitch_ceiling})
    chosen = choose_recording(uploads, body, sample_text=SAMPLE_TEXT, refusal=REFUSAL)
    src_name, shown, transcript = chosen.src, chosen.shown, chosen.transcript

    def job(progress: ProgressFn, workdir: Path) -> dict[str, Any]:
        outputs = []
        if body.sample:
            progress(0.02, "speaking the sample sentence (espeak-ng)")
            syn = synthesize(SAMPLE_TEXT)
            x, rate = syn.audio.astype(np.float64), syn.sample_rate
            save_audio(workdir / "sample.wav", syn.audio, rate)
            outputs.append("sample.wav")
        else:
            progress(0.02, "reading the recording")
            samples, rate = load_audio(workdir / src_name, mono=True, max_seconds=MAX_SECONDS)
            x = samples[:, 0].astype(np.float64)
        progress(0.08, "pitch, intensity and glottal cycles")
        pros = extract_prosody(x, rate, base)
        words, phones, source = [], [], "none"
        if pros.voiced:
            al = align_phonemes(
                x,
                rate,
                transcript,
                fallback_to_recognition=body.fallback,
                progress=scaled(progress, 0.3, 0.85),
            )
            words, phones, source = al.words, al.phones, al.source
        entry = _Entry(pros, words, phones, source, x.astype(np.float32), rate, shown)
        key = _remember(entry)
        progress(0.9, "drawing Fig. 5")
        result = accents_of(pros, base, words, phones, source, name=shown, sample_rate=rate)
        stem = safe_filename(Path(shown).stem or "speech")
        (workdir / f"{stem}-fig5.png").write_bytes(render_figure(result, x, rate))
        write_text_atomic(
            workdir / f"{stem}-accents.json", json.dumps(result.to_dict(), indent=2) + "\n"
        )
        outputs += [f"{stem}-fig5.png", f"{stem}-accents.json"]
        if phones:
            write_textgrid(
                workdir / f"{stem}.TextGrid",
                {
                    "words": [(w.start, w.end, w.text) for w in words],
                    "phones": [(ph.start, ph.end, ph.phone) for ph in phones],
                },
                pros.duration,
            )
            outputs.append(f"{stem}.TextGrid")
        progress(1.0, "done")
        return {**_view(key, entry, base), "notes": result.notes, "outputs": outputs}

    return {"job": jobs.submit(job, title="Analyzing speech", inputs=chosen.inputs).id}


@router.post("/analysis/{key}/accents")
def reselect(key: str, body: Thresholds) -> dict[str, Any]:
    """Re-select the accents with new thresholds on the cached measurements (fast)."""
    entry = _recall(key)
    return _selection(entry, body.params())


@router.get("/analysis/{key}/figure.png")
def figure(
    key: str,
    strength_threshold: float = Query(0.45, ge=0, le=1),
    min_gap: float = Query(0.3, ge=0, le=10),
    pause_reward: float = Query(0.3, ge=0, le=10),
) -> Response:
    """Fig. 5 as a PNG for the current slider values."""
    entry = _recall(key)
    params = AccentParams(
        strength_threshold=strength_threshold, min_gap=min_gap, pause_reward=pause_reward
    ).checked()
    result = _accents(entry, params)
    png = render_figure(result, entry.samples, entry.rate)
    return Response(
        png, media_type="image/png", headers={"Content-Disposition": 'inline; filename="fig5.png"'}
    )


PAGE = StudioPage(
    slug="speech",
    title="Speech",
    summary="Pitch accents (time and strength) and timed phones of any recording — "
    "BodySpeech §3.3.1 — with the paper's two thresholds as sliders; text to speech sample.",
    router=router,
    static_dir=Path(__file__).parent / "static",
    order=10,
)

__all__ = ["PAGE", "router"]
