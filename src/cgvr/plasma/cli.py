"""``cgvr plasma ...``: run the plasma ball (paper 04), render frames / MP4, time it."""

from __future__ import annotations

import argparse
from pathlib import Path

from cgvr.core.command import add_command, add_group, emit, log
from cgvr.core.errors import InputError
from cgvr.core.progress import progress_bar

METHOD_CHOICES = ("charge", "energy", "sphere", "sprite")


def _size(text: str) -> tuple[int, int]:
    try:
        w, h = (int(v) for v in text.lower().split("x"))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected WIDTHxHEIGHT such as 1280x720, got {text!r}"
        ) from None
    return (w, h)


def _sizes(text: str) -> list[int]:
    try:
        values = [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected comma-separated integers, got {text!r}"
        ) from None
    if not values:
        raise argparse.ArgumentTypeError("give at least one size")
    return values


def _box(text: str) -> tuple[float, float, float]:
    try:
        values = tuple(float(v) for v in text.replace("x", ",").split(","))
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected three box lengths such as 32,32,64, got {text!r}"
        ) from None
    if len(values) != 3:
        raise argparse.ArgumentTypeError(
            f"expected three box lengths such as 32,32,64, got {text!r}"
        )
    return values  # type: ignore[return-value]


def _add_algorithm(p: argparse.ArgumentParser) -> None:
    p.add_argument(
        "--algorithm",
        default="nlist",
        choices=("nlist", "cells"),
        help="CPU force path: nlist = Verlet neighbour list with a skin, rebuilt when a particle "
        "has moved skin/2 (fast, default); cells = Algorithm 1 as in the paper (hash, sort, cell "
        "table every step). CUDA always runs Algorithm 1",
    )


def _add_params(p: argparse.ArgumentParser) -> None:
    from cgvr.plasma.sim import PlasmaParams

    d = PlasmaParams()
    p.add_argument("--n", type=int, default=8192, help="number of particles")
    p.add_argument("--seed", type=int, default=0, help="random seed (same seed, same run)")
    p.add_argument("--dt", type=float, default=d.dt, help="time step")
    p.add_argument(
        "--cutoff",
        "--cell-size",
        type=float,
        default=d.cutoff,
        help="interaction cutoff = hash cell size (sphere radius 1)",
    )
    p.add_argument("--coulomb", type=float, default=d.coulomb, help="Coulomb constant 1/(4πε₀)")
    p.add_argument("--softening", type=float, default=d.softening, help="softening length")
    p.add_argument("--damping", type=float, default=d.damping, help="damping γ (0 = off)")
    p.add_argument(
        "--restitution",
        type=float,
        default=d.restitution,
        help="fraction of normal speed kept at a wall bounce",
    )
    p.add_argument(
        "--spread", type=float, default=d.spread, help="initial cloud σ as a fraction of the radius"
    )
    p.add_argument(
        "--temperature", type=float, default=d.temperature, help="initial kT of the velocities"
    )
    p.add_argument(
        "--box",
        type=_box,
        help="periodic box LX,LY,LZ instead of the spherical container (minimum-image forces; "
        "the cutoff must be below half the shortest side)",
    )
    p.add_argument(
        "--skin",
        type=float,
        help="Verlet skin of the neighbour list (default 15%% of the cutoff)",
    )
    p.add_argument(
        "--precision",
        default="float32",
        choices=("float32", "float64"),
        help="float type of the neighbour-list force kernel (integration is float64)",
    )
    _add_algorithm(p)
    p.add_argument(
        "--device",
        default="auto",
        choices=("cpu", "cuda", "auto"),
        help="cpu, cuda (refused without a GPU) or auto (CUDA when a GPU is present)",
    )


def _params(args: argparse.Namespace):
    from cgvr.plasma.sim import PlasmaParams

    return PlasmaParams(
        coulomb=args.coulomb,
        cutoff=args.cutoff,
        softening=args.softening,
        damping=args.damping,
        restitution=args.restitution,
        spread=args.spread,
        temperature=args.temperature,
        dt=args.dt,
        box=args.box,
        skin=args.skin,
        precision=args.precision,
    ).validate()


def register(subparsers: argparse._SubParsersAction) -> None:
    g = add_group(
        subparsers,
        "plasma",
        help="charged-particle plasma ball, spatially hashed (paper 04)",
        description="A plasma ball of ±q charges in a spherical container (Lyes & Hawick): "
        "Coulomb forces over a hash grid, velocity Verlet with damping, and the paper's four "
        "renderings (charge, energy, sphere, sprite) as PNG frames or MP4.",
    )
    p = add_command(
        g,
        "run",
        _run,
        help="simulate, and render frames / a video / snapshots",
        description="Simulate the plasma ball and write what you ask for.\n\n"
        "examples:\n"
        "  cgvr plasma run --n 8192 --steps 2000 --render sprite -o plasma.mp4\n"
        "  cgvr plasma run --n 4096 --steps 500 --render energy -o last.png\n"
        "  cgvr plasma run --n 4096 --steps 300 --render charge --frames frames/ --every 10\n"
        "  cgvr plasma run --n 8192 --steps 1000 --state-out states.npz --state-every 100 --json\n"
        "  cgvr plasma run --n 65536 --box 32,32,64 --cutoff 1.93 --skin 0.3 --coulomb 0.0125 "
        "--softening 0 --damping 0.05 --dt 0.001 --steps 500   # the LAMMPS scene's physics\n"
        "  cgvr plasma run --n 4096 --steps 200 --algorithm cells   # Algorithm 1 as written",
    )
    _add_params(p)
    p.add_argument("--steps", type=int, default=1000, help="time steps to run")
    p.add_argument(
        "--render",
        choices=METHOD_CHOICES,
        default="sprite",
        help="rendering: charge/energy billboards, sphere impostors, additive sprites",
    )
    p.add_argument(
        "-o", "--output", type=Path, help=".mp4 video of the run, or .png of the last frame"
    )
    p.add_argument("--frames", type=Path, help="folder to write PNG frames into")
    p.add_argument("--every", type=int, default=4, help="render a frame every K steps")
    p.add_argument("--size", type=_size, default=(1280, 720), help="frame size WIDTHxHEIGHT")
    p.add_argument("--fps", type=float, default=30.0, help="video frames per second")
    p.add_argument(
        "--distance",
        type=float,
        default=3.0,
        help="camera distance in sphere radii (the paper's 'camera back x5': 15)",
    )
    p.add_argument("--yaw", type=float, default=30.0, help="camera yaw, degrees")
    p.add_argument("--pitch", type=float, default=20.0, help="camera pitch, degrees")
    p.add_argument(
        "--particle-size", type=float, default=0.015, help="billboard radius in sphere radii"
    )
    p.add_argument("--state-out", type=Path, help=".npz of positions and velocities")
    p.add_argument("--state-every", type=int, default=100, help="snapshot every K steps")

    p = add_command(
        g,
        "bench",
        _bench,
        help="seconds per step at the paper's sizes (Table 1), CPU",
        description="Time the simulation at the paper's Table 1 sizes and print ours beside the "
        "paper's Quadro 4000 and GTX 680 figures.\n\n"
        "examples:\n  cgvr plasma bench\n  cgvr plasma bench --sizes 4096,8192 --steps 50 --json",
    )
    p.add_argument(
        "--sizes",
        type=_sizes,
        default=[4096, 8192, 16384, 65536],
        help="comma-separated particle counts",
    )
    p.add_argument("--steps", type=int, default=50, help="timed steps per size")
    _add_algorithm(p)
    p.add_argument("--device", default="auto", choices=("cpu", "cuda", "auto"), help="device")


def _run(args: argparse.Namespace) -> int:
    import numpy as np
    from PIL import Image

    from cgvr.core.io import atomic_write
    from cgvr.plasma.pipeline import resolve_device, save_states, simulate
    from cgvr.plasma.render import Camera, render
    from cgvr.plasma.sim import check_particle_count

    params = _params(args)
    if params.box is not None and args.device == "cuda":
        raise InputError("--box: the periodic box runs on the CPU only; use --device cpu")
    device = resolve_device(args.device)
    if params.box is not None:  # auto: the CUDA kernels have the spherical container only
        device = "cpu"
    check_particle_count(args.n)
    if args.steps < 0:
        raise InputError(f"--steps must be >= 0, got {args.steps}")
    if args.every <= 0 or args.state_every <= 0:
        raise InputError("--every and --state-every must be positive")
    if not (0 < args.fps <= 240):
        raise InputError(f"--fps must be in (0, 240], got {args.fps}")
    camera = Camera(
        distance=args.distance, yaw=args.yaw, pitch=args.pitch, particle_size=args.particle_size
    ).validate()
    w, h = args.size
    if not (8 <= w <= 8192 and 8 <= h <= 8192):
        raise InputError(f"--size must be 8..8192 pixels each way, got {w}x{h}")
    out = args.output
    if out is not None and out.suffix.lower() not in (".mp4", ".png"):
        raise InputError(f"-o {out}: give a .mp4 (video) or .png (last frame) file name")
    if out is not None and out.suffix.lower() == ".mp4" and (w % 2 or h % 2):
        # H.264 (libx264, yuv420p) codes 2x2 chroma blocks: ffmpeg refuses odd frame sizes
        raise InputError(
            f"--size {w}x{h}: an .mp4 needs an even width and height (H.264); "
            f"use --size {w - w % 2}x{h - h % 2}, or write .png frames with --frames"
        )
    if args.frames is not None:
        args.frames.mkdir(parents=True, exist_ok=True)
    for target in [out, args.state_out]:
        if target is not None and not target.parent.exists():
            raise InputError(f"cannot write {target}: folder {target.parent} does not exist")
    if args.state_out is not None and args.state_out.suffix.lower() != ".npz":
        raise InputError(f"--state-out {args.state_out}: give a .npz file name")

    outputs: list[str] = []
    with progress_bar("plasma") as bar, contextlib_video(out, (w, h), args.fps) as send:
        view = {}
        if params.box is not None:  # look at the box's centre, framed like the unit ball
            view = {"radius": 0.5 * max(params.box), "centre": np.asarray(params.box) / 2}

        def on_frame(state) -> None:
            img = render(state, args.render, camera, (w, h), **view)
            if send is not None:
                send(img)
            if args.frames is not None:
                with atomic_write(args.frames / f"frame_{state.steps:06d}.png", "wb") as fh:
                    Image.fromarray(img).save(fh, format="PNG")

        want_frames = send is not None or args.frames is not None
        state, stats, arrays = simulate(
            args.n,
            args.steps,
            params,
            seed=args.seed,
            frame_every=args.every if want_frames else 0,
            on_frame=on_frame,
            state_every=args.state_every if args.state_out else 0,
            device=device,
            algorithm=args.algorithm,
            progress=bar,
        )
    if out is not None:
        if out.suffix.lower() == ".png":
            img = render(state, args.render, camera, (w, h), **view)
            with atomic_write(out, "wb") as fh:
                Image.fromarray(img).save(fh, format="PNG")
        outputs.append(str(out))
    if args.frames is not None:
        outputs.append(str(args.frames))
    if args.state_out is not None and arrays is not None:
        save_states(args.state_out, arrays, params)
        outputs.append(str(args.state_out))
    stats.outputs = outputs
    result = {
        "device": device,
        "algorithm": "cells" if device == "cuda" else args.algorithm,
        "render": args.render,
        **stats.__dict__,
    }
    if not args.json:
        result.pop("kinetic"), result.pop("potential"), result.pop("energy_steps")
    emit(args, result, lambda: _human_run(stats, device))
    return 0


def contextlib_video(out: Path | None, size: tuple[int, int], fps: float):
    """The video writer when -o is an .mp4, else a context yielding None."""
    import contextlib

    from cgvr.plasma.pipeline import video_writer

    if out is not None and out.suffix.lower() == ".mp4":
        return video_writer(out, size, fps)
    return contextlib.nullcontext(None)


def _human_run(stats, device: str) -> str:
    e0 = stats.kinetic[0] + stats.potential[0]
    e1 = stats.kinetic[-1] + stats.potential[-1]
    lines = [
        f"{stats.n} particles, {stats.steps} steps on {device}: "
        f"{stats.seconds_per_step * 1e3:.2f} ms/step ({stats.steps_per_second:.0f} steps/s)",
        f"mean neighbours inside the cutoff: {stats.mean_neighbours:.1f}",
        f"total energy {e0:.6g} -> {e1:.6g}; Maxwell-Boltzmann kT fit {stats.mb_temperature:.3g}",
        f"frames rendered: {stats.frames}"
        + (f" ({stats.render_seconds_per_frame * 1e3:.1f} ms each)" if stats.frames else ""),
    ]
    lines += [f"wrote {o}" for o in stats.outputs]
    return "\n".join(lines)


def _bench(args: argparse.Namespace) -> int:
    from cgvr.plasma.bench import PAPER_TABLE1, time_steps
    from cgvr.plasma.pipeline import resolve_device
    from cgvr.plasma.sim import check_particle_count

    device = resolve_device(args.device)
    if args.steps <= 0:
        raise InputError(f"--steps must be positive, got {args.steps}")
    for n in args.sizes:
        check_particle_count(n)
    rows = []
    with progress_bar("plasma bench") as bar:
        for k, n in enumerate(args.sizes):
            sec, neigh = time_steps(n, args.steps, device=device, algorithm=args.algorithm)
            quadro, gtx = PAPER_TABLE1.get(n, (None, None))
            rows.append(
                {
                    "n": n,
                    "device": device,
                    "algorithm": "cells" if device == "cuda" else args.algorithm,
                    "seconds_per_step": sec,
                    "mean_neighbours": neigh,
                    "paper_quadro4000": quadro,
                    "paper_gtx680": gtx,
                    "ratio_vs_gtx680": (gtx / sec) if gtx else None,
                }
            )
            bar((k + 1) / len(args.sizes), f"N={n}")

    def human() -> str:
        out = [
            f"{'N':>8} {'ours s/step':>12} {'neigh':>6} {'Quadro':>8} {'GTX680':>8} {'x GTX':>7}"
        ]
        for r in rows:
            q = f"{r['paper_quadro4000']:.5f}" if r["paper_quadro4000"] else "-"
            g = f"{r['paper_gtx680']:.5f}" if r["paper_gtx680"] else "-"
            x = f"{r['ratio_vs_gtx680']:.1f}" if r["ratio_vs_gtx680"] else "-"
            out.append(
                f"{r['n']:>8} {r['seconds_per_step']:>12.5f} "
                f"{r['mean_neighbours']:>6.1f} {q:>8} {g:>8} {x:>7}"
            )
        return "\n".join(out)

    emit(args, rows, human)
    log("paper figures: Table 1 (kernel seconds per step, CUDA, Quadro 4000 / GTX 680)")
    return 0
