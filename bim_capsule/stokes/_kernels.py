"""Numba kernels of the Stokes single layer (the plain-numpy reference is in single_layer.py).

Every kernel computes exactly the discretisation of ``single_layer.py``; tests keep the two
equal to round-off. Units: lengths in c, viscosity μ = 1, densities in force per area.

Which rule each (target, triangle) pair gets, and the points of the polar and adaptive rules,
come from _rules.py (triangle_rule, child_accepted, polar_points, adaptive_points), shared with
the near-field plan; this file holds the sums.
The regular rules are stacked: rule r occupies points offsets[r] … offsets[r+1] − 1.
The single-layer kernel sums the base rule over *all* triangles in one branch-free SIMD pass
and then, for the few triangles that need a better rule, adds (better rule − base rule).
"""
import numpy as np
from numba import njit, prange

from ._rules import (POLAR, adaptive_points, child_accepted, contains, dist2, near_size,
                     polar_points, polar_size, rotate_to, rule_scratch, triangle_rule)

INV_8PI = 1.0 / (8.0 * np.pi)

# Reassociation lets LLVM vectorise the reductions; x ** -0.5 (not 1/np.sqrt, which numba keeps
# scalar) is lowered to the IEEE vector sqrt and division: no approximate instruction is used.
_FAST = {"reassoc", "nsz", "contract", "nnan", "ninf", "arcp"}


@njit(cache=True, inline="always")
def area_normal(x, a, b, c):
    """Area A and unit normal (n0, n1, n2) of the flat triangle (x_a, x_b, x_c), outward for
    counter-clockwise corners: A n = ½ (x_b − x_a) × (x_c − x_a)."""
    e10, e11, e12 = x[b, 0] - x[a, 0], x[b, 1] - x[a, 1], x[b, 2] - x[a, 2]
    e20, e21, e22 = x[c, 0] - x[a, 0], x[c, 1] - x[a, 1], x[c, 2] - x[a, 2]
    n0 = 0.5 * (e11 * e22 - e12 * e21)
    n1 = 0.5 * (e12 * e20 - e10 * e22)
    n2 = 0.5 * (e10 * e21 - e11 * e20)
    A = np.sqrt(n0 * n0 + n1 * n1 + n2 * n2)
    return A, n0 / A, n1 / A, n2 / A


@njit(cache=True, parallel=True)
def face_geometry(x, faces):
    """Per face: area A (M,), unit normal n (M, 3), centroid (M, 3), squared longest edge (M,)."""
    M = faces.shape[0]
    area = np.empty(M)
    normal = np.empty((M, 3))
    cen = np.empty((M, 3))
    h2 = np.empty(M)
    for t in prange(M):
        a, b, c = faces[t, 0], faces[t, 1], faces[t, 2]
        area[t], normal[t, 0], normal[t, 1], normal[t, 2] = area_normal(x, a, b, c)
        e10, e11, e12 = x[b, 0] - x[a, 0], x[b, 1] - x[a, 1], x[b, 2] - x[a, 2]
        e20, e21, e22 = x[c, 0] - x[a, 0], x[c, 1] - x[a, 1], x[c, 2] - x[a, 2]
        e30, e31, e32 = x[c, 0] - x[b, 0], x[c, 1] - x[b, 1], x[c, 2] - x[b, 2]
        for d in range(3):
            cen[t, d] = (x[a, d] + x[b, d] + x[c, d]) / 3.0
        h2[t] = max(e10 * e10 + e11 * e11 + e12 * e12, e20 * e20 + e21 * e21 + e22 * e22,
                    e30 * e30 + e31 * e31 + e32 * e32)
    return area, normal, cen, h2


@njit(cache=True, parallel=True)
def rule_values(faces, v, bary):
    """Nodal 3-vectors v (N, 3) interpolated linearly to the stacked rule points of every
    triangle, (M, Q, 3): the points themselves (v = x) or the density (v = Δf)."""
    M = faces.shape[0]
    Q = bary.shape[0]
    f = np.empty((M, Q, 3))
    for t in prange(M):
        a, b, c = faces[t, 0], faces[t, 1], faces[t, 2]
        for q in range(Q):
            l0, l1, l2 = bary[q, 0], bary[q, 1], bary[q, 2]
            for d in range(3):
                f[t, q, d] = l0 * v[a, d] + l1 * v[b, d] + l2 * v[c, d]
    return f


@njit(cache=True)
def rule_points(x, faces, area, bary, w):
    """Quadrature points y (M, Q, 3) and weights A_T w_q (M, Q) of the stacked regular rules."""
    wa = np.empty((faces.shape[0], bary.shape[0]))
    for t in range(faces.shape[0]):
        for q in range(bary.shape[0]):
            wa[t, q] = area[t] * w[q]
    return rule_values(faces, x, bary), wa


@njit(cache=True, parallel=True)
def base_soa(y, wa, fq, normal, q0, q1):
    """Structure-of-arrays copy of the base rule (points q0 … q1 − 1 of every triangle):
    Y (3, P) points, WF (3, P) = A w Δf, WN (3, P) = A w n_T, P = M (q1 − q0)."""
    M = y.shape[0]
    nq = q1 - q0
    P = M * nq
    Y = np.empty((3, P))
    WF = np.empty((3, P))
    WN = np.empty((3, P))
    for t in prange(M):
        for q in range(nq):
            k = t * nq + q
            w = wa[t, q0 + q]
            for d in range(3):
                Y[d, k] = y[t, q0 + q, d]
                WF[d, k] = w * fq[t, q0 + q, d]
                WN[d, k] = w * normal[t, d]
    return Y, WF, WN


@njit(cache=True, fastmath=_FAST)
def stokeslet_dot(r0, r1, r2, g0, g1, g2):
    """G(r)·g with the Stokeslet G_ij = δ_ij/r + r_i r_j/r³ (r = x − y in c, g any 3-vector),
    without forming G: g/r + r (r·g)/r³. The one pointwise kernel of the SIMD reductions
    (LLVM inlines it; the loops vectorise as before, measured)."""
    inv = (r0 * r0 + r1 * r1 + r2 * r2) ** -0.5
    rg = (r0 * g0 + r1 * g1 + r2 * g2) * inv * inv * inv
    return g0 * inv + r0 * rg, g1 * inv + r1 * rg, g2 * inv + r2 * rg


@njit(cache=True, fastmath=_FAST)
def soa_sum(xi0, xi1, xi2, pi, Y, WF, WN, k0, k1):
    """Σ_{k0 ≤ k < k1} G(x_i − Y_k)·(WF_k − p_i WN_k) over structure-of-arrays points (SIMD);
    k0 = 0, k1 = Y.shape[1]: the base rule on every triangle (``base_soa``).

    The index runs unsigned: numba wraps a signed index that might be negative (i < 0 → i + n),
    and when the loop starts at a run-time k0 LLVM cannot drop that select, so it loads the
    points with AVX gathers instead of contiguous vector loads (measured: the plan's adaptive
    sums 2.3× slower)."""
    a0 = 0.0
    a1 = 0.0
    a2 = 0.0
    for k in range(np.uint64(k0), np.uint64(k1)):
        u0, u1, u2 = stokeslet_dot(xi0 - Y[0, k], xi1 - Y[1, k], xi2 - Y[2, k],
                                   WF[0, k] - pi * WN[0, k], WF[1, k] - pi * WN[1, k],
                                   WF[2, k] - pi * WN[2, k])
        a0 += u0
        a1 += u1
        a2 += u2
    return a0, a1, a2


@njit(cache=True, fastmath=_FAST)
def _pair_sum(R, G, n):
    """Σ_k G(R_k)·G_k over the first n buffered (r, weighted density) pairs (SIMD)."""
    a0 = 0.0
    a1 = 0.0
    a2 = 0.0
    for k in range(n):
        u0, u1, u2 = stokeslet_dot(R[0, k], R[1, k], R[2, k], G[0, k], G[1, k], G[2, k])
        a0 += u0
        a1 += u1
        a2 += u2
    return a0, a1, a2


@njit(cache=True)
def _grow(R, G, n, extra):
    """Larger buffers with room for n + extra pairs (the first n kept)."""
    cap = max(2 * R.shape[1], n + extra)
    R2 = np.empty((3, cap))
    G2 = np.empty((3, cap))
    R2[:, :n] = R[:, :n]
    G2[:, :n] = G[:, :n]
    return R2, G2


@njit(cache=True)
def _push_rule(R, G, n, xi0, xi1, xi2, pi, t, y, wa, fq, n0, n1, n2, q0, q1, sign):
    """Append the regular points q0 … q1 − 1 of triangle t, weights times ``sign``."""
    for q in range(q0, q1):
        w = sign * wa[t, q]
        R[0, n] = xi0 - y[t, q, 0]
        R[1, n] = xi1 - y[t, q, 1]
        R[2, n] = xi2 - y[t, q, 2]
        G[0, n] = w * (fq[t, q, 0] - pi * n0)
        G[1, n] = w * (fq[t, q, 1] - pi * n1)
        G[2, n] = w * (fq[t, q, 2] - pi * n2)
        n += 1
    return n


@njit(cache=True)
def _push_bary(R, G, n, x, density, i, ia, ib, ic, pi, n0, n1, n2, lam, wq, K, rvec, use_rvec):
    """Append K points given by barycentrics lam on (ia, ib, ic) and weights wq; r = x_i − y,
    or the precomputed rvec (polar rule)."""
    for q in range(K):
        l0, l1, l2 = lam[q, 0], lam[q, 1], lam[q, 2]
        w = wq[q]
        for d in range(3):
            if use_rvec:
                R[d, n] = rvec[q, d]
            else:
                R[d, n] = x[i, d] - (l0 * x[ia, d] + l1 * x[ib, d] + l2 * x[ic, d])
        G[0, n] = w * (l0 * density[ia, 0] + l1 * density[ib, 0] + l2 * density[ic, 0] - pi * n0)
        G[1, n] = w * (l0 * density[ia, 1] + l1 * density[ib, 1] + l2 * density[ic, 1] - pi * n1)
        G[2, n] = w * (l0 * density[ia, 2] + l1 * density[ib, 2] + l2 * density[ic, 2] - pi * n2)
        n += 1
    return n


@njit(cache=True, parallel=True)
def single_layer_kernel(x, faces, density, p, area, normal, cen, h2, y, wa, fq, offsets, thr2,
                        polar, near, Y, WF, WN, nchunk):
    """u_i = 1/(8π) Σ_T ∫_T G(x_i, y)·[Δf(y) − p_i n_T] dS,  G = I/r + r r/r³, r = x_i − y.

    p_i = Δf_i · n_i (subtraction with ∫_S G·n dS = 0). polar, near: the special rules'
    parameters (_rules.polar_points, _rules.adaptive_points); the composite child rule sits after
    the regular rules in the stacked points. (Y, WF, WN) from ``base_soa``; the targets
    are processed in ``nchunk`` interleaved chunks sharing scratch. Returns (N, 3).
    """
    kappa2, ccb = near[0], near[6]
    nchild = near[3].shape[0]
    comp0 = offsets[offsets.shape[0] - 1]
    N = x.shape[0]
    M = faces.shape[0]
    kpol, knear = polar_size(polar), near_size(near)
    base = offsets.shape[0] - 2
    nbase = offsets[base + 1] - offsets[base]
    nbest = offsets[1] - offsets[0]
    r_list = kappa2
    if thr2.shape[0] > 0:
        r_list = max(kappa2, thr2[thr2.shape[0] - 1])
    need = nbase + max(kpol, 4 * knear, nbest)       # most buffer entries one triangle adds
    nchunk = max(1, min(N, nchunk))
    out = np.empty((N, 3))
    for chunk in prange(nchunk):
        # scratch reused by all targets of this chunk (targets chunk, chunk + nchunk, …)
        scratch = rule_scratch(kpol, knear, near[1])
        lam, rvec, wq = scratch[0], scratch[1], scratch[2]
        listed = np.empty(M, dtype=np.int64)
        R = np.empty((3, 4096 + need))
        G = np.empty((3, 4096 + need))
        for i in range(chunk, N, nchunk):
            xi0, xi1, xi2 = x[i, 0], x[i, 1], x[i, 2]
            pi = p[i]
            # base rule on every triangle
            a0, a1, a2 = soa_sum(xi0, xi1, xi2, pi, Y, WF, WN, 0, Y.shape[1])
            # triangles that need a better rule: those containing node i and the near ones
            nn = 0
            for t in range(M):
                if contains(faces, t, i) or dist2(xi0, xi1, xi2, cen, t) < r_list * h2[t]:
                    listed[nn] = t
                    nn += 1
            nb = 0
            for j in range(nn):
                t = listed[j]
                n0, n1, n2 = normal[t, 0], normal[t, 1], normal[t, 2]
                if nb + need > R.shape[1]:
                    R, G = _grow(R, G, nb, need)
                # − base rule of this triangle
                nb = _push_rule(R, G, nb, xi0, xi1, xi2, pi, t, y, wa, fq, n0, n1, n2,
                                offsets[base], offsets[base + 1], -1.0)
                rule = triangle_rule(contains(faces, t, i), dist2(xi0, xi1, xi2, cen, t), h2[t],
                                     kappa2, thr2)
                if rule >= 0:                                    # + the better regular rule
                    nb = _push_rule(R, G, nb, xi0, xi1, xi2, pi, t, y, wa, fq, n0, n1, n2,
                                    offsets[rule], offsets[rule + 1], 1.0)
                elif rule == POLAR:                              # + the polar rule (r given)
                    v0, v1, v2 = rotate_to(faces, t, i)
                    K = polar_points(x, v0, v1, v2, area[t], polar, lam, rvec, wq)
                    nb = _push_bary(R, G, nb, x, density, i, v0, v1, v2, pi, n0, n1, n2,
                                    lam, wq, K, rvec, True)
                else:                                            # + the adaptive rule, by child
                    v0, v1, v2 = faces[t, 0], faces[t, 1], faces[t, 2]
                    for c in range(4):
                        if child_accepted(x, i, v0, v1, v2, ccb, c, kappa2, h2[t]):
                            q0 = comp0 + c * nchild
                            nb = _push_rule(R, G, nb, xi0, xi1, xi2, pi, t, y, wa, fq,
                                            n0, n1, n2, q0, q0 + nchild, 1.0)
                        else:
                            K = adaptive_points(x, i, v0, v1, v2, area[t], c, near, scratch)
                            nb = _push_bary(R, G, nb, x, density, i, v0, v1, v2, pi, n0, n1, n2,
                                            lam, wq, K, rvec, False)
            c0, c1, c2 = _pair_sum(R, G, nb)
            out[i, 0] = (a0 + c0) * INV_8PI
            out[i, 1] = (a1 + c1) * INV_8PI
            out[i, 2] = (a2 + c2) * INV_8PI
    return out


@njit(cache=True)
def _add_point(blk, sn, l0, l1, l2, w, r0, r1, r2, n0, n1, n2):
    """Accumulate w G(r) into the three vertex blocks (weights λ_k) and w G·n_T into sn,
    G_ij = δ_ij/r + r_i r_j/r³. The tensor is formed here, not in a separate pointwise function:
    a njit ``stokeslet(r) -> 6-tuple`` called from here made mobility_matrix 1.7–1.8× slower
    (CPU time, levels 2–3, benchmarks/compare_kernels.py), so this piece keeps the inline form."""
    inv = 1.0 / np.sqrt(r0 * r0 + r1 * r1 + r2 * r2)
    inv3 = inv * inv * inv
    g00 = w * (inv + r0 * r0 * inv3)
    g11 = w * (inv + r1 * r1 * inv3)
    g22 = w * (inv + r2 * r2 * inv3)
    g01 = w * (r0 * r1 * inv3)
    g02 = w * (r0 * r2 * inv3)
    g12 = w * (r1 * r2 * inv3)
    for k in range(3):
        lk = l0 if k == 0 else (l1 if k == 1 else l2)
        blk[k, 0] += lk * g00
        blk[k, 1] += lk * g11
        blk[k, 2] += lk * g22
        blk[k, 3] += lk * g01
        blk[k, 4] += lk * g02
        blk[k, 5] += lk * g12
    sn[0] += g00 * n0 + g01 * n1 + g02 * n2
    sn[1] += g01 * n0 + g11 * n1 + g12 * n2
    sn[2] += g02 * n0 + g12 * n1 + g22 * n2


@njit(cache=True)
def _scatter(Mat, i, blk, verts):
    """Mat[3i:3i+3, 3v:3v+3] += symmetric 3×3 block k, for the face's vertices v = verts[k]."""
    for k in range(3):
        c = 3 * verts[k]
        r = 3 * i
        Mat[r, c] += blk[k, 0]
        Mat[r + 1, c + 1] += blk[k, 1]
        Mat[r + 2, c + 2] += blk[k, 2]
        Mat[r, c + 1] += blk[k, 3]
        Mat[r + 1, c] += blk[k, 3]
        Mat[r, c + 2] += blk[k, 4]
        Mat[r + 2, c] += blk[k, 4]
        Mat[r + 1, c + 2] += blk[k, 5]
        Mat[r + 2, c + 1] += blk[k, 5]


@njit(cache=True, parallel=True)
def mobility_kernel(x, faces, nnode, area, normal, cen, h2, y, wa, bary, offsets, thr2,
                    polar, near):
    """Dense (3N, 3N) matrix of the single-layer operator, subtraction included.

    M[i, j] = 1/(8π) Σ_{T ∋ j} ∫_T λ_j(y) G(x_i, y) dS
              − δ_ij 1/(8π) [Σ_T ∫_T G(x_i, y)·n_T dS] n_iᵀ.
    Same rules as ``single_layer_kernel`` (every triangle with its own rule, no base pass).
    """
    kappa2, ccb = near[0], near[6]
    nchild = near[3].shape[0]
    comp0 = offsets[offsets.shape[0] - 1]
    N = x.shape[0]
    M = faces.shape[0]
    kpol, knear = polar_size(polar), near_size(near)
    Mat = np.zeros((3 * N, 3 * N))
    for i in prange(N):
        scratch = rule_scratch(kpol, knear, near[1])
        lam, rvec, wq = scratch[0], scratch[1], scratch[2]
        blk = np.empty((3, 6))
        sn = np.zeros(3)
        verts = np.empty(3, dtype=np.int64)
        xi0, xi1, xi2 = x[i, 0], x[i, 1], x[i, 2]
        for t in range(M):
            n0, n1, n2 = normal[t, 0], normal[t, 1], normal[t, 2]
            blk[:, :] = 0.0
            rule = triangle_rule(contains(faces, t, i), dist2(xi0, xi1, xi2, cen, t), h2[t],
                                 kappa2, thr2)
            if rule >= 0:
                verts[0], verts[1], verts[2] = faces[t, 0], faces[t, 1], faces[t, 2]
                for q in range(offsets[rule], offsets[rule + 1]):
                    _add_point(blk, sn, bary[q, 0], bary[q, 1], bary[q, 2], wa[t, q],
                               xi0 - y[t, q, 0], xi1 - y[t, q, 1], xi2 - y[t, q, 2], n0, n1, n2)
                _scatter(Mat, i, blk, verts)
                continue
            if rule == POLAR:                                    # r given (no cancellation)
                v0, v1, v2 = rotate_to(faces, t, i)
                verts[0], verts[1], verts[2] = v0, v1, v2
                K = polar_points(x, v0, v1, v2, area[t], polar, lam, rvec, wq)
                for q in range(K):
                    _add_point(blk, sn, lam[q, 0], lam[q, 1], lam[q, 2], wq[q],
                               rvec[q, 0], rvec[q, 1], rvec[q, 2], n0, n1, n2)
                _scatter(Mat, i, blk, verts)
                continue
            v0, v1, v2 = faces[t, 0], faces[t, 1], faces[t, 2]          # the adaptive rule
            verts[0], verts[1], verts[2] = v0, v1, v2
            for c in range(4):
                if child_accepted(x, i, v0, v1, v2, ccb, c, kappa2, h2[t]):
                    q0 = comp0 + c * nchild                      # the precomputed child rule
                    for q in range(q0, q0 + nchild):
                        _add_point(blk, sn, bary[q, 0], bary[q, 1], bary[q, 2], wa[t, q],
                                   xi0 - y[t, q, 0], xi1 - y[t, q, 1], xi2 - y[t, q, 2],
                                   n0, n1, n2)
                    continue
                K = adaptive_points(x, i, v0, v1, v2, area[t], c, near, scratch)
                for q in range(K):
                    l0, l1, l2 = lam[q, 0], lam[q, 1], lam[q, 2]
                    _add_point(blk, sn, l0, l1, l2, wq[q],
                               xi0 - (l0 * x[v0, 0] + l1 * x[v1, 0] + l2 * x[v2, 0]),
                               xi1 - (l0 * x[v0, 1] + l1 * x[v1, 1] + l2 * x[v2, 1]),
                               xi2 - (l0 * x[v0, 2] + l1 * x[v1, 2] + l2 * x[v2, 2]),
                               n0, n1, n2)
            _scatter(Mat, i, blk, verts)
        r = 3 * i
        for a in range(3):                     # subtraction: − (∫ G·n_T dS) ⊗ n_i
            for b in range(3):
                Mat[r + a, r + b] -= sn[a] * nnode[i, b]
        for a in range(3):
            for c in range(3 * N):
                Mat[r + a, c] *= INV_8PI
    return Mat
