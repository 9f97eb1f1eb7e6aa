"""Timing helpers shared by ``cgvr plasma bench`` and ``benchmarks/plasma.py``, and the
side-by-side check against LAMMPS (issue 14's anchor) on its own scene file."""

from __future__ import annotations

import re
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

from cgvr.core.errors import InputError
from cgvr.plasma.sim import PlasmaParams, PlasmaState, init_plasma, kinetic_energy, step

#: How a user gets LAMMPS (the benchmark itself installs nothing).
LAMMPS_HOW = "Debian/Ubuntu: apt-get install lammps openmpi-bin (gives `lmp` and `mpirun`)"

#: Table 1 of the paper: average kernel seconds per step (Quadro 4000, GTX 680).
PAPER_TABLE1: dict[int, tuple[float, float]] = {
    4096: (0.0064, 0.00348),
    8192: (0.0153, 0.00581),
    16384: (0.0491, 0.01406),
    65536: (0.6541, 0.14542),
}
#: Table 2: average frame rates, sphere shader (Quadro 4000, GTX 680).
PAPER_TABLE2: dict[int, tuple[float, float]] = {
    4096: (188.4, 332.5),
    8192: (73.6, 205.7),
    16384: (21.2, 87.4),
    65536: (1.4, 6.9),
}
#: Table 3: frame rates at 8192 particles per rendering method (Quadro 4000, GTX 680).
PAPER_TABLE3: dict[str, tuple[float, float]] = {
    "charge": (40.2, 64.5),
    "energy": (40.6, 63.7),
    "sphere": (73.6, 205.7),
    "sprite": (39.8, 107.3),
}


def time_steps(
    n: int,
    steps: int,
    params: PlasmaParams | None = None,
    seed: int = 0,
    warmup: int = 3,
    device: str = "cpu",
    algorithm: str = "nlist",
) -> tuple[float, float]:
    """Median seconds per full step (drift, list check/rebuild or hash/sort, forces, kick) from
    the initial cloud, and the mean number of neighbours inside the cutoff (§4: it spreads)."""
    params = params or PlasmaParams()
    from cgvr.plasma.pipeline import stepper

    advance = stepper(device, algorithm)
    state = init_plasma(n, params, seed)
    for _ in range(warmup):
        advance(state, params)
    neigh = []
    times = []
    for _ in range(steps):
        t = time.perf_counter()
        advance(state, params)
        times.append(time.perf_counter() - t)
        neigh.append(state.neighbours)
    return float(np.mean(times)), float(np.mean(neigh))


def lammps_scene(seed: int = 12345) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The scene of ``plasma_lammps.in`` rebuilt with our generator (LAMMPS's random streams
    differ): 32x32x64 simple-cubic lattice (65 536 sites), spacing 1, jittered by up to 0.1,
    half +1 and half −1 at random, velocities of kT = 0.1; positions wrapped into the box."""
    rng = np.random.default_rng(seed)
    g = np.stack(np.meshgrid(np.arange(32), np.arange(32), np.arange(64), indexing="ij"), -1)
    pos = g.reshape(-1, 3).astype(np.float64) + rng.uniform(-0.1, 0.1, size=(32 * 32 * 64, 3))
    pos %= np.array([32.0, 32.0, 64.0])
    q = np.where(rng.permutation(pos.shape[0]) < pos.shape[0] // 2, 1.0, -1.0)
    vel = rng.normal(0.0, np.sqrt(0.1), size=pos.shape)
    return pos, vel, q


def lammps_params(
    box: tuple[float, float, float] = (32.0, 32.0, 64.0), precision: str = "float32"
) -> PlasmaParams:
    """The physics of ``plasma_lammps.in`` in our terms: ``pair_style coul/cut 1.93`` with
    ``dielectric 80`` (k = 1/80, no softening), ``neighbor 0.3 bin`` (skin 0.3), ``fix viscous
    0.05`` (damping γ = 0.05, unit mass), ``timestep 0.001``, periodic box."""
    return PlasmaParams(
        coulomb=1.0 / 80.0,
        cutoff=1.93,
        softening=0.0,
        damping=0.05,
        dt=0.001,
        box=box,
        skin=0.3,
        precision=precision,
    ).validate()


def scene_state(pos: np.ndarray, vel: np.ndarray, q: np.ndarray, params: PlasmaParams):
    """A :class:`PlasmaState` for given arrays, forces evaluated (neighbour-list path)."""
    from cgvr.plasma.nlist import neighbor_forces

    f, u, c = neighbor_forces(pos, q, params)
    return PlasmaState(
        positions=np.array(pos, np.float64),
        velocities=np.array(vel, np.float64),
        charges=np.array(q, np.float64),
        forces=f,
        potential=u,
        neighbours=c,
    )


def time_scene(
    state: PlasmaState, params: PlasmaParams, steps: int, algorithm: str = "nlist"
) -> dict:
    """Run ``steps`` steps of a scene: wall seconds per step (mean), process CPU seconds per
    step, list builds and mean neighbours inside the cutoff."""
    step(state, params, algorithm=algorithm)  # compile, first build
    b0 = state.extra.get("nlist_builds", 0)
    neigh = 0.0
    c = time.process_time()
    t = time.perf_counter()
    for _ in range(steps):
        step(state, params, algorithm=algorithm)
        neigh += state.neighbours
    wall = (time.perf_counter() - t) / steps
    cpu = (time.process_time() - c) / steps
    return {
        "seconds_per_step": wall,
        "cpu_seconds_per_step": cpu,
        "builds": state.extra.get("nlist_builds", 0) - b0,
        "neighbours": neigh / steps,
    }


def time_lammps_scene(steps: int = 50, algorithm: str = "nlist") -> tuple[float, float]:
    """Seconds per step of our code on the LAMMPS scene (periodic box, same physics) and the
    mean neighbours inside the cutoff."""
    pos, vel, q = lammps_scene()
    params = lammps_params()
    r = time_scene(scene_state(pos, vel, q, params), params, steps, algorithm)
    return r["seconds_per_step"], r["neighbours"]


def lammps_command(procs: int = 2) -> list[str] | None:
    """``mpirun --allow-run-as-root -np P lmp`` (or plain ``lmp`` for one process / without
    mpirun), or None when LAMMPS is not installed."""
    lmp = shutil.which("lmp") or shutil.which("lmp_serial")
    if lmp is None:
        return None
    if procs > 1 and shutil.which("mpirun"):
        return ["mpirun", "--allow-run-as-root", "-np", str(procs), lmp]
    return [lmp]


LOOP_RE = re.compile(r"Loop time of ([0-9.eE+-]+) on (\d+) procs for (\d+) steps")


def run_lammps(
    input_path: Path, procs: int = 2, timeout: float = 900, cwd: Path | None = None
) -> dict | None:
    """Run LAMMPS on an input file: seconds per step (from "Loop time of T on P procs for N
    steps"), list builds, the thermo table; None when ``lmp`` is missing."""
    cmd = lammps_command(procs)
    if cmd is None:
        return None
    path = Path(input_path).resolve()
    out = subprocess.run(
        [*cmd, "-in", str(path), "-log", "none"],
        capture_output=True,
        text=True,
        timeout=timeout,
        cwd=cwd or path.parent,
    )
    text = out.stdout
    m = LOOP_RE.search(text)
    if out.returncode != 0 or m is None:
        raise RuntimeError(f"LAMMPS failed ({out.returncode}): {(out.stderr or text)[-800:]}")
    builds = re.search(r"Neighbor list builds = (\d+)", text)
    return {
        "seconds_per_step": float(m.group(1)) / int(m.group(3)),
        "procs": int(m.group(2)),
        "steps": int(m.group(3)),
        "builds": int(builds.group(1)) if builds else None,
        "thermo": parse_thermo(text),
    }


def parse_thermo(text: str) -> dict[int, dict[str, float]]:
    """LAMMPS's thermo table (``Step Temp E_pair ...`` and its rows) as step → column → value."""
    rows: dict[int, dict[str, float]] = {}
    head: list[str] | None = None
    for line in text.splitlines():
        parts = line.split()
        if parts[:1] == ["Step"]:
            head = parts
            continue
        if head is None:
            continue
        try:
            vals = [float(v) for v in parts]
        except ValueError:
            head = None
            continue
        if len(vals) == len(head):
            rows[int(vals[0])] = dict(zip(head, vals, strict=True))
        else:
            head = None
    return rows


def read_lammps_dump(path: Path) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """A ``dump custom id q x y z vx vy vz`` snapshot: positions, velocities, charges (by id)
    and the box lengths."""
    lines = Path(path).read_text().splitlines()
    try:
        at = next(k for k, v in enumerate(lines) if v.startswith("ITEM: BOX BOUNDS"))
        bounds = np.array([[float(v) for v in lines[at + k].split()[:2]] for k in (1, 2, 3)])
        cols = lines[at + 4].split()[2:]
        data = np.loadtxt(lines[at + 5 :], ndmin=2)
    except (StopIteration, ValueError, IndexError) as exc:
        raise InputError(f"{path}: not a LAMMPS custom dump with a box ({exc})") from None
    need = ["id", "q", "x", "y", "z", "vx", "vy", "vz"]
    if not set(need) <= set(cols):
        raise InputError(f"{path}: the dump needs columns {' '.join(need)}, has {cols}")
    c = {name: cols.index(name) for name in need}
    data = data[np.argsort(data[:, c["id"]])]
    pos = data[:, [c["x"], c["y"], c["z"]]] - bounds[:, 0]
    vel = data[:, [c["vx"], c["vy"], c["vz"]]]
    return pos, vel, data[:, c["q"]], bounds[:, 1] - bounds[:, 0]


def lammps_check(
    input_path: Path,
    steps: int = 100,
    region: tuple[int, int, int] | None = None,
    procs: int = 1,
    precision: str = "float32",
) -> dict | None:
    """Run LAMMPS's scene for ``steps`` steps after it dumps its exact starting state; run ours
    from that state and compare the thermo energies per atom (E_pair unshifted, as coul/cut;
    TotEng; Temp with 3N−3 degrees of freedom) at step 0 and ``steps``. ``region`` shrinks the
    lattice block (tests). None when LAMMPS is not installed."""
    if lammps_command(procs) is None:
        return None
    from cgvr.plasma.nlist import neighbor_forces

    text = Path(input_path).read_text()
    if region is not None:
        text, k = re.subn(
            r"region box block .*",
            f"region box block 0 {region[0]} 0 {region[1]} 0 {region[2]}",
            text,
        )
        if k != 1:
            raise InputError(f"{input_path}: no `region box block` line to resize")
    if not re.search(r"^run \d+", text, flags=re.M):
        raise InputError(f"{input_path}: no `run N` line")
    with tempfile.TemporaryDirectory(prefix="cgvr-lammps-") as tmp:
        dump = Path(tmp) / "start.dump"
        text = re.sub(
            r"^thermo \d+.*$", f"thermo {steps}", text, count=1, flags=re.M
        )  # fmt: skip
        text = re.sub(
            r"^run \d+.*$",
            f"write_dump all custom {dump.name} id q x y z vx vy vz modify sort id "
            f"format float %.17g\nrun {steps}",
            text,
            count=1,
            flags=re.M,
        )
        inp = Path(tmp) / "check.in"
        inp.write_text(text)
        res = run_lammps(inp, procs=procs, cwd=Path(tmp))
        pos, vel, q, box = read_lammps_dump(dump)
    params = lammps_params(tuple(float(v) for v in box), precision)
    n = q.shape[0]
    dof = 3 * n - 3

    def thermo(state: PlasmaState) -> dict[str, float]:
        _, u, _ = neighbor_forces(state.positions, state.charges, params, shifted=False)
        ke = float(kinetic_energy(state).sum())
        return {"Temp": 2.0 * ke / dof, "E_pair": u / n, "TotEng": (ke + u) / n}

    state = scene_state(pos, vel, q, params)
    ours = {0: thermo(state)}
    for _ in range(steps):
        step(state, params, algorithm="nlist")
    ours[steps] = thermo(state)
    theirs = res["thermo"]
    if 0 not in theirs or steps not in theirs:
        raise RuntimeError("LAMMPS printed no thermo rows for steps 0 and the last step")
    return {"n": n, "steps": steps, "ours": ours, "lammps": {k: theirs[k] for k in (0, steps)}}


__all__ = [
    "LAMMPS_HOW",
    "PAPER_TABLE1",
    "PAPER_TABLE2",
    "PAPER_TABLE3",
    "lammps_check",
    "lammps_command",
    "lammps_params",
    "lammps_scene",
    "parse_thermo",
    "read_lammps_dump",
    "run_lammps",
    "scene_state",
    "time_lammps_scene",
    "time_scene",
    "time_steps",
]
