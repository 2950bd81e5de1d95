"""Problem (a): membrane velocity for a prescribed traction jump, against exact single layers.

Sphere (references.md): Δf = (3/2)U → u = U; Δf = 3 Ω×x → u = Ω×x; Δf = p n → u = 0.
Spheroid: the traction of a translating rigid ellipsoid, Δf = F/(4π a b²) (x₁²/a⁴ + ρ²/b⁴)^(−1/2)
with F = 6π XA U (axial) or 6π YA U (transverse), has the single layer u = U on the surface.
"""
import numpy as np
import pytest

from bim_capsule.geometry import CapsuleShape, build_rest_mesh
from fem_capsule.exact import prolate_resistance_functions

pytestmark = pytest.mark.fem

U = np.array([1.0, 0.3, -0.2])
OMEGA = np.array([0.2, -0.5, 1.0])
SPHERE_CASES = {
    "translate": (lambda x: np.broadcast_to(1.5 * U, x.shape).copy(), lambda x: np.broadcast_to(U, x.shape), U),
    "rotate": (lambda x: 3.0 * np.cross(OMEGA, x), lambda x: np.cross(OMEGA, x), OMEGA),
    "normal": (lambda x: 2.0 * x / np.linalg.norm(x, axis=1, keepdims=True), lambda x: 0 * x, np.array([2.0])),
}


def _problem(shape, **mesh):
    from fem_capsule.interface import MembraneProblem
    from fem_capsule.mesh import MeshParams, build_box_mesh
    from fem_capsule.surface import AnalyticSurface
    surf = AnalyticSurface(shape)
    box = build_box_mesh(surf, MeshParams(**mesh), variant="interface", log=None)
    return MembraneProblem(box, log=None), surf


def _ellipsoid_translation_traction(r, U):
    """Force density on the fluid of a rigid prolate spheroid (c = 1, b = 1/r, axis x̂) translating with U."""
    ex = prolate_resistance_functions(r)
    b = 1.0 / r
    F = 6 * np.pi * np.array([ex["XA"], ex["YA"], ex["YA"]]) * U       # force on the fluid
    return lambda x: np.outer((x[:, 0] ** 2 + (x[:, 1] ** 2 + x[:, 2] ** 2) / b ** 2 / b ** 2) ** -0.5,
                              F / (4 * np.pi * b * b))


def test_sphere_single_layer_cases_within_one_percent():
    shape = CapsuleShape("sphere", 1.0, level=3)
    prob, _ = _problem(shape, L=6.0, h_s=0.2, h_far=2.0, curvature=0)
    pts = build_rest_mesh(shape).x                 # the 642 BIM nodes, on the sphere
    for name, (traction, exact, scale) in SPHERE_CASES.items():
        res = prob.velocity(traction, pts)
        err = np.linalg.norm(res.velocity - exact(pts), axis=1).max() / np.linalg.norm(scale)
        if name == "normal":
            assert err < 2e-3, (name, err)       # references.md plain BIM level 3: 1.5e-4
        else:
            assert err < 0.01, (name, err)
        if name == "translate":                  # u∞ on the walls instead: O(a/L) box error
            box_err = np.linalg.norm(res.velocity_box - exact(pts), axis=1).max() / np.linalg.norm(U)
            assert box_err > 0.1
    prob.close()


def test_nodal_traction_interpolates_linear_fields():
    from fem_capsule.interface import nodal_traction
    from bim_capsule.geometry import icosphere
    x, faces = icosphere(2)
    A = np.array([[1.0, 2.0, 0.5], [0.0, -1.0, 3.0], [2.0, 0.0, 1.0]])
    f = nodal_traction(x, faces, x @ A.T)
    # points on the flat triangles (barycentric combinations): the interpolant is exact
    rng = np.random.default_rng(1)
    lam = rng.dirichlet([1, 1, 1], size=len(faces))
    q = np.einsum("fk,fkj->fj", lam, x[faces])
    assert np.allclose(f(q), q @ A.T, atol=1e-12)
    assert np.allclose(f(x), x @ A.T, atol=1e-12)


def test_spheroid_translation_traction_r2():
    shape = CapsuleShape("prolate", 2.0, level=3)
    prob, _ = _problem(shape, L=8.0, h_s=0.12, h_far=2.5, curvature=20)
    pts = build_rest_mesh(shape).x
    for Uvec in (np.array([1.0, 0.0, 0.0]), np.array([0.0, 1.0, 0.0])):
        res = prob.velocity(_ellipsoid_translation_traction(2.0, Uvec), pts, compare_box=False)
        err = np.linalg.norm(res.velocity - Uvec, axis=1).max()
        assert err < 0.01, err
    prob.close()


@pytest.mark.slow
def test_sphere_single_layer_fine_and_spheroid_r48():
    shape = CapsuleShape("sphere", 1.0, level=3)
    prob, _ = _problem(shape, L=8.0, h_s=0.1, h_far=2.0, curvature=0)
    pts = build_rest_mesh(shape).x
    for name, (traction, exact, scale) in SPHERE_CASES.items():
        res = prob.velocity(traction, pts, compare_box=False)
        err = np.linalg.norm(res.velocity - exact(pts), axis=1).max() / np.linalg.norm(scale)
        assert err < (5e-4 if name == "normal" else 3e-3), (name, err)
    prob.close()
    shape = CapsuleShape("prolate", 4.8, level=3)
    prob, _ = _problem(shape, L=8.0, h_s=0.06, h_far=2.5, curvature=30)
    pts = build_rest_mesh(shape).x
    for Uvec in (np.array([1.0, 0.0, 0.0]), np.array([0.0, 0.0, 1.0])):
        res = prob.velocity(_ellipsoid_translation_traction(4.8, Uvec), pts, compare_box=False)
        assert np.linalg.norm(res.velocity - Uvec, axis=1).max() < 0.01
    prob.close()
