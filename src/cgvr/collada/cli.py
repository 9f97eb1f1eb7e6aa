"""``cgvr dae2json`` (paper 03's converter) and ``cgvr collada info``."""

from __future__ import annotations

import argparse
from pathlib import Path

from cgvr.collada.jobs import JOBS, load_model, textures_beside, write_model
from cgvr.core.command import add_command, add_group, emit, log
from cgvr.core.errors import InputError
from cgvr.core.filejobs import add_file_command, given
from cgvr.core.progress import progress_bar

DAE2JSON = JOBS[0]
__all__ = ["register", "textures_beside"]

_MiB = 1024 * 1024


def register(subparsers: argparse._SubParsersAction) -> None:
    p = add_file_command(
        subparsers,
        DAE2JSON,
        _dae2json,
        help="convert COLLADA (.dae/.zae) to the paper-03 JSON model or glTF (.glb)",
        description=(
            "Convert a COLLADA file (.dae, or a .zae archive) from Maya, Blender, 3ds Max, ... "
            "to the JSON model of paper 03 (per mesh POSITION, NORMAL, TEXCOORD, WEIGHT, "
            "JOINT_ID, INDEX, BIND_SHAPE_MATRIX, IMAGE_LOCATION, JOINT, ANIMATION, and "
            "MORPH_ANIMATION for animated morph weights; schema in "
            "cgvr/collada/schema/model-v2.schema.json) or to glTF 2.0 binary with the same "
            "skins (one per bind pose), joint translation/rotation/scale animation and "
            "morph-weight animation. The result is Y-up in metres (the file's <up_axis> and "
            "<unit> are folded into the root joints). The options are the `dae2json` file "
            "job's parameters (`cgvr batch dae2json` takes the same).\n\n"
            "examples:\n"
            "  cgvr dae2json hand.dae                      # writes hand.json next to it\n"
            "  cgvr dae2json hand.dae -o web/hand.json --max-influences 3   # the paper's N=3\n"
            "  cgvr dae2json walk.dae --format glb -o walk.glb\n"
            "  cgvr dae2json walk.dae --fps 60 --json      # summary as JSON on stdout"
        ),
        input_metavar="file",
        input_help="input .dae or .zae",
    )
    p.add_argument(
        "-o", "--output", type=Path, default=None, help="output file (default: IN.json / IN.glb)"
    )

    g = add_group(subparsers, "collada", help="inspect COLLADA files (paper 03)")
    q = add_command(
        g,
        "info",
        _info,
        help="meshes, joints, animation and warnings of a .dae/.zae",
        description="Print what a COLLADA file holds as cgvr reads it.\n\n"
        "example:\n  cgvr collada info hand.dae --joints",
    )
    q.add_argument("file", type=Path, help="input .dae or .zae")
    q.add_argument("--joints", action="store_true", help="list the joints with their parents")
    q.add_argument(
        "--max-mb", type=float, default=256, help="refuse files larger than this many MiB"
    )


def _load(args: argparse.Namespace, **kw: object):
    from cgvr.collada import load_collada

    if not args.max_mb > 0:
        raise InputError("--max-mb must be positive")
    with progress_bar(f"reading {args.file.name}") as progress:
        return load_collada(args.file, max_bytes=int(args.max_mb * _MiB), progress=progress, **kw)  # type: ignore[arg-type]


def _dae2json(args: argparse.Namespace, params: dict) -> int:
    if not given(args, "format"):  # from the output's extension, else json
        glb = args.output is not None and args.output.suffix.lower() == ".glb"
        params["format"] = "glb" if glb else "json"
    fmt = params["format"]
    out = args.output or args.input.with_suffix(f".{fmt}")
    if out.resolve() == args.input.resolve():
        raise InputError(f"the output {out} would overwrite the input; pass -o")
    if out.exists() and out.is_dir():
        raise InputError(f"{out} is a directory; give a file name with -o")
    with progress_bar(f"reading {args.input.name}") as bar:
        model = load_model(args.input, params, bar)
    for w in model.warnings:
        log(f"warning: {w}")
    write_model(model, out, params)
    summary = {"output": str(out), "format": fmt, "bytes": out.stat().st_size, **model.summary()}
    emit(
        args,
        summary,
        lambda: (
            f"{out} ({fmt}, {summary['bytes']} bytes): {summary['meshes']} mesh(es), "
            f"{summary['vertices']} vertices, {summary['triangles']} triangles, "
            f"{summary['joints']} joints, {summary['frames']} frames at {model.fps:g} fps"
        ),
    )
    return 0


def _info(args: argparse.Namespace) -> int:
    model = _load(args)
    s = model.summary()
    s["mesh_list"] = [
        {
            "name": m.name,
            "vertices": m.vertex_count,
            "triangles": m.triangle_count,
            "skinned": m.skinned,
            "material": m.material.name,
            "texture": m.material.image_location,
        }
        for m in model.meshes
    ]
    if args.joints:
        s["joint_list"] = [
            {"name": n, "parent": model.joint_names[p] if p >= 0 else None, "animated": bool(a)}
            for n, p, a in zip(
                model.joint_names, model.joint_parents.tolist(), model.animated, strict=True
            )
        ]

    def human() -> str:
        lines = [
            f"{args.file}: {model.authoring_tool or 'unknown tool'}, {model.up_axis}, "
            f"{model.unit_meters:g} m/unit",
            f"  {s['meshes']} mesh(es), {s['vertices']} vertices, {s['triangles']} triangles",
            f"  {s['joints']} joints ({s['animated_joints']} animated), {s['frames']} frames "
            f"at {model.fps:g} fps ({model.duration:.3f} s)",
        ]
        for m in s["mesh_list"]:
            lines.append(
                f"  mesh {m['name']}: {m['vertices']} v, {m['triangles']} tris, "
                f"{'skinned' if m['skinned'] else 'rigid'}, material {m['material']}"
                + (f", texture {m['texture']}" if m["texture"] else "")
            )
        for j in s.get("joint_list", []):
            lines.append(
                f"  joint {j['name']} <- {j['parent'] or '(root)'}{' *' if j['animated'] else ''}"
            )
        lines += [f"  warning: {w}" for w in model.warnings]
        return "\n".join(lines)

    emit(args, s, human)
    return 0
