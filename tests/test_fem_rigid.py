"""Problem (b): resistance of rigid bodies against the exact functions of references.md.

CI: a sphere and an inclined r = 2 spheroid on moderate meshes (the box correction and the
residual functionals must both be right to pass). Slow: r = 2 and 4.8 to 0.5 %, and the curved
capsule's refinement table (converged to 1 %).
"""
import numpy as np
import pytest

from bim_capsule.geometry import CapsuleShape
from fem_capsule.exact import prolate_resistance_functions

pytestmark = pytest.mark.fem
FUNCTIONS = ("XA", "YA", "XC", "YC", "YH", "B")


def _rigid(shape, alpha=0.0, beta=np.pi / 2, **mesh):
    from fem_capsule.mesh import MeshParams, build_box_mesh
    from fem_capsule.rigid import rigid_resistance
    from fem_capsule.surface import AnalyticSurface
    box = build_box_mesh(AnalyticSurface(shape, alpha, beta), MeshParams(**mesh), variant="hole", log=None)
    return rigid_resistance(box, log=None)


def _jeffery_spin(p, B):
    """Spin Ω of a free axisymmetric body with axis p in u∞ = (y, 0, 0): ω∞ + B p × (E·p)."""
    E = np.array([[0, 0.5, 0], [0.5, 0, 0], [0, 0, 0]])
    return np.array([0, 0, -0.5]) + B * np.cross(p, E @ p)


def test_sphere_resistance_and_box_correction():
    res = _rigid(CapsuleShape("sphere", 1.0), L=12.0, h_s=0.25, h_far=3.0, curvature=0)
    f = res.functions
    for k in ("XA", "YA", "XC", "YC"):
        assert f[k] == pytest.approx(1.0, abs=6e-3), k
    assert abs(f["YH"]) < 1e-3
    # without the far-field correction the drag is ~19 % too high in this box (O(a/L))
    assert res.raw["functions"]["XA"] > 1.1
    # the free sphere spins with the vorticity and does not translate
    assert np.allclose(res.free_spin, [0, 0, -0.5], atol=2e-3)
    assert np.abs(res.free_velocity).max() < 2e-3
    # symmetric resistance matrix (Lorentz reciprocity)
    R = res.resistance
    assert np.abs(R - R.T).max() < 1e-3 * np.abs(R).max()


def test_inclined_spheroid_r2_resistance_and_jeffery_spin():
    alpha, beta = 0.5, 0.3
    res = _rigid(CapsuleShape("prolate", 2.0), alpha, beta, L=10.0, h_s=0.12, h_far=3.0, curvature=0)
    exact = prolate_resistance_functions(2.0)
    for k in FUNCTIONS:
        assert res.functions[k] == pytest.approx(exact[k], rel=8e-3), k
    # the free spheroid turns as Jeffery says
    from bim_capsule.geometry import orientation_frame
    p = orientation_frame(alpha, beta)[:, 0]
    assert np.allclose(res.free_spin, _jeffery_spin(p, exact["B"]), atol=4e-3)
    assert np.abs(res.free_velocity).max() < 3e-3       # fore-aft symmetric: no drift


def test_iterative_solver_matches_direct():
    """MINRES with the block preconditioner (BoomerAMG, pressure mass) reproduces MUMPS."""
    from fem_capsule.mesh import MeshParams, build_box_mesh
    from fem_capsule.stokes import SolverParams, StokesBox
    from fem_capsule.surface import AnalyticSurface
    box = build_box_mesh(AnalyticSurface(CapsuleShape("prolate", 2.0)), MeshParams(L=3.0, h_s=0.4, h_far=1.0, curvature=0),
                         variant="hole", log=None)
    direct = StokesBox(box, SolverParams(), log=None)
    iterative = StokesBox(box, SolverParams(solver="minres", rtol=1e-9), log=None)
    E = np.array([[0.0, 1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 0.0]])
    for body, wall in ((lambda x: np.cross([0.0, 0.0, 1.0], x), None), (None, lambda x: x @ E.T)):
        u0 = direct.velocity(direct.solve(wall=wall, body=body)).x.array
        u1 = iterative.velocity(iterative.solve(wall=wall, body=body)).x.array
        assert np.abs(u1 - u0).max() < 1e-6 * np.abs(u0).max()
        assert 1 < iterative.last_iterations < 1000


RUN_DEFAULT = """
import json, sys, time
import numpy as np
from bim_capsule.geometry import CapsuleShape
from fem_capsule import AnalyticSurface, MeshParams, build_box_mesh, rigid_resistance
t0 = time.perf_counter()
box = build_box_mesh(AnalyticSurface(CapsuleShape("prolate", float(sys.argv[1]))), MeshParams(), log=None)
res = rigid_resistance(box, log=None)
print("RESULT", json.dumps({"functions": res.functions, "n_dofs": res.n_dofs,
      "seconds": time.perf_counter() - t0, "peak_memory_gb": res.stats["peak_memory_gb"]}))
"""


@pytest.mark.slow
@pytest.mark.parametrize("r", [2.0, 4.8])
def test_spheroid_resistance_to_half_a_percent(r):
    """The default mesh (L = 10, h_s = a/4, N = 30, h_far = 3): all six functions within 0.5 %,
    in a fresh process so that its time and peak memory are its own."""
    import json
    import subprocess
    import sys
    out = subprocess.run([sys.executable, "-c", RUN_DEFAULT, str(r)], capture_output=True, text=True, timeout=1800)
    assert out.returncode == 0, out.stderr[-3000:]
    res = json.loads([ln for ln in out.stdout.splitlines() if ln.startswith("RESULT ")][-1][7:])
    exact = prolate_resistance_functions(r)
    for k in FUNCTIONS:
        assert res["functions"][k] == pytest.approx(exact[k], rel=5e-3), k
    print(f"r = {r}: {res['n_dofs']} DOFs, {res['seconds']:.1f} s, peak memory {res['peak_memory_gb']:.2f} GB")
    assert res["peak_memory_gb"] < 10.0


@pytest.mark.slow
def test_curved_capsule_resistance_converges():
    """Refinement table of the curved capsule (r = 4.8, K = 0.36): the last two meshes agree to 1 %."""
    shape = CapsuleShape("curved", 4.8, 0.36)
    rows = []
    for f, curvature in ((0.4, 15), (0.3, 22), (0.22, 30)):
        res = _rigid(shape, L=10.0, h_s=f / 4.8, h_far=3.0, curvature=curvature)
        diag = np.concatenate([np.diag(res.resistance), [res.free_spin[2], res.free_velocity[1]]])
        rows.append(diag)
    rows = np.array(rows)
    scale = np.abs(rows[-1, :6])
    change = np.abs(rows[-1, :6] - rows[-2, :6]) / scale
    assert change.max() < 0.01, change
    assert abs(rows[-1, 6] - rows[-2, 6]) < 0.01 * 0.5
