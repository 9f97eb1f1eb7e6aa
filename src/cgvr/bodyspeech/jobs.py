"""The BodySpeech file job: ``bodyspeech`` (see cgvr.core.filejobs) — the one definition that
`cgvr bodyspeech` and `cgvr batch bodyspeech` share (parameters, generation, writing)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from cgvr.core.filejobs import FileJob, Param
from cgvr.core.progress import ProgressFn

AUDIO_SUFFIXES = (".wav", ".flac", ".ogg")

#: The emphasis, fps and coarticulation ranges are checked by BodySpeechParams.checked(), so
#: the command and the batch give its messages.
PARAMS = (
    Param("transcript", str, "", "the spoken text, or a UTF-8 text file holding it (per item)",
          per_item=True, text_or_file=True),
    Param("profile", str, "", "a BodySpeech profile (.bsprofile; also a viseme JSON or a .gmg; "
          "default: the built-in one)", path=True),
    Param("strength_threshold", float, 0.45, "accent candidates: fraction of the strongest "
          "nucleus, 0..1", minimum=0.0, maximum=1.0),
    Param("min_gap", float, 0.3, "pitch-accent time-difference threshold (s)", minimum=0.0),
    Param("gesture_emphasis", float, 0.0, "-1..+1, added to accent strengths for gestures",
          per_item=True),
    Param("face_emphasis", float, 0.0, "-1..+1, added for the face's vowels", per_item=True),
    Param("seed", int, 0, "anticipation times and idle behaviours", per_item=True),
    Param("fps", float, 30.0, "frames per second of the animation"),
    Param("coarticulation", str, "linear", "the paper's interpolation, or Cohen-Massaro "
          "dominance functions", choices=("linear", "dominance")),
    Param("idle", bool, True, "blinks, brows, head motion and yawns"),
    Param("gestures", bool, True, "gestures (off: face only, the body at rest)"),
    Param("bvh", bool, False, "also write the body as BVH"),
    Param("face_csv", bool, False, "also write the per-frame morph weights as CSV"),
    Param("timeline", bool, True, "also write the timeline JSON (accents, gestures, costs)"),
    Param("fallback", bool, False, "if the transcript does not fit the audio, use phone "
          "recognition instead of failing"),
)  # fmt: skip

#: The parameters that say which side files the batch writes; the command names the files.
OUTPUT_PARAMS = ("bvh", "face_csv", "timeline")


def _outputs(params: dict[str, Any]) -> tuple[str, ...]:
    out = [".glb"]  # + the audio, copied beside it
    out += [".bvh"] if params["bvh"] else []
    out += [".face.csv"] if params["face_csv"] else []
    out += [".timeline.json"] if params["timeline"] else []
    return tuple(out)


def bodyspeech_params(params: dict[str, Any]):  # type: ignore[no-untyped-def]
    """The :class:`~cgvr.bodyspeech.BodySpeechParams` (the Fig. 9 sliders) of a job's
    parameters, checked."""
    from cgvr.bodyspeech import BodySpeechParams

    return BodySpeechParams(
        strength_threshold=params["strength_threshold"],
        min_gap=params["min_gap"],
        gesture_emphasis=params["gesture_emphasis"],
        face_emphasis=params["face_emphasis"],
        seed=params["seed"],
        fps=params["fps"],
        coarticulation=params["coarticulation"],
        idle=params["idle"],
        gestures=params["gestures"],
    ).checked()


def generate_bodyspeech(
    audio: Any,
    params: dict[str, Any],
    profile: Any = None,
    progress: ProgressFn | None = None,
    *,
    sample_rate: int | None = None,
    transcript: str | None = None,
):  # type: ignore[no-untyped-def]
    """Paper 01's runtime stage (Fig. 2) on one recording (a path, or samples + rate) with the
    job's parameters; ``profile`` overrides the ``profile`` parameter (already resolved)."""
    from cgvr.bodyspeech import generate

    text = transcript or str(params.get("transcript") or "").strip() or None
    return generate(
        audio,
        text,
        profile if profile is not None else (params["profile"] or None),
        bodyspeech_params(params),
        sample_rate=sample_rate,
        fallback_to_recognition=params["fallback"],
        progress=progress,
    )


def run_bodyspeech(
    audio: Path, params: dict[str, Any], out_stem: Path, progress: ProgressFn | None = None
) -> list[Path]:
    """One recording → the avatar gesturing and speaking (.glb, the audio beside it), plus the
    side outputs asked for — what ``cgvr bodyspeech AUDIO -o STEM.glb`` writes."""
    from cgvr.bodyspeech import (
        write_audio_beside,
        write_bodyspeech_bvh,
        write_bodyspeech_glb,
        write_face_csv,
        write_timeline,
    )

    result = generate_bodyspeech(audio, params, progress=progress)
    glb = Path(f"{out_stem}.glb")
    written = [write_bodyspeech_glb(glb, result), write_audio_beside(glb, result, audio)]
    if params["bvh"]:
        written.append(write_bodyspeech_bvh(Path(f"{out_stem}.bvh"), result))
    if params["face_csv"]:
        written.append(write_face_csv(Path(f"{out_stem}.face.csv"), result))
    if params["timeline"]:
        written.append(write_timeline(Path(f"{out_stem}.timeline.json"), result))
    return [Path(p) for p in written]


def warm_bodyspeech() -> None:
    """A batch worker's warm-up: the speech models and the default profile (gesture graph +
    visemes), otherwise loaded by each worker's first item."""
    from cgvr.bodyspeech.pipeline import resolve_profile
    from cgvr.speech.jobs import warm_speech

    warm_speech()
    resolve_profile(None)


JOBS = [
    FileJob(
        "bodyspeech",
        "speech → the default avatar gesturing and speaking (one glTF clip), BVH, CSV, timeline",
        run_bodyspeech,
        AUDIO_SUFFIXES,
        _outputs,
        PARAMS,
        system="bodyspeech",
        warmup=warm_bodyspeech,
    )
]
