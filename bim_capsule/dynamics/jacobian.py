"""Jacobian of the capsule's velocity field, J = ∂u/∂x, for the stiff integrator.

    J ≈ ∇u∞ ⊗ I_N + D(x) · ∂F/∂x

D(x) is the dense single-layer mobility divided by Ca and by the nodal areas (u − u∞ = D·F),
∂F/∂x the sparse membrane-force Jacobian. The geometric dependence of D on x (∂D/∂x·F) is
left out: the stiffness is the membrane's elastic relaxation, which D·∂F/∂x carries, and the
Rosenbrock-W integrator keeps its order with any approximate Jacobian.

∂F/∂x is built by forward differences on a graph colouring: the nodal force at node i depends
on the nodes within two edges of i (bending: Laplace–Beltrami of H), so nodes more than four
edges apart can be perturbed together.
"""
import numpy as np
import scipy.sparse as sp

from ..geometry.topology import edges


def distance_coloring(faces, n_nodes, distance=4):
    """Greedy colouring of the nodes such that nodes ≤ `distance` edges apart differ in colour.

    Returns (colors (N,) int array, support): support is the boolean sparse pattern (N × N) of the
    nodes within distance/2 edges (the force-dependence stencil).
    """
    e = edges(faces)
    A = sp.coo_matrix((np.ones(2 * len(e)), (np.r_[e[:, 0], e[:, 1]], np.r_[e[:, 1], e[:, 0]])),
                      shape=(n_nodes, n_nodes)).tocsr() + sp.identity(n_nodes, format="csr")
    half = A.copy()
    for _ in range(distance // 2 - 1):
        half = (half @ A).astype(bool).astype(float)
    conflict = (half @ half).astype(bool).tocsr()
    colors = -np.ones(n_nodes, dtype=np.int64)
    for i in range(n_nodes):
        used = set(colors[conflict.indices[conflict.indptr[i]:conflict.indptr[i + 1]]])
        c = 0
        while c in used:
            c += 1
        colors[i] = c
    return colors, half.astype(bool).tocsr()


def force_jacobian(force, x, colors, support, eps=1e-7):
    """Sparse ∂F/∂x (3N × 3N, CSR) of a nodal force function F(x) by coloured forward differences.

    force: callable (N, 3) → (N, 3); x: (N, 3) positions (units c); eps: difference step (units c).
    """
    n = len(x)
    f0 = force(x)
    rows, cols, vals = [], [], []
    sup = support.tocsc()
    for c in range(int(colors.max()) + 1):
        nodes = np.flatnonzero(colors == c)
        for d in range(3):
            xp = x.copy()
            xp[nodes, d] += eps
            df = (force(xp) - f0) / eps
            # each row node i belongs to exactly one perturbed node j of this colour
            for j in nodes:
                ii = sup.indices[sup.indptr[j]:sup.indptr[j + 1]]
                rows.append((3 * ii[:, None] + np.arange(3)).ravel())
                cols.append(np.full(3 * len(ii), 3 * j + d))
                vals.append(df[ii].ravel())
    return sp.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                         shape=(3 * n, 3 * n))


def velocity_jacobian(model, x, colors, support):
    """Dense approximate Jacobian J = ∇u∞ ⊗ I + D(x)·∂F/∂x (3N × 3N) of model.velocity at x."""
    from .model import SHEAR_GRADIENT
    n = len(x)
    K = force_jacobian(model.membrane.forces, x, colors, support)
    D = model.disturbance_matrix(x)
    J = (K.T @ D.T).T if K.nnz < 0.05 * K.shape[0] ** 2 else D @ K.toarray()
    J = np.ascontiguousarray(J)
    idx = np.arange(n)
    for a in range(3):
        for b in range(3):
            if SHEAR_GRADIENT[a, b]:
                J[3 * idx + a, 3 * idx + b] += SHEAR_GRADIENT[a, b]
    return J
