"""fem_capsule.mesh: the gmsh box around a capsule (both variants), markers, curved geometry."""
import numpy as np
import pytest

from bim_capsule.geometry import CapsuleShape

pytestmark = pytest.mark.fem


def _dof_points_on(box, marker, dim):
    """Coordinates of the P2 nodes on the mesh entities of a marker (= geometry nodes for order 2)."""
    import dolfinx.fem
    from fem_capsule.compat import function_space, lagrange_element
    V = function_space(box.mesh, lagrange_element(box.mesh, 2))
    tags = box.facet_tags if dim == 2 else box.cell_tags
    dofs = dolfinx.fem.locate_dofs_topological(V, dim, tags.find(marker))
    return V.tabulate_dof_coordinates()[dofs]


def test_interface_mesh_of_a_curved_capsule_is_curved_and_tagged():
    from fem_capsule.mesh import INSIDE, MEMBRANE, OUTSIDE, WALLS, MeshParams, build_box_mesh
    from fem_capsule.surface import AnalyticSurface
    surf = AnalyticSurface(CapsuleShape("curved", 4.8, 0.36), alpha=np.pi / 6, beta=np.pi / 3)
    box = build_box_mesh(surf, MeshParams(L=4.0, h_s=0.15, h_far=1.5, curvature=20), variant="interface",
                         log=None)
    assert box.stats["geometry_order"] == 2 and box.stats["tetrahedra"] > 1000
    assert box.stats["quality_min"] > 0.05
    assert box.stats["inverted_cells"] == 0
    # every curved cell has a positive Jacobian at its nodes and centroid (dolfinx side)
    from fem_capsule.compat import geometry_dofmap
    from fem_capsule.evaluate import p2_basis
    X = box.mesh.geometry.x[geometry_dofmap(box.mesh)]
    ref = np.array([[0, 0, 0], [1, 0, 0], [0, 1, 0], [0, 0, 1], [0.25, 0.25, 0.25], [0.5, 0.5, 0], [0, 0.5, 0.5]])
    dets = np.array([np.linalg.det(np.einsum("nki,nkj->nij", X, p2_basis(np.tile(r, (len(X), 1)))[1])) for r in ref])
    assert (np.sign(dets) == np.sign(dets[4])).all()
    cells = {m: len(box.cell_tags.find(m)) for m in (OUTSIDE, INSIDE)}
    assert cells[OUTSIDE] > cells[INSIDE] > 100
    # the nodes on the membrane (vertices and edge midpoints) are on the exact surface, except
    # the few edges of cells that had to be straightened to keep every Jacobian positive
    x = _dof_points_on(box, MEMBRANE, 2)
    off = np.abs(surf.snap(x) - x).max(axis=1)
    assert (off > 1e-12).sum() == box.stats["capsule_nodes_off_surface"] <= 0.02 * len(x)
    assert off.max() < 0.02
    # and the wall nodes are on the box
    w = _dof_points_on(box, WALLS, 2)
    assert np.allclose(np.abs(w).max(axis=1), 4.0)
    # the inside cells fill the capsule: volume of the inside fluid vs the spheroid volume 4π a²/3
    import dolfinx.fem
    import ufl
    dx = ufl.Measure("dx", domain=box.mesh, subdomain_data=box.cell_tags)
    vol_in = dolfinx.fem.assemble_scalar(dolfinx.fem.form(1.0 * dx(INSIDE)))
    # curving keeps the volume; curved (P2) geometry gets it to O(h⁴) (flat tetrahedra: −1 %)
    assert vol_in == pytest.approx(4 * np.pi / 3 / 4.8 ** 2, rel=3e-4)
    vol_all = dolfinx.fem.assemble_scalar(dolfinx.fem.form(1.0 * dx))
    assert vol_all == pytest.approx(8.0 ** 3, rel=1e-8)


def test_hole_mesh_and_parameter_checks():
    from fem_capsule.mesh import MEMBRANE, MeshParams, build_box_mesh
    from fem_capsule.surface import AnalyticSurface
    surf = AnalyticSurface(CapsuleShape("sphere", 1.0))
    box = build_box_mesh(surf, MeshParams(L=3.0, h_s=0.3, h_far=1.0, order=1, curvature=0), variant="hole", log=None)
    assert box.stats["geometry_order"] == 1
    assert len(box.facet_tags.find(MEMBRANE)) == box.stats["capsule_triangles"]
    with pytest.raises(ValueError, match="fem.L"):
        build_box_mesh(surf, MeshParams(L=2.0, h_s=1.0, h_far=1.0), log=None)
    with pytest.raises(ValueError, match="fem.h_far"):
        MeshParams(h_s=0.5, h_far=0.2)
    with pytest.raises(ValueError, match="variant"):
        build_box_mesh(surf, MeshParams(L=3.0), variant="both", log=None)
