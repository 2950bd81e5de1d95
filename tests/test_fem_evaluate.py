"""fem_capsule.evaluate: point values of P2 fields on curved meshes (our own pull-back)."""
import numpy as np
import pytest

from bim_capsule.geometry import CapsuleShape, build_rest_mesh

pytestmark = pytest.mark.fem


def test_point_values_on_the_curved_interface_and_in_the_volume():
    import dolfinx.fem
    from fem_capsule.compat import function_space, lagrange_element
    from fem_capsule.evaluate import evaluate, p2_basis
    from fem_capsule.mesh import MeshParams, build_box_mesh
    from fem_capsule.surface import AnalyticSurface
    # P2 basis: partition of unity, nodal at the vertices and edge midpoints
    X = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [0, 0.5, 0.5], [0.5, 0, 0.5],
                  [0.5, 0.5, 0], [0, 0, 0.5], [0, 0.5, 0], [0.5, 0, 0]], dtype=float)
    phi, dphi = p2_basis(X)
    assert np.allclose(phi, np.eye(10)) and np.allclose(dphi.sum(axis=1), 0)
    shape = CapsuleShape("sphere", 1.0, level=3)
    box = build_box_mesh(AnalyticSurface(shape), MeshParams(L=3.0, h_s=0.3, h_far=1.0, curvature=0),
                         variant="interface", log=None)
    V = function_space(box.mesh, lagrange_element(box.mesh, 2, (3,)))
    u = dolfinx.fem.Function(V)
    u.interpolate(lambda x: np.vstack([x[0], 2 * x[1] - x[2], 1.0 + 0 * x[0]]))   # linear: exact
    pts = build_rest_mesh(shape).x                                                  # on the interface
    rng = np.random.default_rng(2)
    vol = rng.uniform(-2.9, 2.9, size=(200, 3))
    for P in (pts, vol):
        v = evaluate(u, P)
        assert np.allclose(v, np.column_stack([P[:, 0], 2 * P[:, 1] - P[:, 2], np.ones(len(P))]), atol=1e-10)
    assert np.isnan(evaluate(u, np.array([[5.0, 0.0, 0.0]]))).all()                  # outside the box
