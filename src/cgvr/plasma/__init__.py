"""cgvr.plasma — charged-particle plasma ball (Lyes & Hawick, paper 04).

Spatially hashed Coulomb particles in a spherical container or a periodic box (§2, Algorithm 1)
on the CPU with Numba — Algorithm 1 as written and a Verlet neighbour-list fast path —, an O(N²)
reference, and the paper's four renderings (§3) as a CPU splatting renderer.
"""

from cgvr.plasma.nlist import NeighborList, neighbor_forces, step_nlist
from cgvr.plasma.render import METHODS, Camera, render
from cgvr.plasma.sim import (
    ALGORITHMS,
    PlasmaParams,
    PlasmaState,
    SimulationDiverged,
    brute_force_forces,
    compute_forces,
    compute_forces_full,
    init_plasma,
    kinetic_energy,
    maxwell_boltzmann_fit,
    maxwell_boltzmann_pdf,
    speeds,
    step,
    total_energy,
)

__all__ = [
    "ALGORITHMS",
    "METHODS",
    "Camera",
    "NeighborList",
    "PlasmaParams",
    "PlasmaState",
    "SimulationDiverged",
    "brute_force_forces",
    "compute_forces",
    "compute_forces_full",
    "init_plasma",
    "kinetic_energy",
    "maxwell_boltzmann_fit",
    "maxwell_boltzmann_pdf",
    "neighbor_forces",
    "render",
    "speeds",
    "step",
    "step_nlist",
    "total_energy",
]
