"""Verlet neighbour lists with a skin: the fast CPU path beside Algorithm 1 (paper 04, §2).

Algorithm 1 rebuilds the cell table every step. Molecular-dynamics codes (LAMMPS, the anchor of
issue 14) instead keep, for each particle, the list of particles within ``cutoff + skin`` and
rebuild it only when some particle has moved more than ``skin / 2`` since the last build (then no
pair can have crossed the cutoff unseen). A build bins the particles into cells of at least
``cutoff + skin`` (the paper's hash grid), reorders them by cell for memory locality, and visits
each pair once through the half stencil (own cell forward + 13 forward cells, Newton's third law)
— or, for the gather kernel, both halves (no write races, SIMD-friendly). Between builds a step
is one pass over a flat CSR list in float32 (``fastmath``; the only branch in the inner loop is the
cutoff mask), float64 in ``precision="float64"`` mode (equal to the O(N²) reference to 1e-9).

Periodic boxes use ghost images (LAMMPS's approach): at a build, the particles of the boundary
cells are copied, shifted by a box length, into a layer of ghost cells; every step the ghosts
follow their owners. A ghost's cell is its owner's cell plus the shift in whole cells (integers,
never re-hashed), so the half stencil finds each periodic pair exactly once: the minimum image
when the cutoff is below half the box. Positions are wrapped back into the box at builds only
(LAMMPS does the same), so between builds they may lie up to ``skin / 2`` outside it.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numba as nb
import numpy as np

from cgvr.core.errors import InputError
from cgvr.plasma.kernels import cell_coord, kick_damp, kick_drift, sort_by_cell, wall_bounce
from cgvr.plasma.sim import KERNEL_LOCK, serial_below

#: Rows of the list are padded to a multiple of this with a chargeless far-away dummy, so the
#: force loop is whole SIMD vectors (16 float32 lanes of AVX-512; two AVX2 vectors).
LANES = 16
#: Cells per (cutoff + skin): 2 means cells of half that and a 5x5x5 stencil of rows, a third
#: fewer candidates than 27 cells of the full length.
REACH = 2
#: Work chunks of the reductions and the list fill (fixed: results never depend on threads).
CHUNKS = 4
#: Most cells of a neighbour-list grid (cells grow past (cutoff + skin) / REACH beyond it).
MAX_CELLS = 1 << 22
#: Below this many particles the per-step kernels run on one thread (waking the pool costs
#: more than it saves; results are identical either way: chunks only split rows).
PARALLEL_MIN = 8192
#: Coordinate of the padding dummy: far from everything, finite in float32, charge 0.
FAR = 1e15


@nb.njit(cache=True)
def _bin(pos, lo0, lo1, lo2, ic0, ic1, ic2, nx, ny, nz, reach, periodic, l0, l1, l2):
    """Hash particles to cells (Alg. 1 l. 2), counting-sort them (l. 3), add ghost cells around
    the grid (periodic: owner cell's particles shifted by whole boxes; open: empty) and lay all
    out in one cell-ordered array (l. 4), so every stencil row is one contiguous range.
    Returns order (sorted local → caller's index), lidx (sorted local → slot), owner, shift,
    gidx (ghost → slot), cstart, cend (per ext cell), cell (sorted local → ext cell)."""
    n = pos.shape[0]
    ex = nx + 2 * reach
    ey = ny + 2 * reach
    ez = nz + 2 * reach
    ncell = ex * ey * ez
    cid = np.empty(n, np.int64)
    for i in range(n):
        cx = cell_coord(pos[i, 0], lo0, ic0, nx)
        cy = cell_coord(pos[i, 1], lo1, ic1, ny)
        cz = cell_coord(pos[i, 2], lo2, ic2, nz)
        cid[i] = ((cz + reach) * ey + cy + reach) * ex + cx + reach
    order, lstart = sort_by_cell(cid, ncell)
    cnt = lstart[1:] - lstart[:-1]
    own = np.full(ncell, -1, np.int64)
    if periodic:
        for gz in range(ez):
            for gy in range(ey):
                for gx in range(ex):
                    inx = reach <= gx < nx + reach and reach <= gy < ny + reach
                    if inx and reach <= gz < nz + reach:
                        continue
                    oc = (
                        (((gz - reach) % nz + reach) * ey + (gy - reach) % ny + reach) * ex
                        + (gx - reach) % nx
                        + reach
                    )
                    c = (gz * ey + gy) * ex + gx
                    own[c] = oc
                    cnt[c] = cnt[oc]
    cstart = np.empty(ncell, np.int64)
    cend = np.empty(ncell, np.int64)
    total = 0
    for c in range(ncell):
        cstart[c] = total
        total += cnt[c]
        cend[c] = total
    g_total = total - n
    lidx = np.empty(n, np.int64)
    owner = np.empty(g_total, np.int64)
    gidx = np.empty(g_total, np.int64)
    shift = np.zeros((g_total, 3))
    g = 0
    for c in range(ncell):
        oc = own[c]
        if oc < 0:
            for k in range(lstart[c], lstart[c + 1]):
                lidx[k] = cstart[c] + k - lstart[c]
        else:
            gx = c % ex
            gy = (c // ex) % ey
            gz = c // (ex * ey)
            s0 = ((gx - reach) // nx) * l0
            s1 = ((gy - reach) // ny) * l1
            s2 = ((gz - reach) // nz) * l2
            for t in range(cnt[c]):
                owner[g] = lstart[oc] + t
                gidx[g] = cstart[c] + t
                shift[g, 0] = s0
                shift[g, 1] = s1
                shift[g, 2] = s2
                g += 1
    cell = np.empty(n, np.int64)
    for k in range(n):
        cell[k] = cid[order[k]]
    return order, lidx, owner, shift, gidx, cstart, cend, cell


@nb.njit(inline="always")
def _stencil_origin(x, y, z, lidx, cell, i, ex, ey):  # pragma: no cover - inlined
    """Slot, coordinates and ext-cell x, y, z of local i: where its stencil of rows starts."""
    e = lidx[i]
    c = cell[i]
    return e, x[e], y[e], z[e], c % ex, (c // ex) % ey, c // (ex * ey)


@nb.njit(parallel=True, fastmath=True, cache=True)
def _count(x, y, z, lidx, cstart, cend, cell, ex, ey, reach, rs2, start, cand):  # pragma: no cover
    """Pairs within rs of each local (row sums, vectorized); candidates per local."""
    n = lidx.shape[0]
    for i in nb.prange(n):
        _e, xi, yi, zi, cx, cy, cz = _stencil_origin(x, y, z, lidx, cell, i, ex, ey)
        k = 0
        m = 0
        for dz in range(-reach, reach + 1):
            for dy in range(-reach, reach + 1):
                row = ((cz + dz) * ey + cy + dy) * ex + cx
                j0 = cstart[row - reach]
                j1 = cend[row + reach]
                m += j1 - j0
                for j in range(j0, j1):
                    dx = xi - x[j]
                    ddy = yi - y[j]
                    ddz = zi - z[j]
                    k += 1 if dx * dx + ddy * ddy + ddz * ddz < rs2 else 0
        start[i + 1] = k - 1  # itself
        cand[i] = m


@nb.njit(parallel=True, cache=True)
def _fill(x, y, z, lidx, cstart, cend, cell, ex, ey, reach, rs2, start, nbr, maxcand, dummy):
    """Write each local's neighbours (ascending slots: streamed memory), branch-free into a
    scratch row, then pad the row to whole lanes with the dummy."""  # pragma: no cover
    n = lidx.shape[0]
    per = (n + CHUNKS - 1) // CHUNKS
    for t in nb.prange(CHUNKS):
        tmp = np.empty(maxcand + 1, np.uint32)
        for i in range(t * per, min(n, (t + 1) * per)):
            e, xi, yi, zi, cx, cy, cz = _stencil_origin(x, y, z, lidx, cell, i, ex, ey)
            k = 0
            for dz in range(-reach, reach + 1):
                for dy in range(-reach, reach + 1):
                    row = ((cz + dz) * ey + cy + dy) * ex + cx
                    for j in range(cstart[row - reach], cend[row + reach]):
                        dx = xi - x[j]
                        ddy = yi - y[j]
                        ddz = zi - z[j]
                        tmp[k] = j
                        k += 1 if (dx * dx + ddy * ddy + ddz * ddz < rs2 and j != e) else 0
            b = start[i]
            for s in range(k):
                nbr[b + s] = tmp[s]
            for s in range(b + k, start[i + 1]):
                nbr[s] = dummy


@nb.njit(parallel=True, fastmath=True, cache=True)
def _forces(x, y, z, q, lidx, start, nbr, rc2, s2, u_rc, zero, one, out):  # pragma: no cover
    """Gather kernel over the padded full list: each local sums its own force (Eq. 1, softened,
    cut at rc), potential and count — no writes to j, whole-vector inner loops (the cutoff mask
    is the only branch), no races between threads."""
    n = lidx.shape[0]
    for i in nb.prange(n):
        e = lidx[i]
        xi = x[e]
        yi = y[e]
        zi = z[e]
        ax = zero
        ay = zero
        az = zero
        u = zero
        c = zero
        row = nbr[start[i] : start[i + 1]]
        for b in range(0, row.shape[0], LANES):
            for s in range(LANES):
                j = row[b + s]
                dx = xi - x[j]
                dy = yi - y[j]
                dz = zi - z[j]
                r2 = dx * dx + dy * dy + dz * dz
                sinv = one / np.sqrt(r2 + s2)
                inv = sinv * sinv
                qj = q[j]
                inside = r2 < rc2
                w = qj * inv * sinv if inside else zero
                ax += w * dx
                ay += w * dy
                az += w * dz
                u += qj * (sinv - u_rc) if inside else zero
                c += one if inside else zero
        qi = q[e]
        out[0, i] = qi * ax
        out[1, i] = qi * ay
        out[2, i] = qi * az
        out[3, i] = qi * u
        out[4, i] = c


@nb.njit(cache=True)
def _load_range(
    pos, charges, lidx, owner, shift, gidx, x, y, z, q, i0, i1, g0, g1
):  # pragma: no cover
    for i in range(i0, i1):
        e = lidx[i]
        x[e] = pos[i, 0]
        y[e] = pos[i, 1]
        z[e] = pos[i, 2]
        q[e] = charges[i]
    for g in range(g0, g1):
        i = owner[g]
        e = gidx[g]
        x[e] = pos[i, 0] + shift[g, 0]
        y[e] = pos[i, 1] + shift[g, 1]
        z[e] = pos[i, 2] + shift[g, 2]
        q[e] = charges[i]


@nb.njit(parallel=True, cache=True)
def _load_par(pos, charges, lidx, owner, shift, gidx, x, y, z, q):  # pragma: no cover - numba
    n = pos.shape[0]
    ng = owner.shape[0]
    pn = (n + CHUNKS - 1) // CHUNKS
    pg = (ng + CHUNKS - 1) // CHUNKS
    for t in nb.prange(CHUNKS):
        _load_range(
            pos, charges, lidx, owner, shift, gidx, x, y, z, q,
            t * pn, min(n, (t + 1) * pn), t * pg, min(ng, (t + 1) * pg),
        )  # fmt: skip


def _load(pos, charges, lidx, owner, shift, gidx, x, y, z, q) -> None:
    """Kernel coordinates and charges: the locals into their slots, each ghost = its owner + its
    box shift (serial below :data:`PARALLEL_MIN` particles: thread wake-ups cost more)."""
    if pos.shape[0] < PARALLEL_MIN:
        _load_range(pos, charges, lidx, owner, shift, gidx, x, y, z, q, 0, pos.shape[0], 0,
                    owner.shape[0])  # fmt: skip
    else:
        _load_par(pos, charges, lidx, owner, shift, gidx, x, y, z, q)


@nb.njit(cache=True)
def _drift_range(
    pos, vel, forces, h, dt, sphere, radius, restitution, ref, i0, i1
):  # pragma: no cover
    """Half kick, drift, the spherical wall (open mode); the largest squared displacement since
    the build and the count of non-finite coordinates over rows i0..i1."""
    m = 0.0
    nbad = 0
    for i in range(i0, i1):
        kick_drift(pos, vel, forces, i, h, dt)
        if sphere:
            wall_bounce(pos, vel, i, radius, restitution)
        dx = pos[i, 0] - ref[i, 0]
        dy = pos[i, 1] - ref[i, 1]
        dz = pos[i, 2] - ref[i, 2]
        d2 = dx * dx + dy * dy + dz * dz
        if d2 > m:
            m = d2
        if not (abs(d2) < math.inf):
            nbad += 1
    return m, nbad


@nb.njit(parallel=True, cache=True)
def _drift_par(pos, vel, forces, h, dt, sphere, radius, restitution, ref):  # pragma: no cover
    n = pos.shape[0]
    per = (n + CHUNKS - 1) // CHUNKS
    best = np.zeros(CHUNKS)
    bad = np.zeros(CHUNKS, np.int64)
    for t in nb.prange(CHUNKS):
        m, k = _drift_range(
            pos, vel, forces, h, dt, sphere, radius, restitution, ref, t * per,
            min(n, (t + 1) * per),
        )  # fmt: skip
        best[t] = m
        bad[t] = k
    return best.max(), bad.sum()


def _drift(pos, vel, forces, h, dt, sphere, radius, restitution, ref) -> tuple[float, int]:
    if pos.shape[0] < PARALLEL_MIN:
        return _drift_range(pos, vel, forces, h, dt, sphere, radius, restitution, ref, 0,
                            pos.shape[0])  # fmt: skip
    return _drift_par(pos, vel, forces, h, dt, sphere, radius, restitution, ref)


@nb.njit(cache=True)
def _kick_range(vel, forces, out, coulomb, h, decay, i0, i1):  # pragma: no cover - numba
    """Forces from the kernel (times the Coulomb constant), second half kick, damping."""
    for i in range(i0, i1):
        for a in range(3):
            f = coulomb * out[a, i]
            forces[i, a] = f
            vel[i, a] = kick_damp(vel[i, a], f, h, decay)


@nb.njit(parallel=True, cache=True)
def _kick_par(vel, forces, out, coulomb, h, decay):  # pragma: no cover - numba
    n = vel.shape[0]
    per = (n + CHUNKS - 1) // CHUNKS
    for t in nb.prange(CHUNKS):
        _kick_range(vel, forces, out, coulomb, h, decay, t * per, min(n, (t + 1) * per))


def _kick(vel, forces, out, coulomb, h, decay) -> None:
    if vel.shape[0] < PARALLEL_MIN:
        _kick_range(vel, forces, out, coulomb, h, decay, 0, vel.shape[0])
    else:
        _kick_par(vel, forces, out, coulomb, h, decay)


@dataclass
class NeighborList:
    """A built Verlet list: particles sorted by cell, ghost images (periodic), padded CSR rows."""

    n: int
    cutoff: float
    skin: float
    box: tuple[float, float, float] | None
    dtype: type
    ref: np.ndarray  # (n, 3) float64 positions at the build: the rebuild criterion's origin
    lidx: np.ndarray  # (n,) slot of each local in the kernel arrays
    owner: np.ndarray  # (g,) local index of each ghost
    shift: np.ndarray  # (g, 3) its box shift
    gidx: np.ndarray  # (g,) its slot
    start: np.ndarray  # (n + 1,) CSR row starts (rows padded to LANES)
    nbr: np.ndarray  # uint32 slots of the neighbours (padding: the dummy slot)
    x: np.ndarray
    y: np.ndarray
    z: np.ndarray
    q: np.ndarray
    out: np.ndarray  # (5, n): forces / k, potential / k, count (kernel dtype)
    pairs: int  # entries within cutoff + skin (before padding)

    @property
    def ghosts(self) -> int:
        return int(self.owner.shape[0])

    def load(self, positions: np.ndarray, charges: np.ndarray) -> None:
        """Copy positions (list order) and charges into the kernel arrays, ghosts included."""
        _load(
            positions, charges, self.lidx, self.owner, self.shift, self.gidx,
            self.x, self.y, self.z, self.q,
        )  # fmt: skip


def check_box(box, cutoff: float) -> tuple[float, float, float]:
    """A periodic box must be three positive lengths, each more than twice the cutoff (then the
    minimum image is the only image inside the cutoff)."""
    try:
        b = tuple(float(v) for v in box)
    except (TypeError, ValueError):
        raise InputError(f"the periodic box must be three lengths, got {box!r}") from None
    if len(b) != 3 or not all(math.isfinite(v) and v > 0 for v in b):
        raise InputError(f"the periodic box must be three positive lengths, got {box!r}")
    if 2.0 * cutoff >= min(b):
        raise InputError(
            f"the cutoff {cutoff} must be less than half the periodic box's shortest side "
            f"({min(b)}): use a larger box or a smaller cutoff"
        )
    return b  # type: ignore[return-value]


def wrap(positions: np.ndarray, box: tuple[float, float, float]) -> None:
    """Map positions into [0, L) on each axis, in place."""
    b = np.asarray(box, np.float64)
    positions -= np.floor(positions / b) * b
    over = positions >= b  # x − floor(x/L)·L can round up to exactly L
    positions[over] -= np.broadcast_to(b, positions.shape)[over]


def build(
    positions: np.ndarray,
    charges: np.ndarray,
    cutoff: float,
    skin: float,
    box: tuple[float, float, float] | None = None,
    *,
    dtype: type = np.float32,
) -> tuple[np.ndarray, NeighborList]:
    """Bin, reorder by cell, add ghosts and search: returns (order, list); ``positions[order]``
    are the list's locals. ``positions`` must lie in ``box`` (see :func:`wrap`) when periodic."""
    with KERNEL_LOCK, serial_below(len(positions)):
        return _build(positions, charges, cutoff, skin, box, dtype)


def _build(positions, charges, cutoff, skin, box, dtype) -> tuple[np.ndarray, NeighborList]:
    pos = np.ascontiguousarray(positions, dtype=np.float64)
    n = pos.shape[0]
    rs = cutoff + skin
    if box is not None:
        lo = np.zeros(3)
        ext = np.asarray(box, np.float64)
        dims = np.maximum(1, np.floor(ext / (rs / REACH)).astype(np.int64))
        while int(np.prod(dims + 2 * REACH)) > MAX_CELLS:
            dims = np.maximum(1, dims * 4 // 5)
        cell = ext / dims
    else:
        lo = pos.min(axis=0) - 1e-9
        ext = np.maximum(pos.max(axis=0) + 1e-9 - lo, 1e-12)
        c = rs / REACH * (1 + 1e-9)
        while True:
            dims = np.maximum(1, np.floor(ext / c).astype(np.int64))
            if int(np.prod(dims + 2 * REACH)) <= MAX_CELLS:
                break
            c *= 1.25
        cell = np.full(3, c)
    nx, ny, nz = (int(v) for v in dims)
    periodic = box is not None
    l0, l1, l2 = box if periodic else (0.0, 0.0, 0.0)
    order, lidx, owner, shift, gidx, cstart, cend, cells = _bin(
        pos, *lo, *(1.0 / cell), nx, ny, nz, REACH, periodic, l0, l1, l2
    )
    sp = pos[order]
    qs = np.asarray(charges, np.float64)[order]
    m = n + owner.shape[0]
    x64 = np.full(m + 1, FAR)
    y64 = np.full(m + 1, FAR)
    z64 = np.full(m + 1, FAR)
    q64 = np.zeros(m + 1)
    _load(sp, qs, lidx, owner, shift, gidx, x64, y64, z64, q64)
    ex, ey = nx + 2 * REACH, ny + 2 * REACH
    start = np.zeros(n + 1, np.int64)
    cand = np.zeros(n, np.int64)
    rs2 = rs * rs
    _count(x64, y64, z64, lidx, cstart, cend, cells, ex, ey, REACH, rs2, start, cand)
    pairs = int(start.sum())
    start[1:] = (start[1:] + LANES - 1) // LANES * LANES
    np.cumsum(start, out=start)
    nbr = np.empty(int(start[-1]), np.uint32)
    maxcand = int(cand.max()) if n else 0
    _fill(x64, y64, z64, lidx, cstart, cend, cells, ex, ey, REACH, rs2, start, nbr, maxcand, m)
    nl = NeighborList(
        n=n,
        cutoff=float(cutoff),
        skin=float(skin),
        box=None if box is None else (float(l0), float(l1), float(l2)),
        dtype=dtype,
        ref=sp,
        lidx=lidx,
        owner=owner,
        shift=shift,
        gidx=gidx,
        start=start,
        nbr=nbr,
        x=x64.astype(dtype),
        y=y64.astype(dtype),
        z=z64.astype(dtype),
        q=q64.astype(dtype),
        out=np.zeros((5, n), dtype),
        pairs=pairs,
    )
    return order, nl


def kernel_constants(nl: NeighborList, softening: float, shifted: bool = True) -> tuple:
    """rc², s², the potential shift 1/√(rc²+s²) (0 unshifted, as LAMMPS's ``coul/cut``), zero
    and one in the list's dtype."""
    dt = nl.dtype
    rc2 = nl.cutoff**2
    s2 = max(softening**2, 1e-30 if dt is np.float32 else 1e-300)
    return dt(rc2), dt(s2), dt(1.0 / math.sqrt(rc2 + s2) if shifted else 0.0), dt(0), dt(1)


def run_kernel(nl: NeighborList, softening: float, shifted: bool = True) -> None:
    """The force kernel into ``nl.out`` (coordinates already loaded)."""
    args = (nl.x, nl.y, nl.z, nl.q, nl.lidx, nl.start, nl.nbr,
            *kernel_constants(nl, softening, shifted), nl.out)  # fmt: skip
    with serial_below(nl.n):
        _forces(*args)


def list_forces(
    nl: NeighborList,
    positions: np.ndarray,
    charges: np.ndarray,
    coulomb: float,
    softening: float,
    shifted: bool = True,
) -> tuple[np.ndarray, float, float]:
    """Forces (n, 3) float64 at ``positions`` (list order), the total potential (shifted at the
    cutoff, as Algorithm 1, unless ``shifted`` is False) and the mean neighbours in the cutoff."""
    with KERNEL_LOCK:
        nl.load(
            np.ascontiguousarray(positions, np.float64), np.ascontiguousarray(charges, np.float64)
        )
        run_kernel(nl, softening, shifted)
    o = nl.out
    forces = np.ascontiguousarray(o[:3].T, dtype=np.float64) * coulomb
    u = 0.5 * coulomb * float(o[3].sum(dtype=np.float64))
    return forces, u, float(o[4].sum(dtype=np.float64)) / max(nl.n, 1)


def neighbor_forces(
    positions: np.ndarray, charges: np.ndarray, params, shifted: bool = True
) -> tuple[np.ndarray, float, float]:
    """Forces (caller's order), potential and mean neighbours through a freshly built list at
    ``params.precision`` — what :func:`cgvr.plasma.compute_forces_full` gives, for tests."""
    from cgvr.plasma.sim import SimulationDiverged

    pos = np.array(positions, dtype=np.float64)
    if not np.isfinite(pos).all():
        raise SimulationDiverged("positions contain NaN or infinity")
    if params.box is not None:
        wrap(pos, check_box(params.box, params.cutoff))
    dtype = np.float32 if params.precision == "float32" else np.float64
    order, nl = build(pos, charges, params.cutoff, params.neighbor_skin, params.box, dtype=dtype)
    q = np.asarray(charges, np.float64)[order]
    f, u, c = list_forces(nl, pos[order], q, params.coulomb, params.softening, shifted)
    out = np.empty_like(f)
    out[order] = f
    return out, u, c


def _permute(state, order: np.ndarray) -> None:
    """Reorder the state's rows by ``order`` (and its ids, so the original order is kept)."""
    state.positions = np.ascontiguousarray(state.positions[order])
    state.velocities = np.ascontiguousarray(state.velocities[order])
    state.forces = np.ascontiguousarray(state.forces[order])
    state.charges = np.ascontiguousarray(state.charges[order])
    ids = np.arange(state.n) if state.ids is None else state.ids
    state.ids = ids[order]


def step_nlist(state, params, dt: float | None = None, *, rebuild: str = "auto"):
    """One velocity-Verlet step through the Verlet list (same physics as Algorithm 1's step).

    Half kick and drift (wall or, periodic, no wrap until the next build); if any particle has
    moved more than skin/2 since the build — checked every step, LAMMPS's ``neigh_modify every
    1 delay 0 check yes`` — or ``rebuild="always"``, wrap, re-sort by cell (the state's rows are
    permuted; ``state.ids`` follows) and rebuild; forces; half kick and damping.
    """
    dt = params.dt if dt is None else float(dt)
    if not (math.isfinite(dt) and dt > 0):
        raise InputError(f"the time step must be a positive number, got {dt}")
    if rebuild not in ("auto", "always"):
        raise InputError(f"rebuild must be 'auto' or 'always', got {rebuild!r}")
    skin = params.neighbor_skin
    dtype = np.float32 if params.precision == "float32" else np.float64
    key = (state.n, params.cutoff, skin, params.box, dtype)
    nl = state.extra.get("nlist")
    if nl is not None and state.extra.get("nlist_key") != key:
        nl = None
    with KERNEL_LOCK:
        return _advance(state, params, dt, nl, key, skin, dtype, rebuild)


def _advance(state, params, dt, nl, key, skin, dtype, rebuild):
    from cgvr.plasma.sim import SimulationDiverged

    h = 0.5 * dt / params.mass
    ref = state.positions if nl is None else nl.ref
    sphere = params.box is None
    maxd2, bad = _drift(
        state.positions, state.velocities, state.forces, h, dt, sphere, params.radius,
        params.restitution, ref,
    )  # fmt: skip
    if bad:
        raise SimulationDiverged(
            f"the simulation diverged at step {state.steps + 1} (NaN in positions); "
            f"the time step dt={dt} is too large — try a smaller --dt or more softening"
        )
    if nl is None or rebuild == "always" or maxd2 > (0.5 * skin) ** 2:
        if params.box is not None:
            wrap(state.positions, params.box)
        order, nl = build(
            state.positions, state.charges, params.cutoff, skin, params.box, dtype=dtype
        )
        _permute(state, order)
        state.extra["nlist"] = nl
        state.extra["nlist_key"] = key
        state.extra["nlist_builds"] = state.extra.get("nlist_builds", 0) + 1
    else:
        nl.load(state.positions, state.charges)
    run_kernel(nl, params.softening)
    _kick(state.velocities, state.forces, nl.out, params.coulomb, h, math.exp(-params.damping * dt))
    state.potential = 0.5 * params.coulomb * float(nl.out[3].sum(dtype=np.float64))
    state.neighbours = float(nl.out[4].sum(dtype=np.float64)) / max(state.n, 1)
    state.steps += 1
    state.time += dt
    if not math.isfinite(state.potential):
        raise SimulationDiverged(
            f"the simulation diverged at step {state.steps} (non-finite energy); "
            f"the time step dt={dt} is too large — try a smaller --dt or more softening"
        )
    return state


__all__ = [
    "LANES",
    "NeighborList",
    "build",
    "check_box",
    "list_forces",
    "neighbor_forces",
    "run_kernel",
    "step_nlist",
    "wrap",
]
