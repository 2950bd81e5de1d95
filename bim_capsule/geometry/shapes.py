"""Rest shapes of the capsule (physics.md, "Rest shape"): sphere, prolate spheroid, curved capsule.

Length unit: the polar semi-axis c = 1. The prolate spheroid is x^p = diag(c, a, a)·x^s with
x^s on the unit icosphere and a = c / r_p. The curved capsule bends the spheroid's axis:
x^c_2 = x^p_2 − k [x^p_1 − ½(x^{pl}_1 + x^{pr}_1)]² with k = K / c (the ends move to −y,
the capsule bows towards +y).
"""
from dataclasses import dataclass

import numpy as np

from .icosphere import MAX_LEVEL, icosphere, marker_node
from .metrics import face_normals
from .topology import edges

SHAPES = ("sphere", "prolate", "curved")
R_P_RANGE = (1.0, 20.0)
K_RANGE = (0.0, 2.0)        # hard bounds; the mesh fold check below may reject less


@dataclass(frozen=True)
class CapsuleShape:
    """Parameters of the rest shape.

    shape : "sphere" | "prolate" | "curved"
    r_p   : aspect ratio c/a (1 … 20); ignored (taken as 1) for "sphere"
    K     : degree of curvature k·c (0 … 2, folding meshes rejected); only for "curved"
    level : icosphere subdivisions, 1 … 6 (2 → 162 nodes)
    """
    shape: str = "prolate"
    r_p: float = 4.8
    K: float = 0.0
    level: int = 2

    def __post_init__(self):
        if self.shape not in SHAPES:
            raise ValueError(f"capsule.shape must be one of {SHAPES}, got {self.shape!r}")
        if not (isinstance(self.level, (int, np.integer)) and 1 <= self.level <= MAX_LEVEL):
            raise ValueError(f"capsule.level must be an integer in 1..{MAX_LEVEL}, got {self.level!r}")
        if not (R_P_RANGE[0] <= float(self.r_p) <= R_P_RANGE[1]):
            raise ValueError(f"capsule.r_p must be in [{R_P_RANGE[0]}, {R_P_RANGE[1]}], got {self.r_p!r}")
        if not (K_RANGE[0] <= float(self.K) <= K_RANGE[1]):
            raise ValueError(f"capsule.K must be in [{K_RANGE[0]}, {K_RANGE[1]}], got {self.K!r}")
        if self.shape != "curved" and self.K != 0.0:
            raise ValueError(f"capsule.K must be 0 for shape {self.shape!r} (use shape = \"curved\")")

    @property
    def a(self) -> float:
        """Equatorial semi-axis a = c / r_p (c = 1)."""
        return 1.0 if self.shape == "sphere" else 1.0 / float(self.r_p)


@dataclass(frozen=True)
class RestMesh:
    """The rest (stress-free, spontaneous) configuration of a capsule.

    x      : (N, 3) rest node positions
    faces  : (M, 3) outward-oriented triangles
    tips   : (left, right) node indices of the left- and right-most nodes (material points)
    marker : node index of the marker at (0, +a, 0) on the spheroid before curving
    shape  : the CapsuleShape it was built from
    """
    x: np.ndarray
    faces: np.ndarray
    tips: tuple
    marker: int
    shape: CapsuleShape


def prolate(xs, r_p):
    """Prolate spheroid x^p = diag(c, a, a)·x^s from unit-sphere points (c = 1, a = 1/r_p)."""
    return xs * np.array([1.0, 1.0 / r_p, 1.0 / r_p])


def curve(xp, K, tips):
    """Curved capsule: x2 ← x2 − k (x1 − ½(x1^pl + x1^pr))² with k = K (c = 1)."""
    xc = xp.copy()
    mid = 0.5 * (xp[tips[0], 0] + xp[tips[1], 0])
    xc[:, 1] -= K * (xp[:, 0] - mid) ** 2
    return xc


def _exact_normals(shape: CapsuleShape, xs):
    """Analytic outward normal of the mapped surface at the images of unit-sphere points xs."""
    a = shape.a
    c = 1.0
    n = xs / np.array([c, a, a])                       # normal of the spheroid: ∇(x²/c² + …)
    if shape.shape == "curved":
        # the map (x1, x2, x3) → (x1, x2 − k x1², x3) has inverse Jacobian ᵀ acting on normals
        x1 = xs[:, 0] * c
        n = n.copy()
        n[:, 0] += 2.0 * shape.K * x1 * n[:, 1]
    return n / np.linalg.norm(n, axis=1, keepdims=True)


def check_mesh_not_folded(shape: CapsuleShape, x, faces, xs, min_cos=0.2):
    """Raise ValueError when a flat triangle turns away from the smooth surface (mesh fold).

    The curving map is a bijection of space, so the smooth surface never self-intersects; its
    coarse triangulation does fold once K is large for the level: a triangle whose normal makes an
    angle > arccos(min_cos) with the smooth normal at its centroid, or two neighbouring triangles
    whose normals are more than 90° apart.
    """
    fn = face_normals(x, faces)
    exact = _exact_normals(shape, xs[faces].mean(axis=1))
    cos = np.einsum("ij,ij->i", fn, exact)
    # neighbouring faces across each edge
    e_all = np.concatenate([faces[:, [0, 1]], faces[:, [1, 2]], faces[:, [2, 0]]])
    key = np.sort(e_all, axis=1)
    fid = np.tile(np.arange(len(faces)), 3)
    order = np.lexsort((key[:, 1], key[:, 0]))
    pairs = fid[order].reshape(-1, 2)
    dihedral_cos = np.einsum("ij,ij->i", fn[pairs[:, 0]], fn[pairs[:, 1]])
    if cos.min() < min_cos or dihedral_cos.min() < 0.0:
        raise ValueError(
            f"capsule.K = {shape.K} folds the level-{shape.level} mesh of r_p = {shape.r_p} "
            f"(worst triangle/smooth normal cosine {cos.min():.2f}, worst neighbour cosine "
            f"{dihedral_cos.min():.2f}); use a smaller K or a finer level")


def build_rest_mesh(shape: CapsuleShape) -> RestMesh:
    """Build the rest mesh of a capsule: icosphere → spheroid → curved capsule (physics.md).

    Returns a RestMesh with node positions in units of c, outward faces, tip and marker indices.
    Raises ValueError if the triangulation folds (K too large for the level).
    """
    xs, faces = icosphere(shape.level)
    right, left = 0, 1                     # node 0 at +x, node 1 at −x (icosphere convention)
    marker = marker_node(xs)
    x = xs.copy() if shape.shape == "sphere" else prolate(xs, float(shape.r_p))
    if shape.shape == "curved":
        x = curve(x, float(shape.K), (left, right))
        check_mesh_not_folded(shape, x, faces, xs)
    x.setflags(write=False)
    faces.setflags(write=False)
    return RestMesh(x=x, faces=faces, tips=(left, right), marker=marker, shape=shape)


__all__ = ["CapsuleShape", "RestMesh", "build_rest_mesh", "prolate", "curve", "edges"]
