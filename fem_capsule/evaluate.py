"""Point values of P2 vector fields on (curved) tet10 meshes, computed here rather than by dolfinx.

Why: membrane points lie on the curved interface, on the face between two cells; dolfinx 0.9's
Newton pull-back then sometimes fails or lands on a wrong preimage of the quadratic cell map
(values off by per cents), and 0.5's GJK collision test can fail there. Here the pull-back of
x(X) = Σ_k φ_k(X) x_k starts from the straight tetrahedron's barycentric coordinates, the
candidate cell whose curved reference point is most inside wins, and u(X) = Σ_k φ_k(X) u_k.

P2 Lagrange on the reference tetrahedron (basix numbering, shared by the geometry and the
velocity space): vertices λ_i(2λ_i − 1), edges (2,3), (1,3), (1,2), (0,3), (0,2), (0,1): 4λ_iλ_j,
λ = (1 − X − Y − Z, X, Y, Z). Lengths in units of c.
"""
import numpy as np
from mpi4py import MPI

from .compat import bounding_box_tree, candidate_cells, geometry_dofmap

EDGES = ((2, 3), (1, 3), (1, 2), (0, 3), (0, 2), (0, 1))
DLAMBDA = np.array([[-1.0, -1.0, -1.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]])


def p2_basis(X):
    """P2 basis values (N, 10) and reference gradients (N, 10, 3) at reference points X (N, 3)."""
    lam = np.column_stack([1.0 - X.sum(axis=1), X])
    phi = np.empty((len(X), 10))
    dphi = np.empty((len(X), 10, 3))
    for i in range(4):
        phi[:, i] = lam[:, i] * (2 * lam[:, i] - 1)
        dphi[:, i] = (4 * lam[:, i] - 1)[:, None] * DLAMBDA[i]
    for e, (i, j) in enumerate(EDGES):
        phi[:, 4 + e] = 4 * lam[:, i] * lam[:, j]
        dphi[:, 4 + e] = 4 * (lam[:, i, None] * DLAMBDA[j] + lam[:, j, None] * DLAMBDA[i])
    return phi, dphi


def pull_back(nodes, p, iterations=12):
    """Reference points X (N, 3) with x(X) = p for cells of nodes (N, n, 3) (n = 4 or 10), and
    the residual |x(X) − p| (N,) (Newton from the straight tetrahedron's barycentric point)."""
    v = nodes[:, :4]
    J0 = np.transpose(v[:, 1:] - v[:, :1], (0, 2, 1))
    X = np.linalg.solve(J0, (p - v[:, 0])[:, :, None])[:, :, 0]
    if nodes.shape[1] == 4:
        return X, np.zeros(len(X))
    with np.errstate(all="ignore"):
        for _ in range(iterations):
            phi, dphi = p2_basis(X)
            r = np.einsum("nk,nki->ni", phi, nodes) - p
            J = np.einsum("nki,nkj->nij", nodes, dphi)
            bad = ~np.isfinite(np.linalg.cond(J))
            J[bad] = np.eye(3)
            X = X - np.linalg.solve(J, r[:, :, None])[:, :, 0]
        phi, _ = p2_basis(X)
        res = np.linalg.norm(np.einsum("nk,nki->ni", phi, nodes) - p, axis=1)
    res[~np.isfinite(res)] = np.inf
    return X, res


def locate(mesh, points):
    """(cells (N,), reference points (N, 3), score (N,)) of the local cell that best holds each point.

    score = the smallest barycentric coordinate of the reference point (≥ 0 inside); −inf and
    cell −1 where no local cell comes near.
    """
    tdim = mesh.topology.dim
    n_local = mesh.topology.index_map(tdim).size_local
    dm = geometry_dofmap(mesh)
    x = mesh.geometry.x
    bulge = 0.0                            # how far curved cells reach past their vertices' boxes
    if dm.shape[1] == 10:
        mids = 0.5 * (x[dm[:, [i for i, _ in EDGES]]] + x[dm[:, [j for _, j in EDGES]]])
        bulge = float(np.abs(x[dm[:, 4:]] - mids).max(initial=0.0))
    cand = candidate_cells(bounding_box_tree(mesh, tdim, padding=2.0 * bulge + 1e-12), points)
    pp = np.repeat(np.arange(len(points)), np.diff(cand.offsets))
    pc = np.asarray(cand.array)
    keep = pc < n_local
    pp, pc = pp[keep], pc[keep]
    nodes = x[dm[pc]]
    X, res = pull_back(nodes, points[pp])
    size = np.linalg.norm(nodes[:, 1] - nodes[:, 0], axis=1)
    score = np.minimum(1.0 - X.sum(axis=1), X.min(axis=1))
    score[~np.isfinite(score) | (res > 1e-10 * size)] = -np.inf       # Newton did not converge
    best = np.full(len(points), -np.inf)
    np.maximum.at(best, pp, score)
    cells = np.full(len(points), -1, dtype=np.int32)
    Xbest = np.zeros((len(points), 3))
    win = (score >= best[pp]) & np.isfinite(score)
    cells[pp[win]] = pc[win]
    Xbest[pp[win]] = X[win]
    return cells, Xbest, best


def evaluate(u, points, comm=MPI.COMM_WORLD, tolerance=0.05):
    """Values (N, 3) of a P2 vector Function u at points (N, 3); every rank gets all of them.

    A point belongs to the cell whose curved reference point is most inside (on an interface
    either side will do: u is continuous). A point on the exact surface may sit O(h³) outside
    the curved cells (barycentric ≈ −10⁻³): the cell's polynomial is then extrapolated that far.
    NaN where no cell holds the point within `tolerance` (reference coordinates). With MPI the
    rank with the best cell evaluates the point.
    """
    V = u.function_space
    mesh = V.mesh
    points = np.ascontiguousarray(points, dtype=np.float64)
    cells, X, score = locate(mesh, points)
    if comm.size > 1:
        top = score.copy()
        comm.Allreduce(MPI.IN_PLACE, top, op=MPI.MAX)
        owner = np.where((cells >= 0) & (score >= top), comm.rank, comm.size).astype(np.int64)
        comm.Allreduce(MPI.IN_PLACE, owner, op=MPI.MIN)
        cells[owner != comm.rank] = -1
    ok = (cells >= 0) & (score >= -tolerance)
    vals = np.zeros((len(points), 3))
    if ok.any():
        dofs = np.array([V.dofmap.cell_dofs(c) for c in cells[ok]])           # (M, 10) blocks
        phi, _ = p2_basis(X[ok])
        uu = u.x.array.reshape(-1, 3)[dofs]                                    # (M, 10, 3)
        vals[ok] = np.einsum("mk,mki->mi", phi, uu)
    found = ok.astype(float)
    if comm.size > 1:
        comm.Allreduce(MPI.IN_PLACE, vals, op=MPI.SUM)
        comm.Allreduce(MPI.IN_PLACE, found, op=MPI.SUM)
    vals[found < 0.5] = np.nan
    return vals
