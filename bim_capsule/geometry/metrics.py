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
