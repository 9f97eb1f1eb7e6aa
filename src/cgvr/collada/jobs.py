"""The COLLADA file job: ``dae2json`` (see cgvr.core.filejobs) — the one definition that
`cgvr dae2json` and `cgvr batch dae2json` share (parameters, loading, writing)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from cgvr.core.errors import InputError
from cgvr.core.filejobs import FileJob, Param
from cgvr.core.progress import ProgressFn

_MiB = 1 << 20

PARAMS = (
    Param("format", str, "json", "the paper-03 JSON model, or glTF binary (the command: from "
          "-o's extension when not given)", choices=("json", "glb")),
    Param("max_influences", int, 4, "joint influences per vertex: the strongest N kept, "
          "renormalized, zero-padded (paper: 3)", minimum=1, maximum=64),
    Param("fps", float, None, "resample the animation to this rate (default: the file's key "
          "rate, else 30)", minimum=1.0),
    Param("keep_axes", bool, False, "do not convert <up_axis>/<unit> to Y-up metres"),
    Param("max_mb", float, 256.0, "refuse files larger than this many MiB (> 0)"),
)  # fmt: skip


def load_model(dae: Path, params: dict[str, Any], progress: ProgressFn | None = None):  # type: ignore[no-untyped-def]
    """One .dae/.zae read with the job's parameters (§3 of paper 03) → a ``Model``."""
    from cgvr.collada import load_collada

    if not params["max_mb"] > 0:
        raise InputError("parameter max_mb (--max-mb) must be positive")
    return load_collada(
        dae,
        max_bytes=int(params["max_mb"] * _MiB),
        progress=progress,
        max_influences=params["max_influences"],
        fps=params["fps"],
        convert_axes=not params["keep_axes"],
    )


def textures_beside(model: Any, out: Path) -> list[Path]:
    """Textures packed in a .zae go next to the JSON (as PNG/JPEG), where IMAGE_LOCATION
    points; textures on disk stay where they are (the JSON refers to them relatively).
    Returns the files written."""
    from cgvr.collada.glb import texture_png_or_jpeg
    from cgvr.core.command import log
    from cgvr.core.io import safe_filename, write_bytes_atomic

    written: list[Path] = []
    for mesh in model.meshes:
        mat = mesh.material
        if mat.image_data is None or mat.image_location is None:
            continue
        data = texture_png_or_jpeg(None, data=mat.image_data)
        if data is None:
            log(f"warning: texture {mat.image_location} could not be read; left out")
            continue
        ext = ".jpg" if data[:3] == b"\xff\xd8\xff" else ".png"
        dest = out.resolve().parent / safe_filename(Path(mat.image_location).stem + ext)
        if not dest.exists():
            write_bytes_atomic(dest, data)
            log(f"wrote texture {dest}")
            written.append(dest)
        mat.image_path = dest
    return written


def write_model(model: Any, out: Path, params: dict[str, Any]) -> list[Path]:
    """The model as ``params["format"]`` into ``out`` (+ the textures a .zae packs, beside a
    JSON); returns the files written."""
    from cgvr.collada import write_json, write_model_glb

    if params["format"] == "glb":
        write_model_glb(model, out, max_influences=params["max_influences"])
        return [out]
    written = textures_beside(model, out)
    write_json(model, out, max_influences=params["max_influences"])
    return [out, *written]


def run_dae2json(
    dae: Path, params: dict[str, Any], out_stem: Path, progress: ProgressFn | None = None
) -> list[Path]:
    """One .dae/.zae → ``STEM.json`` (+ textures a .zae packs) or ``STEM.glb`` (paper 03)."""
    model = load_model(dae, params, progress)
    return write_model(model, Path(f"{out_stem}.{params['format']}"), params)


JOBS = [
    FileJob(
        "dae2json",
        "COLLADA (.dae/.zae) to the paper-03 JSON model or glTF binary",
        run_dae2json,
        (".dae", ".zae"),
        lambda p: (f".{p['format']}",),
        PARAMS,
        system="collada",
    )
]
