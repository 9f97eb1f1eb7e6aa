"""``cgvr chromakey ...``: key green-screen footage and put the visitor into a painting."""

from __future__ import annotations

import argparse
import math
import re
import warnings
from contextlib import nullcontext
from pathlib import Path
from typing import Any

from cgvr.chromakey.jobs import (
    CAMERA_PARAMS,
    JOBS,
    KEY_PARAMS,
    calibration,
    composite_file,
    is_video,
    key_settings,
)
from cgvr.core.command import add_command, add_group, emit, log
from cgvr.core.errors import InputError
from cgvr.core.filejobs import Param, add_file_command, add_param_arguments, given
from cgvr.core.progress import progress_bar

COMPOSITE = JOBS[0]

EXAMPLES_COMPOSITE = """\
examples:
  cgvr chromakey sample -o visitor.png
  cgvr chromakey composite visitor.png --artwork henry-viii --height 174 -o henry.png
  cgvr chromakey sample -o visitor.mp4 --frames 48
  cgvr chromakey composite visitor.mp4 --artwork great-wave --height 174 -o wave.mp4
  cgvr chromakey composite visitor.png --artwork my-painting.json \\
      --camera-height 210 --camera-pitch 20 --camera-vfov 45 -o me.png   # measured height
"""


def _key_options(p: argparse.ArgumentParser) -> None:
    """The keyer's options: the `chromakey` job's keyer parameters (one definition)."""
    g = p.add_argument_group("keyer (all measured from the frame unless given)")
    add_param_arguments(g, KEY_PARAMS)  # type: ignore[arg-type]


def _params(args: argparse.Namespace, params: tuple[Param, ...]) -> dict[str, Any]:
    """These parameters from a command line, checked as `cgvr batch` checks them."""
    return {
        p.name: p.parse(getattr(args, p.name), p.option) if given(args, p.name) else p.default
        for p in params
    }


def settings_from_args(args: argparse.Namespace, *, video: bool = False) -> Any:
    """The keyer's settings from the command's keyer options (see :func:`key_settings`)."""
    return key_settings(_params(args, KEY_PARAMS), video=video)


def _camera_options(p: argparse.ArgumentParser) -> None:
    g = p.add_argument_group("measured height (used when --height is not given)")
    add_param_arguments(g, CAMERA_PARAMS)  # type: ignore[arg-type]


def _calibration(args: argparse.Namespace) -> Any:
    return calibration(_params(args, CAMERA_PARAMS))


def register(subparsers: argparse._SubParsersAction) -> None:
    group = add_group(
        subparsers,
        "chromakey",
        help="digital-art chroma key: the visitor inside the painting, at real size",
        description="Key a visitor filmed in front of a green sheet and composite them into a "
        "painting at the painting's real scale (paper 10).\n\n" + EXAMPLES_COMPOSITE,
    )
    p = add_command(group, "artworks", _artworks, help="list the artworks in the catalogue")
    p = add_file_command(
        group,
        COMPOSITE,
        _composite,
        name="composite",
        help="put the visitor of a green-screen image or video into an artwork",
        description="Key a green-screen image or video and composite the visitor into an "
        "artwork at real size: scale = visitor height / reference height × reference pixels "
        "(the paper's 180 : 174 = 1 : X), soles on the artwork's floor line.\n\n"
        "The options are the `chromakey` file job's parameters (`cgvr batch chromakey` takes "
        "the same).\n\n" + EXAMPLES_COMPOSITE,
        input_help="green-screen image (.png/.jpg) or video (.mp4 …)",
    )
    p.add_argument("-o", "--output", type=Path, required=True, help=".png/.jpg or .mp4")

    p = add_command(
        group,
        "matte",
        _matte,
        help="the soft matte (alpha) of a green-screen image",
        description="Write the matte of a green-screen image as an 8-bit PNG (white = visitor),"
        " and optionally the despilled visitor as RGBA PNG.\n\nexamples:\n"
        "  cgvr chromakey matte visitor.png -o alpha.png\n"
        "  cgvr chromakey matte visitor.png -o alpha.png --rgba visitor-cut.png --erode 1",
    )
    p.add_argument("input", type=Path, help="green-screen image")
    p.add_argument("-o", "--output", type=Path, required=True, help="alpha .png")
    p.add_argument("--rgba", type=Path, default=None, help="also write the cut-out RGBA .png")
    _key_options(p)

    p = add_command(
        group,
        "sample",
        _sample,
        help="generate the green-screen sample (a drawn visitor in front of a lit sheet)",
        description="Generate a green-screen image or video of a drawn visitor with uneven "
        "lighting, spill, noise and JPEG compression, and optionally its true matte.\n\n"
        "examples:\n  cgvr chromakey sample -o visitor.png --alpha truth.png\n"
        "  cgvr chromakey sample -o visitor.png --camera-height 210 --camera-pitch 15 "
        "--camera-vfov 45 --visitor-height 174   # as that camera sees a 174 cm visitor\n"
        "  cgvr chromakey sample -o visitor.mp4 --frames 48 --size 1280x720",
    )
    p.add_argument("-o", "--output", type=Path, required=True, help=".png/.jpg or .mp4")
    p.add_argument("--size", default="1280x720", help="WIDTHxHEIGHT")
    p.add_argument("--frames", type=int, default=1, help="frames (video output)")
    p.add_argument("--alpha", type=Path, default=None, help="write the true matte (.png)")
    p.add_argument("--seed", type=int, default=0)
    p.add_argument(
        "--visitor-height",
        type=float,
        default=174.0,
        help="with a camera calibration: the drawn visitor's real height, cm",
    )
    p.add_argument(
        "--distance",
        type=float,
        default=300.0,
        help="with a camera calibration: the visitor's distance from the camera, cm",
    )
    _camera_options(p)

    p = add_command(
        group,
        "scale",
        _scale,
        help="the paper's real-size proportion for a visitor in an artwork",
        description="Print X of the paper's ref : visitor = 1 : X and the visitor's height in "
        "the artwork's pixels.\n\nexample:\n  cgvr chromakey scale --artwork henry-viii "
        "--height 174",
    )
    p.add_argument("--artwork", required=True, help="catalogue id or artwork .json")
    p.add_argument("--height", type=float, required=True, help="visitor height, cm")

    p = add_command(
        group,
        "measure",
        _measure,
        help="measure the visitor's height from a frame and a calibrated camera",
        description="Visitor height from the matte's head and sole rows and the camera's "
        "height, pitch and field of view (the ray through the soles meets the floor; the head "
        "is at the same distance), with its first-order error.\n\nexample:\n"
        "  cgvr chromakey measure visitor.png --camera-height 210 --camera-pitch 20 "
        "--camera-vfov 45",
    )
    p.add_argument("input", type=Path, help="green-screen image")
    _camera_options(p)
    _key_options(p)


def _artworks(args: argparse.Namespace) -> None:
    from cgvr.chromakey.catalogue import list_artworks

    arts = [a.to_dict() for a in list_artworks()]

    def human() -> str:
        lines = []
        for a in arts:
            r = a["reference"]
            lines.append(
                f"{a['id']:12s} {a['title']} ({a['artist']}, {a['year']}), "
                f"{a['width']}×{a['height']} px; reference: {r['name']} = "
                f"{r['size_cm']:g} cm over {r['pixels']:.0f} px"
            )
        return "\n".join(lines)

    emit(args, arts, human)


def _is_video(path: Path) -> bool:
    return is_video(path)


def _composite(args: argparse.Namespace, params: dict[str, Any]) -> None:
    video_in = _is_video(args.input)
    with progress_bar("compositing") if video_in else nullcontext() as bar:
        art, info, out = composite_file(args.input, args.output, params, bar)
    if video_in:
        emit(
            args,
            info,
            lambda: (
                f"wrote {args.output}: {info['frames']} frames into '{art.title}' "
                f"({info['frames_with_visitor']} with the visitor)"
            ),
        )
        return
    info.pop("warnings")
    for w in out.warnings:
        log(f"warning: {w}")
    result = {"output": str(args.output), "artwork": art.id, **info}

    def human() -> str:
        if out.placement is None:
            return f"wrote {args.output} (no visitor placed: {'; '.join(out.warnings)})"
        pl = out.placement
        return (
            f"wrote {args.output}: visitor {out.height_cm:.0f} cm ({out.height_source}) = "
            f"{pl.height_px} px in '{art.title}' (reference {art.reference.size_cm:g} cm = "
            f"{art.reference.pixels:.0f} px, ratio {out.height_cm / art.reference.size_cm:.3f})"
        )

    emit(args, result, human)


def _matte(args: argparse.Namespace) -> None:
    from cgvr.chromakey.keyer import Keyer, NoKeyColorWarning
    from cgvr.chromakey.media import read_image, write_gray, write_image

    if args.output.suffix.lower() != ".png":
        raise InputError("the matte is written as .png (-o alpha.png)")
    frame = read_image(args.input)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", NoKeyColorWarning)
        res = Keyer(settings_from_args(args)).key(frame)
    for w in res.warnings:
        log(f"warning: {w}")
    write_gray(args.output, res.alpha)
    if args.rgba is not None:
        import numpy as np

        a = res.alpha[..., None]
        straight = np.where(a > 1e-3, res.foreground / np.maximum(a, 1e-3), 0)
        write_image(args.rgba, np.clip(straight + 0.5, 0, 255).astype("uint8"), alpha=res.alpha)
    cover = float(res.alpha.mean())
    result = {
        "output": str(args.output),
        "keyed": res.keyed,
        "coverage": cover,
        "key_color": res.plate.key.tolist() if res.plate else None,
        "thresholds": [res.t_lo, res.t_hi],
        "warnings": res.warnings,
    }
    emit(
        args,
        result,
        f"wrote {args.output} (visitor covers {100 * cover:.1f} % of the frame)"
        + ("" if res.keyed else " — no green found, the frame was passed through"),
    )


def _size(text: str) -> tuple[int, int]:
    m = re.fullmatch(r"(\d+)[xX×](\d+)", text.strip())
    if not m:
        raise InputError(f"--size {text!r} must be WIDTHxHEIGHT, e.g. 1280x720")
    w, h = int(m.group(1)), int(m.group(2))
    if not (64 <= w <= 7680 and 64 <= h <= 4320):
        raise InputError("--size must be between 64x64 and 7680x4320")
    return w, h


def _sample(args: argparse.Namespace) -> None:
    from cgvr.chromakey.media import write_gray, write_image
    from cgvr.chromakey.pipeline import write_video

    w, h = _size(args.size)
    if not 1 <= args.frames <= 3000:
        raise InputError("--frames must be 1–3000")
    video = _is_video(args.output)
    figure: dict[str, float] = {}
    cal = _calibration(args)
    if cal is not None:  # draw the visitor where this camera would see them
        from cgvr.chromakey.realsize import check_height, project_person

        check_height(args.visitor_height)
        if not 50 <= args.distance <= 5000:
            raise InputError("--distance must be 50–5000 cm")
        top, bottom = project_person(args.visitor_height, args.distance, h, cal)
        if top < 0 or bottom > h:
            raise InputError(
                "the visitor would not fit in this camera's view: stand further "
                "away (--distance) or tilt the camera"
            )
        figure = {"figure_height": bottom - top, "feet_row": bottom}
    if args.alpha is not None and args.alpha.suffix.lower() != ".png":
        raise InputError("--alpha is written as .png")
    if video:
        from cgvr.chromakey import synth

        def frames() -> Any:
            for i in range(args.frames):
                v = synth.draw_visitor(w, h, phase=2 * math.pi * i / 24, seed=args.seed, **figure)
                if i == 0 and args.alpha is not None:
                    write_gray(args.alpha, v.alpha)
                bar(i / args.frames, f"frame {i + 1}")
                yield synth.green_screen(v.rgb, v.alpha, seed=args.seed + i)

        with progress_bar("generating") as bar:
            n = write_video(args.output, frames(), fps=25.0)
    else:
        if args.frames != 1:
            raise InputError("several --frames need a video output (.mp4)")
        from cgvr.chromakey import synth

        v = synth.draw_visitor(w, h, seed=args.seed, **figure)
        write_image(args.output, synth.green_screen(v.rgb, v.alpha, seed=args.seed))
        if args.alpha is not None:
            write_gray(args.alpha, v.alpha)
        n = 1
    result = {"output": str(args.output), "frames": n, "width": w, "height": h}
    emit(args, result, f"wrote {args.output} ({n} frame{'s' if n > 1 else ''}, {w}×{h})")


def _scale(args: argparse.Namespace) -> None:
    from cgvr.chromakey.catalogue import load_artwork
    from cgvr.chromakey.realsize import check_height, paper_ratio, target_pixels

    art = load_artwork(args.artwork)
    h = check_height(args.height)
    ref = art.reference
    x = paper_ratio(ref.size_cm, h)
    px = target_pixels(h, ref.size_cm, ref.pixels)
    result = {
        "artwork": art.id,
        "reference_cm": ref.size_cm,
        "reference_px": ref.pixels,
        "visitor_cm": h,
        "ratio": x,
        "visitor_px": px,
    }
    emit(
        args,
        result,
        f"{ref.size_cm:g} : {h:g} = 1 : {x:.3f} → the visitor is {px:.1f} px "
        f"tall in '{art.title}' ({ref.name} = {ref.pixels:.0f} px)",
    )


def _measure(args: argparse.Namespace) -> None:
    from cgvr.chromakey.keyer import key_frame
    from cgvr.chromakey.media import read_image
    from cgvr.chromakey.realsize import measure_from_matte

    cal = _calibration(args)
    if cal is None:
        raise InputError("give --camera-height, --camera-pitch and --camera-vfov")
    res = key_frame(read_image(args.input), settings_from_args(args))
    if not res.keyed:
        raise InputError("no green sheet in the frame: nothing to measure")
    m = measure_from_matte(res.alpha, cal)
    emit(
        args,
        m,
        f"visitor height {m.height_cm:.1f} ± {m.error_cm:.1f} cm at "
        f"{m.distance_cm / 100:.2f} m from the camera",
    )
