"""Physics of §2 / Algorithm 1 against an O(N²) reference and conservation laws."""

from __future__ import annotations

import numpy as np
import pytest
from plasma_helpers import energy_drift

from cgvr.core.errors import InputError, TooLargeError
from cgvr.plasma import sim
from cgvr.plasma.sim import PlasmaParams, compute_forces, compute_forces_full, init_plasma, step


@pytest.mark.parametrize(
    ("n", "cutoff", "spread"), [(1500, 0.08, 0.25), (800, 0.3, 0.3), (400, 5.0, 0.3), (1, 0.1, 0.2)]
)
def test_forces_match_brute_force(n: int, cutoff: float, spread: float) -> None:
    params = PlasmaParams(cutoff=cutoff, spread=spread)
    state = init_plasma(n, params, seed=n)
    f, u, neigh = compute_forces_full(state.positions, state.charges, params)
    fb, ub = sim.brute_force_forces(state.positions, state.charges, params)
    scale = max(np.abs(fb).max(), 1e-300)
    assert np.abs(f - fb).max() <= 1e-9 * scale
    assert u == pytest.approx(ub, rel=1e-9, abs=1e-300)
    if n > 1:
        assert neigh > 0
        # Newton's third law holds for the sum (every pair counted symmetrically)
        assert np.abs(f.sum(axis=0)).max() <= 1e-9 * np.abs(f).sum()


@pytest.mark.parametrize(("stencil", "reach"), [("half", 1), ("full", 1), ("full", 2), ("half", 3)])
def test_every_stencil_matches_brute_force(stencil: str, reach: int) -> None:
    params = PlasmaParams(cutoff=0.15)
    state = init_plasma(1200, params, seed=5)
    f, u, _ = compute_forces_full(state.positions, state.charges, params, stencil, reach)
    fb, ub = sim.brute_force_forces(state.positions, state.charges, params)
    assert np.abs(f - fb).max() <= 1e-9 * np.abs(fb).max()
    assert u == pytest.approx(ub, rel=1e-9)


def test_cutoff_excludes_far_pairs() -> None:
    params = PlasmaParams(cutoff=0.5, softening=0.0)
    pos = np.array([[0.0, 0.0, 0.0], [0.4, 0.0, 0.0], [0.0, 0.9, 0.0]])
    q = np.array([1.0, -1.0, 1.0])
    f = compute_forces(pos, q, params)
    # 0 and 1 attract with k q q / r^2 (Eq. 1); 2 is out of range of both
    expected = params.coulomb / 0.4**2
    assert f[0, 0] == pytest.approx(expected, rel=1e-12)
    assert f[1, 0] == pytest.approx(-expected, rel=1e-12)
    assert np.all(f[2] == 0.0)


def test_energy_conserved_without_damping() -> None:
    params = PlasmaParams(damping=0.0, restitution=1.0, spread=0.12, coulomb=2e-5, dt=2e-3)
    state = init_plasma(256, params, seed=3)
    e0, worst = energy_drift(state, params, 10_000, 50)
    assert state.neighbours > 0.5
    assert worst <= 2e-3 * abs(e0)


def test_damping_removes_energy() -> None:
    params = PlasmaParams(damping=2.0, restitution=1.0)
    state = init_plasma(512, params, seed=1)
    energies = [sim.total_energy(state)]
    for _ in range(200):
        step(state, params)
        energies.append(sim.total_energy(state))
    assert energies[-1] < 0.5 * energies[0]


def test_wall_keeps_every_particle_inside() -> None:
    # all like charges, hot and strongly repulsive: they hammer the wall
    params = PlasmaParams(coulomb=5e-3, temperature=0.5, damping=0.0, restitution=0.9, dt=2e-3)
    state = init_plasma(600, params, seed=2)
    state.charges[:] = 1.0
    n0 = state.n
    hits = 0
    for _ in range(400):
        before = np.linalg.norm(state.positions, axis=1)
        step(state, params)
        r = np.linalg.norm(state.positions, axis=1)
        assert r.max() <= params.radius
        assert np.isfinite(state.positions).all()
        hits += int(np.sum((before > 0.95) & (r < before)))
    assert state.n == n0 and state.positions.shape == (n0, 3)
    assert hits > 0


def test_wall_reflects_normal_velocity_with_restitution() -> None:
    params = PlasmaParams(coulomb=0.0, damping=0.0, restitution=0.5, dt=0.1)
    state = init_plasma(1, params, seed=0)
    state.positions[:] = [[0.95, 0.0, 0.0]]
    state.velocities[:] = [[1.0, 0.0, 0.0]]
    step(state, params)
    assert state.positions[0, 0] == pytest.approx(0.95, abs=1e-12)  # mirrored 0.05 back in
    assert state.velocities[0, 0] == pytest.approx(-0.5)
    # oblique hit: the normal part flips and shrinks, the tangential part is kept
    state.positions[:] = [[0.95, 0.0, 0.0]]
    state.velocities[:] = [[1.0, 0.3, 0.0]]
    step(state, params)
    n = state.positions[0] / np.linalg.norm(state.positions[0])
    v = state.velocities[0]
    vn = v @ n
    assert vn < 0
    assert np.linalg.norm(state.positions[0]) < params.radius


def test_deterministic_for_a_seed() -> None:
    params = PlasmaParams()
    a = init_plasma(2000, params, seed=7)
    b = init_plasma(2000, params, seed=7)
    for _ in range(20):
        step(a, params)
        step(b, params)
    assert np.array_equal(a.positions, b.positions)
    assert np.array_equal(a.velocities, b.velocities)
    c = init_plasma(2000, params, seed=8)
    assert not np.array_equal(a.positions[:10], c.positions[:10])


def test_initial_cloud_is_central_and_charges_balanced() -> None:
    params = PlasmaParams(spread=0.2)
    state = init_plasma(20_000, params, seed=0)
    r = np.linalg.norm(state.positions, axis=1)
    assert r.max() < params.radius
    assert np.median(r) < 0.4 * params.radius
    assert set(np.unique(state.charges)) == {-1.0, 1.0}
    assert abs(np.mean(state.charges)) < 0.03


def test_kinetic_energy_is_eq2() -> None:
    state = init_plasma(10, PlasmaParams(mass=2.0), seed=0)
    v = state.velocities
    assert np.allclose(sim.kinetic_energy(state), 0.5 * 2.0 * (v**2).sum(axis=1))


def test_maxwell_boltzmann_fit_recovers_temperature() -> None:
    rng = np.random.default_rng(0)
    v = rng.normal(0, np.sqrt(0.3), size=(200_000, 3))
    s = np.linalg.norm(v, axis=1)
    assert sim.maxwell_boltzmann_fit(s) == pytest.approx(0.3, rel=0.01)
    grid = np.linspace(0, 5, 20001)
    assert np.trapezoid(sim.maxwell_boltzmann_pdf(grid, 0.3), grid) == pytest.approx(1.0, rel=1e-4)


def test_nan_is_detected_with_step_number() -> None:
    params = PlasmaParams(coulomb=1.0, softening=0.0, dt=1.0, damping=0.0)
    state = init_plasma(3000, params, seed=0)
    with pytest.raises(sim.SimulationDiverged, match=r"step \d+.*time step"):
        for _ in range(200):
            step(state, params)


@pytest.mark.parametrize("n", [0, -5])
def test_bad_particle_counts(n: int) -> None:
    with pytest.raises(InputError, match="positive integer"):
        init_plasma(n)


def test_absurd_particle_count_quotes_memory() -> None:
    with pytest.raises(TooLargeError, match="GiB"):
        init_plasma(10**12)


@pytest.mark.parametrize("cutoff", [0.0, -1.0, float("nan")])
def test_bad_cell_size(cutoff: float) -> None:
    with pytest.raises(InputError, match="cutoff"):
        PlasmaParams(cutoff=cutoff).validate()
    with pytest.raises(InputError, match="cutoff"):
        compute_forces(np.zeros((2, 3)), np.ones(2), PlasmaParams(cutoff=cutoff))
