"""Energy-consistent bending: the exact gradient of a discrete Helfrich energy (second scheme).

physics.md, "Membrane mechanics": E_b = 2 K_B ∫ (H − H0)² dA. Discretised here as

    E_h = 2 K_B Σ_i (H_i − H0_i)² A_i,    H_i = M_i / A_i,
    M_i = ¼ Σ_{edges e ∋ i} l_e θ_e,       A_i = ⅛ Σ_{j ∈ ring(i)} (cot α_ij + cot β_ij) |x_i − x_j|²

M_i is Jülicher's (1996) edge-based integrated mean curvature (θ_e the signed dihedral angle
between the outward normals of the two triangles of edge e, > 0 where the surface is convex,
l_e its length; ½ Σ_e l_e θ_e is the integral of H over a closed polyhedron and each edge is
shared by two nodes), A_i the circumcentric (Voronoi) dual area, without Meyer's obtuse switch.
H0_i is the same discrete H of the rest shape, so E_h and the force vanish at rest exactly.
The nodal force on the fluid is F = −∂E_h/∂x in closed form (bending_forces_energy); E_h is
invariant under translations and rotations, so Σ F = 0 and Σ x × F = 0 by construction (to
round-off) and no balance step is needed.

Why this energy:
- Meyer's H and mixed area A_M (bending.py) are not smooth in x: the mixed area switches formula
  when a triangle turns obtuse (common on the prolate and curved meshes), so that energy has a
  discontinuous gradient, and H = ½ K·n also needs the gradient of the vertex normal. E_h is
  smooth wherever no dihedral angle reaches ±π and no triangle degenerates, and its gradient is
  short (dihedral angle, edge length, cotangent and area gradients) with the same two-ring
  stencil as Meyer's force, so the Jacobian by coloured differences (dynamics/jacobian.py) works.
- Guckenberger et al. (Comput. Phys. Commun. 207, 2016) compared six flat-triangle algorithms:
  none converges pointwise at every node, some diverge, irregular meshes hurt most; the
  Kantor–Nelson dihedral energy is not a consistent discretisation of Helfrich's energy with a
  spontaneous curvature, while Jülicher's edge energy, varied exactly, is among the
  well-behaved; Bian, Litvinov & Koumoutsakos (2020) found Jülicher's energy with a reference
  state (this H0_i) the most accurate and robust of four schemes.
- The area: Jülicher's barycentric A_i = ⅓ Σ A_T is inconsistent with M_i (M_i ≈ ¼ Σ l_e d_e / R
  on a sphere, d_e the dual edge, i.e. the Voronoi area over R): on the icosphere its H is 15 %
  off at the twelve five-valent nodes at every level, and the inflated sphere's nodal force
  density then diverges (max error 3.6 → 250 over levels 2 → 5). With the Voronoi area H
  converges at O(h²) everywhere and the inflated sphere's nodal force converges (4.5 % → 1.4 %);
  area="barycentric" is kept for that comparison (tests/test_bending_energy.py).
What converges for a variational scheme is the energy, hence the force tested against smooth
modes (weakly, O(h²)); a smooth perturbation's nodal force density does not converge (as with
Meyer's force, bending.py). The price of the Voronoi area: it can turn ≤ 0 at a node surrounded
by obtuse triangles, where H = M/A is undefined (edge_curvature then raises ValueError). The
rest meshes are far from it (smallest nodal area / mean: 0.24 curved r_p 4.8 K 0.36 level 2,
0.20 level 4) and smooth deformations keep it, but random nodal noise of 0.1 mean edge on
those anisotropic meshes already makes some areas negative.

Units (physics.md): lengths in c, curvatures 1/c, κ_b = K_B/(c² G), forces G c, energies G c².
`hinges` is precomputed once per mesh (Membrane does). nodal_areas, edge_curvature,
bending_energy_edge and bending_forces_energy are the plain-numpy references; the *_compiled
functions compute the same discretisation with the numba kernels of _energy_kernels.py (equal
to ≤ 1e-12 relative, tests/test_bending_energy.py) and are what Membrane uses.
"""
from typing import NamedTuple

import numpy as np

from . import _energy_kernels as _ek

_AREA_IDS = {"voronoi": _ek.VORONOI_ID, "barycentric": _ek.BARYCENTRIC_ID}


class Hinges(NamedTuple):
    """Edges of a closed, outward-oriented mesh with their two triangles.

    ijkl (E, 4): edge (i, j); k the third node of the triangle (i, j, k) (oriented as in faces),
    l the third node of the triangle (j, i, l).
    faces (M, 3): the triangles.
    """
    ijkl: np.ndarray
    faces: np.ndarray


def hinges(faces):
    """Hinges of a closed manifold mesh (faces (M, 3), outward and consistently oriented)."""
    faces = np.ascontiguousarray(faces, dtype=np.int64)
    # directed half-edges a→b with the opposite corner c, for every face (a, b, c)
    a = faces.ravel()
    b = faces[:, [1, 2, 0]].ravel()
    c = faces[:, [2, 0, 1]].ravel()
    fwd = a < b
    n = faces.max() + 1
    key_f = a[fwd] * n + b[fwd]
    key_b = b[~fwd] * n + a[~fwd]
    of, ob = np.argsort(key_f), np.argsort(key_b)
    if len(key_f) != len(key_b) or not np.array_equal(key_f[of], key_b[ob]):
        raise ValueError("hinges: the mesh is not closed and consistently oriented")
    ijkl = np.stack([a[fwd][of], b[fwd][of], c[fwd][of], c[~fwd][ob]], axis=1)
    return Hinges(ijkl=ijkl, faces=faces)


def _geometry(x, hg):
    """Per face: area vectors N (M, 3), areas A (M,); per hinge: edge e, length l, angle θ,
    unit normals n1 (triangle i j k) and n2 (triangle j i l)."""
    f = hg.faces
    N = np.cross(x[f[:, 1]] - x[f[:, 0]], x[f[:, 2]] - x[f[:, 0]])
    A = 0.5 * np.linalg.norm(N, axis=1)
    i, j, k, l_ = hg.ijkl.T
    e = x[j] - x[i]
    le = np.linalg.norm(e, axis=1)
    N1 = np.cross(e, x[k] - x[i])
    N2 = np.cross(x[l_] - x[i], e)              # (x_i − x_j) × (x_l − x_j) = (x_l − x_i) × e
    n1 = N1 / np.linalg.norm(N1, axis=1)[:, None]
    n2 = N2 / np.linalg.norm(N2, axis=1)[:, None]
    # signed dihedral angle, > 0 for a convex edge (outward normals)
    theta = np.arctan2(np.einsum("ij,ij->i", np.cross(n1, n2), e) / le,
                       np.einsum("ij,ij->i", n1, n2))
    return N, A, e, le, theta, n1, n2, np.linalg.norm(N1, axis=1), np.linalg.norm(N2, axis=1)


def _face_corners(x, faces):
    """Per face and corner m (opposite the edge p q, p = m+1, q = m+2 mod 3): cot of the angle
    at m, squared edge length |x_p − x_q|², the unit normal n (M, 3) and 2·area (M,)."""
    N = np.cross(x[faces[:, 1]] - x[faces[:, 0]], x[faces[:, 2]] - x[faces[:, 0]])
    twoA = np.linalg.norm(N, axis=1)
    cot, L2 = np.empty((len(faces), 3)), np.empty((len(faces), 3))
    for m in range(3):
        xm, xp, xq = (x[faces[:, (m + s) % 3]] for s in range(3))
        cot[:, m] = np.einsum("ij,ij->i", xp - xm, xq - xm) / twoA
        L2[:, m] = np.einsum("ij,ij->i", xp - xq, xp - xq)
    return cot, L2, N / twoA[:, None], twoA


def nodal_areas(x, faces, area="voronoi"):
    """Nodal areas A_i (N,), c²: "voronoi" ⅛ Σ (cot α_ij + cot β_ij) |x_i − x_j|² (the
    circumcentric dual cell, signed pieces in obtuse triangles, no obtuse switch) or
    "barycentric" ⅓ Σ_T A_T. Both sum to the surface area exactly."""
    n = len(x)
    cot, L2, _, twoA = _face_corners(x, faces)
    if area == "barycentric":
        return np.bincount(faces.ravel(), np.repeat(twoA / 6.0, 3), n)
    if area != "voronoi":
        raise ValueError(f"area must be 'voronoi' or 'barycentric', got {area!r}")
    out = np.zeros(n)
    for m in range(3):
        w = 0.125 * cot[:, m] * L2[:, m]          # ⅛ cot_m |x_p − x_q|² to p and to q
        out += np.bincount(faces[:, (m + 1) % 3], w, n) + np.bincount(faces[:, (m + 2) % 3], w, n)
    return out


def _area_gradient_add(x, faces, g, area, add):
    """add(idx, vec) the gradient of Σ_i g_i A_i (A_i of nodal_areas) with respect to x."""
    cot, L2, n, twoA = _face_corners(x, faces)
    if area == "barycentric":
        d = (g[faces].sum(axis=1) / 3.0)[:, None]
        for m in range(3):
            xp, xq = x[faces[:, (m + 1) % 3]], x[faces[:, (m + 2) % 3]]
            add(faces[:, m], d * 0.5 * np.cross(n, xq - xp))       # ∂A_T/∂x_m
        return
    corners = [x[faces[:, m]] for m in range(3)]
    # ∂(2A)/∂x_a = n × (x_c − x_b) for the corners (a, b, c) in face order
    d2A = [np.cross(n, corners[(a + 2) % 3] - corners[(a + 1) % 3]) for a in range(3)]
    for m in range(3):
        p, q = (m + 1) % 3, (m + 2) % 3
        xm, xp, xq = corners[m], corners[p], corners[q]
        w = (0.125 * (g[faces[:, p]] + g[faces[:, q]]))[:, None]
        c, L = cot[:, m, None], L2[:, m, None]
        inv = (1.0 / twoA)[:, None]
        # ⅛ (g_p + g_q) [cot_m ∂L_m + L_m ∂cot_m], cot_m = d_m / 2A, d_m = (x_p − x_m)·(x_q − x_m)
        dd = {m: -(xp - xm) - (xq - xm), p: xq - xm, q: xp - xm}
        for a in range(3):
            dcot = (dd[a] - c * d2A[a]) * inv
            dL = 2.0 * (xp - xq) if a == p else -2.0 * (xp - xq) if a == q else 0.0
            add(faces[:, a], w * (c * dL + L * dcot))


def edge_curvature(x, hg, area="voronoi"):
    """Jülicher's nodal mean curvature H_i = M_i / A_i (N,), 1/c, and the nodal areas A_i (N,), c².

    M_i = ¼ Σ_{e ∋ i} l_e θ_e. With Voronoi areas H = 1/R + O(h²) at every node of an icosphere
    of radius R; with barycentric areas the ratio is inconsistent (A_i ≠ ¼ Σ l_e d_e), 15 % off
    at the 12 five-valent nodes at every level.
    """
    x = np.asarray(x, dtype=float)
    n = len(x)
    _, _, _, le, theta, *_ = _geometry(x, hg)
    w = 0.25 * le * theta
    M = np.bincount(hg.ijkl[:, 0], w, n) + np.bincount(hg.ijkl[:, 1], w, n)
    Ai = nodal_areas(x, hg.faces, area)
    if Ai.min() <= 0.0:
        bad = int(np.argmin(Ai))
        _refuse_area(area, bad, Ai[bad])
    return M / Ai, Ai


class DegenerateGeometry(ValueError):
    """A configuration outside the energy scheme's domain: a nodal area ≤ 0, where H = M/A is
    undefined. The stiff integrator rejects a trial step that reaches one (it shrinks the step)."""


def _refuse_area(area, bad, value):
    """The DegenerateGeometry error for a nodal area ≤ 0 (node bad, area value), where H = M/A is undefined."""
    raise DegenerateGeometry(f"membrane.bending_scheme = \"energy\": the {area} area of node {bad} is "
                     f"{value:.3g} ≤ 0 (obtuse triangles around it), so H = M/A is undefined; "
                     "use bending_scheme = \"meyer\" or a finer mesh")


def bending_energy_edge(x, hg, H0, kappa_b, area="voronoi"):
    """E_h = 2 κ_b Σ_i (H_i − H0_i)² A_i (Jülicher H, nodal areas `area`), units G c²."""
    H, Ai = edge_curvature(x, hg, area)
    return float(2.0 * kappa_b * np.sum((H - H0) ** 2 * Ai))


def bending_forces_energy(x, hg, H0, kappa_b, area="voronoi"):
    """Nodal bending force on the fluid F = −∂E_h/∂x (N, 3), units G c, exact gradient.

    With H_i = M_i/A_i: ∂E_h/∂M_i = 4 κ_b (H_i − H0_i), ∂E_h/∂A_i = 2 κ_b (H0_i² − H_i²), and
    ∂(l θ) = θ ∂l + l ∂θ per hinge; the area term is _area_gradient_add.
    Dihedral gradient (hinge i j, flaps k, l; h_k = 2A_ijk/l, t_k = (x_k − x_i)·e/l²):
    ∂θ/∂x_k = −n1/h_k, ∂θ/∂x_l = −n2/h_l, ∂θ/∂x_i = (1 − t_k) n1/h_k + (1 − t_l) n2/h_l,
    ∂θ/∂x_j = t_k n1/h_k + t_l n2/h_l (these sum to zero, and give no torque).
    """
    x = np.asarray(x, dtype=float)
    n = len(x)
    _, _, e, le, theta, n1, n2, twoA1, twoA2 = _geometry(x, hg)
    i, j, k, l_ = hg.ijkl.T
    H, _ = edge_curvature(x, hg, area)
    dM = 4.0 * kappa_b * (H - H0)                   # ∂E/∂M_i
    dA = 2.0 * kappa_b * (H0 * H0 - H * H)          # ∂E/∂A_i
    grad = np.zeros((n, 3))

    def add(idx, vec):
        vec = np.broadcast_to(vec, (len(idx), 3))
        for r in range(3):
            grad[:, r] += np.bincount(idx, vec[:, r], n)

    # hinges: c_e ∂(l θ), c_e = ¼ (∂E/∂M_i + ∂E/∂M_j)
    c = 0.25 * (dM[i] + dM[j])
    eh = e / le[:, None]
    ak = n1 * (le / twoA1)[:, None]                 # n1 / h_k
    al = n2 * (le / twoA2)[:, None]                 # n2 / h_l
    tk = (np.einsum("ij,ij->i", x[k] - x[i], e) / le ** 2)[:, None]
    tl = (np.einsum("ij,ij->i", x[l_] - x[i], e) / le ** 2)[:, None]
    cl, ct = (c * le)[:, None], (c * theta)[:, None]
    add(i, -ct * eh + cl * ((1.0 - tk) * ak + (1.0 - tl) * al))
    add(j, ct * eh + cl * (tk * ak + tl * al))
    add(k, -cl * ak)
    add(l_, -cl * al)
    _area_gradient_add(x, hg.faces, dA, area, add)
    return -grad


# ----------------------------------------------------------------------------- compiled


def _compiled_args(x, hg, area):
    if area not in _AREA_IDS:
        raise ValueError(f"area must be 'voronoi' or 'barycentric', got {area!r}")
    return (np.ascontiguousarray(x, dtype=np.float64),
            np.ascontiguousarray(hg.faces, dtype=np.int64),
            np.ascontiguousarray(hg.ijkl, dtype=np.int64), _AREA_IDS[area])


def edge_curvature_compiled(x, hg, area="voronoi"):
    """edge_curvature by the compiled kernel: (H_i = M_i/A_i (N,) 1/c, A_i (N,) c²); the same
    ValueError where an area is ≤ 0."""
    x, faces, ijkl, aid = _compiled_args(x, hg, area)
    H, Ai, bad, amin = _ek.edge_curvature_kernel(x, faces, ijkl, aid)
    if amin <= 0.0:
        _refuse_area(area, int(bad), amin)
    return H, Ai


def bending_energy_edge_compiled(x, hg, H0, kappa_b, area="voronoi"):
    """bending_energy_edge by the compiled kernel: E_h = 2 κ_b Σ_i (H_i − H0_i)² A_i, G c²."""
    x, faces, ijkl, aid = _compiled_args(x, hg, area)
    E, bad, amin = _ek.bending_energy_kernel(x, faces, ijkl,
                                             np.ascontiguousarray(H0, dtype=np.float64),
                                             float(kappa_b), aid)
    if amin <= 0.0:
        _refuse_area(area, int(bad), amin)
    return float(E)


def bending_forces_energy_compiled(x, hg, H0, kappa_b, area="voronoi", out=None):
    """bending_forces_energy by the compiled kernel: F = −∂E_h/∂x (N, 3), units G c.

    out (N, 3) float64 C-contiguous, optional: F is added to it in place and out returned
    (left unchanged if the ValueError for an area ≤ 0 is raised).
    """
    x, faces, ijkl, aid = _compiled_args(x, hg, area)
    if out is None:
        out = np.zeros_like(x)
    _, bad, amin = _ek.bending_forces_energy_add(x, faces, ijkl,
                                                 np.ascontiguousarray(H0, dtype=np.float64),
                                                 float(kappa_b), aid, out)
    if amin <= 0.0:
        _refuse_area(area, int(bad), amin)
    return out


__all__ = ["Hinges", "hinges", "nodal_areas", "edge_curvature", "bending_energy_edge",
           "bending_forces_energy", "edge_curvature_compiled", "bending_energy_edge_compiled",
           "bending_forces_energy_compiled"]
