"""Bending: Helfrich energy with spontaneous curvature, Meyer et al. (2002) discrete operators.

physics.md, "Membrane mechanics": E_b = 2 K_B ∫ (H − H0)² dA, and the force per area on the
fluid f_b = 2 K_B [Δ_s(H − H0) + 2 (H − H0)(H² − K_G + H0 H)] n, with, at every node
(Meyer, Desbrun, Schröder & Barr 2002):

- A_M  mixed Voronoi area (Voronoi area of non-obtuse triangles; A/2 at an obtuse corner,
       A/4 at the other corners of an obtuse triangle);
- K    mean-curvature normal (1/2A_M) Σ_j (cot α_ij + cot β_ij)(x_i − x_j) = 2 H n;
- n    unit vertex normal (area-weighted face normals, geometry.vertex_normals);
- H    signed mean curvature ½ K·n (> 0 on a sphere with outward normals);
- K_G  Gaussian curvature by the angle deficit (2π − Σθ)/A_M;
- Δ_s  cotangent Laplace–Beltrami (1/2A_M) Σ_j (cot α_ij + cot β_ij)(u_j − u_i).

Nodal bending force = f_b A_M. Units (physics.md): lengths in c, curvatures in 1/c, κ_b =
K_B/(c² G), nodal forces in G c, energies in G c². The numpy functions here are the references
for the compiled kernels in _kernels.py; bending_forces / bending_energy use the kernels.

Accuracy on icosphere-derived meshes (tests/test_membrane_bending.py, run with -s): H and K_G
converge at O(h²) on the sphere, but on anisotropic shapes the cotangent H has an O(1)-relative
error at a few nodes (non-symmetric one-rings), so Δ_s(H − H0) is not pointwise convergent:
the nodal force of a smooth perturbation converges only weakly (projections on smooth modes,
O(h²)), while the static displacement response to a smooth load converges pointwise, O(h²).
physics.md's force is normal only: with a non-uniform H0 (any non-spherical rest shape) its net
force and torque on a deformed capsule converge to a nonzero continuum limit; the omitted
tangential part −4 K_B (H − H0) ∇_s H0 (option tangential=True) restores balance up to
discretisation error, and remove_rigid_modes (balance=True) makes it exact.
"""
from typing import NamedTuple

import numpy as np

from ..geometry.metrics import face_area_vectors, vertex_normals
from . import _kernels

KAPPA_B_RANGE = (0.0, 10.0)


class Curvatures(NamedTuple):
    """Discrete differential geometry of a closed mesh at its nodes (Meyer et al. 2002).

    area (N,), kvec (N, 3), normal (N, 3), H (N,), KG (N,), cot (M, 3): see bending_geometry.
    """
    area: np.ndarray
    kvec: np.ndarray
    normal: np.ndarray
    H: np.ndarray
    KG: np.ndarray
    cot: np.ndarray


def _corner_data(x, faces):
    """Per face: corner dot products d (M, 3), 2·area (M,), squared opposite-edge lengths (M, 3)."""
    p = [x[faces[:, k]] for k in range(3)]
    e = [p[2] - p[1], p[0] - p[2], p[1] - p[0]]      # e_k: edge opposite corner k
    d = np.stack([-np.einsum("ij,ij->i", e[2], e[1]),
                  -np.einsum("ij,ij->i", e[0], e[2]),
                  -np.einsum("ij,ij->i", e[1], e[0])], axis=1)
    two_a = 2.0 * np.linalg.norm(face_area_vectors(x, faces), axis=1)
    l2 = np.stack([np.einsum("ij,ij->i", ek, ek) for ek in e], axis=1)
    return d, two_a, l2, e


def cotangents(x, faces):
    """Cotangent of the interior angle at each corner of each face, (M, 3)."""
    d, two_a, _, _ = _corner_data(x, faces)
    return d / two_a[:, None]


def mixed_voronoi_areas(x, faces):
    """Mixed Voronoi area A_M per node (N,), units c² (Meyer et al. 2002, obtuse rule).

    Σ_i A_M,i equals the total area of the flat triangulation.
    """
    d, two_a, l2, _ = _corner_data(x, faces)
    cot = d / two_a[:, None]
    A = 0.5 * two_a
    nxt, prv = [1, 2, 0], [2, 0, 1]
    vor = np.stack([0.125 * (l2[:, nxt[k]] * cot[:, nxt[k]] + l2[:, prv[k]] * cot[:, prv[k]])
                    for k in range(3)], axis=1)
    obtuse = d < 0.0
    any_obt = obtuse.any(axis=1)
    contrib = np.where(any_obt[:, None], np.where(obtuse, 0.5, 0.25) * A[:, None], vor)
    return np.bincount(faces.ravel(), weights=contrib.ravel(), minlength=len(x))


def laplace_beltrami(x, faces, u, area=None):
    """Cotangent Laplace–Beltrami of a nodal scalar u (N,), units [u]/c².

    Δ_s u_i = (1/2A_M,i) Σ_j (cot α_ij + cot β_ij)(u_j − u_i). Exact on no function in
    general; on a sphere it approximates the spherical Laplacian to O(h²) on smooth meshes.
    """
    u = np.asarray(u, dtype=float)
    cot = cotangents(x, faces)
    area = mixed_voronoi_areas(x, faces) if area is None else area
    out = np.zeros(len(x))
    for k in range(3):
        i, j = faces[:, (k + 1) % 3], faces[:, (k + 2) % 3]     # edge opposite corner k
        w = 0.5 * cot[:, k]
        out += np.bincount(i, weights=w * (u[j] - u[i]), minlength=len(x))
        out += np.bincount(j, weights=w * (u[i] - u[j]), minlength=len(x))
    return out / area


def mean_curvature_normal(x, faces, area=None):
    """Mean-curvature normal K_i = (1/2A_M) Σ_j (cot α + cot β)(x_i − x_j) = 2 H n, (N, 3), 1/c."""
    cot = cotangents(x, faces)
    area = mixed_voronoi_areas(x, faces) if area is None else area
    out = np.zeros_like(x, dtype=float)
    for k in range(3):
        i, j = faces[:, (k + 1) % 3], faces[:, (k + 2) % 3]
        w = 0.5 * cot[:, k, None] * (x[i] - x[j])
        np.add.at(out, i, w)
        np.add.at(out, j, -w)
    return out / area[:, None]


def mean_curvature(x, faces):
    """Signed nodal mean curvature H = ½ K·n (N,), 1/c; H = 1/R on a sphere of radius R."""
    return 0.5 * np.einsum("ij,ij->i", mean_curvature_normal(x, faces), vertex_normals(x, faces))


def angle_sums(x, faces):
    """Σ of the interior angles of the triangles around each node (N,), radians."""
    d, two_a, _, _ = _corner_data(x, faces)
    theta = np.arctan2(two_a[:, None], d)
    return np.bincount(faces.ravel(), weights=theta.ravel(), minlength=len(x))


def gaussian_curvature(x, faces, area=None):
    """Gaussian curvature by the angle deficit (2π − Σθ)/A_M (N,), 1/c².

    Σ_i K_G,i A_M,i = 2π χ exactly (Gauss–Bonnet; 4π for a closed genus-0 mesh).
    """
    area = mixed_voronoi_areas(x, faces) if area is None else area
    return (2.0 * np.pi - angle_sums(x, faces)) / area


def curvatures(x, faces):
    """All of Meyer et al.'s operators at once (numpy reference), as a Curvatures tuple."""
    x = np.asarray(x, dtype=float)
    area = mixed_voronoi_areas(x, faces)
    kvec = mean_curvature_normal(x, faces, area)
    n = vertex_normals(x, faces)
    return Curvatures(area=area, kvec=kvec, normal=n, H=0.5 * np.einsum("ij,ij->i", kvec, n),
                      KG=gaussian_curvature(x, faces, area), cot=cotangents(x, faces))


def bending_geometry(x, faces):
    """Curvatures tuple by the compiled kernel (same values as curvatures(x, faces))."""
    x = np.ascontiguousarray(x, dtype=np.float64)
    faces = np.ascontiguousarray(faces, dtype=np.int64)
    return Curvatures(*_kernels.bending_geometry(x, faces))


def bending_force_density_reference(x, faces, H0, kappa_b):
    """Normal bending force per area on the fluid f_b·n (N,), units G/c, and the Curvatures.

    f_b·n = 2 κ_b [Δ_s(H − H0) + 2 (H − H0)(H² − K_G + H0 H)] (physics.md), plain numpy.
    """
    g = curvatures(x, faces)
    u = g.H - np.asarray(H0, dtype=float)
    lap = laplace_beltrami(x, faces, u, g.area)
    # Helfrich force with spontaneous curvature H0, physics.md
    fb = 2.0 * kappa_b * (lap + 2.0 * u * (g.H ** 2 - g.KG + H0 * g.H))
    return fb, g


def remove_rigid_modes(x, F, w):
    """F − w_i (a + b × (x_i − x_c)) with a, b such that Σ F = 0 and Σ (x − x_c) × F = 0.

    The subtracted field is the rigid-body traction density a + b × r times the nodal weight
    w (N,) (an area). x_c = Σ w x / Σ w, a = Σ F / Σ w, b = J⁻¹ Σ r × F,
    J = Σ w (|r|² I − r rᵀ). Plain numpy; units of F are kept.
    """
    x = np.asarray(x, dtype=float)
    w = np.asarray(w, dtype=float)
    xc = (w[:, None] * x).sum(0) / w.sum()
    r = x - xc
    a = F.sum(0) / w.sum()
    J = np.einsum("i,ij,ik->jk", w, r, r)
    J = np.trace(J) * np.eye(3) - J
    b = np.linalg.solve(J, np.cross(r, F).sum(0))
    return F - w[:, None] * (a + np.cross(b, r))


def surface_gradient(x, faces, u, normal=None):
    """Tangential gradient ∇_s u of a nodal scalar at the nodes (N, 3), units [u]/c.

    Per face, the gradient of the linear interpolant Σ_k u_k n × (x_{k+2} − x_{k+1}) / 2A;
    at a node, the area-weighted mean over its faces, projected on the vertex tangent plane.
    """
    x = np.asarray(x, dtype=float)
    u = np.asarray(u, dtype=float)
    av = face_area_vectors(x, faces)
    A = np.linalg.norm(av, axis=1)
    n = av / A[:, None]
    gf = np.zeros((len(faces), 3))
    for k in range(3):
        e = x[faces[:, (k + 2) % 3]] - x[faces[:, (k + 1) % 3]]
        gf += u[faces[:, k], None] * np.cross(n, e) / (2 * A[:, None])
    g = np.zeros_like(x)
    w = np.zeros(len(x))
    for k in range(3):
        np.add.at(g, faces[:, k], gf * A[:, None])
        np.add.at(w, faces[:, k], A)
    g /= w[:, None]
    normal = vertex_normals(x, faces) if normal is None else normal
    return g - np.einsum("ij,ij->i", g, normal)[:, None] * normal


def bending_forces_reference(x, faces, H0, kappa_b, balance=False, tangential=False):
    """Nodal bending force on the fluid f_b A_M n (N, 3), units G c, plain numpy.

    tangential: add −4 κ_b (H − H0) ∇_s H0 A_M (tangential part of −δE_b/δx for a material H0).
    balance: remove the net force and torque (remove_rigid_modes with weights A_M).
    """
    fb, g = bending_force_density_reference(x, faces, H0, kappa_b)
    F = (fb * g.area)[:, None] * g.normal
    if tangential:
        # tangential force of a material spontaneous curvature: −4 K_B (H − H0) ∇_s H0
        F += (-4.0 * kappa_b * (g.H - H0) * g.area)[:, None] * surface_gradient(x, faces, H0,
                                                                               g.normal)
    return remove_rigid_modes(x, F, g.area) if balance else F


def bending_energy_reference(x, faces, H0, kappa_b):
    """Bending energy 2 κ_b Σ (H − H0)² A_M (units G c²), plain numpy."""
    g = curvatures(x, faces)
    return float(2.0 * kappa_b * np.sum((g.H - H0) ** 2 * g.area))


def bending_forces(x, faces, H0, kappa_b, balance=False, tangential=False):
    """Nodal bending force on the fluid (N, 3), units G c (compiled kernel).

    x (N, 3) positions, faces (M, 3), H0 (N,) spontaneous mean curvature (normally the rest
    shape's nodal H), kappa_b = K_B/(c² G). Force = f_b A_M with f_b of physics.md.
    physics.md's formula is normal only; with a non-uniform H0 it leaves a net force and
    torque that do not vanish under refinement. tangential=True adds the tangential
    part −4 K_B (H − H0) ∇_s H0 of −δE_b/δx, after which both converge to zero with the mesh;
    balance=True removes what remains exactly (remove_rigid_modes, weights A_M).
    """
    x = np.ascontiguousarray(x, dtype=np.float64)
    out = np.zeros_like(x)
    _kernels.bending_forces_add(x, np.ascontiguousarray(faces, dtype=np.int64),
                                np.ascontiguousarray(H0, dtype=np.float64), float(kappa_b),
                                bool(balance), bool(tangential), out)
    return out


def bending_energy(x, faces, H0, kappa_b):
    """Bending energy E_b = 2 κ_b Σ (H − H0)² A_M, units G c² (compiled kernel)."""
    return float(_kernels.bending_energy_kernel(
        np.ascontiguousarray(x, dtype=np.float64), np.ascontiguousarray(faces, dtype=np.int64),
        np.ascontiguousarray(H0, dtype=np.float64), float(kappa_b)))


__all__ = ["Curvatures", "cotangents", "mixed_voronoi_areas", "laplace_beltrami",
           "mean_curvature_normal", "mean_curvature", "angle_sums", "gaussian_curvature",
           "curvatures", "bending_geometry", "bending_force_density_reference",
           "bending_forces_reference", "remove_rigid_modes", "surface_gradient", "bending_energy_reference",
           "bending_forces", "bending_energy", "KAPPA_B_RANGE"]
