"""Compiled (numba) kernels of the membrane forces: the hot path of every time step.

Each kernel mirrors a plain-numpy reference of the same formula (laws.py, inplane.py,
bending.py); tests/test_membrane_*.py keep the two equal to ~1e-12 relative. Nondimensional
units (physics.md): lengths in c, forces in G·c (G = 1), bending modulus κ_b = K_B/(c² G).
"""
import math

import numpy as np
from numba import njit

from .laws import NEO_HOOKEAN_ID

TWO_PI = 2.0 * math.pi


@njit(cache=True)
def law_energy(law_id, C, I1, I2):
    """W(I1, I2) per unit rest area (units G): Skalak (law_id 0) or neo-Hookean (1)."""
    if law_id == NEO_HOOKEAN_ID:
        return 0.5 * (I1 - 1.0 + 1.0 / (1.0 + I2))              # neo-Hookean, physics.md
    return 0.25 * ((I1 * I1 + 2.0 * I1 - 2.0 * I2) + C * I2 * I2)  # Skalak, physics.md


@njit(cache=True)
def law_derivatives(law_id, C, I1, I2):
    """(∂W/∂I1, ∂W/∂I2) of law_id (units G)."""
    if law_id == NEO_HOOKEAN_ID:
        return 0.5, -0.5 / ((1.0 + I2) * (1.0 + I2))
    return 0.5 * (I1 + 1.0), 0.5 * (C * I2 - 1.0)


# ----------------------------------------------------------------------------- in-plane


@njit(cache=True)
def _face_invariants(x, faces, dm_inv, f):
    """F = D_s D_m⁻¹ (columns F0, F1) and C = FᵀF of face f (Charrier et al. 1989)."""
    i0, i1, i2 = faces[f, 0], faces[f, 1], faces[f, 2]
    a = dm_inv[f, 0, 0]
    b = dm_inv[f, 0, 1]
    c = dm_inv[f, 1, 0]
    d = dm_inv[f, 1, 1]
    F0 = np.empty(3)
    F1 = np.empty(3)
    for r in range(3):
        e1 = x[i1, r] - x[i0, r]
        e2 = x[i2, r] - x[i0, r]
        F0[r] = e1 * a + e2 * c
        F1[r] = e1 * b + e2 * d
    C11 = F0[0] * F0[0] + F0[1] * F0[1] + F0[2] * F0[2]
    C12 = F0[0] * F1[0] + F0[1] * F1[1] + F0[2] * F1[2]
    C22 = F1[0] * F1[0] + F1[1] * F1[1] + F1[2] * F1[2]
    return F0, F1, C11, C12, C22


@njit(cache=True)
def inplane_energy_kernel(x, faces, dm_inv, area0, law_id, C):
    """E = Σ_T A0_T W(I1, I2) (units G c²), I1 = tr C − 2, I2 = det C − 1."""
    E = 0.0
    for f in range(faces.shape[0]):
        F0, F1, C11, C12, C22 = _face_invariants(x, faces, dm_inv, f)
        E += area0[f] * law_energy(law_id, C, C11 + C22 - 2.0, C11 * C22 - C12 * C12 - 1.0)
    return E


@njit(cache=True)
def inplane_forces_add(x, faces, dm_inv, area0, law_id, C, out):
    """Add the in-plane nodal forces on the fluid, −∂E/∂x (units G c), to out (N, 3).

    Per face: P = ∂W/∂F = 2 W_1 F + 2 W_2 F adj(C), ∂E/∂D_s = A0 P D_m⁻ᵀ (Charrier et al.).
    """
    for f in range(faces.shape[0]):
        i0, i1, i2 = faces[f, 0], faces[f, 1], faces[f, 2]
        F0, F1, C11, C12, C22 = _face_invariants(x, faces, dm_inv, f)
        W1, W2 = law_derivatives(law_id, C, C11 + C22 - 2.0, C11 * C22 - C12 * C12 - 1.0)
        a = dm_inv[f, 0, 0]
        b = dm_inv[f, 0, 1]
        c = dm_inv[f, 1, 0]
        d = dm_inv[f, 1, 1]
        A0 = area0[f]
        for r in range(3):
            P0 = 2.0 * W1 * F0[r] + 2.0 * W2 * (F0[r] * C22 - F1[r] * C12)
            P1 = 2.0 * W1 * F1[r] + 2.0 * W2 * (F1[r] * C11 - F0[r] * C12)
            g1 = A0 * (P0 * a + P1 * b)          # ∂E/∂(x1 − x0)
            g2 = A0 * (P0 * c + P1 * d)          # ∂E/∂(x2 − x0)
            out[i0, r] += g1 + g2
            out[i1, r] -= g1
            out[i2, r] -= g2


# ----------------------------------------------------------------------------- bending


@njit(cache=True)
def bending_geometry(x, faces):
    """Meyer et al. (2002) discrete operators at the nodes of a closed mesh.

    Returns (area, kvec, normal, H, KG, cot):
      area   (N,)   mixed Voronoi area A_M (obtuse-triangle rule)
      kvec   (N, 3) mean-curvature normal K = (1/2A_M) Σ_j (cot α + cot β)(x_i − x_j)
      normal (N, 3) unit vertex normal, area-weighted face normals
      H      (N,)   signed mean curvature ½ K·n (> 0 on a sphere)
      KG     (N,)   Gaussian curvature (2π − Σθ)/A_M
      cot    (M, 3) cotangent of the angle at each face corner
    """
    N = x.shape[0]
    M = faces.shape[0]
    area = np.zeros(N)
    kvec = np.zeros((N, 3))
    nrm = np.zeros((N, 3))
    angsum = np.zeros(N)
    cot = np.empty((M, 3))
    for f in range(M):
        v0, v1, v2 = faces[f, 0], faces[f, 1], faces[f, 2]
        # edge vectors: e0 = x2 − x1 (opposite corner 0), e1 = x0 − x2, e2 = x1 − x0
        e0 = x[v2] - x[v1]
        e1 = x[v0] - x[v2]
        e2 = x[v1] - x[v0]
        nx = e2[1] * (-e1[2]) - e2[2] * (-e1[1])      # (x1 − x0) × (x2 − x0)
        ny = e2[2] * (-e1[0]) - e2[0] * (-e1[2])
        nz = e2[0] * (-e1[1]) - e2[1] * (-e1[0])
        twoA = math.sqrt(nx * nx + ny * ny + nz * nz)
        A = 0.5 * twoA
        # dot products at the corners: corner 0 between e2 and −e1, etc.
        d0 = -(e2[0] * e1[0] + e2[1] * e1[1] + e2[2] * e1[2])
        d1 = -(e0[0] * e2[0] + e0[1] * e2[1] + e0[2] * e2[2])
        d2 = -(e1[0] * e0[0] + e1[1] * e0[1] + e1[2] * e0[2])
        c0 = d0 / twoA
        c1 = d1 / twoA
        c2 = d2 / twoA
        cot[f, 0] = c0
        cot[f, 1] = c1
        cot[f, 2] = c2
        angsum[v0] += math.atan2(twoA, d0)
        angsum[v1] += math.atan2(twoA, d1)
        angsum[v2] += math.atan2(twoA, d2)
        l0 = e0[0] * e0[0] + e0[1] * e0[1] + e0[2] * e0[2]
        l1 = e1[0] * e1[0] + e1[1] * e1[1] + e1[2] * e1[2]
        l2 = e2[0] * e2[0] + e2[1] * e2[1] + e2[2] * e2[2]
        # mixed Voronoi area (Meyer et al., obtuse-triangle rule)
        if d0 < 0.0:
            area[v0] += 0.5 * A
            area[v1] += 0.25 * A
            area[v2] += 0.25 * A
        elif d1 < 0.0:
            area[v0] += 0.25 * A
            area[v1] += 0.5 * A
            area[v2] += 0.25 * A
        elif d2 < 0.0:
            area[v0] += 0.25 * A
            area[v1] += 0.25 * A
            area[v2] += 0.5 * A
        else:
            area[v0] += 0.125 * (l1 * c1 + l2 * c2)
            area[v1] += 0.125 * (l2 * c2 + l0 * c0)
            area[v2] += 0.125 * (l0 * c0 + l1 * c1)
        for r in range(3):
            # ½ Σ cot (x_i − x_j) over the two edges of each corner
            kvec[v0, r] += 0.5 * (c1 * e1[r] - c2 * e2[r])
            kvec[v1, r] += 0.5 * (c2 * e2[r] - c0 * e0[r])
            kvec[v2, r] += 0.5 * (c0 * e0[r] - c1 * e1[r])
        nrm[v0, 0] += nx
        nrm[v0, 1] += ny
        nrm[v0, 2] += nz
        nrm[v1, 0] += nx
        nrm[v1, 1] += ny
        nrm[v1, 2] += nz
        nrm[v2, 0] += nx
        nrm[v2, 1] += ny
        nrm[v2, 2] += nz
    H = np.empty(N)
    KG = np.empty(N)
    for i in range(N):
        s = math.sqrt(nrm[i, 0] ** 2 + nrm[i, 1] ** 2 + nrm[i, 2] ** 2)
        h = 0.0
        for r in range(3):
            nrm[i, r] /= s
            kvec[i, r] /= area[i]
            h += kvec[i, r] * nrm[i, r]
        H[i] = 0.5 * h                                  # H = ½ K·n
        KG[i] = (TWO_PI - angsum[i]) / area[i]          # angle deficit
    return area, kvec, nrm, H, KG, cot


@njit(cache=True)
def laplace_beltrami_kernel(faces, cot, area, u):
    """Cotangent Laplace–Beltrami Δ_s u_i = (1/2A_M) Σ_j (cot α + cot β)(u_j − u_i)."""
    L = np.zeros(u.shape[0])
    for f in range(faces.shape[0]):
        v0, v1, v2 = faces[f, 0], faces[f, 1], faces[f, 2]
        c0, c1, c2 = cot[f, 0], cot[f, 1], cot[f, 2]
        # edge (v1, v2) carries cot of corner 0, etc.
        L[v1] += 0.5 * c0 * (u[v2] - u[v1])
        L[v2] += 0.5 * c0 * (u[v1] - u[v2])
        L[v2] += 0.5 * c1 * (u[v0] - u[v2])
        L[v0] += 0.5 * c1 * (u[v2] - u[v0])
        L[v0] += 0.5 * c2 * (u[v1] - u[v0])
        L[v1] += 0.5 * c2 * (u[v0] - u[v1])
    for i in range(u.shape[0]):
        L[i] /= area[i]
    return L


@njit(cache=True)
def remove_rigid_modes_kernel(x, F, w):
    """Subtract w_i (a + b × (x_i − x_c)) from F (in place) so that Σ F = 0 and Σ x × F = 0.

    x_c = Σ w x / Σ w; a = Σ F / Σ w; b = J⁻¹ Σ (x − x_c) × F with J = Σ w (|r|² I − r rᵀ).
    """
    N = x.shape[0]
    W = 0.0
    xc = np.zeros(3)
    for i in range(N):
        W += w[i]
        for r in range(3):
            xc[r] += w[i] * x[i, r]
    for r in range(3):
        xc[r] /= W
    tot = np.zeros(3)
    tq = np.zeros(3)
    J = np.zeros((3, 3))
    for i in range(N):
        r0 = x[i, 0] - xc[0]
        r1 = x[i, 1] - xc[1]
        r2 = x[i, 2] - xc[2]
        tot[0] += F[i, 0]
        tot[1] += F[i, 1]
        tot[2] += F[i, 2]
        tq[0] += r1 * F[i, 2] - r2 * F[i, 1]
        tq[1] += r2 * F[i, 0] - r0 * F[i, 2]
        tq[2] += r0 * F[i, 1] - r1 * F[i, 0]
        rr = r0 * r0 + r1 * r1 + r2 * r2
        J[0, 0] += w[i] * (rr - r0 * r0)
        J[1, 1] += w[i] * (rr - r1 * r1)
        J[2, 2] += w[i] * (rr - r2 * r2)
        J[0, 1] -= w[i] * r0 * r1
        J[0, 2] -= w[i] * r0 * r2
        J[1, 2] -= w[i] * r1 * r2
    J[1, 0] = J[0, 1]
    J[2, 0] = J[0, 2]
    J[2, 1] = J[1, 2]
    # b = J⁻¹ tq by the adjugate (J is symmetric positive definite for a closed surface)
    c00 = J[1, 1] * J[2, 2] - J[1, 2] * J[2, 1]
    c01 = J[1, 2] * J[2, 0] - J[1, 0] * J[2, 2]
    c02 = J[1, 0] * J[2, 1] - J[1, 1] * J[2, 0]
    c11 = J[0, 0] * J[2, 2] - J[0, 2] * J[2, 0]
    c12 = J[0, 1] * J[2, 0] - J[0, 0] * J[2, 1]
    c22 = J[0, 0] * J[1, 1] - J[0, 1] * J[1, 0]
    det = J[0, 0] * c00 + J[0, 1] * c01 + J[0, 2] * c02
    b0 = (c00 * tq[0] + c01 * tq[1] + c02 * tq[2]) / det
    b1 = (c01 * tq[0] + c11 * tq[1] + c12 * tq[2]) / det
    b2 = (c02 * tq[0] + c12 * tq[1] + c22 * tq[2]) / det
    a0 = tot[0] / W
    a1 = tot[1] / W
    a2 = tot[2] / W
    for i in range(N):
        r0 = x[i, 0] - xc[0]
        r1 = x[i, 1] - xc[1]
        r2 = x[i, 2] - xc[2]
        F[i, 0] -= w[i] * (a0 + b1 * r2 - b2 * r1)
        F[i, 1] -= w[i] * (a1 + b2 * r0 - b0 * r2)
        F[i, 2] -= w[i] * (a2 + b0 * r1 - b1 * r0)


@njit(cache=True)
def nodal_surface_gradient(x, faces, nrm, u):
    """Tangential gradient ∇_s u at the nodes (N, 3), units [u]/c: the per-face gradient of the
    linear interpolant, Σ_k u_k n × (x_{k+2} − x_{k+1}) / 2A, averaged over the incident faces
    with area weights and projected on the tangent plane of the vertex normal nrm."""
    N = x.shape[0]
    g = np.zeros((N, 3))
    w = np.zeros(N)
    for f in range(faces.shape[0]):
        v = (faces[f, 0], faces[f, 1], faces[f, 2])
        ax = (x[v[1], 1] - x[v[0], 1]) * (x[v[2], 2] - x[v[0], 2]) \
            - (x[v[1], 2] - x[v[0], 2]) * (x[v[2], 1] - x[v[0], 1])
        ay = (x[v[1], 2] - x[v[0], 2]) * (x[v[2], 0] - x[v[0], 0]) \
            - (x[v[1], 0] - x[v[0], 0]) * (x[v[2], 2] - x[v[0], 2])
        az = (x[v[1], 0] - x[v[0], 0]) * (x[v[2], 1] - x[v[0], 1]) \
            - (x[v[1], 1] - x[v[0], 1]) * (x[v[2], 0] - x[v[0], 0])
        twoA = math.sqrt(ax * ax + ay * ay + az * az)
        nx, ny, nz = ax / twoA, ay / twoA, az / twoA
        gx = 0.0
        gy = 0.0
        gz = 0.0
        for k in range(3):
            a = v[(k + 1) % 3]
            b = v[(k + 2) % 3]
            ex = x[b, 0] - x[a, 0]
            ey = x[b, 1] - x[a, 1]
            ez = x[b, 2] - x[a, 2]
            gx += u[v[k]] * (ny * ez - nz * ey)
            gy += u[v[k]] * (nz * ex - nx * ez)
            gz += u[v[k]] * (nx * ey - ny * ex)
        # face gradient = (gx, gy, gz)/2A; weight A → add (g/2A)·A = g/2
        for k in range(3):
            g[v[k], 0] += 0.5 * gx
            g[v[k], 1] += 0.5 * gy
            g[v[k], 2] += 0.5 * gz
            w[v[k]] += 0.5 * twoA
    for i in range(N):
        gn = 0.0
        for r in range(3):
            g[i, r] /= w[i]
            gn += g[i, r] * nrm[i, r]
        for r in range(3):
            g[i, r] -= gn * nrm[i, r]
    return g


@njit(cache=True)
def bending_forces_add(x, faces, H0, kappa_b, balance, tangential, out):
    """Add the nodal bending forces on the fluid (units G c) to out (N, 3); return E_b.

    f_b = 2 κ_b [Δ_s(H − H0) + 2 (H − H0)(H² − K_G + H0 H)] n, nodal force f_b A_M
    (physics.md, Meyer et al. 2002); E_b = 2 κ_b Σ (H − H0)² A_M.
    tangential: also add −4 κ_b (H − H0) ∇_s H0 A_M, the tangential part of −δE_b/δx that a
    material (nodal) H0 produces and physics.md's normal-only formula omits.
    balance: remove the remaining net force and torque by subtracting an area-weighted
    rigid-body traction (remove_rigid_modes_kernel).
    """
    area, kvec, nrm, H, KG, cot = bending_geometry(x, faces)
    u = H - H0
    L = laplace_beltrami_kernel(faces, cot, area, u)
    E = 0.0
    fb_nodal = np.empty((x.shape[0], 3))
    for i in range(x.shape[0]):
        # Helfrich force with spontaneous curvature H0, physics.md
        fb = 2.0 * kappa_b * (L[i] + 2.0 * u[i] * (H[i] * H[i] - KG[i] + H0[i] * H[i]))
        s = fb * area[i]
        for r in range(3):
            fb_nodal[i, r] = s * nrm[i, r]
        E += 2.0 * kappa_b * u[i] * u[i] * area[i]
    if tangential:
        g = nodal_surface_gradient(x, faces, nrm, H0)
        for i in range(x.shape[0]):
            s = -4.0 * kappa_b * u[i] * area[i]
            for r in range(3):
                fb_nodal[i, r] += s * g[i, r]
    if balance:
        remove_rigid_modes_kernel(x, fb_nodal, area)
    for i in range(x.shape[0]):
        for r in range(3):
            out[i, r] += fb_nodal[i, r]
    return E


@njit(cache=True)
def bending_energy_kernel(x, faces, H0, kappa_b):
    """E_b = 2 κ_b Σ_i (H_i − H0_i)² A_M,i (units G c²)."""
    area, kvec, nrm, H, KG, cot = bending_geometry(x, faces)
    E = 0.0
    for i in range(x.shape[0]):
        E += 2.0 * kappa_b * (H[i] - H0[i]) ** 2 * area[i]
    return E


# ----------------------------------------------------------------------------- both


@njit(cache=True)
def membrane_forces_kernel(x, faces, dm_inv, area0, law_id, C, H0, kappa_b, inplane, bending,
                           balance, tangential):
    """Total nodal force on the fluid (N, 3): in-plane (if inplane) + bending (if bending)."""
    out = np.zeros((x.shape[0], 3))
    if inplane:
        inplane_forces_add(x, faces, dm_inv, area0, law_id, C, out)
    if bending and kappa_b != 0.0:
        bending_forces_add(x, faces, H0, kappa_b, balance, tangential, out)
    return out
