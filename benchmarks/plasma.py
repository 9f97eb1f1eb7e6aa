"""Benchmark of cgvr.plasma: the paper's Tables 1 and 3, and LAMMPS on its own scene, side by side.

    uv run python benchmarks/plasma.py                 # everything (about a minute at low load)
    uv run python benchmarks/plasma.py --only lammps   # the LAMMPS scene only
    uv run python benchmarks/plasma.py --sizes 4096,8192 --steps 20 --json

Rows: ``figure, unit, ours, anchor, anchor_value, ratio`` with ratio > 1 when we are better.

- Table 1 (seconds per step, the paper's CUDA kernels on a Quadro 4000 / GTX 680) beside our
  neighbour-list CPU path (2 cores), and our Algorithm 1 path (hash, sort, cell table every step)
  run in the same process — the speed-up of the fast path.
- The LAMMPS scene ``../shared/bench/plasma_lammps.in`` (65 536 charges, periodic box 32x32x64,
  ``coul/cut`` 1.93, skin 0.3, velocity Verlet + viscous damping, dt 0.001): our full step on the
  same physics vs ``mpirun --allow-run-as-root -np 2 lmp -in ... -log none`` run in the same
  benchmark run ("Loop time of T on P procs for N steps": T/N), when ``lmp`` is on PATH (to get
  it: ``apt-get install lammps openmpi-bin``; without it the row quotes issue 14's 8.8 ms and
  says so). Also the agreement of our thermo energies with LAMMPS's at steps 0 and 100 on
  LAMMPS's own dumped starting state (ratio = ours / LAMMPS, 1 is perfect), and our force kernel
  against the obvious Numba 27-cell gather.
- Table 3 (frames per second at 8192 particles per rendering method, GTX 680) beside our CPU
  splatting renderer at 1280x720, and the paper's "camera back x5" sprite observation.

Particle state lives in plain NumPy arrays (structure of arrays), not cgvr.ecs columns: the
kernels need contiguous float arrays that are permuted by cell at every list rebuild, which an
ECS column store would have to copy back and forth; issue 14 allowed either, we keep NumPy.
Wall times on a shared machine are noisy: the 1-minute load is printed with the table (stderr
with --json) and the LAMMPS-scene rows include process CPU time per step.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

from cgvr.plasma import Camera, PlasmaParams, compute_forces_full, init_plasma, render, step
from cgvr.plasma.bench import (
    LAMMPS_HOW,
    PAPER_TABLE1,
    PAPER_TABLE3,
    lammps_check,
    lammps_params,
    lammps_scene,
    run_lammps,
    scene_state,
    time_scene,
    time_steps,
)
from cgvr.plasma.nlist import neighbor_forces

LAMMPS_IN = Path(__file__).resolve().parents[2] / "shared" / "bench" / "plasma_lammps.in"
LAMMPS_STATED = 0.0088


def row(figure: str, unit: str, ours: float, anchor: str, value: float, higher_better: bool):
    ratio = (ours / value if higher_better else value / ours) if ours and value else None
    return {
        "figure": figure,
        "unit": unit,
        "ours": ours,
        "anchor": anchor,
        "anchor_value": value,
        "ratio": ratio,
    }


def load() -> float:
    return os.getloadavg()[0]


def table1_rows(sizes: list[int], steps: int) -> list[dict]:
    rows = []
    for n in sizes:
        fast, neigh = time_steps(n, steps, algorithm="nlist")
        alg1, _ = time_steps(n, max(2, steps // 4), algorithm="cells")
        quadro, gtx = PAPER_TABLE1.get(n, (None, None))
        tag = f"Table 1, N={n} ({neigh:.1f} neighbours), CPU 2 cores, neighbour list"
        if gtx is not None:
            rows.append(row(tag, "s/step", fast, "paper GTX 680 (CUDA)", gtx, False))
            rows.append(row(tag, "s/step", fast, "paper Quadro 4000 (CUDA)", quadro, False))
        rows.append(row(tag, "s/step", fast, "our Algorithm 1 path, same process", alg1, False))
    return rows


def lammps_rows(steps: int, lammps: bool, log=print) -> list[dict]:
    pos, vel, q = lammps_scene()
    params = lammps_params()
    ours = time_scene(scene_state(pos, vel, q, params), params, steps)
    neigh = ours["neighbours"]
    # the force evaluation alone: our list kernel vs the obvious 27-cell gather (Algorithm 1)
    t = time.perf_counter()
    neighbor_forces(pos, q, params)
    build_and_forces = time.perf_counter() - t
    from cgvr.plasma.nlist import build, run_kernel

    order, nl = build(pos, q, params.cutoff, params.neighbor_skin, params.box)
    nl.load(pos[order], q[order])
    run_kernel(nl, 0.0)
    t = time.perf_counter()
    for _ in range(10):
        run_kernel(nl, 0.0)
    kernel = (time.perf_counter() - t) / 10
    compute_forces_full(pos, q, params)
    t = time.perf_counter()
    for _ in range(2):
        compute_forces_full(pos, q, params)
    gather = (time.perf_counter() - t) / 2
    measured = None
    have = lammps and LAMMPS_IN.is_file()
    if have:
        res = run_lammps(LAMMPS_IN, procs=2)
        if res is not None:
            measured = res["seconds_per_step"]
            log(
                f"LAMMPS: {measured * 1e3:.2f} ms/step on {res['procs']} procs, "
                f"{res['builds']} list builds in {res['steps']} steps"
            )
    if measured is None:
        log(f"LAMMPS not run ({'no lmp on PATH' if have else 'skipped'}); {LAMMPS_HOW}")
    anchor = (
        "LAMMPS coul/cut, mpirun -np 2, same run"
        if measured
        else "LAMMPS 2 cores as stated in issue 14 (lmp not run)"
    )
    tag = f"LAMMPS scene 65536 charges, periodic, rc 1.93 ({neigh:.1f} neighbours)"
    rows = [
        row(f"{tag}: full step", "s/step", ours["seconds_per_step"], anchor,
            measured or LAMMPS_STATED, False),
        row(f"{tag}: full step, process CPU time (2 threads)", "cpu s/step",
            ours["cpu_seconds_per_step"], anchor + " (wall)", measured or LAMMPS_STATED, False),
        row(f"{tag}: force kernel, float32 Verlet list ({ours['builds']} builds/{steps} steps)",
            "s/call", kernel, "obvious Numba 27-cell gather (Algorithm 1), same process",
            gather, False),
        row(f"{tag}: list build + forces from scratch", "s/call", build_and_forces,
            "obvious Numba 27-cell gather (Algorithm 1), same process", gather, False),
    ]  # fmt: skip
    if have:
        check = lammps_check(LAMMPS_IN, steps=100, procs=2)
        if check is not None:
            for k in (0, 100):
                for col in ("TotEng", "E_pair", "Temp"):
                    rows.append(
                        row(
                            f"LAMMPS scene thermo {col} per atom at step {k}, same start "
                            "(agreement)",
                            "lj units",
                            check["ours"][k][col],
                            "LAMMPS thermo output, same run",
                            check["lammps"][k][col],
                            True,
                        )
                    )
    return rows


def table3_rows(n: int, frames: int, size: tuple[int, int]) -> list[dict]:
    params = PlasmaParams()
    state = init_plasma(n, params, seed=0)
    for _ in range(50):
        step(state, params, algorithm="nlist")
    rows = []
    for method, (_quadro, gtx) in PAPER_TABLE3.items():
        fps = _fps(state, method, Camera(), size, frames)
        rows.append(
            row(
                f"Table 3, {method}, N={n}, {size[0]}x{size[1]} CPU splatting (render only)",
                "fps",
                fps,
                "paper GTX 680 (OpenGL, render + simulation)",
                gtx,
                True,
            )
        )
    far = _fps(state, "sprite", Camera(distance=15.0), size, frames)
    rows.append(
        row(
            f"Table 3, sprite, camera back x5, N={n}, {size[0]}x{size[1]} CPU splatting",
            "fps",
            far,
            "paper GTX 680, sprite camera back x5",
            194.8,
            True,
        )
    )
    return rows


def _fps(state, method: str, cam: Camera, size: tuple[int, int], frames: int) -> float:
    render(state, method, cam, size)
    times = []
    for _ in range(frames):
        t = time.perf_counter()
        render(state, method, cam, size)
        times.append(time.perf_counter() - t)
    return 1.0 / float(np.median(times))


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--sizes", default="4096,8192,16384,65536")
    ap.add_argument("--steps", type=int, default=20, help="timed steps per Table 1 size")
    ap.add_argument("--scene-steps", type=int, default=100, help="timed steps, LAMMPS scene")
    ap.add_argument("--frames", type=int, default=10)
    ap.add_argument("--render-n", type=int, default=8192)
    ap.add_argument("--size", default="1280x720")
    ap.add_argument("--only", choices=("table1", "lammps", "table3"), help="one part only")
    ap.add_argument("--no-lammps", action="store_true", help="skip the 65 536-charge scene")
    ap.add_argument("--no-lmp", action="store_true", help="run our scene but not LAMMPS itself")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    sizes = [int(s) for s in args.sizes.split(",") if s]
    w, h = (int(v) for v in args.size.split("x"))

    def log(msg: str) -> None:
        print(msg, file=sys.stderr if args.json else sys.stdout)

    before = load()
    rows: list[dict] = []
    if args.only in (None, "table1"):
        rows += table1_rows(sizes, args.steps)
    if args.only == "lammps" or (args.only is None and not args.no_lammps):
        rows += lammps_rows(args.scene_steps, not args.no_lmp, log)
    if args.only in (None, "table3"):
        rows += table3_rows(args.render_n, args.frames, (w, h))
    log(f"1-minute load average: {before:.2f} before, {load():.2f} after (2 cores)")
    if args.json:
        json.dump(rows, sys.stdout, indent=2)
        sys.stdout.write("\n")
        return 0
    print(f"{'figure':<96} {'unit':>10} {'ours':>11} {'anchor value':>12} {'ratio':>7}  anchor")
    for r in rows:
        ratio = f"{r['ratio']:.3g}" if r["ratio"] else "-"
        print(
            f"{r['figure']:<96} {r['unit']:>10} {r['ours']:>11.5g} {r['anchor_value']:>12.5g} "
            f"{ratio:>7}  {r['anchor']}"
        )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
