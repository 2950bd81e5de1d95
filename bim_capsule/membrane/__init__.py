"""Membrane mechanics (physics.md, "Membrane mechanics"): constitutive laws, in-plane forces on
flat triangles (Charrier et al. 1989), bending forces with Meyer et al. (2002) operators.

Nondimensional units: lengths in c, forces in G c (G = 1), energies in G c², κ_b = K_B/(c² G).
Nodal forces are the forces the membrane exerts on the fluid (−δE/δx for the in-plane part).
"""
from .bending_energy import DegenerateGeometry
from .forces import Membrane, MembraneParams
from .laws import NeoHookeanLaw, SkalakLaw, principal_tensions

__all__ = ["DegenerateGeometry", "Membrane", "MembraneParams", "SkalakLaw", "NeoHookeanLaw", "principal_tensions"]
