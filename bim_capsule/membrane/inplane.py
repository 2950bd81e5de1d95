"""In-plane (shear + area dilatation) membrane forces on flat linear triangles.

Charrier, Shrivastava & Wu (1989), eigenvalue-free form (physics.md, "Membrane mechanics"):
each triangle deforms uniformly from rest to now, F = D_s D_m⁻¹ (3×2) maps a local 2-D rest
frame onto the current triangle, C = FᵀF, I1 = tr C − 2, I2 = det C − 1, and the triangle's
energy is E_T = A0 · W(I1, I2). Nodal forces on the fluid are −∂E/∂x.

Units (physics.md): lengths in c, W and tensions in G, energies in G c², nodal forces in G c.
The plain-numpy functions here are the reference for the compiled kernels in _kernels.py.
"""
from typing import NamedTuple

import numpy as np

from ..geometry.metrics import face_area_vectors
from . import _kernels


class InplaneReference(NamedTuple):
    """Rest-state data of every triangle.

    faces  : (M, 3) int64, the triangles
    dm_inv : (M, 2, 2) inverse rest edge matrix D_m⁻¹ in a local orthonormal 2-D frame
             (first axis along x1 − x0), length⁻¹
    area0  : (M,) rest areas A0, length²
    """
    faces: np.ndarray
    dm_inv: np.ndarray
    area0: np.ndarray


def inplane_reference(x0, faces):
    """Precompute D_m⁻¹ and rest areas of the rest configuration x0 (N, 3), faces (M, 3).

    D_m = [[|x1 − x0|, e·(x2 − x0)], [0, t·(x2 − x0)]] with e = (x1 − x0)/|x1 − x0| and
    t = n × e (n the unit face normal), so D_m is the rest triangle in a local 2-D frame.
    """
    x0 = np.ascontiguousarray(x0, dtype=np.float64)
    faces = np.ascontiguousarray(faces, dtype=np.int64)
    av = face_area_vectors(x0, faces)
    area0 = np.linalg.norm(av, axis=1)
    if np.any(area0 <= 0.0):
        raise ValueError("inplane_reference: degenerate rest triangle (zero area)")
    n = av / area0[:, None]
    u = x0[faces[:, 1]] - x0[faces[:, 0]]
    v = x0[faces[:, 2]] - x0[faces[:, 0]]
    lu = np.linalg.norm(u, axis=1)
    e = u / lu[:, None]
    t = np.cross(n, e)
    dm = np.zeros((len(faces), 2, 2))
    dm[:, 0, 0] = lu
    dm[:, 0, 1] = np.einsum("ij,ij->i", e, v)
    dm[:, 1, 1] = np.einsum("ij,ij->i", t, v)
    # closed-form inverse of the upper-triangular 2×2 matrix
    dm_inv = np.zeros_like(dm)
    dm_inv[:, 0, 0] = 1.0 / dm[:, 0, 0]
    dm_inv[:, 1, 1] = 1.0 / dm[:, 1, 1]
    dm_inv[:, 0, 1] = -dm[:, 0, 1] / (dm[:, 0, 0] * dm[:, 1, 1])
    return InplaneReference(faces=faces, dm_inv=dm_inv, area0=area0)


def deformation(x, ref):
    """Per-face deformation gradient F = D_s D_m⁻¹ (M, 3, 2) and C = FᵀF (M, 2, 2), numpy."""
    x = np.asarray(x, dtype=np.float64)
    f = ref.faces
    ds = np.stack([x[f[:, 1]] - x[f[:, 0]], x[f[:, 2]] - x[f[:, 0]]], axis=2)   # (M, 3, 2)
    F = ds @ ref.dm_inv
    C = np.swapaxes(F, 1, 2) @ F
    return F, C


def invariants(C):
    """Strain invariants I1 = tr C − 2, I2 = det C − 1 of right Cauchy–Green tensors (…, 2, 2)."""
    I1 = C[..., 0, 0] + C[..., 1, 1] - 2.0
    I2 = C[..., 0, 0] * C[..., 1, 1] - C[..., 0, 1] * C[..., 1, 0] - 1.0
    return I1, I2


def inplane_energy_reference(x, ref, law):
    """In-plane energy E = Σ_T A0 W(I1, I2) (units G c²), plain numpy."""
    _, C = deformation(x, ref)
    I1, I2 = invariants(C)
    return float(np.sum(ref.area0 * law.energy(I1, I2)))


def inplane_forces_reference(x, ref, law):
    """Nodal in-plane force on the fluid −∂E/∂x (N, 3), units G c, plain numpy.

    ∂W/∂F = 2 W_1 F + 2 W_2 F adj(C) (from ∂ tr C/∂F = 2F, ∂ det C/∂F = 2F adj C) and
    ∂E/∂D_s = A0 (∂W/∂F) D_m⁻ᵀ; its columns are the gradients for x1 − x0 and x2 − x0.
    """
    x = np.asarray(x, dtype=np.float64)
    F, C = deformation(x, ref)
    I1, I2 = invariants(C)
    W1, W2 = law.derivatives(I1, I2)
    adj = np.empty_like(C)
    adj[:, 0, 0] = C[:, 1, 1]
    adj[:, 1, 1] = C[:, 0, 0]
    adj[:, 0, 1] = -C[:, 0, 1]
    adj[:, 1, 0] = -C[:, 1, 0]
    P = 2.0 * W1[:, None, None] * F + 2.0 * W2[:, None, None] * (F @ adj)
    G = ref.area0[:, None, None] * (P @ np.swapaxes(ref.dm_inv, 1, 2))        # (M, 3, 2)
    out = np.zeros_like(x)
    f = ref.faces
    np.add.at(out, f[:, 0], G[:, :, 0] + G[:, :, 1])
    np.add.at(out, f[:, 1], -G[:, :, 0])
    np.add.at(out, f[:, 2], -G[:, :, 1])
    return out


def inplane_energy(x, ref, law):
    """In-plane elastic energy E = Σ_T A0 W(I1, I2), units G c² (compiled kernel)."""
    x = np.ascontiguousarray(x, dtype=np.float64)
    return float(_kernels.inplane_energy_kernel(x, ref.faces, ref.dm_inv, ref.area0,
                                                law.law_id, float(law.C)))


def inplane_forces(x, ref, law):
    """In-plane nodal force on the fluid −∂E/∂x, (N, 3), units G c (compiled kernel)."""
    x = np.ascontiguousarray(x, dtype=np.float64)
    out = np.zeros_like(x)
    _kernels.inplane_forces_add(x, ref.faces, ref.dm_inv, ref.area0, law.law_id,
                                float(law.C), out)
    return out


def principal_stretches(x, ref):
    """Per-face principal stretches (λ1 ≥ λ2), (M, 2): square roots of the eigenvalues of C."""
    _, C = deformation(x, ref)
    tr = C[:, 0, 0] + C[:, 1, 1]
    disc = np.hypot(0.5 * (C[:, 0, 0] - C[:, 1, 1]), C[:, 0, 1])   # no cancellation at λ1 = λ2
    return np.sqrt(np.stack([0.5 * tr + disc, np.maximum(0.5 * tr - disc, 0.0)], axis=1))


def inplane_tensions(x, ref, law):
    """Per-face principal Cauchy tensions (T1, T2) for λ1 ≥ λ2, (M, 2), units G (for export).

    T1 = (1/λ2) ∂W/∂λ1, T2 = (1/λ1) ∂W/∂λ2 (references.md, "Membrane law checks").
    """
    lam = principal_stretches(x, ref)
    T1, T2 = law.principal_tensions(lam[:, 0], lam[:, 1])
    return np.stack([T1, T2], axis=1)


__all__ = ["InplaneReference", "inplane_reference", "inplane_energy", "inplane_forces",
           "inplane_energy_reference", "inplane_forces_reference", "inplane_tensions",
           "principal_stretches", "deformation", "invariants"]
