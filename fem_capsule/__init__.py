"""fem_capsule: the independent finite-element (dolfinx, Taylor–Hood) Stokes reference.

Nondimensional units throughout: lengths in c (the polar semi-axis), viscosity 1, shear rate 1.

    from fem_capsule import AnalyticSurface, MeshParams, build_box_mesh, rigid_resistance
    box = build_box_mesh(AnalyticSurface(CapsuleShape("prolate", 4.8)), MeshParams(), "hole")
    res = rigid_resistance(box)            # res.functions["XA"], res.free_spin, …

Modules (one idea each): compat (dolfinx 0.5/0.9 differences), surface (analytic capsule
surface, snapping), mesh (gmsh box, both variants), stokes (Taylor–Hood forms and solvers),
farfield (Stokeslet/dipole wall data), rigid (problem (b)), interface (problem (a)),
exact (spheroid resistance functions), config ([fem] table), output (JSON/HDF5/XDMF), cli.
Names are imported lazily, so that `import fem_capsule` does not load dolfinx.
"""
import importlib

_API = {
    "AnalyticSurface": "surface", "TriangulatedSurface": "surface",
    "MappedSurface": "surface",
    "MeshParams": "mesh", "BoxMesh": "mesh", "build_box_mesh": "mesh",
    "SolverParams": "stokes", "StokesBox": "stokes", "peak_memory_gb": "stokes",
    "rigid_resistance": "rigid", "RigidResult": "rigid", "resistance_functions": "rigid",
    "free_motion": "rigid", "free_motion_at": "rigid", "rotate_resistance": "rigid",
    "MembraneProblem": "interface", "membrane_velocity": "interface", "nodal_traction": "interface",
    "shear_flow": "interface", "fluid_at_rest": "interface",
    "prolate_resistance_functions": "exact",
    "FemParams": "config", "parse_fem": "config",
}

__all__ = sorted(_API)


def __getattr__(name):
    if name in _API:
        return getattr(importlib.import_module(f".{_API[name]}", __name__), name)
    raise AttributeError(f"module 'fem_capsule' has no attribute {name!r}")
