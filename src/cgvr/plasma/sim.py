"""The plasma simulation of Lyes & Hawick (paper 04, §2 and Algorithm 1), on the CPU.

N equal-mass particles carry charges ±q and push/pull each other by Coulomb's law (Eq. 1),
softened so that close pairs stay finite and cut off at the cell size: only pairs in the same or
a neighbouring cell interact (§2, Fig. 3). Each step follows Algorithm 1 — hash positions to
cells, sort by cell, build the cell start/end table, sum forces over the 27 neighbour cells,
integrate — with velocity Verlet (symplectic, so total energy is conserved when damping is off),
a damping force every step and a spherical wall that bounces particles back (Fig. 1).
"""

from __future__ import annotations

import contextlib
import math
import threading
from collections.abc import Iterator
from dataclasses import dataclass, field, replace

import numba as nb
import numpy as np

from cgvr.core.errors import CgvrError, InputError, TooLargeError
from cgvr.plasma.kernels import (
    cell_coord,
    coulomb_pair,
    kick_damp,
    kick_drift,
    sort_by_cell,
    wall_bounce,
)

#: Bytes of state and per-step scratch per particle (positions, velocities, forces, charges,
#: sorted copies, cell ids, ...): what a refusal for an absurd N quotes.
BYTES_PER_PARTICLE = 8 * 3 * 6 + 8 * 4 + 8 * 3
#: Largest N accepted (memory, not time, is the limit the message quotes).
MAX_PARTICLES = 50_000_000
#: Most cells the hash grid may have; cells grow beyond the cutoff past this (still correct).
MAX_CELLS = 1 << 22
#: Work chunks of the half-shell kernel (fixed: results do not depend on the thread count).
CHUNKS = 4
#: Cells per cutoff length: 2 means cells of cutoff/2 and a 5x5x5 stencil (less wasted work).
REACH = 2
#: Serialises the parallel kernels: Numba's workqueue threading layer (used where neither
#: OpenMP nor TBB is present) must not be entered from two threads at once (studio sessions).
KERNEL_LOCK = threading.RLock()


#: Below this many particles the parallel kernels run on the calling thread only: on a busy
#: machine a parallel region waits for its slowest (descheduled) worker, which costs far more
#: than the work (results are identical: the chunking does not depend on the thread count).
PARALLEL_MIN = 8192


@contextlib.contextmanager
def serial_below(n: int) -> Iterator[None]:
    """Run the enclosed Numba parallel kernels on one thread when ``n`` < :data:`PARALLEL_MIN`
    (Numba's thread count is per calling thread, so other threads are not affected)."""
    if n >= PARALLEL_MIN:
        yield
        return
    old = nb.get_num_threads()
    nb.set_num_threads(1)
    try:
        yield
    finally:
        nb.set_num_threads(old)


class SimulationDiverged(CgvrError):
    """A non-finite value appeared: the time step is too large for the forces."""

    exit_code = 2
    http_status = 422


@dataclass(frozen=True)
class PlasmaParams:
    """Tunable constants of the model (§2: the paper scales ε so the system runs in real time).

    ``box`` (three lengths) replaces the spherical container by a periodic box [0, L)³ with
    minimum-image forces (the LAMMPS scene of issue 14); ``skin`` is the Verlet skin of the
    neighbour-list path (None: 15 % of the cutoff) and ``precision`` its kernel's float type.

    ``coulomb`` is 1/(4πε₀) in model units; ``cutoff`` is the cell size and interaction range;
    ``softening`` (length) keeps the force finite as r → 0; ``damping`` is γ of the drag force
    −γ m v (per unit time, 0 = off); ``radius`` is the spherical container, ``restitution`` the
    fraction of normal speed kept at a wall bounce; ``spread`` the initial cloud's standard
    deviation as a fraction of the radius (the cloud starts near the centre and spreads).
    """

    coulomb: float = 2e-5
    cutoff: float = 0.08
    softening: float = 0.01
    damping: float = 0.2
    radius: float = 1.0
    restitution: float = 0.8
    mass: float = 1.0
    charge: float = 1.0
    spread: float = 0.25
    temperature: float = 1e-4
    dt: float = 2e-3
    box: tuple[float, float, float] | None = None
    skin: float | None = None
    precision: str = "float32"

    @property
    def neighbor_skin(self) -> float:
        """The Verlet skin of the neighbour-list path: ``skin``, or 15 % of the cutoff."""
        return 0.15 * self.cutoff if self.skin is None else float(self.skin)

    def validate(self) -> PlasmaParams:
        checks = {
            "cutoff (cell size)": self.cutoff,
            "radius": self.radius,
            "mass": self.mass,
            "dt (time step)": self.dt,
            "spread": self.spread,
        }
        for name, value in checks.items():
            if not (math.isfinite(value) and value > 0):
                raise InputError(f"{name} must be a positive number, got {value}")
        for name, value in {
            "coulomb": self.coulomb,
            "softening": self.softening,
            "damping": self.damping,
            "temperature": self.temperature,
            "charge": self.charge,
        }.items():
            if not (math.isfinite(value) and value >= 0):
                raise InputError(f"{name} must be a number >= 0, got {value}")
        if not (0.0 <= self.restitution <= 1.0):
            raise InputError(f"restitution must be in [0, 1], got {self.restitution}")
        if self.skin is not None and not (math.isfinite(self.skin) and self.skin >= 0):
            raise InputError(f"skin must be a number >= 0, got {self.skin}")
        if self.precision not in ("float32", "float64"):
            raise InputError(f"precision must be 'float32' or 'float64', got {self.precision!r}")
        if self.box is not None:
            from cgvr.plasma.nlist import check_box

            check_box(self.box, self.cutoff)
        return self


@dataclass
class PlasmaState:
    """Particle state as structure-of-arrays (float64 positions/velocities, (N, 3))."""

    positions: np.ndarray
    velocities: np.ndarray
    charges: np.ndarray
    forces: np.ndarray
    potential: float = 0.0
    neighbours: float = 0.0
    steps: int = 0
    time: float = 0.0
    mass: float = 1.0
    extra: dict = field(default_factory=dict)
    #: Original index of each row (the neighbour-list path reorders particles by cell).
    ids: np.ndarray | None = None

    @property
    def n(self) -> int:
        return int(self.positions.shape[0])

    def copy(self) -> PlasmaState:
        return replace(
            self,
            positions=self.positions.copy(),
            velocities=self.velocities.copy(),
            charges=self.charges.copy(),
            forces=self.forces.copy(),
            extra={k: v for k, v in self.extra.items() if not k.startswith("nlist")},
            ids=None if self.ids is None else self.ids.copy(),
        )

    def in_original_order(self, values: np.ndarray) -> np.ndarray:
        """Rows of a per-particle array put back in the order :func:`init_plasma` made them."""
        if self.ids is None:
            return values
        out = np.empty_like(values)
        out[self.ids] = values
        return out


def check_particle_count(n: int) -> None:
    """Refuse N <= 0 or an N whose state would not fit, quoting the memory it would need."""
    if not isinstance(n, int | np.integer) or n <= 0:
        raise InputError(f"the number of particles must be a positive integer, got {n}")
    if n > MAX_PARTICLES:
        need = n * BYTES_PER_PARTICLE / 2**30
        raise TooLargeError(
            f"{n} particles would need about {need:.1f} GiB of memory; use at most "
            f"{MAX_PARTICLES} particles"
        )


def init_plasma(n: int, params: PlasmaParams | None = None, seed: int = 0) -> PlasmaState:
    """A cloud of ``n`` particles concentrated near the centre with random ±q charges (§3).

    Positions are Gaussian with σ = spread·radius, redrawn until inside the sphere (with a
    periodic ``params.box``: uniform in the box); charges are +q or −q at random irrespective of
    position; velocities are Maxwellian at ``temperature``.
    """
    params = (params or PlasmaParams()).validate()
    check_particle_count(n)
    rng = np.random.default_rng(seed)
    if params.box is not None:  # periodic: uniform in the box
        pos = rng.random((n, 3)) * np.asarray(params.box, np.float64)
    else:
        pos = rng.normal(0.0, params.spread * params.radius, size=(n, 3))
        limit = 0.98 * params.radius
        bad = np.linalg.norm(pos, axis=1) >= limit
        while bad.any():
            pos[bad] = rng.normal(0.0, params.spread * params.radius, size=(int(bad.sum()), 3))
            bad = np.linalg.norm(pos, axis=1) >= limit
    charges = np.where(rng.random(n) < 0.5, params.charge, -params.charge).astype(np.float64)
    vel = rng.normal(0.0, math.sqrt(params.temperature / params.mass), size=(n, 3))
    state = PlasmaState(
        positions=np.ascontiguousarray(pos),
        velocities=np.ascontiguousarray(vel),
        charges=charges,
        forces=np.zeros((n, 3)),
        mass=params.mass,
    )
    _refresh_forces(state, params)
    return state


# ----------------------------------------------------------------------------------------------
# Algorithm 1: hash, sort, cell table, forces over 27 neighbour cells
# ----------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class Grid:
    """The hash grid: origin, cell size (>= cutoff) and cells per axis (x fastest)."""

    lo: tuple[float, float, float]
    cell: float
    dims: tuple[int, int, int]


def make_grid(positions: np.ndarray, cutoff: float) -> Grid:
    """A grid of cubic cells of size >= cutoff covering the particles' bounding box."""
    if not (math.isfinite(cutoff) and cutoff > 0):
        raise InputError(f"the cell size (cutoff) must be a positive number, got {cutoff}")
    lo = positions.min(axis=0) - 1e-9
    hi = positions.max(axis=0) + 1e-9
    ext = np.maximum(hi - lo, 1e-12)
    cell = float(cutoff)
    while True:
        dims = np.maximum(1, np.floor(ext / cell).astype(np.int64))
        if int(np.prod(dims)) <= MAX_CELLS:
            break
        cell *= 1.25
    return Grid(
        (float(lo[0]), float(lo[1]), float(lo[2])),
        cell,
        (int(dims[0]), int(dims[1]), int(dims[2])),
    )


@nb.njit(cache=True)
def _hash_and_sort(pos, lo0, lo1, lo2, inv_cell, nx, ny, nz):  # pragma: no cover - numba
    """Cell id per particle, counting sort by cell, and the cell start table (Alg. 1 l. 2-4)."""
    n = pos.shape[0]
    cid = np.empty(n, np.int64)
    for i in range(n):
        cx = cell_coord(pos[i, 0], lo0, inv_cell, nx)
        cy = cell_coord(pos[i, 1], lo1, inv_cell, ny)
        cz = cell_coord(pos[i, 2], lo2, inv_cell, nz)
        cid[i] = (cz * ny + cy) * nx + cx
    return sort_by_cell(cid, nx * ny * nz)


@nb.njit(parallel=True, fastmath=False, cache=True)
def _cell_forces(
    sx, sy, sz, sq, start, nx, ny, nz, inv_cell, lo0, lo1, lo2, k, rc2, s2, u_rc, reach
):  # pragma: no cover - numba
    """Forces on particles in cell order: each particle gathers over the 9 contiguous rows of
    3 x-adjacent cells around it (the 27 neighbour cells), so the inner loop streams memory."""
    n = sx.shape[0]
    fx = np.zeros(n)
    fy = np.zeros(n)
    fz = np.zeros(n)
    pot = np.zeros(n)
    cnt = np.zeros(n, np.int64)
    for i in nb.prange(n):
        xi = sx[i]
        yi = sy[i]
        zi = sz[i]
        qi = sq[i]
        cx = cell_coord(xi, lo0, inv_cell, nx)
        cy = cell_coord(yi, lo1, inv_cell, ny)
        cz = cell_coord(zi, lo2, inv_cell, nz)
        ax = 0.0
        ay = 0.0
        az = 0.0
        u = 0.0
        c = 0
        x0 = max(cx - reach, 0)
        x1 = min(cx + reach, nx - 1)
        for z in range(max(cz - reach, 0), min(cz + reach + 1, nz)):
            for y in range(max(cy - reach, 0), min(cy + reach + 1, ny)):
                row = (z * ny + y) * nx
                j0 = start[row + x0]
                j1 = start[row + x1 + 1]
                for j in range(j0, j1):
                    dx = xi - sx[j]
                    dy = yi - sy[j]
                    dz = zi - sz[j]
                    r2 = dx * dx + dy * dy + dz * dz
                    if r2 < rc2 and j != i:
                        f, e = coulomb_pair(r2, k * qi * sq[j], s2, u_rc)
                        ax += f * dx
                        ay += f * dy
                        az += f * dz
                        u += e
                        c += 1
        fx[i] = ax
        fy[i] = ay
        fz[i] = az
        pot[i] = u
        cnt[i] = c
    return fx, fy, fz, pot, cnt


@nb.njit(parallel=True, cache=True)
def _cell_forces_half(
    sx, sy, sz, sq, start, nx, ny, nz, inv_cell, lo0, lo1, lo2, k, rc2, s2, u_rc, reach, nchunks
):  # pragma: no cover - numba
    """Half-shell stencil with Newton's third law: each pair once. A particle visits the rest of
    its own row and the forward rows (13 cells of 27 when cells are the cutoff; with
    ``reach`` = 2 the cells are half the cutoff, fewer far candidates) as contiguous ranges of
    the cell-sorted arrays; each chunk of particles accumulates into its own buffer (no write
    races), then the buffers are summed in a fixed order: deterministic for a chunk count."""
    n = sx.shape[0]
    buf = np.zeros((nchunks, 5, n))
    per = (n + nchunks - 1) // nchunks
    for t in nb.prange(nchunks):
        b = buf[t]
        for i in range(t * per, min(n, (t + 1) * per)):
            xi = sx[i]
            yi = sy[i]
            zi = sz[i]
            qi = sq[i]
            cx = cell_coord(xi, lo0, inv_cell, nx)
            cy = cell_coord(yi, lo1, inv_cell, ny)
            cz = cell_coord(zi, lo2, inv_cell, nz)
            x0 = max(cx - reach, 0)
            x1 = min(cx + reach, nx - 1)
            side = 2 * reach + 1
            ax = 0.0
            ay = 0.0
            az = 0.0
            u = 0.0
            c = 0.0
            for r in range(1 + reach + reach * side):
                if r == 0:
                    j0 = i + 1
                    j1 = start[(cz * ny + cy) * nx + x1 + 1]
                else:
                    if r <= reach:
                        y = cy + r
                        z = cz
                    else:
                        y = cy - reach + (r - reach - 1) % side
                        z = cz + 1 + (r - reach - 1) // side
                    if y < 0 or y >= ny or z >= nz:
                        continue
                    row = (z * ny + y) * nx
                    j0 = start[row + x0]
                    j1 = start[row + x1 + 1]
                for j in range(j0, j1):
                    dx = xi - sx[j]
                    dy = yi - sy[j]
                    dz = zi - sz[j]
                    r2 = dx * dx + dy * dy + dz * dz
                    if r2 < rc2:
                        f, e = coulomb_pair(r2, k * qi * sq[j], s2, u_rc)
                        ax += f * dx
                        ay += f * dy
                        az += f * dz
                        b[0, j] -= f * dx
                        b[1, j] -= f * dy
                        b[2, j] -= f * dz
                        u += e
                        b[3, j] += e
                        c += 1.0
                        b[4, j] += 1.0
            b[0, i] += ax
            b[1, i] += ay
            b[2, i] += az
            b[3, i] += u
            b[4, i] += c
    out = np.zeros((5, n))
    for t in range(nchunks):
        out += buf[t]
    return out[0], out[1], out[2], out[3], out[4]


@nb.njit(cache=True)
def _hash_periodic(pos, ic0, ic1, ic2, nx, ny, nz):  # pragma: no cover - numba
    """Alg. 1 l. 2-4 in a periodic box (positions in [0, L)): cell ids, sort, start table."""
    n = pos.shape[0]
    cid = np.empty(n, np.int64)
    for i in range(n):
        cx = cell_coord(pos[i, 0], 0.0, ic0, nx)
        cy = cell_coord(pos[i, 1], 0.0, ic1, ny)
        cz = cell_coord(pos[i, 2], 0.0, ic2, nz)
        cid[i] = (cz * ny + cy) * nx + cx
    return sort_by_cell(cid, nx * ny * nz)


@nb.njit(parallel=True, cache=True)
def _cell_forces_periodic(
    sx, sy, sz, sq, start, nx, ny, nz, ic0, ic1, ic2, l0, l1, l2, k, rc2, s2, u_rc
):  # pragma: no cover - numba
    """Alg. 1's force loop in a periodic box: the 27 neighbour cells wrap around (each visited
    once even when an axis has fewer than 3 cells) and each pair takes its minimum image."""
    n = sx.shape[0]
    fx = np.zeros(n)
    fy = np.zeros(n)
    fz = np.zeros(n)
    pot = np.zeros(n)
    cnt = np.zeros(n, np.int64)
    for i in nb.prange(n):
        xi = sx[i]
        yi = sy[i]
        zi = sz[i]
        qi = sq[i]
        cx = cell_coord(xi, 0.0, ic0, nx)
        cy = cell_coord(yi, 0.0, ic1, ny)
        cz = cell_coord(zi, 0.0, ic2, nz)
        ax = 0.0
        ay = 0.0
        az = 0.0
        u = 0.0
        c = 0
        zlo, zn = (cz - 1, 3) if nz >= 3 else (0, nz)
        ylo, yn = (cy - 1, 3) if ny >= 3 else (0, ny)
        xlo, xn = (cx - 1, 3) if nx >= 3 else (0, nx)
        for oz in range(zn):
            z = (zlo + oz) % nz
            for oy in range(yn):
                y = (ylo + oy) % ny
                for ox in range(xn):
                    cell = (z * ny + y) * nx + (xlo + ox) % nx
                    for j in range(start[cell], start[cell + 1]):
                        dx = xi - sx[j]
                        dy = yi - sy[j]
                        dz = zi - sz[j]
                        dx -= l0 * math.floor(dx / l0 + 0.5)
                        dy -= l1 * math.floor(dy / l1 + 0.5)
                        dz -= l2 * math.floor(dz / l2 + 0.5)
                        r2 = dx * dx + dy * dy + dz * dz
                        if r2 < rc2 and j != i:
                            f, e = coulomb_pair(r2, k * qi * sq[j], s2, u_rc)
                            ax += f * dx
                            ay += f * dy
                            az += f * dz
                            u += e
                            c += 1
        fx[i] = ax
        fy[i] = ay
        fz[i] = az
        pot[i] = u
        cnt[i] = c
    return fx, fy, fz, pot, cnt


def _forces_periodic(
    pos: np.ndarray, q: np.ndarray, params: PlasmaParams
) -> tuple[np.ndarray, float, float]:
    """Algorithm 1 in the periodic box (cells of at least the cutoff, 27-cell gather)."""
    from cgvr.plasma.nlist import check_box, wrap

    box = np.asarray(check_box(params.box, params.cutoff))
    pos = pos.copy()
    wrap(pos, tuple(box))
    dims = np.maximum(1, np.floor(box / params.cutoff).astype(np.int64))
    while int(np.prod(dims)) > MAX_CELLS:
        dims = np.maximum(1, dims * 4 // 5)
    inv = dims / box
    nx, ny, nz = (int(v) for v in dims)
    order, start = _hash_periodic(pos, *inv, nx, ny, nz)
    sp = pos[order]
    rc2 = params.cutoff**2
    s2 = max(params.softening**2, 1e-300)
    with KERNEL_LOCK, serial_below(pos.shape[0]):
        fx, fy, fz, pot, cnt = _cell_forces_periodic(
            np.ascontiguousarray(sp[:, 0]),
            np.ascontiguousarray(sp[:, 1]),
            np.ascontiguousarray(sp[:, 2]),
            q[order],
            start,
            nx,
            ny,
            nz,
            *inv,
            *box,
            params.coulomb,
            rc2,
            s2,
            1.0 / math.sqrt(rc2 + s2),
        )
    forces = np.empty((pos.shape[0], 3))
    forces[order, 0] = fx
    forces[order, 1] = fy
    forces[order, 2] = fz
    return forces, 0.5 * float(pot.sum()), float(cnt.mean())


def compute_forces_full(
    positions: np.ndarray,
    charges: np.ndarray,
    params: PlasmaParams,
    stencil: str = "half",
    reach: int = 0,
) -> tuple[np.ndarray, float, float]:
    """Forces (N, 3), total potential energy and mean neighbours inside the cutoff (Alg. 1).

    The pair force is F = k qᵢqⱼ r / (r² + s²)^{3/2} for r < cutoff (Eq. 1, softened), the pair
    potential k qᵢqⱼ (1/√(r²+s²) − 1/√(r_c²+s²)) — shifted so energy is continuous at the cutoff.
    ``stencil="half"`` (default) visits 13 forward cells and uses Newton's third law;
    ``"full"`` gathers over all neighbour cells per particle (each pair computed twice).
    ``reach`` is cells per cutoff (0: :data:`REACH`; 1: cells of the cutoff, 27-cell stencil).
    With a periodic ``params.box`` the 27-cell gather wraps around and pairs take the minimum
    image (``stencil`` and ``reach`` do not apply).
    """
    pos = np.ascontiguousarray(positions, dtype=np.float64)
    q = np.ascontiguousarray(charges, dtype=np.float64)
    n = pos.shape[0]
    if n == 0:
        return np.zeros((0, 3)), 0.0, 0.0
    if not np.isfinite(pos).all():
        raise SimulationDiverged(
            "positions contain NaN or infinity; the time step is probably too large"
        )
    if stencil not in ("half", "full"):
        raise InputError(f"unknown stencil {stencil!r}; use 'half' or 'full'")
    if params.box is not None:
        if not (math.isfinite(params.cutoff) and params.cutoff > 0):
            raise InputError(
                f"the cell size (cutoff) must be a positive number, got {params.cutoff}"
            )
        return _forces_periodic(pos, q, params)
    want = reach or REACH
    grid = make_grid(pos, params.cutoff / want)
    if grid.cell < params.cutoff / want * (1 + 1e-12):
        reach = want
    else:  # the grid was coarsened (too many cells): one cell must cover the cutoff
        grid = make_grid(pos, params.cutoff)
        reach = 1
    inv_cell = 1.0 / grid.cell
    order, start = _hash_and_sort(pos, *grid.lo, inv_cell, *grid.dims)
    sp = pos[order]
    rc2 = params.cutoff**2
    s2 = params.softening**2
    if s2 == 0.0:
        s2 = 1e-300
    u_rc = 1.0 / math.sqrt(rc2 + s2)
    args = (
        np.ascontiguousarray(sp[:, 0]),
        np.ascontiguousarray(sp[:, 1]),
        np.ascontiguousarray(sp[:, 2]),
        q[order],
        start,
        *grid.dims,
        inv_cell,
        *grid.lo,
        params.coulomb,
        rc2,
        s2,
        u_rc,
        reach,
    )
    with KERNEL_LOCK, serial_below(n):
        if stencil == "half":
            fx, fy, fz, pot, cnt = _cell_forces_half(*args, CHUNKS)
        else:
            fx, fy, fz, pot, cnt = _cell_forces(*args)
    forces = np.empty((n, 3))
    forces[order, 0] = fx
    forces[order, 1] = fy
    forces[order, 2] = fz
    return forces, 0.5 * float(pot.sum()), float(cnt.mean())


def compute_forces(positions: np.ndarray, charges: np.ndarray, params: PlasmaParams) -> np.ndarray:
    """Coulomb forces with the cell-list cutoff (Eq. 1, Alg. 1); see :func:`compute_forces_full`."""
    return compute_forces_full(positions, charges, params)[0]


def brute_force_forces(
    positions: np.ndarray, charges: np.ndarray, params: PlasmaParams
) -> tuple[np.ndarray, float]:
    """The O(N²) reference with the same cutoff and softening (all pairs, NumPy, float64;
    minimum image in a periodic box)."""
    pos = np.asarray(positions, dtype=np.float64)
    q = np.asarray(charges, dtype=np.float64)
    n = pos.shape[0]
    forces = np.zeros((n, 3))
    pot = 0.0
    rc2 = params.cutoff**2
    s2 = max(params.softening**2, 1e-300)
    u_rc = 1.0 / math.sqrt(rc2 + s2)
    chunk = max(1, 2_000_000 // max(n, 1))
    box = None if params.box is None else np.asarray(params.box, np.float64)
    for a in range(0, n, chunk):
        d = pos[a : a + chunk, None, :] - pos[None, :, :]
        if box is not None:  # minimum image
            d -= box * np.round(d / box)
        r2 = np.einsum("ijk,ijk->ij", d, d)
        mask = r2 < rc2
        idx = np.arange(a, min(a + chunk, n))
        mask[idx - a, idx] = False
        inv = np.where(mask, 1.0 / (r2 + s2), 0.0)
        kq = params.coulomb * q[a : a + chunk, None] * q[None, :]
        f = kq * inv * np.sqrt(inv)
        forces[a : a + chunk] = np.einsum("ij,ijk->ik", f, d)
        pot += float(np.sum(np.where(mask, kq * (np.sqrt(inv) - u_rc), 0.0)))
    return forces, 0.5 * pot


# ----------------------------------------------------------------------------------------------
# Integration: velocity Verlet, damping, spherical wall
# ----------------------------------------------------------------------------------------------


@nb.njit(parallel=True, cache=True)
def _drift(pos, vel, forces, half_dt_over_m, dt, radius, restitution, box):  # pragma: no cover
    """Half kick, drift, and the spherical wall bounce (mirror back in, reflect v_n); with a
    periodic ``box`` (lengths > 0) the wrap into [0, L) instead."""
    n = pos.shape[0]
    periodic = box[0] > 0.0
    for i in nb.prange(n):
        kick_drift(pos, vel, forces, i, half_dt_over_m, dt)
        if periodic:
            for a in range(3):
                pos[i, a] -= box[a] * math.floor(pos[i, a] / box[a])
                if pos[i, a] >= box[a]:
                    pos[i, a] = 0.0
        else:
            wall_bounce(pos, vel, i, radius, restitution)


@nb.njit(parallel=True, cache=True)
def _kick(vel, forces, half_dt_over_m, decay):  # pragma: no cover - numba
    n = vel.shape[0]
    for i in nb.prange(n):
        for a in range(3):
            vel[i, a] = kick_damp(vel[i, a], forces[i, a], half_dt_over_m, decay)


def _refresh_forces(state: PlasmaState, params: PlasmaParams) -> None:
    f, u, nb_mean = compute_forces_full(state.positions, state.charges, params)
    state.forces = f
    state.potential = u
    state.neighbours = nb_mean


ALGORITHMS = ("cells", "nlist")


def step(
    state: PlasmaState,
    params: PlasmaParams,
    dt: float | None = None,
    *,
    algorithm: str = "cells",
) -> PlasmaState:
    """Advance one time step in place and return the state.

    ``algorithm="cells"``: Algorithm 1's loop body (hash, sort, cell table, forces every step).
    ``"nlist"``: the Verlet neighbour-list path (:mod:`cgvr.plasma.nlist`; reorders the rows
    by cell at rebuilds, ``state.ids`` keeps the original index). Velocity Verlet: v += F/m·dt/2;
    x += v·dt; wall (or periodic wrap); F = forces(x); v += F/m·dt/2; then the damping force
    −γmv applied exactly over the step (v *= e^{−γ dt}). Raises :class:`SimulationDiverged`
    with the step number when a NaN appears.
    """
    dt = params.dt if dt is None else float(dt)
    if not (math.isfinite(dt) and dt > 0):
        raise InputError(f"the time step must be a positive number, got {dt}")
    if algorithm == "nlist":
        from cgvr.plasma.nlist import step_nlist

        return step_nlist(state, params, dt)
    if algorithm != "cells":
        raise InputError(f"unknown algorithm {algorithm!r}; use 'cells' or 'nlist'")
    h = 0.5 * dt / params.mass
    box = np.zeros(3) if params.box is None else np.asarray(params.box, np.float64)
    with KERNEL_LOCK, serial_below(state.n):
        _drift(
            state.positions,
            state.velocities,
            state.forces,
            h,
            dt,
            params.radius,
            params.restitution,
            box,
        )
    try:
        _refresh_forces(state, params)
    except SimulationDiverged as exc:
        raise SimulationDiverged(
            f"the simulation diverged at step {state.steps + 1} (NaN in positions); "
            f"the time step dt={dt} is too large — try a smaller --dt or more softening"
        ) from exc
    with KERNEL_LOCK, serial_below(state.n):
        _kick(state.velocities, state.forces, h, math.exp(-params.damping * dt))
    state.steps += 1
    state.time += dt
    if not (math.isfinite(state.potential) and np.isfinite(state.velocities).all()):
        raise SimulationDiverged(
            f"the simulation diverged at step {state.steps} (NaN in velocities); "
            f"the time step dt={dt} is too large — try a smaller --dt or more softening"
        )
    return state


def kinetic_energy(state: PlasmaState) -> np.ndarray:
    """Kinetic energy of each particle, E_k = ½ m v² (Eq. 2): what the energy colouring uses."""
    return 0.5 * state.mass * np.einsum("ij,ij->i", state.velocities, state.velocities)


def total_energy(state: PlasmaState) -> float:
    """Kinetic plus (shifted, cut-off) Coulomb potential energy of the whole system."""
    return float(kinetic_energy(state).sum()) + state.potential


def speeds(state: PlasmaState) -> np.ndarray:
    """|v| per particle (for the Maxwell–Boltzmann histogram of Fig. 6)."""
    return np.sqrt(np.einsum("ij,ij->i", state.velocities, state.velocities))


def maxwell_boltzmann_fit(speed: np.ndarray, mass: float = 1.0) -> float:
    """The temperature kT of the 3-D Maxwell–Boltzmann speed law fitting ``speed`` (ML: ⟨v²⟩/3)."""
    return float(mass * np.mean(np.asarray(speed, dtype=np.float64) ** 2) / 3.0)


def maxwell_boltzmann_pdf(v: np.ndarray, kt: float, mass: float = 1.0) -> np.ndarray:
    """f(v) = 4π v² (m / 2πkT)^{3/2} exp(−m v² / 2kT)."""
    a = mass / (2.0 * kt)
    return 4.0 * np.pi * v**2 * (a / np.pi) ** 1.5 * np.exp(-a * v**2)


__all__ = [
    "ALGORITHMS",
    "Grid",
    "PlasmaParams",
    "PlasmaState",
    "SimulationDiverged",
    "brute_force_forces",
    "check_particle_count",
    "compute_forces",
    "compute_forces_full",
    "init_plasma",
    "kinetic_energy",
    "make_grid",
    "maxwell_boltzmann_fit",
    "maxwell_boltzmann_pdf",
    "speeds",
    "step",
    "total_energy",
]
