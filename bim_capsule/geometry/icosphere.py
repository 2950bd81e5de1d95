"""Icosahedral triangulation of the unit sphere (physics.md, "Rest shape", step 1).

Level n has 10·4ⁿ + 2 nodes and 20·4ⁿ flat triangles. The mesh is oriented so that two nodes
lie on the x axis (node 0 at +x, node 1 at −x: the capsule's tips) and, for level ≥ 1, one node
lies on +y (the marker node). Faces are ordered counter-clockwise seen from outside, so
(x1 − x0) × (x2 − x0) points outward.
"""
from functools import lru_cache

import numpy as np

MAX_LEVEL = 6


def n_nodes(level: int) -> int:
    """Number of nodes of the icosphere of subdivision ``level``: 10·4ⁿ + 2."""
    return 10 * 4 ** level + 2


def n_faces(level: int) -> int:
    """Number of triangles of the icosphere of subdivision ``level``: 20·4ⁿ."""
    return 20 * 4 ** level


def _icosahedron():
    """Icosahedron with one vertex at +x, its antipode at −x, faces outward (CCW)."""
    # vertex 0 at +x, 1 at −x, an upper ring (x = +1/√5) and a lower ring (x = −1/√5)
    h = 1.0 / np.sqrt(5.0)
    rho = 2.0 / np.sqrt(5.0)
    upper = [(h, rho * np.cos(2 * np.pi * k / 5), rho * np.sin(2 * np.pi * k / 5)) for k in range(5)]
    lower = [(-h, rho * np.cos(2 * np.pi * (k + 0.5) / 5), rho * np.sin(2 * np.pi * (k + 0.5) / 5))
             for k in range(5)]
    x = np.array([(1.0, 0.0, 0.0), (-1.0, 0.0, 0.0)] + upper + lower)
    U = lambda k: 2 + k % 5   # noqa: E731
    L = lambda k: 7 + k % 5   # noqa: E731
    faces = []
    for k in range(5):
        faces.append((0, U(k), U(k + 1)))
        faces.append((U(k), L(k), U(k + 1)))
        faces.append((U(k + 1), L(k), L(k + 1)))
        faces.append((1, L(k + 1), L(k)))
    faces = np.array(faces, dtype=np.int64)
    # orient every face outward
    a, b, c = x[faces[:, 0]], x[faces[:, 1]], x[faces[:, 2]]
    flip = np.einsum("ij,ij->i", np.cross(b - a, c - a), a + b + c) < 0
    faces[flip] = faces[flip][:, [0, 2, 1]]
    return x, faces


def _subdivide(x, faces):
    """Split every triangle into four; new nodes are edge midpoints projected on the sphere."""
    cache = {}
    new_x = list(x)

    def mid(i, j):
        key = (i, j) if i < j else (j, i)
        if key not in cache:
            m = x[i] + x[j]
            new_x.append(m / np.linalg.norm(m))
            cache[key] = len(new_x) - 1
        return cache[key]

    out = []
    for a, b, c in faces:
        ab, bc, ca = mid(a, b), mid(b, c), mid(c, a)
        out += [(a, ab, ca), (b, bc, ab), (c, ca, bc), (ab, bc, ca)]
    return np.array(new_x), np.array(out, dtype=np.int64)


@lru_cache(maxsize=None)
def _icosphere_cached(level):
    x, faces = _icosahedron()
    for _ in range(level):
        x, faces = _subdivide(x, faces)
    if level >= 1:
        # rotate about x so that an equatorial node (an edge midpoint of level 1) sits on +y
        eq = np.flatnonzero(np.abs(x[:, 0]) < 1e-12)
        k = eq[np.argmax(x[eq, 1])]
        ang = np.arctan2(x[k, 2], x[k, 1])
        c, s = np.cos(-ang), np.sin(-ang)
        R = np.array([[1, 0, 0], [0, c, -s], [0, s, c]])
        x = x @ R.T
        x[k] = (0.0, 1.0, 0.0)
    x[0], x[1] = (1.0, 0.0, 0.0), (-1.0, 0.0, 0.0)
    x.setflags(write=False)
    faces.setflags(write=False)
    return x, faces


def icosphere(level: int = 2):
    """Unit-sphere icosahedral mesh.

    Parameters
    ----------
    level : int, 0 … 6
        Number of subdivisions (2 gives the study's 162 nodes / 320 triangles).

    Returns
    -------
    x : (N, 3) float64 array, node positions on the unit sphere (length unit c).
    faces : (M, 3) int64 array, outward-oriented triangles.
    """
    if not isinstance(level, (int, np.integer)) or not 0 <= level <= MAX_LEVEL:
        raise ValueError(f"icosphere: level must be an integer in 0..{MAX_LEVEL}, got {level!r}")
    x, faces = _icosphere_cached(int(level))
    return x.copy(), faces.copy()


def marker_node(x) -> int:
    """Index of the node at +y of a unit icosphere (level ≥ 1)."""
    k = int(np.argmax(x[:, 1]))
    if not np.allclose(x[k], (0.0, 1.0, 0.0)):
        raise ValueError("marker_node: no node on +y (level 0 has none)")
    return k
