"""Numba kernels of the near-field quadrature plan (the Python side is near_plan.py).

A plan records, per target node i, the triangles that need a better rule than the base rule and
the rule each gets, exactly as ``_kernels.single_layer_kernel`` chooses them for the geometry the
plan is built at; the adaptive subdivision's points are kept as barycentrics on the triangle with
area-normalised weights. ``plan_kernel`` evaluates

    u_i = 1/(8π) [ Σ_{all T} base_T + Σ_{T ∈ plan(i)} (rule_T − base_T) ] ( G·(Δf − p_i n_T) ),
    G = I/r + r r/r³,  r = x_i − y,

with the plan's points mapped onto the *current* triangles (y = Σ_k λ_k x_k, weight A_T w).
The polar rule of the triangles at x_i is recomputed at every call (it depends on the triangle's
shape; which triangles contain x_i is topology). At the plan's own geometry the result is the
kernel's discretisation to round-off. Units: lengths in c, μ = 1, densities in force per area.
"""
import numpy as np
from numba import njit, prange

from ._kernels import INV_8PI, _FAST, area_normal, soa_sum, stokeslet_dot
from ._rules import (ADAPTIVE, POLAR, adaptive_points, child_accepted, contains, dist2, near_size,
                     polar_points, polar_size, rotate_to, rule_scratch, triangle_rule)

# group rules: POLAR, the polar vertex rule about the target (recomputed every call); ADAPTIVE,
# the stored adaptive-subdivision points; r ≥ 0, regular rule r of the stacked rules
PAD = 4            # stored groups are padded to a multiple of PAD points (no scalar SIMD tails)


@njit(cache=True)
def _copy_points(L, n, lam, w, k0, k1, sign, fill):
    """Write points k0 … k1 − 1 (barycentrics lam, weights sign × w) to L[:, n …] when ``fill``
    (rows λ1, λ2, w); returns n + k1 − k0."""
    if fill:
        for q in range(k0, k1):
            L[0, n + q - k0] = lam[q, 1]
            L[1, n + q - k0] = lam[q, 2]
            L[2, n + q - k0] = sign * w[q]
    return n + k1 - k0


@njit(cache=True)
def shared_size(near, nbase):
    """Points of the shared prefix: four children of the precomputed child rule, the base rule
    (nbase points, negative), padded to a multiple of PAD."""
    n = 4 * near[3].shape[0] + nbase
    return n + (-n) % PAD


@njit(cache=True)
def shared_points(L, bary, wnorm, comp0, near, nbase):
    """Write the shared prefix to L[:, :shared_size]: the values _adaptive_plan would write for a
    triangle whose four children are all accepted (so the sums are bitwise the same)."""
    nchild = near[3].shape[0]
    n = 0
    for c in range(4):
        q0 = comp0 + c * nchild
        n = _copy_points(L, n, bary, wnorm, q0, q0 + nchild, 1.0, True)
    _base_and_pad(L, 0, n, bary, wnorm, comp0, nbase, True)


@njit(cache=True)
def _base_and_pad(L, start, n, bary, wnorm, comp0, nbase, fill):
    """After the children's points (L[:, start … n − 1]): the base rule (the last regular one,
    nbase points before comp0) with negative weights, then zero-weight points at the centroid up
    to a multiple of PAD from start. Returns the group's count."""
    n = _copy_points(L, n, bary, wnorm, comp0 - nbase, comp0, -1.0, fill) - start
    pad = (-n) % PAD
    if fill:
        for q in range(pad):
            L[0, start + n + q] = 1.0 / 3.0
            L[1, start + n + q] = 1.0 / 3.0
            L[2, start + n + q] = 0.0
    return n + pad


@njit(cache=True)
def _adaptive_plan(x, i, t, faces, h2t, comp0, near, fill, start, L, work):
    """Points of the adaptive rule of triangle t for target i (the four midpoint children in
    order, as _kernels.single_layer_kernel), then the base rule with negative weights (the base pass counted
    it already), then zero-weight points up to a multiple of PAD, written to L[:, start …] when
    ``fill``: rows 0–1 barycentrics λ1, λ2 on (faces[t, 0], faces[t, 1], faces[t, 2])
    (λ0 = 1 − λ1 − λ2), row 2 area-normalised weight. Returns the count, or −1 (nothing written)
    when all four children take the precomputed child rule: those points are the same for every
    triangle, the shared prefix L[:, :shared_size] (shared_points)."""
    scratch, bary, wnorm, nbase = work
    kappa2, ccb = near[0], near[6]
    nchild = near[3].shape[0]
    ia, ib, ic = faces[t, 0], faces[t, 1], faces[t, 2]
    accepted = (child_accepted(x, i, ia, ib, ic, ccb, 0, kappa2, h2t),
                child_accepted(x, i, ia, ib, ic, ccb, 1, kappa2, h2t),
                child_accepted(x, i, ia, ib, ic, ccb, 2, kappa2, h2t),
                child_accepted(x, i, ia, ib, ic, ccb, 3, kappa2, h2t))
    if accepted[0] and accepted[1] and accepted[2] and accepted[3]:
        return -1                         # the four precomputed children: the shared prefix
    n = start
    for c in range(4):
        if accepted[c]:
            q0 = comp0 + c * nchild                             # the precomputed child rule
            n = _copy_points(L, n, bary, wnorm, q0, q0 + nchild, 1.0, fill)
        else:
            K = adaptive_points(x, i, ia, ib, ic, 1.0, c, near, scratch)
            n = _copy_points(L, n, scratch[0], scratch[2], 0, K, 1.0, fill)
    return _base_and_pad(L, start, n, bary, wnorm, comp0, nbase, fill)


@njit(cache=True)
def _target_plan(x, faces, cen, h2, i, r_list, r_check, thr2, comp0, near, fill,
                 g0, gtri, grule, gp, p0, L, c0, ctri, cd2, work):
    """Plan of target i: count (``fill`` False) or write its groups (from g0), points (from p0)
    and watched pairs (from c0). Groups: one per polar or adaptive triangle (points in L), one per
    run of consecutive triangles with the same regular rule. Returns (groups, points, pairs)."""
    kappa2 = near[0]
    xi0, xi1, xi2 = x[i, 0], x[i, 1], x[i, 2]
    ng = 0
    npt = 0
    nc = 0
    prev_rule = POLAR
    prev_t = -2
    for t in range(faces.shape[0]):
        cont = contains(faces, t, i)
        dd = dist2(xi0, xi1, xi2, cen, t)
        if not cont and dd < r_check * h2[t]:          # watched by plan_distortion
            if fill:
                ctri[c0 + nc] = t
                for k in range(3):
                    v = faces[t, k]
                    cd2[c0 + nc, k] = ((xi0 - x[v, 0]) ** 2 + (xi1 - x[v, 1]) ** 2
                                       + (xi2 - x[v, 2]) ** 2)
            nc += 1
        if not (cont or dd < r_list * h2[t]):
            continue
        k = 0
        rule = triangle_rule(cont, dd, h2[t], kappa2, thr2)
        shared = False
        if rule == ADAPTIVE:
            k = _adaptive_plan(x, i, t, faces, h2[t], comp0, near, fill, p0 + npt, L, work)
            shared = k < 0
            if shared:
                k = 0
        elif rule >= 0 and rule == prev_rule and prev_t == t - 1:   # extend the run of triangles
            if fill:
                gp[g0 + ng - 1, 1] = t + 1
            prev_t = t
            continue
        if fill:
            gtri[g0 + ng] = t
            grule[g0 + ng] = rule
            if rule >= 0:                                 # a run of triangles t … t_end − 1
                gp[g0 + ng, 0] = t
                gp[g0 + ng, 1] = t + 1
            elif shared:                                  # the shared prefix of L
                gp[g0 + ng, 0] = 0
                gp[g0 + ng, 1] = shared_size(near, work[3])
            else:                                         # the points in L
                gp[g0 + ng, 0] = p0 + npt
                gp[g0 + ng, 1] = p0 + npt + k
        ng += 1
        npt += k
        prev_rule = rule
        prev_t = t
    return ng, npt, nc


@njit(cache=True)
def _work(near, bary, wnorm, nbase):
    """Scratch of one target's adaptive rule (_rules.rule_scratch, no polar points), the stacked
    rules (bary, wnorm) and the number of base-rule points."""
    return rule_scratch(1, near_size(near), near[1]), bary, wnorm, nbase


@njit(cache=True, parallel=True)
def plan_counts(x, faces, cen, h2, r_list, r_check, thr2, comp0, near, bary, wnorm, nbase):
    """Per target: number of groups, points, watched pairs, (N, 3)."""
    N = x.shape[0]
    counts = np.zeros((N, 3), dtype=np.int64)
    ei = np.empty(0, dtype=np.int64)
    for i in prange(N):
        work = _work(near, bary, wnorm, nbase)
        ng, npt, nc = _target_plan(x, faces, cen, h2, i, r_list, r_check, thr2, comp0, near,
                                   False, 0, ei, ei, np.empty((0, 2), dtype=np.int64), 0,
                                   np.empty((3, 0)), 0, ei, np.empty((0, 3)), work)
        counts[i, 0] = ng
        counts[i, 1] = npt
        counts[i, 2] = nc
    return counts


@njit(cache=True, parallel=True)
def plan_fill(x, faces, cen, h2, r_list, r_check, thr2, comp0, near, bary, wnorm, nbase,
              gptr, pptr, cptr, gtri, grule, gp, L, ctri, cd2):
    """Write every target's plan at the offsets (gptr, pptr, cptr) from plan_counts."""
    for i in prange(x.shape[0]):
        work = _work(near, bary, wnorm, nbase)
        _target_plan(x, faces, cen, h2, i, r_list, r_check, thr2, comp0, near, True,
                     gptr[i], gtri, grule, gp, pptr[i], L, cptr[i], ctri, cd2, work)


@njit(cache=True)
def plan_distortion(x, faces, cptr, ctri, cd2):
    """max |d²/d²_plan − 1| over the watched (target, triangle vertex) squared distances."""
    N = cptr.shape[0] - 1
    m = np.zeros(N)
    for i in range(N):
        mi = 0.0
        for c in range(cptr[i], cptr[i + 1]):
            t = ctri[c]
            for k in range(3):
                v = faces[t, k]
                d2 = (x[i, 0] - x[v, 0]) ** 2 + (x[i, 1] - x[v, 1]) ** 2 + (x[i, 2] - x[v, 2]) ** 2
                mi = max(mi, abs(d2 / cd2[c, k] - 1.0))
        m[i] = mi
    return m.max() if N > 0 else 0.0


# ------------------------------------------------------------------------------ evaluation

@njit(cache=True, fastmath=_FAST)
def _bary_sum(xi0, xi1, xi2, X, D, A, L, q0, q1):
    """A Σ_q w_q G(x_i − y_q)·g_q over the plan points q0 … q1 − 1 (L rows λ1, λ2, w), with
    y_q = Σ_k λ_qk X_k and g_q = Σ_k λ_qk D_k (D_k the corner values of Δf − p_i n_T), evaluated
    in the triangle's frame: x_i − y = (x_i − X_0) − λ1 (X_1 − X_0) − λ2 (X_2 − X_0)."""
    s0, s1, s2 = xi0 - X[0, 0], xi1 - X[0, 1], xi2 - X[0, 2]
    e10, e11, e12 = X[1, 0] - X[0, 0], X[1, 1] - X[0, 1], X[1, 2] - X[0, 2]
    e20, e21, e22 = X[2, 0] - X[0, 0], X[2, 1] - X[0, 1], X[2, 2] - X[0, 2]
    f10, f11, f12 = D[1, 0] - D[0, 0], D[1, 1] - D[0, 1], D[1, 2] - D[0, 2]
    f20, f21, f22 = D[2, 0] - D[0, 0], D[2, 1] - D[0, 1], D[2, 2] - D[0, 2]
    d0, d1, d2 = D[0, 0], D[0, 1], D[0, 2]
    a0 = 0.0
    a1 = 0.0
    a2 = 0.0
    for q in range(np.uint64(q0), np.uint64(q1)):      # unsigned: see _kernels.soa_sum
        l1, l2, w = L[0, q], L[1, q], L[2, q]
        r0 = s0 - l1 * e10 - l2 * e20
        r1 = s1 - l1 * e11 - l2 * e21
        r2 = s2 - l1 * e12 - l2 * e22
        u0, u1, u2 = stokeslet_dot(r0, r1, r2, w * (d0 + l1 * f10 + l2 * f20),
                                   w * (d1 + l1 * f11 + l2 * f21), w * (d2 + l1 * f12 + l2 * f22))
        a0 += u0
        a1 += u1
        a2 += u2
    return A * a0, A * a1, A * a2


@njit(cache=True, fastmath=_FAST)
def _polar_sum(D, lam, rvec, wq, K):
    """Σ_q w_q G(r_q)·g_q over the K polar points (r precomputed, g_q = Σ_k λ_qk D_k)."""
    a0 = 0.0
    a1 = 0.0
    a2 = 0.0
    for q in range(K):
        l0, l1, l2 = lam[q, 0], lam[q, 1], lam[q, 2]
        w = wq[q]
        r0, r1, r2 = rvec[q, 0], rvec[q, 1], rvec[q, 2]
        u0, u1, u2 = stokeslet_dot(r0, r1, r2, w * (l0 * D[0, 0] + l1 * D[1, 0] + l2 * D[2, 0]),
                                   w * (l0 * D[0, 1] + l1 * D[1, 1] + l2 * D[2, 1]),
                                   w * (l0 * D[0, 2] + l1 * D[1, 2] + l2 * D[2, 2]))
        a0 += u0
        a1 += u1
        a2 += u2
    return a0, a1, a2


@njit(cache=True)
def _corners(x, density, pi, n0, n1, n2, v0, v1, v2, X, D):
    """X_k = x_{v_k}, D_k = Δf_{v_k} − p_i n_T for the corners (v0, v1, v2) of a triangle."""
    for k in range(3):
        v = v0 if k == 0 else (v1 if k == 1 else v2)
        for d in range(3):
            X[k, d] = x[v, d]
        D[k, 0] = density[v, 0] - pi * n0
        D[k, 1] = density[v, 1] - pi * n1
        D[k, 2] = density[v, 2] - pi * n2


@njit(cache=True)
def base_rule_soa(x, faces, density, bary, w):
    """Face areas A (M,), unit normals (M, 3) and the base rule (bary (Q, 3), w (Q,)) as
    structure of arrays: Y (3, MQ) points, WF (3, MQ) = A w Δf, WN (3, MQ) = A w n_T
    (triangle-major, as _kernels.base_soa)."""
    M = faces.shape[0]
    Q = bary.shape[0]
    area = np.empty(M)
    normal = np.empty((M, 3))
    Y = np.empty((3, M * Q))
    WF = np.empty((3, M * Q))
    WN = np.empty((3, M * Q))
    for t in range(M):
        a, b, c = faces[t, 0], faces[t, 1], faces[t, 2]
        A, normal[t, 0], normal[t, 1], normal[t, 2] = area_normal(x, a, b, c)
        area[t] = A
        for q in range(Q):
            k = t * Q + q
            l0, l1, l2 = bary[q, 0], bary[q, 1], bary[q, 2]
            wa = A * w[q]
            for d in range(3):
                Y[d, k] = l0 * x[a, d] + l1 * x[b, d] + l2 * x[c, d]
                WF[d, k] = wa * (l0 * density[a, d] + l1 * density[b, d] + l2 * density[c, d])
                WN[d, k] = wa * normal[t, d]
    return area, normal, Y, WF, WN


@njit(cache=True)
def upgrade_soa(x, faces, density, area, normal, RT, rt_off, nq):
    """(rule r − base rule) for the regular rules r < R = len(rt_off) − 2 (the shared table RT,
    segments rt_off) on every triangle, as structure of arrays (R, 3, M nq), triangle-major,
    each triangle's segment zero-padded to nq points: UY points, UWF = A w Δf, UWN = A w n_T."""
    M = faces.shape[0]
    R = rt_off.shape[0] - 2
    UY = np.empty((R, 3, M * nq))
    UWF = np.zeros((R, 3, M * nq))
    UWN = np.zeros((R, 3, M * nq))
    for t in range(M):
        a, b, c = faces[t, 0], faces[t, 1], faces[t, 2]
        for r in range(R):
            n = rt_off[r + 1] - rt_off[r]
            for q in range(nq):
                k = t * nq + q
                if q < n:
                    j = rt_off[r] + q
                    l1, l2, wa = RT[0, j], RT[1, j], area[t] * RT[2, j]
                    l0 = 1.0 - l1 - l2                  # exact: the rules' λ0 is 1 − λ1 − λ2
                else:                                     # padding: zero weight at the centroid
                    l0, l1, l2, wa = 1.0 / 3.0, 1.0 / 3.0, 1.0 / 3.0, 0.0
                for d in range(3):
                    UY[r, d, k] = l0 * x[a, d] + l1 * x[b, d] + l2 * x[c, d]
                    if wa != 0.0:
                        UWF[r, d, k] = wa * (l0 * density[a, d] + l1 * density[b, d]
                                             + l2 * density[c, d])
                        UWN[r, d, k] = wa * normal[t, d]
    return UY, UWF, UWN


@njit(cache=True, parallel=True)
def plan_kernel(x, faces, density, p, area, normal, Y, WF, WN, RT, rt_off, UY, UWF, UWN, nq,
                polar, gptr, gtri, grule, gp, L, nchunk):
    """u_i = 1/(8π) Σ_T ∫_T G(x_i, y)·[Δf(y) − p_i n_T] dS with the near-field rules of a plan.

    (Y, WF, WN): the base rule on every triangle (base_rule_soa). The plan: target i has groups
    gptr[i] … gptr[i+1] − 1, group g triangle gtri[g] with rule grule[g]: ADAPTIVE → points
    L[:, gp[g, 0] … gp[g, 1] − 1] (base rule included with negative weights); POLAR → the polar
    rule (``polar`` as in single_layer_kernel) plus the shared table segment RT[:, rt_off[-2] …
    rt_off[-1] − 1] (minus the base rule); regular rule r → triangles gp[g, 0] … gp[g, 1] − 1
    of (UY, UWF, UWN)[r] (upgrade_soa: rule r minus base, nq points per triangle).
    Targets in ``nchunk`` interleaved chunks. Returns (N, 3).
    """
    kpol = polar_size(polar)
    N = x.shape[0]
    nrt = rt_off.shape[0] - 2                                 # index of the "− base" segment
    nchunk = max(1, min(N, nchunk))
    out = np.empty((N, 3))
    for chunk in prange(nchunk):
        lam = np.empty((kpol, 3))
        rvec = np.empty((kpol, 3))
        wq = np.empty(kpol)
        X = np.empty((3, 3))
        D = np.empty((3, 3))
        for i in range(chunk, N, nchunk):
            xi0, xi1, xi2 = x[i, 0], x[i, 1], x[i, 2]
            pi = p[i]
            a0, a1, a2 = soa_sum(xi0, xi1, xi2, pi, Y, WF, WN, 0, Y.shape[1])       # base rule everywhere
            for g in range(gptr[i], gptr[i + 1]):
                t = gtri[g]
                rule = grule[g]
                n0, n1, n2 = normal[t, 0], normal[t, 1], normal[t, 2]     # (t: first of a run)
                if rule == POLAR:                                      # polar rule about i
                    ia, ib, ic = rotate_to(faces, t, i)
                    K = polar_points(x, ia, ib, ic, area[t], polar, lam, rvec, wq)
                    _corners(x, density, pi, n0, n1, n2, i, ib, ic, X, D)
                    c0, c1, c2 = _polar_sum(D, lam, rvec, wq, K)
                    a0 += c0
                    a1 += c1
                    a2 += c2
                    q0, q1 = rt_off[nrt], rt_off[nrt + 1]
                    _corners(x, density, pi, n0, n1, n2, faces[t, 0], faces[t, 1], faces[t, 2],
                             X, D)
                    c0, c1, c2 = _bary_sum(xi0, xi1, xi2, X, D, area[t], RT, q0, q1)
                elif rule == ADAPTIVE:                                 # stored subdivision
                    _corners(x, density, pi, n0, n1, n2, faces[t, 0], faces[t, 1], faces[t, 2],
                             X, D)
                    c0, c1, c2 = _bary_sum(xi0, xi1, xi2, X, D, area[t], L, gp[g, 0], gp[g, 1])
                else:                                    # run of triangles: rule − base
                    c0, c1, c2 = soa_sum(xi0, xi1, xi2, pi, UY[rule], UWF[rule], UWN[rule],
                                         gp[g, 0] * nq, gp[g, 1] * nq)
                a0 += c0
                a1 += c1
                a2 += c2
            out[i, 0] = a0 * INV_8PI
            out[i, 1] = a1 * INV_8PI
            out[i, 2] = a2 * INV_8PI
    return out
