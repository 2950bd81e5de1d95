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
from scipy.linalg.blas import dgemm
from numba import njit, prange

from ..geometry.metrics import cross_matrices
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


_PATTERNS = {}


def _fd_pattern(colors, support, n):
    """The coloured-difference pattern of (colors, support), built once per pair of arrays:
    gather = [(perturbed nodes, direction, row nodes)], and the CSR structure (indices, indptr)
    with the permutation from the gathered values' order to CSR order."""
    key = (id(colors), id(support))
    hit = _PATTERNS.get(key)
    if hit is not None and hit[0] is colors and hit[1] is support:
        return hit[2]
    sup = support.tocsc()
    # the (row, column) pattern: for perturbed node j and direction d, rows 3i..3i+2, i ∈ sup(j)
    rows, cols, gather = [], [], []
    for c in range(int(colors.max()) + 1):
        nodes = np.flatnonzero(colors == c)
        for d in range(3):
            for j in nodes:
                ii = sup.indices[sup.indptr[j]:sup.indptr[j + 1]]
                rows.append((3 * ii[:, None] + np.arange(3)).ravel())
                cols.append(np.full(3 * len(ii), 3 * j + d))
            gather.append((nodes, d, np.concatenate([sup.indices[sup.indptr[j]:sup.indptr[j + 1]]
                                                     for j in nodes])))
    rows, cols = np.concatenate(rows), np.concatenate(cols)
    order = sp.csr_matrix((np.arange(1.0, len(rows) + 1.0), (rows, cols)), shape=(3 * n, 3 * n))
    pattern = (gather, order.data.astype(np.int64) - 1, order.indices, order.indptr)
    if len(_PATTERNS) > 8:
        _PATTERNS.clear()
    _PATTERNS[key] = (colors, support, pattern)
    return pattern


def force_jacobian(force, x, colors, support, eps=1e-7):
    """Sparse ∂F/∂x (3N × 3N, CSR) of local nodal force functions by coloured forward differences.

    force: callable (N, 3) → (N, 3), or → a tuple of (N, 3) arrays (then a tuple of matrices is
    returned); F_i must depend only on the nodes of `support`'s column i. x: (N, 3) positions
    (units c); eps: difference step (units c).
    """
    n = len(x)
    f0 = force(x)
    single = not isinstance(f0, tuple)
    f0 = (f0,) if single else f0
    gather, perm, indices, indptr = _fd_pattern(colors, support, n)
    vals = [[] for _ in f0]
    for nodes, d, ii in gather:
        xp = x.copy()
        xp[nodes, d] += eps
        fp = force(xp)
        fp = (fp,) if single else fp
        # each row node i belongs to exactly one perturbed node j of this colour
        for v, a, b in zip(vals, fp, f0):
            v.append(((a[ii] - b[ii]) / eps).ravel())
    mats = tuple(sp.csr_matrix((np.concatenate(v)[perm], indices.copy(), indptr.copy()),
                               shape=(3 * n, 3 * n)) for v in vals)
    return mats[0] if single else mats


def rigid_mode_projector(x, w):
    """Factors (U (3N × 6), V (6 × 3N)) of the balance map Π F = U V F.

    Π F_i = w_i (a + b × r_i), a = Σ F / Σ w, b = Jm⁻¹ Σ r × F, r = x − x_c (x_c the w-weighted
    centroid, Jm = Σ w (|r|² I − r rᵀ)): the rigid-body traction that the membrane's bending
    balance (bending.remove_rigid_modes) subtracts; F − ΠF has zero net force and torque.
    """
    n = len(x)
    xc = (w[:, None] * x).sum(0) / w.sum()
    r = x - xc
    Jm = np.einsum("i,ij,ik->jk", w, r, r)
    Jm = np.trace(Jm) * np.eye(3) - Jm
    cross = cross_matrices(r)                          # [r_i]× v = r_i × v
    U = np.zeros((n, 3, 6))
    U[:, :, :3] = w[:, None, None] * np.eye(3)
    U[:, :, 3:] = -w[:, None, None] * cross          # w_i b × r_i = −w_i [r_i]× b
    V = np.zeros((6, n, 3))
    V[:3] = np.eye(3)[:, None, :] / w.sum()
    V[3:] = np.einsum("ab,nbc->anc", np.linalg.inv(Jm), cross)
    return U.reshape(3 * n, 6), V.reshape(6, 3 * n)


#: rows of D per block of dense_times_sparse: a block of Dᵀ and its product (N × ROW_BLOCK each, 4 MB
#: at level 4) stay in cache while every nonzero of K passes over them
ROW_BLOCK = 64


@njit(cache=True, parallel=True)
def _dense_times_csr(D, indptr, indices, data, ncols, block):
    """D K (C-contiguous) for dense D (n × m) and CSR K (m × ncols): per block of ``block`` rows of D,
    row c of (D K)ᵀ is Σ_{(r, c) ∈ K} K_rc · (row r of Dᵀ), contiguous AXPYs of length ``block`` on a
    block that stays in cache; blocks in parallel. Each entry sums its terms in CSR order."""
    n, m = D.shape
    nblocks = (n + block - 1) // block
    out = np.empty((n, ncols))
    for ib in prange(nblocks):
        i0 = ib * block
        b = min(n, i0 + block) - i0
        DT = np.empty((m, b))
        for i in range(b):
            for r in range(m):
                DT[r, i] = D[i0 + i, r]
        acc = np.zeros((ncols, b))
        for r in range(m):
            for k in range(indptr[r], indptr[r + 1]):
                c = indices[k]
                v = data[k]
                for j in range(b):
                    acc[c, j] += v * DT[r, j]
        for i in range(b):
            for c in range(ncols):
                out[i0 + i, c] = acc[c, i]
    return out


def dense_times_sparse(D, K):
    """D · K (dense, C-contiguous) for dense D (n × m) and sparse K (m × p); O(n·nnz(K))."""
    K = sp.csr_matrix(K)
    return _dense_times_csr(np.ascontiguousarray(D, dtype=np.float64), K.indptr.astype(np.int64),
                            K.indices.astype(np.int64), K.data.astype(np.float64), K.shape[1],
                            ROW_BLOCK)


def velocity_jacobian(model, x, colors, support, scheme=None):
    """Dense approximate Jacobian J = ∇u∞ ⊗ I + D(x)·∂F/∂x (3N × 3N) of model.velocity at x.

    ``scheme``: regular quadrature rules of the mobility D (single_layer.mobility_matrix; the
    implicit integrator passes the cheaper JACOBIAN_SCHEME: J is an approximation anyway)."""
    return CapsuleJacobian(model, colors, support, scheme)(x)


def rotate_blocks(D, R):
    """P D Pᵀ for P = blockdiag(R, …, R): every 3×3 block D_ij → R D_ij Rᵀ (D (3N, 3N), R (3, 3)
    a rotation); a new array. The mobility of a capsule turned rigidly by R (a rigid turn maps
    the single-layer operator this way), from D at the old orientation."""
    n = D.shape[0] // 3
    A = np.matmul(R, D.reshape(n, 3, 3 * n))                  # R D_i· per block row
    return (A.reshape(-1, 3) @ R.T).reshape(3 * n, 3 * n)     # · Rᵀ per block column


class CapsuleJacobian:
    """The implicit integrator's Jacobian of a CapsuleModel: ``J(x)`` builds it in full
    (velocity_jacobian); with ``keep_mobility`` it keeps the mobility D of that build, so that
    ``J.partial(x)`` re-assembles J at x from D rotated with the body (rotate_blocks, the best-fit
    rotation since the build) and new force Jacobians: the part of an old J that goes stale first
    (README "Time integration"), without the mobility, most of a build at levels 3–4."""

    def __init__(self, model, colors, support, scheme=None, keep_mobility=False):
        self.model, self.colors, self.support, self.scheme = model, colors, support, scheme
        self.keep_mobility = bool(keep_mobility)
        self.D = self.xD = None

    def _forces(self, x):
        return force_jacobian(self.model.membrane.local_force_parts, x, self.colors, self.support)

    def __call__(self, x):
        """J at x (dense 3N × 3N), built in full."""
        K_in, K_b = self._forces(x)
        D = self.model.disturbance_matrix(x, scheme=self.scheme)
        if self.keep_mobility:
            self.D, self.xD = D, np.array(x, dtype=float)
        return assemble_jacobian(self.model, x, D, K_in, K_b)

    def has_mobility(self):
        """Is there a kept mobility for ``partial``?"""
        return self.D is not None

    def partial(self, x):
        """J at x from the kept mobility (rotated with the body) and new force Jacobians."""
        from .rosenbrock import best_rotation
        D = rotate_blocks(self.D, best_rotation(self.xD, x))
        return assemble_jacobian(self.model, x, D, *self._forces(x))

    def state(self):
        """The kept mobility and the positions it was built at (for an exact resume), or {}."""
        return {} if self.D is None else {"D": self.D, "xD": self.xD}

    def restore(self, s):
        """Take a state() back; without "D" the next build is in full."""
        self.D = np.array(s["D"]) if "D" in s else None
        self.xD = np.array(s["xD"]) if "D" in s else None


def assemble_jacobian(model, x, D, K_in, K_b):
    """J = ∇u∞ ⊗ I + D·(K_in + (I − Π) K_b) (dense 3N × 3N) from the disturbance mobility D
    (3N × 3N, (c γ̇) per force unit: model.disturbance_matrix) and the sparse in-plane and bending
    force Jacobians at x (force_jacobian of membrane.local_force_parts); Π is the bending
    balance's rigid-mode projector at x, where the membrane applies the balance."""
    from ..stokes.shear_flow import GRADIENT as SHEAR_GRADIENT
    n = len(x)
    mem = model.membrane
    J = dense_times_sparse(D, K_in + K_b)             # D·K with K sparse: O(N·nnz), not O(N³)
    if mem.balance_bending and mem.params.kappa_b > 0:
        from ..geometry.curvature import mixed_voronoi_areas
        U, V = rigid_mode_projector(x, mixed_voronoi_areas(x, model.faces))
        # D (I − Π) K_b, Π = U V: J −= (D U)(K_bᵀ Vᵀ)ᵀ as a rank-6 update in place (no N² temporary)
        Jt = dgemm(-1.0, np.asarray(K_b.T @ V.T), D @ U, beta=1.0, c=J.T, trans_b=True,
                   overwrite_c=True)
        if not np.shares_memory(Jt, J):
            J = np.ascontiguousarray(Jt.T)
    idx = np.arange(n)
    for a in range(3):
        for b in range(3):
            if SHEAR_GRADIENT[a, b]:
                J[3 * idx + a, 3 * idx + b] += SHEAR_GRADIENT[a, b]
    return J
