"""``cgvr planet ...``: build fractal planets, look up lattice paths, run the simulation."""

from __future__ import annotations

import argparse
import io
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from cgvr.core.command import add_command, add_group, emit
from cgvr.core.errors import InputError
from cgvr.core.filejobs import add_file_command
from cgvr.core.io import write_bytes_atomic
from cgvr.core.progress import progress_bar, scaled
from cgvr.planet.jobs import (
    JOBS,
    OUTPUT_PARAMS,
    build_planet,
    outputs_of,
    palette_of,
    planet_params,
)

PLANET = JOBS[0]

if TYPE_CHECKING:
    from cgvr.planet.fast import Planet
    from cgvr.planet.params import PlanetParams
    from cgvr.planet.simulate import Simulation
    from cgvr.planet.terrain import Palette, Terrain


def _floats3(text: str) -> tuple[float, float, float]:
    try:
        parts = [float(x) for x in text.split(",")]
    except ValueError:
        parts = []
    if len(parts) != 3:
        raise argparse.ArgumentTypeError(f"expected three comma-separated numbers, got {text!r}")
    return (parts[0], parts[1], parts[2])


def _add_planet_args(p: argparse.ArgumentParser, *, levels: int) -> None:
    p.add_argument("--levels", "-n", type=int, default=levels, help="subdivision levels N (>= 1)")
    p.add_argument("--water", type=float, default=71.113, help="surface water, percent of the area")
    p.add_argument(
        "--variance", "-V", type=float, default=0.1, help="elevation variance V in (0, 1]"
    )
    p.add_argument("--roughness", "-R", type=float, default=0.65, help="roughness R in (0, 1]")
    p.add_argument("--seed", type=int, default=1, help="random seed (same seed, same planet)")
    p.add_argument("--base", default="tetra", help="base polyhedron: tetra (the paper) or icosa")
    p.add_argument(
        "--ice-latitude", type=float, default=None, help="ice caps beyond this latitude (degrees)"
    )
    p.add_argument(
        "--palette",
        type=Path,
        help="JSON object of colour bands and thresholds (fields of cgvr.planet.Palette, e.g. "
        '{"beach_height": 0.05, "forest": [0.1, 0.3, 0.1]})',
    )


def register(subparsers: argparse._SubParsersAction) -> None:
    g = add_group(
        subparsers,
        "planet",
        help="fractal planets on a subdivided tetrahedron (paper 07) and lattice simulations",
        description="Fractal planets: a tetrahedron (or icosahedron) subdivided as a quad-tree "
        "with "
        "midpoint displacement (Willemse & Hawick), seas by area, meshes, maps, renders, and a "
        "predator-prey model on the triangle lattice.",
    )
    p = add_file_command(
        g,
        PLANET,
        _build,
        name="build",
        help="build a planet and write mesh / heightmap / colour map / render",
        description="Build a fractal planet and write its outputs. The options are the `planet` "
        "file job's parameters (`cgvr batch planet` sweeps them over a manifest).\n\n"
        "examples:\n"
        "  # Fig. 9's settings at level 9\n"
        "  cgvr planet build --levels 9 --water 71.113 --variance 0.1 --roughness 0.65 \\\n"
        "      --seed 1 -o planet.glb --heightmap h.png --colormap c.png --render view.png\n"
        "  cgvr planet build --levels 11 -o planet.glb --heightmap h.png --map-width 4096\n"
        "  cgvr planet build --levels 7 --base icosa -o planet.obj -o planet.ply\n"
        "  cgvr planet build --levels 6 --reference --json   # the paper's pointer quad-tree",
        input_option="--palette",
        input_metavar="palette",
        input_help="JSON object of colour bands and thresholds (fields of cgvr.planet.Palette, "
        'e.g. {"beach_height": 0.05, "forest": [0.1, 0.3, 0.1]})',
        omit=OUTPUT_PARAMS,
        flags={"levels": ("-n",), "variance": ("-V",), "roughness": ("-R",)},
    )
    p.add_argument(
        "-o",
        "--output",
        type=Path,
        action="append",
        default=[],
        help="mesh output .glb, .obj or .ply (repeatable)",
    )
    p.add_argument("--heightmap", type=Path, help="16-bit equirectangular heightmap PNG")
    p.add_argument("--colormap", type=Path, help="equirectangular colour map PNG")
    p.add_argument("--render", type=Path, help="rendered PNG of the globe (CPU rasterizer)")
    p.add_argument(
        "--reference",
        action="store_true",
        help="build with the paper's reference quad-tree (slow) instead",
    )

    p = add_command(
        g,
        "path",
        _path,
        help="a face's quad-tree path, index and its three neighbours (three-adjacency rules)",
        description="Show a face's three neighbours by the three-adjacency rules (Table 3).\n\n"
        "examples:\n  cgvr planet path CCLLL\n  cgvr planet path --index 123 --levels 4",
    )
    p.add_argument("path", nargs="?", help="a path of L, T, C, R (e.g. CCLLL)")
    p.add_argument("--index", type=int, help="a face index instead of a path")
    p.add_argument("--levels", type=int, help="levels of the planet the index refers to")

    p = add_command(
        g,
        "info",
        _info,
        help="counts and memory a level needs (before building)",
        description="Faces, vertices and the memory the fast build needs at a level.\n\n"
        "example:\n  cgvr planet info --levels 12",
    )
    p.add_argument("--levels", "-n", type=int, required=True, help="subdivision levels N")
    p.add_argument("--base", default="tetra", help="tetra or icosa")

    p = add_command(
        g,
        "simulate",
        _simulate,
        help="predator-prey (Lotka-Volterra) on the planet's land, respecting water and elevation",
        description="Run a predator-prey lattice model on the faces of a planet: prey grows on "
        "land "
        "(less on high ground), predators eat it, both diffuse across land edges only.\n\n"
        "examples:\n  cgvr planet simulate --levels 7 --water 60 --steps 600 -o sim.npz\n"
        "  cgvr planet simulate --levels 6 --steps 300 --gif sim.gif --frames 30",
    )
    _add_planet_args(p, levels=7)
    p.add_argument("--steps", type=int, default=600, help="time steps")
    p.add_argument("--frames", type=int, default=40, help="frames kept (evenly spaced)")
    p.add_argument("--dt", type=float, default=0.1, help="time step")
    p.add_argument("--sim-seed", type=int, default=1, help="seed of the initial populations")
    p.add_argument(
        "-o", "--output", type=Path, help="write frames as .npz (prey, predators, times, land)"
    )
    p.add_argument("--gif", type=Path, help="write an animated GIF of the globe")
    p.add_argument("--size", type=int, default=384, help="GIF size in pixels")


def _params(args: argparse.Namespace) -> PlanetParams:
    from cgvr.planet.params import PlanetParams

    return PlanetParams(args.levels, args.variance, args.roughness, args.seed, args.base)


def _palette(args: argparse.Namespace) -> Palette:
    from cgvr.planet.terrain import Palette, load_palette

    if args.palette is not None:
        return load_palette(args.palette, ice_latitude=args.ice_latitude)
    return Palette(ice_latitude=args.ice_latitude)


def _build(args: argparse.Namespace, params: dict) -> None:
    p = planet_params(params)
    palette_of(args.input, params)  # a bad palette is refused before anything is built
    if args.reference:
        _build_reference(args, p)
        return
    outputs = outputs_of(params, list(args.output), args.heightmap, args.colormap, args.render)
    with progress_bar("planet") as bar:
        summary = build_planet(args.input, params, outputs, bar)

    def human() -> str:
        uni = summary["uniformity"]
        lines = [
            f"planet: {summary['faces']:,} faces, {summary['vertices']:,} vertices "
            f"({summary['base']}, level {summary['levels']}) "
            f"built in {summary['build_seconds']:.2f} s",
            f"sea level {summary['sea_level']:+.5f}: {summary['water_percent']:.3f} % water "
            f"by area (target {summary['water_percent_target']:.3f} %)",
            f"elevation {summary['elevation_min']:+.5f} .. {summary['elevation_max']:+.5f}; "
            f"face area max/min {uni['max_min_ratio']:.3f}, CV {uni['cv']:.4f}",
        ]
        lines += [f"wrote {p}" for p in summary["outputs"]]
        return "\n".join(lines)

    emit(args, summary, human)


def _build_reference(args: argparse.Namespace, params: PlanetParams) -> None:
    import time

    from cgvr.planet.quadtree import build_reference

    if params.base != "tetra":
        raise InputError("the reference quad-tree is the paper's tetrahedron net: use --base tetra")
    if params.levels > 9:
        raise InputError(
            f"the reference quad-tree is for checking, up to level 9; got {params.levels}"
        )
    if args.output or args.heightmap or args.colormap or args.render:
        raise InputError(
            "--reference only builds and reports; drop the outputs (the fast build writes them)"
        )
    t0 = time.perf_counter()
    with progress_bar("reference quad-tree") as bar:
        ref = build_reference(
            params.levels, params.variance, params.roughness, params.seed, progress=bar
        )
    dt = time.perf_counter() - t0
    r = np.sqrt((ref.vertices**2).sum(axis=1))
    summary = {
        "levels": params.levels,
        "faces": len(ref.faces),
        "vertices": len(ref.vertices),
        "elevation_min": float(r.min() - 1),
        "elevation_max": float(r.max() - 1),
        "build_seconds": dt,
    }
    emit(
        args,
        summary,
        f"reference quad-tree: {len(ref.faces):,} faces, {len(ref.vertices):,} vertices "
        f"in {dt:.2f} s",
    )


def _path(args: argparse.Namespace) -> None:
    from cgvr.planet.bases import EDGE_NAMES
    from cgvr.planet.quadtree import check_path, index_to_path, neighbour_path, path_to_index

    if args.path is not None and args.index is not None:
        raise InputError("give a path or --index, not both")
    if args.path is None:
        if args.index is None or args.levels is None:
            raise InputError("give a path (e.g. CCLLL) or --index with --levels")
        if args.levels < 0:
            raise InputError(f"--levels must be at least 0, got {args.levels}")
        path = index_to_path(args.index, args.levels + 1)
    else:
        path = check_path(args.path)
    nbrs = {name: neighbour_path(path, e) for e, name in enumerate(EDGE_NAMES)}
    result = {
        "path": path,
        "levels": len(path) - 1,
        "index": path_to_index(path),
        "neighbours": {k: {"path": v, "index": path_to_index(v)} for k, v in nbrs.items()},
    }
    emit(
        args,
        result,
        lambda: "\n".join(
            [f"{path} (face {result['index']} at level {len(path) - 1})"]
            + [
                f"  {k:>6}: {v['path']} (face {v['index']})"
                for k, v in result["neighbours"].items()
            ]
        ),
    )


def _info(args: argparse.Namespace) -> None:
    from cgvr.planet.params import (
        available_bytes,
        check_params,
        estimate_bytes,
        face_count,
        vertex_count,
    )

    check_params(args.levels, 0.5, 0.5, 0, args.base)
    need = estimate_bytes(args.levels, args.base)
    have = available_bytes()
    result = {
        "levels": args.levels,
        "base": args.base,
        "faces": face_count(args.levels, args.base),
        "vertices": vertex_count(args.levels, args.base),
        "memory_bytes": need,
        "available_bytes": have,
        "fits": need <= 0.85 * have,
    }
    emit(
        args,
        result,
        f"level {args.levels} ({args.base}): {result['faces']:,} faces, "
        f"{result['vertices']:,} vertices, "
        f"needs about {need / 2**30:.2f} GiB ({have / 2**30:.1f} GiB available: "
        f"{'fits' if result['fits'] else 'does NOT fit'})",
    )


def _simulate(args: argparse.Namespace) -> None:
    from cgvr.planet.fast import build_planet
    from cgvr.planet.params import check_memory, check_water
    from cgvr.planet.simulate import PredatorPrey, frame_colors, simulate
    from cgvr.planet.terrain import face_colors, make_terrain

    params = _params(args)
    check_water(args.water)
    if params.levels > 9:
        raise InputError(
            f"simulate runs up to level 9 (4.2 M faces per frame); got {params.levels}"
        )
    if args.output is not None and args.output.suffix.lower() != ".npz":
        raise InputError(f"{args.output}: simulation frames are written as .npz")
    if args.gif is not None and args.gif.suffix.lower() != ".gif":
        raise InputError(f"{args.gif}: the animation is written as .gif")
    for p in (args.output, args.gif):
        if p is not None and not p.parent.exists():
            raise InputError(f"output folder {p.parent} does not exist")
    model = PredatorPrey(dt=args.dt)
    check_memory(params.levels, params.base, extra_per_face=8 * args.frames)
    with progress_bar("simulation") as bar:
        planet = build_planet(
            params.levels,
            params.variance,
            params.roughness,
            params.seed,
            base=params.base,
            progress=scaled(bar, 0, 0.2),
        )
        terrain = make_terrain(planet, args.water, _palette(args))
        sim = simulate(
            planet,
            terrain,
            steps=args.steps,
            frames=args.frames,
            model=model,
            seed=args.sim_seed,
            progress=scaled(bar, 0.2, 0.8),
        )
        written = []
        if args.output is not None:
            buf = io.BytesIO()
            np.savez_compressed(
                buf,
                times=sim.times,
                prey=sim.prey,
                predators=sim.predators,
                land=sim.land,
                capacity=sim.capacity,
                faces=planet.faces,
                neighbours=planet.neighbours,
            )
            write_bytes_atomic(args.output, buf.getvalue())
            written.append(str(args.output))
        if args.gif is not None:
            _write_gif(
                args.gif,
                planet,
                terrain,
                sim,
                args.size,
                face_colors(planet, terrain),
                frame_colors,
            )
            written.append(str(args.gif))
    totals = sim.totals()
    result = {
        **planet.summary(),
        **terrain.summary(),
        "steps": args.steps,
        "frames": len(sim.times),
        "land_faces": int(sim.land.sum()),
        "totals": totals,
        "outputs": written,
    }
    emit(
        args,
        result,
        lambda: "\n".join(
            [
                f"predator-prey on {int(sim.land.sum()):,} land faces of "
                f"{len(planet.faces):,}, {args.steps} steps"
            ]
            + [
                f"  t={t:7.2f}  prey {x:12.2f}  predators {y:12.2f}"
                for t, x, y in zip(totals["time"], totals["prey"], totals["predators"], strict=True)
            ]
            + [f"wrote {p}" for p in written]
        ),
    )


def _write_gif(
    path: Path,
    planet: Planet,
    terrain: Terrain,
    sim: Simulation,
    size: int,
    base_colors: np.ndarray,
    frame_colors: Callable[[Simulation, int, np.ndarray], np.ndarray],
) -> None:
    from PIL import Image

    from cgvr.planet.export import surface_positions
    from cgvr.planet.render import View, render_globe

    if not isinstance(size, int) or not 16 <= size <= 1024:
        raise InputError(f"--size must be 16..1024 pixels, got {size}")
    pos = surface_positions(planet, terrain)
    # unshared vertices so each face has its own colour
    tri = planet.faces
    fpos = pos[tri].reshape(-1, 3)
    ftri = np.arange(len(fpos)).reshape(-1, 3)
    from cgvr.core.mesh import compute_vertex_normals

    normals = compute_vertex_normals(pos, tri)[tri].reshape(-1, 3)
    frames = []
    for i in range(len(sim.times)):
        cols = np.repeat(frame_colors(sim, i, base_colors), 3, axis=0)
        img = render_globe(
            fpos,
            ftri,
            cols,
            size=size,
            view=View(yaw=30.0 + 360.0 * i / len(sim.times)),
            normals=normals,
            supersample=1,
        )
        frames.append(Image.fromarray(img))
    buf = io.BytesIO()
    frames[0].save(buf, format="GIF", save_all=True, append_images=frames[1:], duration=100, loop=0)
    write_bytes_atomic(path, buf.getvalue())


__all__ = ["register"]
