"""The optional [fem] table of a run configuration (TOML), validated into FemParams.

    [fem]
    L = 10.0            # box half-width (units of c)
    h_s = 0.05          # element size at the capsule (default: a/4, a the equatorial radius)
    h_far = 3.0         # largest element size (walls)
    grading = 0.25      # h = min(h_far, min(h_s, 2πR/N) + grading·d)
    order = 2           # geometry order (1 straight, 2 curved)
    curvature = 30      # N: elements per 2π radius of curvature R (0 = off)
    stl_level = 5       # icosphere level of the triangulation handed to gmsh
    solver = "mumps"    # or "minres", "gmres" (block preconditioner)
    factorization = "ldlt"  # or "lu" (mumps)
    rtol = 1e-10        # iterative solvers
    max_it = 5000
    box_correction = true   # rigid: Stokeslet + dipole far field on the walls
    far_field = "exact"     # velocity: exact single-layer wall data, or "none" (u = u∞)
    xdmf = true             # write the FEM fields for ParaView
    algorithm_2d = 5        # gmsh Mesh.Algorithm, Mesh.Algorithm3D
    algorithm_3d = 1

All keys are optional (the values above are the defaults, except h_s).
Errors name the key ("fem.h_s must be in …").
"""
from dataclasses import dataclass, field, fields

from .mesh import MeshParams
from .stokes import SolverParams

_NUM = (int, float)
FEM_KEYS = {
    "L": _NUM, "h_s": _NUM, "h_far": _NUM, "grading": _NUM, "order": int, "curvature": int,
    "algorithm_2d": int, "algorithm_3d": int,
    "solver": str, "factorization": str, "rtol": _NUM, "max_it": int,
    "stl_level": int, "box_correction": bool, "far_field": str, "xdmf": bool,
}
FAR_FIELDS = ("exact", "none")


@dataclass(frozen=True)
class FemParams:
    """Everything the [fem] table sets: mesh, linear solver and output options.

    stl_level      : icosphere level (3 … 7) of the fine analytic triangulation given to gmsh
    box_correction : rigid problem: Stokeslet + dipole far field on the walls (else u = u∞)
    far_field      : membrane velocity: "exact" single-layer wall data or "none" (u = u∞)
    xdmf           : write the FEM fields as XDMF
    """
    mesh: MeshParams = field(default_factory=MeshParams)
    solver: SolverParams = field(default_factory=SolverParams)
    stl_level: int = 5
    box_correction: bool = True
    far_field: str = "exact"
    xdmf: bool = True

    def __post_init__(self):
        if not (isinstance(self.stl_level, int) and 3 <= self.stl_level <= 7):
            raise ValueError(f"fem.stl_level must be an integer in [3, 7], got {self.stl_level!r}")
        if self.far_field not in FAR_FIELDS:
            raise ValueError(f"fem.far_field must be one of {FAR_FIELDS}, got {self.far_field!r}")


def parse_fem(table) -> FemParams:
    """Validate the raw [fem] table (dict or None) into FemParams; ValueError names fem.KEY."""
    table = dict(table or {})
    for key, value in table.items():
        if key not in FEM_KEYS:
            raise ValueError(f"unknown key fem.{key}; allowed: {sorted(FEM_KEYS)}")
        want = FEM_KEYS[key]
        if (want is not bool and isinstance(value, bool)) or not isinstance(value, want):
            raise ValueError(f"fem.{key} has the wrong type ({type(value).__name__}: {value!r})")
    mesh_keys = {f.name for f in fields(MeshParams)}
    solver_keys = {f.name for f in fields(SolverParams)}
    mesh = MeshParams(**{k: (float(v) if FEM_KEYS[k] is _NUM else v) for k, v in table.items() if k in mesh_keys})
    solver = SolverParams(**{k: (float(v) if FEM_KEYS[k] is _NUM else v) for k, v in table.items() if k in solver_keys})
    rest = {k: v for k, v in table.items() if k not in mesh_keys | solver_keys}
    return FemParams(mesh=mesh, solver=solver, **rest)


def fem_to_dict(p: FemParams) -> dict:
    """The resolved [fem] table (flat, TOML/JSON-ready)."""
    out = {f.name: getattr(p.mesh, f.name) for f in fields(MeshParams)}
    out.update({f.name: getattr(p.solver, f.name) for f in fields(SolverParams)})
    out.update(stl_level=p.stl_level, box_correction=p.box_correction, far_field=p.far_field, xdmf=p.xdmf)
    return out
