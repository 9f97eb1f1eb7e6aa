"""The neighbour-list fast path and the periodic box against Algorithm 1, the O(N²) reference
(minimum image) and LAMMPS's own thermo output when ``lmp`` is installed."""

from __future__ import annotations

import shutil
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from plasma_helpers import energy_drift, rel_err

from cgvr.core.errors import InputError
from cgvr.plasma import (
    PlasmaParams,
    SimulationDiverged,
    brute_force_forces,
    compute_forces_full,
    init_plasma,
    step,
)
from cgvr.plasma.nlist import LANES, build, neighbor_forces, step_nlist, wrap

BOXES = [None, (3.0, 2.5, 4.0), (1.0, 1.0, 1.0), (1.3, 5.0, 0.95)]


@pytest.mark.parametrize("box", BOXES)
def test_forces_equal_brute_force_in_float64(box) -> None:
    cutoff = 0.15 if box is None else 0.45
    params = PlasmaParams(cutoff=cutoff, box=box, precision="float64", skin=0.07)
    state = init_plasma(1200, params, seed=11)
    fb, ub = brute_force_forces(state.positions, state.charges, params)
    fa, ua, ca = compute_forces_full(state.positions, state.charges, params)
    fn, un, cn = neighbor_forces(state.positions, state.charges, params)
    assert rel_err(fa, fb) <= 1e-9 and rel_err(fn, fb) <= 1e-9
    assert ua == pytest.approx(ub, rel=1e-9) and un == pytest.approx(ub, rel=1e-9)
    assert ca == pytest.approx(cn) and cn > 1
    # each pair once, equal and opposite: the total force vanishes
    assert np.abs(fn.sum(axis=0)).max() <= 1e-9 * np.abs(fn).sum()


@pytest.mark.parametrize("box", [None, (3.0, 2.5, 4.0)])
def test_float32_kernel_is_close(box) -> None:
    cutoff = 0.15 if box is None else 0.45
    params = PlasmaParams(cutoff=cutoff, box=box, precision="float32")
    state = init_plasma(1500, params, seed=2)
    fb, ub = brute_force_forces(state.positions, state.charges, params)
    fn, un, _ = neighbor_forces(state.positions, state.charges, params)
    assert rel_err(fn, fb) <= 1e-4
    assert un == pytest.approx(ub, rel=1e-4)


def test_minimum_image_pairs_across_the_faces() -> None:
    # two charges near opposite faces interact through the face, not across the box
    params = PlasmaParams(cutoff=0.5, softening=0.0, box=(2.0, 2.0, 2.0), precision="float64")
    pos = np.array([[0.1, 1.0, 1.0], [1.9, 1.0, 1.0], [1.0, 1.0, 1.0]])
    q = np.array([1.0, -1.0, 1.0])
    expected = params.coulomb / 0.2**2  # attraction over the x face, distance 0.2
    for f in (
        compute_forces_full(pos, q, params)[0],
        neighbor_forces(pos, q, params)[0],
        brute_force_forces(pos, q, params)[0],
    ):
        assert f[0, 0] == pytest.approx(-expected, rel=1e-12)
        assert f[1, 0] == pytest.approx(expected, rel=1e-12)
        assert np.all(f[2] == 0.0)


def test_rows_are_padded_whole_lanes_and_lattice_counts() -> None:
    # a perfect simple-cubic lattice: 6 + 12 + 8 = 26 sites closer than 1.8 spacings
    g = np.stack(np.meshgrid(*(np.arange(8.0),) * 3, indexing="ij"), -1).reshape(-1, 3) + 0.5
    params = PlasmaParams(cutoff=1.8, box=(8.0, 8.0, 8.0), softening=0.0, skin=0.1)
    _, nl = build(g, np.ones(len(g)), params.cutoff, 0.1, params.box)
    assert np.all(np.diff(nl.start) % LANES == 0)
    _, _, c = neighbor_forces(g, np.ones(len(g)), params)
    assert c == pytest.approx(26.0)
    assert nl.pairs == 26 * len(g)


def test_neighbor_list_run_equals_algorithm1_run() -> None:
    params = PlasmaParams(cutoff=0.12, precision="float64", temperature=5e-3, damping=0.0)
    a = init_plasma(1500, params, seed=4)
    b = a.copy()
    for _ in range(40):
        step(a, params)
        step(b, params, algorithm="nlist")
    assert b.ids is not None and sorted(b.ids) == list(range(b.n))
    assert np.abs(a.positions - b.in_original_order(b.positions)).max() <= 1e-10
    assert np.abs(a.velocities - b.in_original_order(b.velocities)).max() <= 1e-10
    assert np.array_equal(a.charges, b.in_original_order(b.charges))
    assert a.potential == pytest.approx(b.potential, rel=1e-9)


@pytest.mark.parametrize("box", [None, (2.0, 2.0, 3.0)])
def test_rebuild_criterion_equals_rebuilding_every_step(box) -> None:
    params = PlasmaParams(
        cutoff=0.3 if box else 0.12,
        box=box,
        precision="float64",
        temperature=0.02,
        damping=0.0,
        skin=0.05,
    )
    lazy = init_plasma(1000, params, seed=9)
    eager = lazy.copy()
    for _ in range(60):
        step_nlist(lazy, params)
        step_nlist(eager, params, rebuild="always")
    builds = lazy.extra["nlist_builds"]
    assert 2 < builds < 30 and eager.extra["nlist_builds"] == 60
    pl = lazy.in_original_order(lazy.positions)
    pe = eager.in_original_order(eager.positions)
    if box is not None:  # the lazy run wraps at its builds only
        d = pl - pe
        d -= np.asarray(box) * np.round(d / np.asarray(box))
    else:
        d = pl - pe
    assert np.abs(d).max() <= 1e-10
    assert lazy.potential == pytest.approx(eager.potential, rel=1e-9)


@pytest.mark.parametrize("precision", ["float64", "float32"])
def test_energy_conserved_without_damping(precision: str) -> None:
    params = PlasmaParams(
        damping=0.0, restitution=1.0, spread=0.12, coulomb=2e-5, dt=2e-3, precision=precision
    )
    state = init_plasma(256, params, seed=3)
    e0, worst = energy_drift(state, params, 10_000, 50, "nlist")
    assert state.neighbours > 0.5 and state.extra["nlist_builds"] > 1
    assert worst <= 2e-3 * abs(e0)


def test_energy_conserved_in_the_periodic_box() -> None:
    params = PlasmaParams(
        box=(2.0, 2.0, 2.0), cutoff=0.3, coulomb=2e-4, softening=0.02, damping=0.0,
        temperature=2e-3, dt=2e-3, precision="float32",
    )  # fmt: skip
    state = init_plasma(800, params, seed=5)
    e0, worst = energy_drift(state, params, 3000, 25, "nlist")
    assert worst <= 2e-3 * abs(e0)


def test_containment_sphere_and_box() -> None:
    params = PlasmaParams(coulomb=5e-3, temperature=0.5, damping=0.0, restitution=0.9)
    state = init_plasma(600, params, seed=2)
    state.charges[:] = 1.0
    for _ in range(300):
        step(state, params, algorithm="nlist")
        assert np.linalg.norm(state.positions, axis=1).max() <= params.radius
    assert state.n == 600
    box = (1.5, 1.5, 1.5)
    params = PlasmaParams(box=box, cutoff=0.2, skin=0.06, temperature=0.05, damping=0.0)
    state = init_plasma(500, params, seed=1)
    for _ in range(200):
        step(state, params, algorithm="nlist")
        # between builds positions stray at most skin/2 out of the box, never further
        assert state.positions.min() >= -0.03 - 1e-12
        assert (state.positions - np.asarray(box)).max() <= 0.03 + 1e-12
    wrapped = state.positions.copy()
    wrap(wrapped, box)
    assert wrapped.min() >= 0.0 and (wrapped < np.asarray(box)).all()
    step(state, params)  # Algorithm 1 wraps every step
    assert state.positions.min() >= 0.0 and (state.positions < np.asarray(box)).all()


def test_deterministic_for_a_seed() -> None:
    params = PlasmaParams(temperature=5e-3)
    a = init_plasma(3000, params, seed=7)
    b = init_plasma(3000, params, seed=7)
    for _ in range(30):
        step(a, params, algorithm="nlist")
        step(b, params, algorithm="nlist")
    assert np.array_equal(a.positions, b.positions) and np.array_equal(a.ids, b.ids)
    assert a.potential == b.potential
    c = b.copy()
    assert "nlist" not in c.extra  # a copy rebuilds its own list
    step(b, params, algorithm="nlist")
    step(c, params, algorithm="nlist")
    assert np.array_equal(b.in_original_order(b.positions), c.in_original_order(c.positions))


def test_charges_changed_between_steps_are_used() -> None:
    params = PlasmaParams(precision="float64")
    a = init_plasma(800, params, seed=3)
    step(a, params, algorithm="nlist")
    a.charges[:] = 1.0
    step(a, params, algorithm="nlist")
    _, ub = brute_force_forces(a.positions, a.charges, params)
    assert a.potential == pytest.approx(ub, rel=1e-9)


def test_nan_detected_with_step_number() -> None:
    params = PlasmaParams(coulomb=1.0, softening=0.0, dt=1.0, damping=0.0)
    state = init_plasma(3000, params, seed=0)
    with pytest.raises(SimulationDiverged, match=r"step \d+.*time step"):
        for _ in range(200):
            step(state, params, algorithm="nlist")


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"box": (1.0, 1.0, 1.0), "cutoff": 0.5}, "half the periodic box"),
        ({"box": (4.0, 0.1, 4.0), "cutoff": 0.08}, "half the periodic box"),
        ({"box": (1.0, -1.0, 1.0)}, "positive"),
        ({"box": (1.0, 1.0)}, "three"),
        ({"box": "big"}, "three"),
        ({"skin": -0.1}, "skin"),
        ({"skin": float("nan")}, "skin"),
        ({"precision": "float16"}, "precision"),
    ],
)
def test_bad_parameters(kwargs: dict, match: str) -> None:
    with pytest.raises(InputError, match=match):
        PlasmaParams(**kwargs).validate()


def test_bad_algorithm_and_rebuild_mode() -> None:
    params = PlasmaParams()
    state = init_plasma(10, params)
    with pytest.raises(InputError, match="algorithm"):
        step(state, params, algorithm="fast")
    with pytest.raises(InputError, match="rebuild"):
        step_nlist(state, params, rebuild="never")
    with pytest.raises(InputError, match="time step"):
        step(state, params, -1.0, algorithm="nlist")


def test_periodic_init_fills_the_box() -> None:
    box = (2.0, 3.0, 4.0)
    state = init_plasma(5000, replace(PlasmaParams(), box=box), seed=0)
    assert state.positions.min() >= 0 and (state.positions < np.asarray(box)).all()
    assert np.allclose(state.positions.mean(axis=0), np.asarray(box) / 2, atol=0.05)


@pytest.mark.skipif(shutil.which("lmp") is None, reason="LAMMPS (lmp) is not installed")
def test_thermo_matches_lammps_on_its_scene(shared_data: Path) -> None:
    from cgvr.plasma.bench import lammps_check

    scene = shared_data.parent / "bench" / "plasma_lammps.in"
    if not scene.is_file():
        pytest.skip("../shared/bench/plasma_lammps.in is absent")
    # the standard scene's physics and input file on an 8x8x16 block (1024 charges), one process
    r = lammps_check(scene, steps=100, region=(8, 8, 16), procs=1)
    assert r is not None and r["n"] == 1024
    for k in (0, 100):
        ours, theirs = r["ours"][k], r["lammps"][k]
        assert ours["Temp"] == pytest.approx(theirs["Temp"], rel=1e-5)
        assert ours["TotEng"] == pytest.approx(theirs["TotEng"], rel=1e-5)
        # E_pair is a small sum of cancelling terms: compare on the scale of the total energy
        assert abs(ours["E_pair"] - theirs["E_pair"]) <= 1e-5 * abs(theirs["TotEng"])
    assert r["ours"][0]["E_pair"] == pytest.approx(r["lammps"][0]["E_pair"], rel=1e-5)
