"""The expression file job for ``cgvr batch``: ``expression`` (see cgvr.core.filejobs)."""

from __future__ import annotations

import io
import json
from pathlib import Path
from typing import Any

from cgvr.core.command import to_jsonable
from cgvr.core.errors import InputError
from cgvr.core.filejobs import FileJob, Param
from cgvr.core.io import write_bytes_atomic, write_text_atomic
from cgvr.core.progress import ProgressFn

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".webp", ".tif", ".tiff")

PARAMS = (
    Param("method", str, "template", "template = the paper's equal-weight distances; weighted = "
          "learned per-point weights; linear = logistic regression on geometric features",
          choices=("template", "weighted", "linear")),
    Param("points", str, None, "basic = brows+eyes+mouth (TFEID setting); full = + chin and "
          "contour (JAFFE) (default: the templates' set, basic for the shipped ones)",
          choices=("basic", "full")),
    Param("templates", str, "", "templates or an adapted profile JSON (default: shipped)",
          path=True),
    Param("model", str, "", "linear model JSON (with method linear; default: shipped)",
          path=True),
    Param("max_faces", int, 4, "faces a picture at most", minimum=1, maximum=64),
    Param("draw", bool, False, "also write the picture with the points and labels drawn"),
)  # fmt: skip


def recognizer(params: dict[str, Any]) -> Any:
    """The :class:`~cgvr.expression.Recognizer` the parameters choose (paper 08 §3.3: the
    templates, their point set and the distance), checked: templates of another point set than
    the one asked for are an InputError."""
    from cgvr.expression import Recognizer, load_linear, load_templates

    if params["method"] == "linear":
        lin = load_linear(params["model"]) if params.get("model") else None
        return Recognizer(method="linear", linear=lin)
    t = load_templates(params["templates"]) if params["templates"] else None
    points = params.get("points")
    if t is not None and points and t.point_set != points:
        raise InputError(
            f"--points {points} but {params['templates']} holds {t.point_set!r} templates: "
            "templates from another point set; retrain or drop --points"
        )
    return Recognizer(t, method=params["method"], points=points or "basic")


def classify_picture(
    image: Path, rec: Any, max_faces: int, name: str | None = None
) -> tuple[Any, list[Any], dict[str, Any]]:
    """Every face of one picture: (the RGB image, the faces, their document ``{"file", "size",
    "faces"}`` with ``file`` = ``name`` or the file's name). The work of both `cgvr expression
    classify IMAGE` and the ``expression`` job."""
    from cgvr.expression import load_image

    img = load_image(image)
    faces = rec.classify_image(img, max_faces=max_faces)
    doc = {"file": name if name is not None else image.name, "size": [img.shape[1], img.shape[0]],
           "faces": [f.to_dict() for f in faces]}  # fmt: skip
    return img, faces, doc


def drawn_png(img: Any, faces: list[Any]) -> bytes:
    """The picture with each face's points and label drawn, as PNG bytes."""
    from PIL import Image

    from cgvr.expression import draw_faces

    buf = io.BytesIO()
    Image.fromarray(draw_faces(img, faces)).save(buf, format="PNG")
    return buf.getvalue()


def _outputs(params: dict[str, Any]) -> tuple[str, ...]:
    return (".expression.json", ".expression.png") if params["draw"] else (".expression.json",)


def run_expression(
    image: Path, params: dict[str, Any], out_stem: Path, progress: ProgressFn | None = None
) -> list[Path]:
    """Every face of one picture → ``STEM.expression.json`` (label, confidence, the seven
    distances, the 68 points; what `cgvr expression classify IMAGE --json` prints)."""
    rec = recognizer(params)
    img, faces, doc = classify_picture(image, rec, params["max_faces"])
    if not faces:
        raise InputError(f"{image.name}: no face found")
    out = Path(f"{out_stem}.expression.json")
    write_text_atomic(out, json.dumps(to_jsonable(doc), indent=2) + "\n")
    written = [out]
    if params["draw"]:
        png = Path(f"{out_stem}.expression.png")
        write_bytes_atomic(png, drawn_png(img, faces))
        written.append(png)
    return written


JOBS = [
    FileJob(
        "expression",
        "the expression of every face in a picture (label, confidence, distances, points)",
        run_expression,
        IMAGE_SUFFIXES,
        _outputs,
        PARAMS,
        system="expression",
    )
]
