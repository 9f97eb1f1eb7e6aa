"""The shared per-particle blocks (cgvr.plasma.kernels), compiled and as plain Python, against
NumPy references written independently of them."""

from __future__ import annotations

import math
import warnings

import numba as nb
import numpy as np
import pytest

from cgvr.plasma import kernels


@nb.njit
def _cells(x, lo, inv, n):  # pragma: no cover - numba
    """Three inlined uses in one loop, as in the hashing kernels."""
    out = np.empty((x.shape[0], 3), np.int64)
    for i in range(x.shape[0]):
        out[i, 0] = kernels.cell_coord(x[i, 0], lo, inv, n)
        out[i, 1] = kernels.cell_coord(x[i, 1], lo, inv, n)
        out[i, 2] = kernels.cell_coord(x[i, 2], lo, inv, n)
    return out


@nb.njit
def _sorted(cid, ncell):  # pragma: no cover - numba
    return kernels.sort_by_cell(cid, ncell)


@nb.njit
def _pairs(r2, kq, s2, u_rc):  # pragma: no cover - numba
    f = np.empty(r2.shape[0])
    e = np.empty(r2.shape[0])
    for i in range(r2.shape[0]):
        f[i], e[i] = kernels.coulomb_pair(r2[i], kq[i], s2, u_rc)
    return f, e


@nb.njit
def _integrate(pos, vel, forces, h, dt, radius, restitution, decay):  # pragma: no cover - numba
    for i in range(pos.shape[0]):
        kernels.kick_drift(pos, vel, forces, i, h, dt)
        kernels.wall_bounce(pos, vel, i, radius, restitution)
        for a in range(3):
            vel[i, a] = kernels.kick_damp(vel[i, a], forces[i, a], h, decay)


def test_cell_coord_is_the_clamped_floor() -> None:
    x = np.concatenate([np.linspace(-3.0, 12.0, 1001), [-0.5, -1e-12, 0.0, 9.999, 10.0, 1e9]])
    ref = np.clip(np.floor((x - 0.5) * 0.8), 0, 7).astype(np.int64)
    xyz = np.stack([x, x[::-1], np.roll(x, 7)], axis=1)
    with warnings.catch_warnings(record=True) as caught:  # compiled here, inlined three times
        warnings.simplefilter("always")
        got = _cells(xyz, 0.5, 0.8, 8)
    assert not [w for w in caught if issubclass(w.category, nb.errors.NumbaWarning)]
    assert np.array_equal(got, np.stack([ref, ref[::-1], np.roll(ref, 7)], axis=1))
    assert [kernels.cell_coord(v, 0.5, 0.8, 8) for v in x] == ref.tolist()  # the plain-Python form
    assert not _cells(xyz, 0.0, 1.0, 1).any()


def test_sort_by_cell_is_a_stable_counting_sort() -> None:
    rng = np.random.default_rng(3)
    cid = rng.integers(0, 50, 2000)
    cid[:7] = 49  # the last cell, and cells left empty
    order, start = _sorted(cid, 60)
    assert np.array_equal(order, np.argsort(cid, kind="stable"))
    assert np.array_equal(start, np.concatenate([[0], np.cumsum(np.bincount(cid, minlength=60))]))
    order_py, start_py = kernels.sort_by_cell(cid, 60)
    assert np.array_equal(order_py, order) and np.array_equal(start_py, start)


def test_coulomb_pair_is_softened_eq1_with_a_shifted_potential() -> None:
    rng = np.random.default_rng(1)
    r2 = rng.uniform(1e-4, 0.01, 500)
    kq = rng.choice([-2e-5, 2e-5], 500)
    s2, rc2 = 1e-4, 0.01
    u_rc = 1.0 / math.sqrt(rc2 + s2)
    f, e = _pairs(r2, kq, s2, u_rc)
    np.testing.assert_allclose(f, kq / (r2 + s2) ** 1.5, rtol=1e-13)
    np.testing.assert_allclose(e, kq * (1.0 / np.sqrt(r2 + s2) - u_rc), rtol=1e-12, atol=1e-20)
    # the force is minus the potential's derivative: dU/dr = -kq r / (r² + s²)^{3/2} = -f r
    r = np.sqrt(r2)
    h = 1e-7
    up = _pairs((r + h) ** 2, kq, s2, u_rc)[1]
    dn = _pairs((r - h) ** 2, kq, s2, u_rc)[1]
    np.testing.assert_allclose(-(up - dn) / (2 * h), f * r, rtol=1e-5)


@pytest.mark.parametrize("restitution", [0.0, 0.5, 1.0])
def test_integration_blocks_bounce_and_damp(restitution: float) -> None:
    rng = np.random.default_rng(7)
    n = 400
    pos = rng.normal(0, 0.5, (n, 3))
    pos *= np.minimum(1.0, 0.99 / np.linalg.norm(pos, axis=1))[:, None]
    vel = rng.normal(0, 1.0, (n, 3))
    forces = rng.normal(0, 0.1, (n, 3))
    h, dt, radius, decay = 0.05, 0.1, 1.0, 0.97
    # reference: velocity Verlet's halves, the mirror at the sphere, restitution on v_n
    v = vel + h * forces
    x = pos + dt * v
    r = np.linalg.norm(x, axis=1)
    out = r > radius
    nrm = x[out] / r[out, None]
    x[out] = nrm * np.clip(2 * radius - r[out], 0, radius * 0.999999)[:, None]
    vn = np.einsum("ij,ij->i", v[out], nrm)
    v[out] -= ((1 + restitution) * np.maximum(vn, 0))[:, None] * nrm
    v = (v + h * forces) * decay
    p2, v2 = pos.copy(), vel.copy()
    _integrate(p2, v2, forces, h, dt, radius, restitution, decay)
    assert out.sum() > 20  # the test does reach the wall
    np.testing.assert_allclose(p2, x, rtol=1e-13, atol=1e-15)
    np.testing.assert_allclose(v2, v, rtol=1e-13, atol=1e-15)
    assert np.linalg.norm(p2, axis=1).max() < radius
