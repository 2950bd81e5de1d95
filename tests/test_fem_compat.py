"""Smoke test of fem_capsule.compat (the only place where dolfinx 0.5 and 0.9 differ)."""
import numpy as np
import pytest

pytestmark = pytest.mark.fem


def test_compat_spaces_vectors_and_point_location():
    import ufl
    import dolfinx.fem
    import dolfinx.mesh
    from mpi4py import MPI

    from fem_capsule import compat

    mesh = dolfinx.mesh.create_unit_cube(MPI.COMM_WORLD, 3, 3, 3)
    P2 = compat.lagrange_element(mesh, 2, (3,))
    P1 = compat.lagrange_element(mesh, 1)
    W = compat.function_space(mesh, compat.mixed_element([P2, P1]))
    V, _ = W.sub(0).collapse()
    assert V.dofmap.index_map_bs == 3
    # a quadratic field is represented exactly by P2 and evaluated exactly at points
    u = dolfinx.fem.Function(V)
    u.interpolate(lambda x: np.vstack([x[0] ** 2, x[1] * x[2], 1.0 + 0 * x[0]]))
    vec = compat.petsc_vector(u)
    assert vec.getSize() == 3 * V.dofmap.index_map.size_global
    pts = np.array([[0.31, 0.52, 0.77], [0.9, 0.1, 0.45]])
    tree = compat.bounding_box_tree(mesh, 3)
    cand = compat.candidate_cells(tree, pts)
    dm = compat.geometry_dofmap(mesh)
    assert dm.shape[1] == 4
    for i, p in enumerate(pts):
        cells = cand.links(i)
        assert len(cells) > 0
        # pick the containing tetrahedron by barycentric coordinates
        for c in cells:
            v = mesh.geometry.x[dm[c]]
            lam = np.linalg.solve((v[1:] - v[0]).T, p - v[0])
            if lam.min() >= -1e-12 and lam.sum() <= 1 + 1e-12:
                val = np.reshape(u.eval(p[None, :], np.array([c], dtype=np.int32)), (3,))
                assert np.allclose(val, [p[0] ** 2, p[1] * p[2], 1.0]), (val, p)
                break
        else:
            pytest.fail("no containing cell found")
    # the mixed space assembles a Stokes form
    (w, q), (v, r) = ufl.TrialFunctions(W), ufl.TestFunctions(W)
    a = dolfinx.fem.form((ufl.inner(ufl.grad(w), ufl.grad(v)) - q * ufl.div(v) - r * ufl.div(w)) * ufl.dx)
    import dolfinx.fem.petsc
    A = dolfinx.fem.petsc.assemble_matrix(a)
    A.assemble()
    assert A.getSize()[0] == W.dofmap.index_map.size_global * W.dofmap.index_map_bs
    assert compat.DOLFINX_VERSION >= (0, 5)
