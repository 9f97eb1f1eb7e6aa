"""The face file job: ``lipsync`` (see cgvr.core.filejobs) — the one definition that
`cgvr lipsync` and `cgvr batch lipsync` share (parameters, analysis, animation, export)."""

from __future__ import annotations

import shutil
from pathlib import Path
from typing import Any

import numpy as np

from cgvr.core.errors import InputError
from cgvr.core.filejobs import FileJob, Param
from cgvr.core.progress import ProgressFn
from cgvr.face.export import FORMATS

AUDIO_SUFFIXES = (".wav", ".flac", ".ogg")
SUFFIX = {"json": ".json", "tsv": ".tsv", "xml": ".xml", "dat": ".dat", "csv": ".csv",
          "weights": ".weights.json", "glb": ".glb"}  # fmt: skip

PARAMS = (
    Param("transcript", str, "", "the spoken text, or a UTF-8 text file holding it (per item)",
          per_item=True, text_or_file=True),
    Param("textgrid", str, "", "take the phones from this TextGrid's 'phones' tier (per item)",
          per_item=True, path=True),
    Param("format", str, "json", "Rhubarb json/tsv/xml/dat, per-frame csv, weights, or glb "
          "(the command: from -o's extension, else tsv)", choices=FORMATS),
    Param("fps", float, 30.0, "frames per second of the weights", minimum=1.0, maximum=240.0),
    Param("face_emphasis", float, 0.0, "added to every accent strength, -1..+1 (the paper's "
          "face slider)"),
    Param("method", str, "linear", "coarticulation: the paper's interpolation, or "
          "Cohen–Massaro dominance", choices=("linear", "dominance")),
    Param("blend", float, 0.08, "linear transition length (s)", minimum=0.0),
    Param("profile", str, "", "a viseme profile JSON (see `cgvr face profile`; default: the "
          "built-in profile)", path=True),
    Param("idle", bool, True, "blinks, brows, head motion and yawns"),
    Param("seed", int, 0, "seed of the idle behaviours"),
    Param("dat_fps", float, 24.0, "frame rate of the DAT format", minimum=1.0),
    Param("model", str, "avatar", "what a glb (and the preview) shows: the default avatar or "
          "the small generated face", choices=("avatar", "simple")),
    Param("fallback", bool, False, "phone recognition when the transcript does not match"),
)  # fmt: skip


def _outputs(params: dict[str, Any]) -> tuple[str, ...]:
    fmt = params["format"]
    return (".lipsync" + SUFFIX[fmt],) if fmt != "glb" else (".glb",)  # + the audio, copied


def check_params(params: dict[str, Any]) -> None:
    """What the parameter types cannot say (the face slider's range, §3.3.3)."""
    if not -1.0 <= params["face_emphasis"] <= 1.0:
        raise InputError(
            f"--face-emphasis (face_emphasis) must be in [-1, +1], got {params['face_emphasis']}"
        )


def phones_from_textgrid(path: Path) -> list:
    """The ``phones`` tier of a TextGrid as :class:`cgvr.speech.types.Phone` s."""
    from cgvr.speech.textgrid import read_textgrid
    from cgvr.speech.types import Phone

    tg = read_textgrid(path)
    if "phones" not in tg.tiers:
        raise InputError(f"{path}: no 'phones' tier (tiers: {', '.join(tg.tiers) or 'none'})")
    return [Phone(s, e, lab) for s, e, lab in tg.labelled("phones")]


def lipsync_animation(
    audio: Path | tuple[np.ndarray, int],
    params: dict[str, Any],
    progress: ProgressFn | None = None,
    transcript: str | None = None,
):  # type: ignore[no-untyped-def]
    """Speech analysis (§3.3.1) → emphatic visemes and idle behaviours (§3.3.3) of a recording
    (a path, or samples and their rate): ``(analysis, animation, profile)``."""
    from cgvr.core.audio import audio_info
    from cgvr.face.animate import animate_face
    from cgvr.face.profile import load_profile
    from cgvr.speech.analysis import analyze

    check_params(params)
    prof = load_profile(Path(params["profile"]) if params["profile"] else None)
    text = transcript or str(params.get("transcript") or "").strip() or None
    if isinstance(audio, tuple):
        x, rate = audio
        analysis = analyze(x, text, sample_rate=rate, progress=progress)
    else:
        if audio_info(audio).frames == 0:
            raise InputError(f"{audio}: the recording is empty (0 samples)")
        tg_phones = phones_from_textgrid(Path(params["textgrid"])) if params["textgrid"] else None
        analysis = analyze(
            audio,
            text,
            recognize=tg_phones is None,
            fallback_to_recognition=params["fallback"],
            progress=progress,
        )
        if tg_phones is not None:
            analysis.phones = tg_phones
            analysis.phones_source = "textgrid"
    anim = animate_face(
        analysis, prof, params["fps"], params["face_emphasis"], method=params["method"],
        blend=params["blend"], idle=params["idle"], seed=params["seed"],
    )  # fmt: skip
    return analysis, anim, prof


def write_lipsync(
    anim: Any, prof: Any, params: dict[str, Any], out: Path | None, sound_file: str
) -> str | None:
    """The animation in ``params["format"]`` into ``out`` (or returned as text when None)."""
    from cgvr.face.export import export

    return export(anim, params["format"], out, prof, sound_file=sound_file,
                  dat_fps=params["dat_fps"], model=params["model"])  # fmt: skip


def copy_beside(audio: Path, dest: Path) -> Path | None:
    """The recording copied to ``dest`` (a glb's sound, as a viewer expects it), atomically;
    nothing when ``dest`` is the recording itself."""
    if dest.resolve() == audio.resolve():
        return None
    tmp = dest.with_name(dest.name + ".part")
    shutil.copyfile(audio, tmp)
    tmp.replace(dest)
    return dest


def run_lipsync(
    audio: Path, params: dict[str, Any], out_stem: Path, progress: ProgressFn | None = None
) -> list[Path]:
    """Lip sync (§3.3.3) of one recording in one format; a glb gets the audio copied beside it."""
    _, anim, prof = lipsync_animation(audio, params, progress)
    fmt = params["format"]
    if fmt == "glb":
        out = Path(f"{out_stem}.glb")
        write_lipsync(anim, prof, params, out, audio.name)
        sound = copy_beside(audio, Path(f"{out_stem}{audio.suffix.lower()}"))
        return [out, *([sound] if sound else [])]
    out = Path(f"{out_stem}.lipsync{SUFFIX[fmt]}")
    write_lipsync(anim, prof, params, out, audio.name)
    return [out]


def warm_lipsync() -> None:
    """A batch worker's warm-up: the speech models (:func:`cgvr.speech.jobs.warm_speech`), the
    default viseme profile and the animation/export modules."""
    from cgvr.face import animate, export  # noqa: F401
    from cgvr.face.profile import load_profile
    from cgvr.speech.jobs import warm_speech

    warm_speech()
    load_profile(None)


JOBS = [
    FileJob(
        "lipsync",
        "lip sync from speech (Rhubarb formats, per-frame weights, or a glb of the avatar)",
        run_lipsync,
        AUDIO_SUFFIXES,
        _outputs,
        PARAMS,
        system="face",
        warmup=warm_lipsync,
    )
]
