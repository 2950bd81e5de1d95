"""Far field of a force distribution in unbounded Stokes flow (μ = 1), used as wall data.

Disturbance of a force density f (on the fluid) spread over a surface near the origin:

    u'(x) = 1/(8π) ∫ G(x − y)·f(y) dS_y,   G_ij(r) = δ_ij/|r| + r_i r_j/|r|³          (Stokeslet)
          = 1/(8π) [ G_ij(x) F_j − ∂_k G_ij(x) D_jk ] + O(|x|⁻³)                   (multipoles)

with F = ∫ f dS (force) and D_jk = ∫ f_j y_k dS (force dipole: stresslet, rotlet and an
isotropic part that carries no flow). For a rigid body this is exact outside the body (the
double layer of a rigid-body velocity vanishes there); for a λ = 1 membrane it is the whole
disturbance. Imposing u∞ + u' on the walls of the box instead of u∞ removes the O(a/L) and
O((a/L)²) box errors; what is left is O((a/L)³). Lengths in units of c.
"""
import numpy as np

N_MOMENTS = 12       # F (3) then D_jk (9, row-major j, k)


def stokeslet(x):
    """G(x) (N, 3, 3) at points x (N, 3) (no 1/8π)."""
    r = np.linalg.norm(x, axis=1)[:, None, None]
    return np.eye(3)[None] / r + x[:, :, None] * x[:, None, :] / r ** 3


def stokeslet_gradient(x):
    """∂_k G_ij(x) as an (N, 3, 3, 3) array [n, i, j, k] at points x (N, 3)."""
    r = np.linalg.norm(x, axis=1)
    d = np.eye(3)
    xi = x[:, :, None, None]
    xj = x[:, None, :, None]
    xk = x[:, None, None, :]
    r3 = r[:, None, None, None] ** 3
    r5 = r[:, None, None, None] ** 5
    return (-d[None, :, :, None] * xk + d[None, :, None, :] * xj + d[None, None, :, :] * xi) / r3 \
        - 3.0 * xi * xj * xk / r5


def multipole_velocity(x, F, D):
    """u'(x) (N, 3) of the force F (3,) and dipole D (3, 3) on the fluid: 1/(8π)[G·F − ∂G:D]."""
    x = np.asarray(x, dtype=float)
    u = np.einsum("nij,j->ni", stokeslet(x), F)
    u -= np.einsum("nijk,jk->ni", stokeslet_gradient(x), D)
    return u / (8.0 * np.pi)


def moment_basis_field(index):
    """Callable x → u' of the index-th unit moment (0–2: F = e_j; 3–11: D = e_j e_kᵀ)."""
    F = np.zeros(3)
    D = np.zeros((3, 3))
    if index < 3:
        F[index] = 1.0
    else:
        D[(index - 3) // 3, (index - 3) % 3] = 1.0
    return lambda x: multipole_velocity(x, F, D)


def moment_weight(index):
    """Callable y → w (N, 3): the test field whose ∫ f·w dS is the index-th moment (e_j or e_j y_k)."""
    def w(y):
        out = np.zeros_like(y)
        if index < 3:
            out[:, index] = 1.0
        else:
            j, k = divmod(index - 3, 3)
            out[:, j] = y[:, k]
        return out
    return w


def single_layer_far(x, y, f, weights):
    """u'(x) (N, 3) = 1/(8π) Σ_q G(x − y_q) f_q w_q by direct quadrature (targets far from y).

    y (Q, 3) quadrature points, f (Q, 3) force density on the fluid, weights (Q,) areas.
    """
    x = np.asarray(x, dtype=float)
    out = np.zeros_like(x)
    fw = f * weights[:, None]
    for s in range(0, len(x), 256):
        r = x[s:s + 256, None, :] - y[None, :, :]                  # (n, Q, 3)
        rn = np.linalg.norm(r, axis=2)
        rf = np.einsum("nqi,qi->nq", r, fw)
        out[s:s + 256] = (np.einsum("nq,qi->ni", 1.0 / rn, fw)
                          + np.einsum("nqi,nq->ni", r, rf / rn ** 3))
    return out / (8.0 * np.pi)
