"""Helpers shared by the plasma tests: relative error, and the energy drift of an undamped run."""

from __future__ import annotations

import numpy as np

from cgvr.plasma import PlasmaParams, PlasmaState, step, total_energy


def rel_err(f: np.ndarray, ref: np.ndarray) -> float:
    """Largest absolute difference on the scale of the reference's largest entry."""
    return float(np.abs(f - ref).max() / max(np.abs(ref).max(), 1e-300))


def energy_drift(
    state: PlasmaState, params: PlasmaParams, steps: int, every: int, algorithm: str = "cells"
) -> tuple[float, float]:
    """Run ``steps`` steps; return the initial total energy and the largest |E − E₀| seen,
    sampled every ``every`` steps (velocity Verlet conserves energy when damping is off)."""
    e0 = total_energy(state)
    worst = 0.0
    for i in range(steps):
        step(state, params, algorithm=algorithm)
        if i % every == 0:
            worst = max(worst, abs(total_energy(state) - e0))
    return e0, worst
