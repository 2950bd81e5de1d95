"""Metrics of closed triangulated surfaces: areas, normals, volume, centroid, edge lengths, quality.

Positions x are (N, 3) float64 arrays (length unit c); faces (M, 3) int arrays, outward-oriented.
"""
import numpy as np

from .topology import edges as _edges


def face_area_vectors(x, faces):
    """½ (x1 − x0) × (x2 − x0) per face, (M, 3): outward normal times area."""
    a, b, c = x[faces[:, 0]], x[faces[:, 1]], x[faces[:, 2]]
    return 0.5 * np.cross(b - a, c - a)


def face_areas(x, faces):
    """Area of every flat triangle, (M,)."""
    return np.linalg.norm(face_area_vectors(x, faces), axis=1)


def face_normals(x, faces):
    """Unit outward normal of every flat triangle, (M, 3)."""
    v = face_area_vectors(x, faces)
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def vertex_normals(x, faces):
    """Unit node normals: area-weighted average of the incident face normals, (N, 3)."""
    v = face_area_vectors(x, faces)
    n = np.zeros_like(x)
    for k in range(3):
        np.add.at(n, faces[:, k], v)
    return n / np.linalg.norm(n, axis=1, keepdims=True)


def nodal_areas(x, faces):
    """Barycentric node areas (one third of each incident triangle), (N,).

    This is the nodal area consistent with a linear interpolation on flat triangles:
    Σ_i A_i g_i = ∫_S g dS for a piecewise-linear g with nodal values g_i.
    """
    a = face_areas(x, faces) / 3.0
    return np.bincount(faces.ravel(), weights=np.repeat(a, 3), minlength=len(x))


def enclosed_volume(x, faces):
    """Volume enclosed by the closed surface, by the divergence theorem: V = ⅓ ∫ x·n dS."""
    a, b, c = x[faces[:, 0]], x[faces[:, 1]], x[faces[:, 2]]
    return float(np.einsum("ij,ij->", a, np.cross(b, c)) / 6.0)


def surface_area(x, faces):
    """Total area of the triangulated surface."""
    return float(face_areas(x, faces).sum())


def volume_centroid(x, faces):
    """Centroid of the enclosed volume (the capsule's centre of mass), (3,)."""
    a, b, c = x[faces[:, 0]], x[faces[:, 1]], x[faces[:, 2]]
    v6 = np.einsum("ij,ij->i", a, np.cross(b, c))        # 6 × signed tetra volume (origin, a, b, c)
    return (v6[:, None] * (a + b + c)).sum(axis=0) / (4.0 * v6.sum())


def edge_lengths(x, faces_or_edges):
    """Lengths of the unique edges of a face array (M, 3) or of an edge array (E, 2)."""
    e = faces_or_edges if faces_or_edges.shape[1] == 2 else _edges(faces_or_edges)
    return np.linalg.norm(x[e[:, 1]] - x[e[:, 0]], axis=1)


def triangle_quality(x, faces):
    """Shape quality q = 4√3 A / (l₁² + l₂² + l₃²) per face: 1 for equilateral, → 0 when degenerate."""
    a, b, c = x[faces[:, 0]], x[faces[:, 1]], x[faces[:, 2]]
    l2 = ((b - a) ** 2).sum(1) + ((c - b) ** 2).sum(1) + ((a - c) ** 2).sum(1)
    return 4.0 * np.sqrt(3.0) * face_areas(x, faces) / l2


def mesh_statistics(x, faces):
    """Dictionary of mesh statistics: nodes, faces, area, volume, centroid, edge lengths, quality."""
    le = edge_lengths(x, faces)
    q = triangle_quality(x, faces)
    return {
        "nodes": int(len(x)), "faces": int(len(faces)),
        "area": surface_area(x, faces), "volume": enclosed_volume(x, faces),
        "centroid": volume_centroid(x, faces).tolist(),
        "edge_min": float(le.min()), "edge_max": float(le.max()),
        "quality_min": float(q.min()), "quality_mean": float(q.mean()),
    }


def volume_second_moment(x, faces):
    """Second moment of the enclosed volume about its centroid, ∫(x − x_c)(x − x_c)ᵀ dV / V, (3, 3).

    Sum over the tetrahedra (x_c, a, b, c) of ∫_tet y yᵀ dV = V_t/20 [Σ v vᵀ + (Σ v)(Σ v)ᵀ]
    (vertices v relative to x_c, the apex contributing zero).
    """
    xc = volume_centroid(x, faces)
    a, b, c = (x[faces[:, k]] - xc for k in range(3))
    v = np.einsum("ij,ij->i", a, np.cross(b, c)) / 6.0
    s = a + b + c
    m = (np.einsum("i,ij,ik->jk", v, a, a) + np.einsum("i,ij,ik->jk", v, b, b)
         + np.einsum("i,ij,ik->jk", v, c, c) + np.einsum("i,ij,ik->jk", v, s, s)) / 20.0
    return m / v.sum()


def taylor_deformation(x, faces):
    """Taylor deformation D = (L − B)/(L + B) in the shear (x–y) plane, and the inclination (rad).

    L, B: the largest and smallest semi-axes in the x–y plane of the ellipsoid with the same
    second moments of volume (semi-axis² = 5 × eigenvalue), as in references.md. The inclination
    is the angle of the long axis from the flow direction x.
    """
    m = volume_second_moment(x, faces)[:2, :2]
    w, vec = np.linalg.eigh(m)
    L, B = np.sqrt(5.0 * w[1]), np.sqrt(5.0 * w[0])
    angle = float(np.arctan2(vec[1, 1], vec[0, 1]))
    angle = (angle + np.pi / 2) % np.pi - np.pi / 2
    return float((L - B) / (L + B)), angle


def cross_matrices(v):
    """Skew matrices [v_i]× (N, 3, 3) with [v]× w = v × w, for vectors v (N, 3)."""
    c = np.zeros((len(v), 3, 3))
    c[:, 0, 1], c[:, 0, 2] = -v[:, 2], v[:, 1]
    c[:, 1, 0], c[:, 1, 2] = v[:, 2], -v[:, 0]
    c[:, 2, 0], c[:, 2, 1] = -v[:, 1], v[:, 0]
    return c
