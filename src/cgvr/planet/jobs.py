"""The planet file job for ``cgvr batch``: ``planet`` — parameter sweeps (see cgvr.core.filejobs).

The input is a palette JSON (the planet's look, :func:`cgvr.planet.terrain.load_palette`); the
planet's parameters come from ``--params`` and, per row, from a manifest, so a sweep is a
manifest whose rows share one palette and vary ``seed``, ``levels``, ``roughness``…::

    input,output,seed,roughness
    earthlike.json,p1,1,0.6
    earthlike.json,p2,2,0.7
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from cgvr.core.command import to_jsonable
from cgvr.core.filejobs import FileJob, Param
from cgvr.core.io import write_text_atomic
from cgvr.core.progress import ProgressFn

#: The ranges are checked by cgvr.planet itself (PlanetParams, check_water, the map and render
#: writers), so the command and the batch give the library's own messages.
PARAMS = (
    Param("levels", int, 8, "subdivision levels N (>= 1)", per_item=True),
    Param("water", float, 71.113, "surface water, percent of the area", per_item=True),
    Param("variance", float, 0.1, "elevation variance V in (0, 1]", per_item=True),
    Param("roughness", float, 0.65, "roughness R in (0, 1]", per_item=True),
    Param("seed", int, 1, "random seed (same seed, same planet)", per_item=True),
    Param("base", str, "tetra", "base polyhedron: tetra (the paper) or icosa", per_item=True),
    Param("ice_latitude", float, None, "ice caps beyond this latitude (degrees)", per_item=True),
    Param("mesh", str, "glb", "mesh format, or none", choices=("glb", "obj", "ply", "none")),
    Param("maps", bool, True, "also write the heightmap and the colour map"),
    Param("map_width", int, 2048, "width of the maps in pixels (height = width/2)"),
    Param("render", bool, True, "also write a rendered view of the globe"),
    Param("render_size", int, 768, "render size in pixels"),
    Param("yaw", float, 30.0, "view longitude in degrees"),
    Param("pitch", float, 20.0, "view latitude in degrees"),
    Param("sea_surface", bool, True, "flatten the seas (off: keep the sea floor relief)"),
)  # fmt: skip

#: The parameters that say which files the batch writes; the command names the files instead.
OUTPUT_PARAMS = ("mesh", "maps", "render")


def _outputs(params: dict[str, Any]) -> tuple[str, ...]:
    out = [".planet.json"]
    out += [f".{params['mesh']}"] if params["mesh"] != "none" else []
    out += [".height.png", ".color.png"] if params["maps"] else []
    out += [".render.png"] if params["render"] else []
    return tuple(out)


def planet_params(params: dict[str, Any]):  # type: ignore[no-untyped-def]
    """The :class:`~cgvr.planet.params.PlanetParams` of a job's parameters (checked there)."""
    from cgvr.planet.params import PlanetParams, check_water

    p = PlanetParams(params["levels"], params["variance"], params["roughness"], params["seed"],
                     params["base"])  # fmt: skip
    check_water(params["water"])
    return p


def palette_of(path: Path | None, params: dict[str, Any]):  # type: ignore[no-untyped-def]
    """The palette JSON at ``path`` (or the default look) with the job's ice latitude."""
    from cgvr.planet.terrain import Palette, load_palette

    if path is not None:
        return load_palette(path, ice_latitude=params["ice_latitude"])
    return Palette(ice_latitude=params["ice_latitude"])


def outputs_of(
    params: dict[str, Any],
    meshes: list[Path],
    heightmap: Path | None,
    colormap: Path | None,
    render: Path | None,
):  # type: ignore[no-untyped-def]
    """Where :func:`cgvr.planet.pipeline.generate` writes, with the job's map/render/view."""
    from cgvr.planet.pipeline import Outputs
    from cgvr.planet.render import View

    return Outputs(
        meshes=meshes, heightmap=heightmap, colormap=colormap, map_width=params["map_width"],
        render=render, render_size=params["render_size"],
        view=View(yaw=params["yaw"], pitch=params["pitch"]), sea_surface=params["sea_surface"],
    )  # fmt: skip


def build_planet(
    palette: Path | None, params: dict[str, Any], outputs: Any, progress: ProgressFn | None = None
) -> dict[str, Any]:
    """Build the planet (paper 07: Algorithm 2 + seas by area), write ``outputs``; the summary."""
    from cgvr.planet.pipeline import generate

    p = planet_params(params)
    look = palette_of(palette, params)
    _, _, summary = generate(p, params["water"], outputs, palette=look, progress=progress)
    return summary


def run_planet(
    palette: Path, params: dict[str, Any], out_stem: Path, progress: ProgressFn | None = None
) -> list[Path]:
    """One planet of the sweep: mesh, maps, render and ``STEM.planet.json`` (its summary)."""
    stem = str(out_stem)
    outs = outputs_of(
        params,
        [Path(f"{stem}.{params['mesh']}")] if params["mesh"] != "none" else [],
        Path(f"{stem}.height.png") if params["maps"] else None,
        Path(f"{stem}.color.png") if params["maps"] else None,
        Path(f"{stem}.render.png") if params["render"] else None,
    )
    summary = build_planet(palette, params, outs, progress)
    summary_path = Path(f"{stem}.planet.json")
    write_text_atomic(summary_path, json.dumps(to_jsonable(summary), indent=2) + "\n")
    written = [*outs.meshes, outs.heightmap, outs.colormap, outs.render]
    obj_mtl = (
        [Path(f"{stem}.mtl")] if params["mesh"] == "obj" and Path(f"{stem}.mtl").exists() else []
    )
    return [summary_path, *[Path(w) for w in written if w is not None], *obj_mtl]


JOBS = [
    FileJob(
        "planet",
        "a fractal planet per row (parameter sweeps): mesh, maps, render, summary",
        run_planet,
        (".json",),
        _outputs,
        PARAMS,
        system="planet",
    )
]
