"""The per-particle blocks that Algorithm 1, the neighbour list and the CUDA path share (paper 04).

One definition each of: the cell coordinate of a position (Alg. 1 l. 2), the counting sort by
cell and its start table (l. 3-4), the softened Coulomb pair term (Eq. 1), the half kick + drift
and the spherical wall bounce (§2: "particles colliding with the boundary are bounced back ...
with some damping"), and the second half kick with the damping drag (Alg. 1 l. "update
positions, velocities").

They are ``register_jitable(inline="always")``: Numba inlines them into the calling kernel's
typed IR before it is lowered, so they take the caller's flags (``fastmath``, ``parallel``) and
leave no call behind — the same floating-point operations as the code written out in each kernel
(results bit for bit; the hot loops' machine code differs only in instruction order).
``register_jitable`` overloads target Numba's generic target, so the CUDA kernels of
:mod:`cgvr.plasma.cuda` use them as device code (checked by compiling them to PTX), and under
Numba's CUDA simulator they run as the plain Python functions they are. No ``min``/``max`` in
them: Numba's CUDA target cannot compile its vararg ``min``/``max`` overloads. The force loops
themselves stay in their kernels: sharing one loop between the serial, parallel and CUDA kernels
costs speed.

Numba's on-disk cache (``cache=True``) keys a kernel on its own file only: after editing this
file, delete ``src/cgvr/plasma/__pycache__`` (the ``*.nbi``/``*.nbc`` entries) so the kernels
that inline these blocks are recompiled.
"""

from __future__ import annotations

import math

import numpy as np
from numba.extending import register_jitable


@register_jitable(inline="always")
def cell_coord(x, lo, inv_cell, n):  # pragma: no cover - inlined into numba kernels
    """The cell of coordinate ``x`` on an axis of ``n`` cells from ``lo`` (Alg. 1 l. 2), clamped
    to the grid (positions on the far face, or a hair outside, go to the edge cell)."""
    c = int((x - lo) * inv_cell)
    # Branch-free arithmetic, not min/max: Numba's CUDA target cannot compile its vararg min/max
    # overloads, and branches in a block inlined several times into one kernel trip Numba's
    # SSA checks (NumbaIRAssumptionWarning). The same integers as min(max(c, 0), n - 1).
    c *= c > 0
    return c + (c > n - 1) * (n - 1 - c)


@register_jitable(inline="always")
def sort_by_cell(cid, ncell):  # pragma: no cover - inlined into numba kernels
    """Counting sort of particles by cell id (Alg. 1 l. 3-4): ``order`` (sorted → particle, stable)
    and ``start`` (ncell + 1): the particles of cell c are ``order[start[c]:start[c + 1]]``."""
    n = cid.shape[0]
    start = np.zeros(ncell + 1, np.int64)
    for i in range(n):
        start[cid[i] + 1] += 1
    for c in range(ncell):
        start[c + 1] += start[c]
    fill = start[:-1].copy()
    order = np.empty(n, np.int64)
    for i in range(n):
        c = cid[i]
        order[fill[c]] = i
        fill[c] += 1
    return order, start


@register_jitable(inline="always")
def coulomb_pair(r2, kq, s2, u_rc):  # pragma: no cover - inlined into numba kernels
    """Eq. 1 softened, for a pair at squared distance ``r2`` with ``kq`` = k qᵢ qⱼ: the factor f
    of the force on i, F = f·(xᵢ − xⱼ) = kq (xᵢ − xⱼ) / (r² + s²)^{3/2}, and the pair potential
    kq (1/√(r² + s²) − u_rc), shifted by ``u_rc`` = 1/√(r_c² + s²) to vanish at the cutoff."""
    inv = 1.0 / (r2 + s2)
    sinv = math.sqrt(inv)
    return kq * inv * sinv, kq * (sinv - u_rc)


@register_jitable(inline="always")
def kick_drift(pos, vel, forces, i, h, dt):  # pragma: no cover - inlined into numba kernels
    """Velocity Verlet's first half for particle i: v += h·F (h = dt/2m), then x += dt·v."""
    for a in range(3):
        vel[i, a] += h * forces[i, a]
        pos[i, a] += dt * vel[i, a]


@register_jitable(inline="always")
def wall_bounce(pos, vel, i, radius, restitution):  # pragma: no cover - inlined into numba kernels
    """The spherical container (§2, Fig. 1): a particle past the wall is mirrored back inside
    (kept within (0, 0.999999 radius]) and its outward normal velocity reversed and scaled by
    ``restitution`` (the "damping force" of a bounce); the tangential velocity is kept."""
    r2 = pos[i, 0] ** 2 + pos[i, 1] ** 2 + pos[i, 2] ** 2
    if r2 > radius * radius:
        r = math.sqrt(r2)
        nxx = pos[i, 0] / r
        nyy = pos[i, 1] / r
        nzz = pos[i, 2] / r
        inside = 2.0 * radius - r
        if inside > radius * 0.999999:
            inside = radius * 0.999999
        if inside < 0.0:
            inside = 0.0
        pos[i, 0] = nxx * inside
        pos[i, 1] = nyy * inside
        pos[i, 2] = nzz * inside
        vn = vel[i, 0] * nxx + vel[i, 1] * nyy + vel[i, 2] * nzz
        if vn > 0.0:
            s = (1.0 + restitution) * vn
            vel[i, 0] -= s * nxx
            vel[i, 1] -= s * nyy
            vel[i, 2] -= s * nzz


@register_jitable(inline="always")
def kick_damp(v, f, h, decay):  # pragma: no cover - inlined into numba kernels
    """Velocity Verlet's second half kick, v + h·F, then the drag −γmv applied exactly over the
    step (times ``decay`` = e^{−γ dt})."""
    return (v + h * f) * decay


__all__ = ["cell_coord", "coulomb_pair", "kick_damp", "kick_drift", "sort_by_cell", "wall_bounce"]
