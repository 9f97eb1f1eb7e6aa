"""Runs that tie the simulation to renderings and files: the CLI and the studio share these."""

from __future__ import annotations

import contextlib
import functools
import os
import tempfile
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from cgvr.core.errors import InputError, MissingDependencyError, TooLargeError
from cgvr.core.io import atomic_write
from cgvr.core.progress import ProgressFn, report
from cgvr.plasma.render import Camera, render
from cgvr.plasma.sim import (
    ALGORITHMS,
    PlasmaParams,
    PlasmaState,
    init_plasma,
    kinetic_energy,
    maxwell_boltzmann_fit,
    speeds,
    step,
)

#: Most bytes of saved snapshots a run keeps in memory for ``--state-out``.
MAX_STATE_BYTES = 2 * 2**30

DEVICES = ("cpu", "cuda", "auto")


def cuda_present() -> bool:
    """Whether numba.cuda sees a GPU (or Numba's CUDA simulator is on)."""
    try:
        from numba import cuda

        return bool(cuda.is_available())
    except Exception:
        return False


def resolve_device(device: str) -> str:
    """``cpu``; ``cuda`` when a GPU is present (else a clear refusal); ``auto`` picks."""
    if device not in DEVICES:
        raise InputError(f"unknown device {device!r}; choose one of {', '.join(DEVICES)}")
    if device == "cpu":
        return "cpu"
    present = cuda_present()
    if device == "auto":
        return "cuda" if present else "cpu"
    if not present:
        raise InputError(
            "--device cuda: no CUDA GPU is available on this machine; use --device cpu "
            "(or auto, which falls back to the CPU)"
        )
    return "cuda"


def stepper(device: str, algorithm: str = "nlist") -> Callable[..., PlasmaState]:
    """The step function of a resolved device: on the CPU the neighbour-list fast path
    (``algorithm="nlist"``) or Algorithm 1 as written (``"cells"``); CUDA runs Algorithm 1."""
    if device == "cuda":
        from cgvr.plasma.cuda import step_cuda

        return step_cuda
    if algorithm not in ALGORITHMS:
        raise InputError(f"unknown algorithm {algorithm!r}; choose one of {', '.join(ALGORITHMS)}")
    return functools.partial(step, algorithm=algorithm)


@dataclass
class RunStats:
    """What a run reports: per-step time, energies over time, the final speed statistics."""

    n: int
    steps: int
    seconds_per_step: float
    steps_per_second: float
    mean_neighbours: float
    kinetic: list[float] = field(default_factory=list)
    potential: list[float] = field(default_factory=list)
    energy_steps: list[int] = field(default_factory=list)
    frames: int = 0
    render_seconds_per_frame: float = 0.0
    mb_temperature: float = 0.0
    max_radius: float = 0.0
    outputs: list[str] = field(default_factory=list)


def simulate(
    n: int,
    steps: int,
    params: PlasmaParams,
    *,
    seed: int = 0,
    frame_every: int = 0,
    on_frame: Callable[[PlasmaState], None] | None = None,
    state_every: int = 0,
    progress: ProgressFn | None = None,
    device: str = "cpu",
    algorithm: str = "nlist",
) -> tuple[PlasmaState, RunStats, dict[str, np.ndarray] | None]:
    """Run ``steps`` steps from :func:`init_plasma`; call ``on_frame`` every ``frame_every``
    steps (and at step 0); keep snapshots (rows in the original particle order) every
    ``state_every`` steps."""
    if steps < 0:
        raise InputError(f"--steps must be >= 0, got {steps}")
    if frame_every < 0 or state_every < 0:
        raise InputError("frame and state intervals must be >= 0")
    if device == "cuda" and params.box is not None:
        raise InputError("the periodic box runs on the CPU only; use the cpu device")
    advance = stepper(device, algorithm)
    state = init_plasma(n, params, seed)
    snaps: dict[str, list] | None = None
    if state_every:
        count = steps // state_every + 1
        need = count * n * 6 * 4
        if need > MAX_STATE_BYTES:
            raise TooLargeError(
                f"saving state every {state_every} steps would keep {need / 2**30:.1f} GiB; "
                f"save less often (--state-every) or fewer particles"
            )
        snaps = {"step": [], "positions": [], "velocities": []}
    stats = RunStats(
        n=n,
        steps=steps,
        seconds_per_step=0.0,
        steps_per_second=0.0,
        mean_neighbours=state.neighbours,
    )
    sim_time = 0.0
    render_time = 0.0
    neigh = []
    energy_every = max(1, steps // 400)

    def record() -> None:
        stats.energy_steps.append(state.steps)
        stats.kinetic.append(float(kinetic_energy(state).sum()))
        stats.potential.append(state.potential)

    def snapshot() -> None:
        nonlocal render_time
        if snaps is not None and state.steps % state_every == 0:
            snaps["step"].append(state.steps)
            snaps["positions"].append(state.in_original_order(state.positions).astype(np.float32))
            snaps["velocities"].append(state.in_original_order(state.velocities).astype(np.float32))
        if on_frame is not None and frame_every and state.steps % frame_every == 0:
            t = time.perf_counter()
            on_frame(state)
            render_time += time.perf_counter() - t
            stats.frames += 1

    record()
    snapshot()
    for i in range(steps):
        t = time.perf_counter()
        advance(state, params)
        sim_time += time.perf_counter() - t
        neigh.append(state.neighbours)
        if state.steps % energy_every == 0:
            record()
        snapshot()
        if (i + 1) % 10 == 0 or i + 1 == steps:
            report(progress, (i + 1) / steps, f"step {i + 1}/{steps}")
    stats.seconds_per_step = sim_time / steps if steps else 0.0
    stats.steps_per_second = 1.0 / stats.seconds_per_step if stats.seconds_per_step else 0.0
    stats.mean_neighbours = float(np.mean(neigh)) if neigh else state.neighbours
    stats.render_seconds_per_frame = render_time / stats.frames if stats.frames else 0.0
    stats.mb_temperature = maxwell_boltzmann_fit(speeds(state), params.mass)
    stats.max_radius = float(np.sqrt((state.positions**2).sum(axis=1)).max()) if n else 0.0
    arrays = None
    if snaps is not None:
        arrays = {
            "step": np.asarray(snaps["step"], np.int64),
            "positions": np.stack(snaps["positions"]),
            "velocities": np.stack(snaps["velocities"]),
            "charges": state.in_original_order(state.charges).astype(np.float32),
        }
    return state, stats, arrays


def save_states(path: Path, arrays: dict[str, np.ndarray], params: PlasmaParams) -> None:
    """Write snapshots as one .npz (step, positions, velocities, charges, params) atomically."""
    extra = {
        f"param_{k}": np.asarray(v, np.float64 if not isinstance(v, str) else None)
        for k, v in params.__dict__.items()
        if v is not None
    }
    with atomic_write(path, "wb") as fh:
        np.savez_compressed(fh, **arrays, **extra)


def _umask() -> int:
    """The process umask, read without changing it where /proc allows (threads share it)."""
    with contextlib.suppress(OSError, ValueError):
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("Umask:"):
                return int(line.split()[1], 8)
    return 0o022


@contextlib.contextmanager
def video_writer(path: Path, size: tuple[int, int], fps: float) -> Iterator[Callable]:
    """An MP4 writer through imageio-ffmpeg into a temporary file renamed on success."""
    try:
        import imageio_ffmpeg
    except ImportError as exc:  # pragma: no cover - locked dependency
        raise MissingDependencyError("imageio-ffmpeg", "run `uv sync`") from exc
    path = Path(path)
    if path.is_dir() or not path.parent.exists():
        raise InputError(f"cannot write {path}: give a file in an existing folder")
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".mp4", dir=path.parent)
    os.close(fd)
    gen = imageio_ffmpeg.write_frames(
        tmp, size, fps=fps, macro_block_size=1, quality=7, ffmpeg_log_level="error"
    )
    gen.send(None)
    try:
        yield lambda frame: gen.send(np.ascontiguousarray(frame))
        gen.close()
        Path(tmp).chmod(0o666 & ~_umask())  # mkstemp made it 0600; give what open() would
        Path(tmp).replace(path)
    except BaseException:
        with contextlib.suppress(Exception):
            gen.close()
        with contextlib.suppress(FileNotFoundError):
            Path(tmp).unlink()
        raise


def frame_renderer(method: str, camera: Camera, size: tuple[int, int], radius: float):
    """A function state → uint8 image with fixed method, camera and size."""
    return lambda state: render(state, method, camera, size, radius=radius)


__all__ = ["DEVICES", "RunStats", "resolve_device", "save_states", "simulate", "video_writer"]
