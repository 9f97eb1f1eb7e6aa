"""The CUDA backend: Algorithm 1's kernels with numba.cuda, one thread per particle.

hash (cell id per particle) → sort by cell (a stable argsort of the ids; on the host here) →
cell start table (kernel) → forces over the 27 neighbour cells (kernel, gather, each pair
twice so no atomics) → drift + spherical wall and kick + damping (kernels). The same physics as
:mod:`cgvr.plasma.sim`; tested through Numba's CUDA simulator (``NUMBA_ENABLE_CUDASIM=1``) on a
small N, since this project's machines have no GPU. Import it only when CUDA is wanted.
"""

from __future__ import annotations

import math

import numpy as np
from numba import cuda

from cgvr.plasma.kernels import cell_coord, coulomb_pair, kick_damp, kick_drift, wall_bounce
from cgvr.plasma.sim import PlasmaParams, PlasmaState, make_grid

THREADS = 128


@cuda.jit
def _hash_kernel(pos, lo, inv_cell, dims, cid):  # pragma: no cover - device code
    i = cuda.grid(1)
    if i < pos.shape[0]:
        cx = cell_coord(pos[i, 0], lo[0], inv_cell, dims[0])
        cy = cell_coord(pos[i, 1], lo[1], inv_cell, dims[1])
        cz = cell_coord(pos[i, 2], lo[2], inv_cell, dims[2])
        cid[i] = (cz * dims[1] + cy) * dims[0] + cx


@cuda.jit
def _cell_table_kernel(sorted_cid, start, end):  # pragma: no cover - device code
    i = cuda.grid(1)
    n = sorted_cid.shape[0]
    if i < n:
        c = sorted_cid[i]
        if i == 0 or sorted_cid[i - 1] != c:
            start[c] = i
        if i == n - 1 or sorted_cid[i + 1] != c:
            end[c] = i + 1


@cuda.jit
def _force_kernel(spos, sq, start, end, lo, inv_cell, dims, coef, out):  # pragma: no cover
    i = cuda.grid(1)
    n = spos.shape[0]
    if i >= n:
        return
    k, rc2, s2, u_rc = coef[0], coef[1], coef[2], coef[3]
    xi, yi, zi, qi = spos[i, 0], spos[i, 1], spos[i, 2], sq[i]
    nx, ny, nz = dims[0], dims[1], dims[2]
    cx = cell_coord(xi, lo[0], inv_cell, nx)
    cy = cell_coord(yi, lo[1], inv_cell, ny)
    cz = cell_coord(zi, lo[2], inv_cell, nz)
    ax = 0.0
    ay = 0.0
    az = 0.0
    u = 0.0
    cnt = 0.0
    # the 27 neighbour cells, clipped to the grid (comparisons, not min/max: Numba's CUDA target
    # cannot compile the vararg min/max overloads)
    for z in range(cz - 1 if cz > 0 else 0, cz + 2 if cz + 2 < nz else nz):
        for y in range(cy - 1 if cy > 0 else 0, cy + 2 if cy + 2 < ny else ny):
            for x in range(cx - 1 if cx > 0 else 0, cx + 2 if cx + 2 < nx else nx):
                c = (z * ny + y) * nx + x
                for j in range(start[c], end[c]):
                    dx = xi - spos[j, 0]
                    dy = yi - spos[j, 1]
                    dz = zi - spos[j, 2]
                    r2 = dx * dx + dy * dy + dz * dz
                    if r2 < rc2 and j != i:
                        f, e = coulomb_pair(r2, k * qi * sq[j], s2, u_rc)
                        ax += f * dx
                        ay += f * dy
                        az += f * dz
                        u += e
                        cnt += 1.0
    out[i, 0] = ax
    out[i, 1] = ay
    out[i, 2] = az
    out[i, 3] = u
    out[i, 4] = cnt


@cuda.jit
def _drift_kernel(pos, vel, forces, h, dt, radius, restitution):  # pragma: no cover
    i = cuda.grid(1)
    if i >= pos.shape[0]:
        return
    kick_drift(pos, vel, forces, i, h, dt)
    wall_bounce(pos, vel, i, radius, restitution)


@cuda.jit
def _kick_kernel(vel, forces, h, decay):  # pragma: no cover - device code
    i = cuda.grid(1)
    if i < vel.shape[0]:
        for a in range(3):
            vel[i, a] = kick_damp(vel[i, a], forces[i, a], h, decay)


def _blocks(n: int) -> int:
    return (n + THREADS - 1) // THREADS


def compute_forces_cuda(
    positions: np.ndarray, charges: np.ndarray, params: PlasmaParams
) -> tuple[np.ndarray, float, float]:
    """Forces, potential and mean neighbours as :func:`cgvr.plasma.compute_forces_full`."""
    pos = np.ascontiguousarray(positions, dtype=np.float64)
    n = pos.shape[0]
    grid = make_grid(pos, params.cutoff)
    lo = cuda.to_device(np.array(grid.lo))
    dims = cuda.to_device(np.array(grid.dims, np.int64))
    inv_cell = 1.0 / grid.cell
    d_pos = cuda.to_device(pos)
    d_cid = cuda.device_array(n, np.int64)
    _hash_kernel[_blocks(n), THREADS](d_pos, lo, inv_cell, dims, d_cid)
    cid = d_cid.copy_to_host()
    order = np.argsort(cid, kind="stable")
    ncell = int(np.prod(grid.dims))
    start = cuda.to_device(np.zeros(ncell, np.int64))
    end = cuda.to_device(np.zeros(ncell, np.int64))
    _cell_table_kernel[_blocks(n), THREADS](cuda.to_device(cid[order]), start, end)
    rc2 = params.cutoff**2
    s2 = max(params.softening**2, 1e-300)
    coef = cuda.to_device(np.array([params.coulomb, rc2, s2, 1.0 / math.sqrt(rc2 + s2)]))
    out = cuda.device_array((n, 5), np.float64)
    _force_kernel[_blocks(n), THREADS](
        cuda.to_device(pos[order]),
        cuda.to_device(np.ascontiguousarray(charges, np.float64)[order]),
        start,
        end,
        lo,
        inv_cell,
        dims,
        coef,
        out,
    )
    res = out.copy_to_host()
    forces = np.empty((n, 3))
    forces[order] = res[:, :3]
    return forces, 0.5 * float(res[:, 3].sum()), float(res[:, 4].mean())


def step_cuda(state: PlasmaState, params: PlasmaParams, dt: float | None = None) -> PlasmaState:
    """One velocity-Verlet step on the GPU (same scheme as :func:`cgvr.plasma.step`)."""
    dt = params.dt if dt is None else float(dt)
    h = 0.5 * dt / params.mass
    n = state.n
    d_pos = cuda.to_device(state.positions)
    d_vel = cuda.to_device(state.velocities)
    _drift_kernel[_blocks(n), THREADS](
        d_pos, d_vel, cuda.to_device(state.forces), h, dt, params.radius, params.restitution
    )
    state.positions = d_pos.copy_to_host()
    f, u, neigh = compute_forces_cuda(state.positions, state.charges, params)
    _kick_kernel[_blocks(n), THREADS](d_vel, cuda.to_device(f), h, math.exp(-params.damping * dt))
    state.velocities = d_vel.copy_to_host()
    state.forces, state.potential, state.neighbours = f, u, neigh
    state.steps += 1
    state.time += dt
    return state


__all__ = ["compute_forces_cuda", "step_cuda"]
