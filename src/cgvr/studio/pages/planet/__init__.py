"""Studio page "Planet": generate a fractal planet, look at it, click its lattice, simulate.

The web edge of :mod:`cgvr.planet` (public API only). Generation and the simulation run as jobs
with progress; each job writes every download plus a compact binary for the WebGL2 viewer:

``viewer.bin`` (little-endian): ``uint32[4]`` magic ``PLNT``, V, F, base faces; ``float32``
positions (V,3, y up, seas flattened); ``float32`` normals (V,3); ``uint32`` faces (F,3);
``int32`` neighbours (F,3); ``uint8`` face colours (F,3).
``sim.bin``: ``uint32[3]`` magic ``PSIM``, frames T, F; ``uint8`` face colours (T,F,3).
"""

from __future__ import annotations

import io
import struct
from pathlib import Path
from typing import Any

import numpy as np
from fastapi import APIRouter
from pydantic import BaseModel

from cgvr.core.errors import InputError
from cgvr.core.io import write_bytes_atomic
from cgvr.core.progress import ProgressFn, scaled
from cgvr.planet import (
    Outputs,
    Palette,
    PlanetParams,
    build_planet,
    face_colors,
    frame_colors,
    generate,
    make_terrain,
    neighbour_path,
    path_to_index,
    simulate,
)
from cgvr.planet.export import surface_positions, to_y_up
from cgvr.planet.params import check_water
from cgvr.planet.quadtree import check_path
from cgvr.studio.jobs import Jobs
from cgvr.studio.registry import StudioPage

#: The browser draws every face as its own triangle; level 8 is 262 144 faces.
MAX_PAGE_LEVELS = 8
MAX_SIM_LEVELS = 7
router = APIRouter()


class PlanetRequest(BaseModel):
    """Planet parameters as the page sends them (checked by :class:`PlanetParams`)."""

    levels: int = 6
    water: float = 71.113
    variance: float = 0.1
    roughness: float = 0.65
    seed: int = 1
    base: str = "tetra"
    ice_latitude: float | None = None
    map_width: int = 1024


class SimulationRequest(PlanetRequest):
    levels: int = 6
    water: float = 60.0
    steps: int = 400
    frames: int = 40


def _checked(body: PlanetRequest, max_levels: int) -> tuple[PlanetParams, Palette]:
    # The page's bound first: a huge level would otherwise reach face counts too long to print.
    if body.levels > max_levels:
        raise InputError(
            f"the page shows up to level {max_levels} ({4 * 4**max_levels:,} faces); "
            f"use `cgvr planet build --levels N` for more"
        )
    params = PlanetParams(body.levels, body.variance, body.roughness, body.seed, body.base)
    check_water(body.water)
    return params, Palette(ice_latitude=body.ice_latitude)


def _viewer_bin(planet: Any, terrain: Any) -> bytes:
    from cgvr.core.mesh import compute_vertex_normals

    pos = to_y_up(surface_positions(planet, terrain)).astype(np.float32)
    normals = compute_vertex_normals(pos.astype(np.float64), planet.faces).astype(np.float32)
    colors = np.round(np.clip(face_colors(planet, terrain), 0, 1) * 255).astype(np.uint8)
    nbase = len(planet.faces) // 4**planet.levels
    buf = io.BytesIO()
    buf.write(struct.pack("<4sIII", b"PLNT", len(pos), len(planet.faces), nbase))
    for arr in (pos, normals, planet.faces.astype("<u4"), planet.neighbours.astype("<i4"), colors):
        buf.write(np.ascontiguousarray(arr).tobytes())
    return buf.getvalue()


@router.post("/build")
def build(body: PlanetRequest, jobs: Jobs) -> dict[str, str]:
    """Start a job: planet + GLB/OBJ/PLY + heightmap + colour map + render + viewer data."""
    params, palette = _checked(body, MAX_PAGE_LEVELS)
    outputs_template = Outputs(map_width=body.map_width)
    outputs_template.check()

    def job(progress: ProgressFn, workdir: Path) -> dict[str, Any]:
        outs = Outputs(
            meshes=[workdir / "planet.glb", workdir / "planet.obj", workdir / "planet.ply"],
            heightmap=workdir / "heightmap.png",
            colormap=workdir / "colormap.png",
            map_width=body.map_width,
            render=workdir / "render.png",
            render_size=640,
        )
        planet, terrain, summary = generate(
            params, body.water, outs, palette=palette, progress=scaled(progress, 0, 0.95)
        )
        write_bytes_atomic(workdir / "viewer.bin", _viewer_bin(planet, terrain))
        progress(1.0, "done")
        names = [Path(p).name for p in summary.pop("outputs")] + ["viewer.bin"]
        return {**summary, "outputs": names}

    return {"job": jobs.submit(job, title=f"Planet level {params.levels}").id}


@router.post("/simulate")
def run_simulation(body: SimulationRequest, jobs: Jobs) -> dict[str, str]:
    """Start a job: the predator–prey model on the planet's land; frames for the globe."""
    params, palette = _checked(body, MAX_SIM_LEVELS)
    if not 1 <= body.steps <= 5000:
        raise InputError(f"steps must be 1..5000 on the page, got {body.steps}")
    if not 1 <= body.frames <= min(120, body.steps + 1):
        raise InputError(f"frames must be 1..{min(120, body.steps + 1)}, got {body.frames}")

    def job(progress: ProgressFn, workdir: Path) -> dict[str, Any]:
        planet = build_planet(
            params.levels,
            params.variance,
            params.roughness,
            params.seed,
            base=params.base,
            progress=scaled(progress, 0, 0.1),
        )
        terrain = make_terrain(planet, body.water, palette)
        sim = simulate(
            planet,
            terrain,
            steps=body.steps,
            frames=body.frames,
            progress=scaled(progress, 0.1, 0.9),
        )
        base = face_colors(planet, terrain)
        buf = io.BytesIO()
        buf.write(struct.pack("<4sII", b"PSIM", len(sim.times), len(planet.faces)))
        for i in range(len(sim.times)):
            buf.write(np.round(frame_colors(sim, i, base) * 255).astype(np.uint8).tobytes())
        write_bytes_atomic(workdir / "sim.bin", buf.getvalue())
        write_bytes_atomic(workdir / "viewer.bin", _viewer_bin(planet, terrain))
        npz = io.BytesIO()
        np.savez_compressed(
            npz, times=sim.times, prey=sim.prey, predators=sim.predators, land=sim.land
        )
        write_bytes_atomic(workdir / "simulation.npz", npz.getvalue())
        progress(1.0, "done")
        return {
            **planet.summary(),
            **terrain.summary(),
            "land_faces": int(sim.land.sum()),
            "totals": sim.totals(),
            "outputs": ["sim.bin", "viewer.bin", "simulation.npz"],
        }

    return {"job": jobs.submit(job, title=f"Predator-prey on level {params.levels}").id}


@router.get("/path")
def path_neighbours(path: str) -> dict[str, Any]:
    """The three neighbours of a tetrahedron-net face by the three-adjacency rules (Table 3)."""
    p = check_path(path)
    nbrs = {name: neighbour_path(p, e) for e, name in enumerate(("right", "bottom", "left"))}
    return {
        "path": p,
        "index": path_to_index(p),
        "neighbours": {k: {"path": v, "index": path_to_index(v)} for k, v in nbrs.items()},
    }


PAGE = StudioPage(
    slug="planet",
    title="Planet",
    summary="Fractal planets on a subdivided tetrahedron (paper 07): generate, orbit the globe, "
    "click a face for its quad-tree path and neighbours, download GLB/OBJ/PLY and maps, and run "
    "a predator-prey simulation on the land.",
    router=router,
    static_dir=Path(__file__).parent / "static",
    order=70,
)

__all__ = ["PAGE", "router"]
