"""Studio page "Face": lip sync with emphatic visemes (paper 01 §3.2.2, §3.3.3, Fig. 7).

Upload a recording and its text (or use the generated sample sentence); the job analyzes the
speech (:func:`cgvr.speech.analyze`), animates the face (:func:`cgvr.face.animate_face`) with
the chosen face-emphasis and coarticulation, and writes the glb (played in the shared WebGL2
viewer, clocked by the audio), Rhubarb TSV/JSON, per-frame CSV and the viseme contact sheet.
"""

from __future__ import annotations

import io
from pathlib import Path
from typing import Any, Literal

import numpy as np
from fastapi import APIRouter, UploadFile
from pydantic import BaseModel, Field

from cgvr.core.audio import load_audio, save_audio
from cgvr.core.io import safe_filename, write_bytes_atomic, write_text_atomic
from cgvr.core.progress import ProgressFn, scaled
from cgvr.face import (
    animate_face,
    contact_sheet,
    default_profile,
    rhubarb_cues,
    to_csv,
    to_rhubarb_json,
    to_rhubarb_tsv,
    write_face_glb,
)
from cgvr.face.avatar import load_avatar
from cgvr.speech import analyze, synthesize
from cgvr.studio.jobs import Jobs
from cgvr.studio.registry import StudioPage
from cgvr.studio.uploads import Uploads, choose_recording, receive_recording

MAX_SECONDS = 300.0
SAMPLE_TEXT = "Bob made a huge mistake, but nobody saw it. Now he wonders what to do."

#: What a job request without a recording is told.
REFUSAL = "choose a recording to upload, or animate the sample sentence"

router = APIRouter()


class LipsyncRequest(BaseModel):
    """What to animate and how."""

    upload: str | None = None
    sample: bool = False
    transcript: str | None = Field(default=None, max_length=100_000)
    face_emphasis: float = Field(default=0.0, ge=-1, le=1)
    method: Literal["linear", "dominance"] = "linear"
    fps: float = Field(default=30.0, ge=5, le=120)
    idle: bool = True
    #: When the transcript does not match the recording: phone recognition instead of an error.
    fallback: bool = False


def _focus() -> list[float]:
    """Where the viewer looks: just below the avatar's Head joint (the mouth), in metres."""
    av = load_avatar()
    head = av.joint_positions[av.skeleton.names.index("Head")]
    return [round(float(x), 4) for x in head + np.array([0.0, 0.01, 0.02])]


@router.post("/upload")
async def upload_audio(file: UploadFile, uploads: Uploads) -> dict[str, Any]:
    """Upload a recording (WAV, FLAC or OGG; typed by content) and check that it decodes."""
    return await receive_recording(
        uploads, file, max_seconds=MAX_SECONDS, verb="animates",
        longer="use `cgvr lipsync` for longer files",
    )  # fmt: skip


@router.get("/visemes.png")
def visemes_png() -> Any:
    """The contact sheet of the default profile's visemes and emphatic forms."""
    from fastapi.responses import Response

    from cgvr.face.profile import CATEGORY_NAMES, VOWEL_CATEGORIES

    prof = default_profile()
    frames = []
    for c, name in enumerate(CATEGORY_NAMES):
        frames.append((name, prof.viseme(c)))
        if c in VOWEL_CATEGORIES:
            frames += [(name + " low", prof.viseme(c, "low")),
                       (name + " high", prof.viseme(c, "high"))]  # fmt: skip
    buf = io.BytesIO()
    contact_sheet(frames, load_avatar(), cell=120).save(buf, format="PNG")
    return Response(buf.getvalue(), media_type="image/png")


@router.post("/animate")
def animate_job(body: LipsyncRequest, uploads: Uploads, jobs: Jobs) -> dict[str, str]:
    """Start the job: speech analysis → face animation → glb, Rhubarb TSV/JSON, CSV."""
    chosen = choose_recording(uploads, body, sample_text=SAMPLE_TEXT, refusal=REFUSAL)
    src, shown, transcript = chosen.src, chosen.shown, chosen.transcript
    # Our own sample text always matches our own sample speech: if it ever failed to align,
    # that would be our fault, so the sample falls back quietly (the page still says so).
    fallback = body.fallback or (body.sample and transcript == SAMPLE_TEXT)

    def job(progress: ProgressFn, workdir: Path) -> dict[str, Any]:
        outputs: list[str] = []
        stem = safe_filename(Path(shown).stem or "face")
        if body.sample:
            progress(0.02, "speaking the sample sentence (espeak-ng)")
            syn = synthesize(SAMPLE_TEXT)
            x, rate = syn.audio.astype(np.float64), syn.sample_rate
        else:
            progress(0.02, "reading the recording")
            samples, rate = load_audio(workdir / src, mono=True, max_seconds=MAX_SECONDS)
            x = samples[:, 0].astype(np.float64)
        save_audio(workdir / f"{stem}-audio.wav", x.astype(np.float32), rate)
        outputs.append(f"{stem}-audio.wav")
        analysis = analyze(
            x,
            transcript,
            sample_rate=rate,
            fallback_to_recognition=fallback,
            progress=scaled(progress, 0.05, 0.8),
        )
        progress(0.82, "visemes, emphasis and idle behaviours")
        prof = default_profile()
        anim = animate_face(
            analysis, prof, body.fps, body.face_emphasis, method=body.method, idle=body.idle
        )
        progress(0.9, "writing the glb and the lip-sync files")
        write_face_glb(workdir / f"{stem}-face.glb", anim, prof)
        write_text_atomic(workdir / f"{stem}.tsv", to_rhubarb_tsv(anim))
        write_text_atomic(workdir / f"{stem}-rhubarb.json", to_rhubarb_json(anim, shown))
        write_text_atomic(workdir / f"{stem}-weights.csv", to_csv(anim))
        buf = io.BytesIO()
        used = sorted({v.category for v in anim.visemes})
        names = {v.category: v.name for v in anim.visemes}
        contact_sheet([(names[c], prof.viseme(c)) for c in used], load_avatar(),
                      cell=120).save(buf, format="PNG")  # fmt: skip
        write_bytes_atomic(workdir / f"{stem}-visemes.png", buf.getvalue())
        outputs += [f"{stem}-face.glb", f"{stem}.tsv", f"{stem}-rhubarb.json",
                    f"{stem}-weights.csv", f"{stem}-visemes.png"]  # fmt: skip
        progress(1.0, "done")
        jaw = anim.curve("jawOpen")
        step = max(1, len(jaw) // 2000)
        return {
            "name": shown,
            "duration": round(anim.duration, 3),
            "fps": anim.fps,
            "phones_source": analysis.phones_source,
            "fell_back": analysis.phones_source.startswith("recognition (")
            and transcript is not None,
            "accents": [a.to_dict() for a in analysis.accents],
            "cues": [{"start": s, "end": e, "value": v} for s, e, v in rhubarb_cues(anim)],
            "visemes": [v.to_dict() for v in anim.visemes],
            "jaw": {
                "times": np.round(anim.times[::step], 3).tolist(),
                "values": np.round(jaw[::step], 3).tolist(),
            },
            "focus": _focus(),
            "emphatic_vowels": sum(v.accent is not None for v in anim.visemes),
            "warnings": analysis.notes + anim.warnings,
            "outputs": outputs,
        }

    return {"job": jobs.submit(job, title="Animating the face", inputs=chosen.inputs).id}


PAGE = StudioPage(
    slug="face",
    title="Face",
    summary="Lip sync with emphatic visemes — BodySpeech §3.3.3 — played on a 3D face with the "
    "audio; Rhubarb, CSV and glb exports.",
    router=router,
    static_dir=Path(__file__).parent / "static",
    order=12,
)

__all__ = ["PAGE", "router"]
