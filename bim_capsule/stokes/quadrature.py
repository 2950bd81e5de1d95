"""Quadrature rules for flat triangles and for the weakly singular (1/r) Stokeslet integrals.

Conventions
-----------
* Triangle rules are given in barycentric coordinates: ``bary`` (Q, 3), row q holds
  (λ0, λ1, λ2) of point q, y_q = λ0 x0 + λ1 x1 + λ2 x2, and area-normalised weights
  ``w`` (Q,) with Σ w = 1, so that  ∫_T g dS ≈ A_T Σ_q w_q g(y_q)  (A_T the triangle's area).
* Gauss–Legendre rules are on [0, 1] with weights summing to 1.
* Vertex-singular rules (target at vertex 0): ``vertex_singular_rule`` (Duffy transform with
  Gauss–Legendre) and ``polar_vertex_rule`` (polar coordinates with u = asinh(tan φ), robust
  to obtuse apex angles; the one the single layer uses). Their weights carry the Jacobian,
  which cancels the 1/|y − x0| singularity.
* Near-singular rule (target close to, but not on, the triangle): ``adaptive_near_rule``,
  adaptive midpoint subdivision with a Gauss rule on every piece.

All rules are dimensionless; the caller multiplies by the triangle's area (length unit c).
"""
from functools import lru_cache
from itertools import permutations

import numpy as np

__all__ = ["gauss_legendre_01", "triangle_rule", "triangle_rule_degree", "collapsed_gauss_triangle",
           "vertex_singular_rule", "polar_vertex_rule", "polar_pieces", "adaptive_near_rule",
           "composite_child_rule", "CHILDREN",
           "TRIANGLE_RULES", "integrate_triangle", "inverse_distance_vertex_exact",
           "POLAR_N_U", "POLAR_N_S", "POLAR_MAX_PIECE", "POLAR_MAX_PIECES",
           "NEAR_KAPPA", "NEAR_CHILD_RULE", "NEAR_MAX_DEPTH", "NEAR_MAX_LEAVES"]

#: defaults of the polar vertex rule (see ``polar_vertex_rule``)
POLAR_N_U = 8            # Gauss–Legendre points per angular piece
POLAR_N_S = 1            # radial points: one is exact for a linear density times the Stokeslet
POLAR_MAX_PIECE = 1.6    # longest angular piece in the variable u = asinh(tan φ)
POLAR_MAX_PIECES = 16    # cap on the number of pieces (apex angle → 180°)

#: defaults of the adaptive near-singular rule (see ``adaptive_near_rule``)
NEAR_KAPPA = 1.25        # accept a (sub)triangle once |x0 − centroid| ≥ κ · longest edge
NEAR_CHILD_RULE = 7      # Gauss rule on every accepted subtriangle
NEAR_MAX_DEPTH = 6       # at most 6 midpoint subdivisions (subtriangles of 4⁻⁶ the area)
NEAR_MAX_LEAVES = 64     # at most 64 subtriangles per child (256 per triangle)


def gauss_legendre_01(n: int):
    """n-point Gauss–Legendre rule on [0, 1]: (nodes (n,), weights (n,), Σ w = 1).

    Exact for polynomials of degree ≤ 2n − 1.
    """
    if n < 1:
        raise ValueError(f"gauss_legendre_01: n must be ≥ 1, got {n}")
    t, w = np.polynomial.legendre.leggauss(int(n))
    return 0.5 * (t + 1.0), 0.5 * w


def _orbit_s21(a):
    """The three distinct permutations of (a, a, 1 − 2a), in a fixed order."""
    b = 1.0 - 2.0 * a
    return [(b, a, a), (a, b, a), (a, a, b)]


def _orbit_s111(a, b):
    """The six permutations of (a, b, 1 − a − b)."""
    return list(permutations((a, b, 1.0 - a - b)))


def _assemble(orbits):
    """Build (bary, w) from a list of (weight, [points]) orbits."""
    pts, w = [], []
    for weight, orbit in orbits:
        pts += orbit
        w += [weight] * len(orbit)
    bary = np.array(pts, dtype=np.float64)
    bary[:, 0] = 1.0 - bary[:, 1] - bary[:, 2]          # exact partition of unity
    return bary, np.array(w, dtype=np.float64)


# Fully symmetric rules with positive weights and interior points. The 1-, 3- and 7-point rules
# are in closed form (7 points: Radon's degree-5 rule). The 12- and 16-point rules were obtained
# here by solving their moment equations (symmetric orbit ansatz, least squares to round-off);
# tests/test_stokes_quadrature.py checks every rule against the exact monomial moments.
_SQ15 = np.sqrt(15.0)
_A7 = ((6.0 - _SQ15) / 21.0, (6.0 + _SQ15) / 21.0)

_ORBITS = {
    1: (1, [(1.0, [(1 / 3, 1 / 3, 1 / 3)])]),
    3: (2, [(1 / 3, _orbit_s21(1 / 6))]),
    7: (5, [(9 / 40, [(1 / 3, 1 / 3, 1 / 3)]),
            ((155.0 - _SQ15) / 1200.0, _orbit_s21(_A7[0])),
            ((155.0 + _SQ15) / 1200.0, _orbit_s21(_A7[1]))]),
    12: (6, [(0.050844906370208026, _orbit_s21(0.06308901449150298)),
             (0.11678627572638729, _orbit_s21(0.24928674517090513)),
             (0.08285107561836902, _orbit_s111(0.053145049844814246, 0.31035245103378767))]),
    16: (8, [(0.1443156076777446, [(1 / 3, 1 / 3, 1 / 3)]),
             (0.09509163426731435, _orbit_s21(0.4592925882926917)),
             (0.10321737053471239, _orbit_s21(0.17056930775172582)),
             (0.03245849762320006, _orbit_s21(0.05054722831702998)),
             (0.02723031417442917, _orbit_s111(0.008394777409926304, 0.2631128296347308))]),
}

#: number of points → polynomial degree integrated exactly
TRIANGLE_RULES = {n: deg for n, (deg, _) in _ORBITS.items()}


@lru_cache(maxsize=None)
def _triangle_rule_cached(n):
    bary, w = _assemble(_ORBITS[n][1])
    w = w / w.sum()                 # remove the last-digit drift of the tabulated weights
    bary.setflags(write=False)
    w.setflags(write=False)
    return bary, w


def triangle_rule(n_points: int = 7):
    """Symmetric Gauss rule on a triangle with ``n_points`` ∈ {1, 3, 7, 12, 16}.

    Returns (bary (Q, 3), w (Q,)), Σ w = 1; degrees 1, 2, 5, 6, 8 respectively
    (``TRIANGLE_RULES``). Positive weights, all points inside the triangle.
    """
    if n_points not in _ORBITS:
        raise ValueError(f"triangle_rule: n_points must be one of {sorted(_ORBITS)}, got {n_points}")
    bary, w = _triangle_rule_cached(n_points)
    return bary.copy(), w.copy()


def triangle_rule_degree(n_points: int) -> int:
    """Polynomial degree integrated exactly by ``triangle_rule(n_points)``."""
    return TRIANGLE_RULES[n_points]


def collapsed_gauss_triangle(n: int):
    """Conical-product (collapsed Gauss–Legendre) rule with n² points, exact to degree 2n − 2.

    Duffy map of the unit square onto the triangle: λ1 = s(1 − t), λ2 = s t, dA ∝ s ds dt,
    with an n-point Gauss–Legendre rule in s and t (the Jacobian s costs one degree in s).
    Not symmetric, but of arbitrary order:
    the tests use it for high-accuracy references. Returns (bary (n², 3), w (n²,)), Σ w = 1.
    """
    s, ws = gauss_legendre_01(n)
    t, wt = gauss_legendre_01(n)
    S, T = np.meshgrid(s, t, indexing="ij")
    W = 2.0 * (ws[:, None] * wt[None, :]) * S        # ∫_T dA = ½ → normalise by 2
    l1, l2 = (S * (1.0 - T)).ravel(), (S * T).ravel()
    bary = np.stack([1.0 - l1 - l2, l1, l2], axis=1)
    return bary, W.ravel()


def vertex_singular_rule(n_t: int = 8, n_s: int = 2):
    """Rule for a triangle whose integrand is singular like 1/|y − x0| at vertex 0 (y = x0).

    Duffy transform y = x0 + s[(x1 − x0) + t(x2 − x1)], (s, t) ∈ [0, 1]², dS = 2A s ds dt,
    i.e. barycentrics (1 − s, s(1 − t), s t). Since |y − x0| = s |d(t)| with
    d(t) = (x1 − x0) + t (x2 − x1), the Jacobian s cancels the 1/r singularity: for the
    Stokeslet G(x0, y) = I/r + r r/r³ = Ĝ(d(t))/s the transformed integrand of a density that
    is linear on the triangle is *linear in s* (an n_s = 1 Gauss rule is already exact in s) and
    analytic in t (Gauss–Legendre converges geometrically in n_t).

    Returns (bary (n_s·n_t, 3), w (n_s·n_t,)) with Σ w = 1 (area-normalised, as the other
    triangle rules: ∫_T g dS ≈ A Σ w_q g(y_q)).
    """
    s, ws = gauss_legendre_01(n_s)
    t, wt = gauss_legendre_01(n_t)
    S, T = np.meshgrid(s, t, indexing="ij")
    W = 2.0 * (ws[:, None] * wt[None, :]) * S
    l1, l2 = (S * (1.0 - T)).ravel(), (S * T).ravel()
    bary = np.stack([1.0 - S.ravel(), l1, l2], axis=1)
    return bary, W.ravel()


def polar_pieces(u1, u2, max_piece=POLAR_MAX_PIECE, max_pieces=POLAR_MAX_PIECES):
    """Number of equal pieces of [u1, u2] no longer than ``max_piece`` (at least 1, capped)."""
    return int(min(max_pieces, max(1, np.ceil((u2 - u1) / max_piece))))


def polar_vertex_rule(x0, x1, x2, n_u=POLAR_N_U, n_s=POLAR_N_S, max_piece=POLAR_MAX_PIECE):
    """Rule for ∫_T g dS with g ~ 1/|y − x0| at the vertex x0, robust to obtuse apex angles.

    Polar coordinates about x0: with h the distance from x0 to the line of the opposite edge
    x1x2 (unit direction τ, L = |x2 − x1|) and s = h tan φ the position along that line measured
    from the foot of the perpendicular, substitute s = h sinh u (u = asinh(tan φ)). A point is
    y = x0 + σ [e(u) − x0], e(u) the point of the edge at s(u), σ ∈ [0, 1], and

        dS = 2A σ dσ dt,  dt = (h cosh u / L) du,  |y − x0| = σ h cosh u,

    so the 1/r singularity *and* the 1/cosh u growth of the radial extent both cancel: 1/r is
    integrated exactly, and the Stokeslet G = (I + r̂ r̂)/r only leaves r̂ = ν sech u + τ tanh u,
    analytic in u with poles at ±iπ/2. The u interval [asinh(s1/h), asinh(s2/h)] is split into
    equal pieces no longer than ``max_piece`` with an ``n_u``-point Gauss–Legendre rule each
    (geometric convergence independent of the apex angle); σ gets ``n_s`` Gauss points (the
    σ-integrand of a linear density times the Stokeslet is linear in σ: n_s = 1 is exact).

    Returns (bary (K, 3), w (K,)) with barycentrics on (x0, x1, x2) and area-normalised weights
    (∫_T g dS ≈ A Σ w_q g(y_q); Σ w = 1 up to the quadrature error of ∫ cosh u du).
    """
    x0, x1, x2 = (np.asarray(p, dtype=np.float64) for p in (x0, x1, x2))
    e = x2 - x1
    L = np.linalg.norm(e)
    tau = e / L
    s1, s2 = np.dot(x1 - x0, tau), np.dot(x2 - x0, tau)
    h = np.linalg.norm((x1 - x0) - s1 * tau)
    u1, u2 = np.arcsinh(s1 / h), np.arcsinh(s2 / h)
    m = polar_pieces(u1, u2, max_piece)
    du = (u2 - u1) / m
    gu, gw = gauss_legendre_01(n_u)
    u = (u1 + du * (np.arange(m)[:, None] + gu[None, :])).ravel()
    wu = np.tile(du * gw, m)
    t = (h * np.sinh(u) - s1) / L                     # edge parameter: e = x1 + t (x2 − x1)
    wt = h * np.cosh(u) / L * wu
    sig, ws = gauss_legendre_01(n_s)
    S, T = np.meshgrid(sig, t, indexing="ij")
    W = 2.0 * ws[:, None] * S * wt[None, :]
    bary = np.stack([1.0 - S.ravel(), (S * (1.0 - T)).ravel(), (S * T).ravel()], axis=1)
    return bary, W.ravel()


#: the four midpoint children of a triangle as barycentric corner matrices (rows = corners):
#: (A, ab, ca), (ab, B, bc), (ca, bc, C), (ab, bc, ca)
CHILDREN = np.array([[[1, 0, 0], [.5, .5, 0], [.5, 0, .5]],
                     [[.5, .5, 0], [0, 1, 0], [0, .5, .5]],
                     [[.5, 0, .5], [0, .5, .5], [0, 0, 1]],
                     [[.5, .5, 0], [0, .5, .5], [.5, 0, .5]]], dtype=np.float64)


def composite_child_rule(child_rule=NEAR_CHILD_RULE):
    """The ``child_rule``-point Gauss rule on each of the four midpoint children: (bary (4Q, 3),
    w (4Q,)), child c at rows cQ … cQ + Q − 1, Σ w = 1."""
    cb, cw = triangle_rule(child_rule)
    bary = np.concatenate([cb @ C for C in CHILDREN])
    return bary, np.tile(0.25 * cw, 4)


def _subtree_rule(x0, X, C0, depth0, kappa, cb, cw, max_depth, max_leaves):
    """Depth-first midpoint subdivision of the subtriangle C0 (barycentric corners on X)."""
    stack = [(C0, depth0)]
    bary, w = [], []
    n_leaves = 0
    while stack:
        C, depth = stack.pop()
        P = C @ X
        cen = (P[0] + P[1] + P[2]) / 3.0
        h2 = max(((P[1] - P[0]) ** 2).sum(), ((P[2] - P[0]) ** 2).sum(), ((P[2] - P[1]) ** 2).sum())
        if (((x0 - cen) ** 2).sum() >= kappa * kappa * h2 or depth >= max_depth
                or n_leaves + len(stack) + 4 > max_leaves):
            bary.append(cb @ C)
            w.append(cw * 0.25 ** depth)
            n_leaves += 1
            continue
        for child in CHILDREN:
            stack.append((child @ C, depth + 1))
    return bary, w


def adaptive_near_rule(x0, tri, kappa=NEAR_KAPPA, child_rule=NEAR_CHILD_RULE,
                       max_depth=NEAR_MAX_DEPTH, max_leaves=NEAR_MAX_LEAVES):
    """Rule for a triangle close to the target x0 (|x0 − centroid| < κ h) that does not contain it.

    The triangle is split into its four midpoint children (``CHILDREN``); each child is then
    subdivided depth first until a subtriangle satisfies |x0 − centroid|² ≥ κ² (longest edge)²,
    or has depth ``max_depth``, or splitting it would give the child more than ``max_leaves``
    subtriangles; every accepted subtriangle gets the ``child_rule``-point Gauss rule. Thin
    triangles (spheroid meshes) whose edge passes close to x0 are refined only where needed.

    Returns (bary (K, 3), w (K,)) on ``tri`` (3, 3), area-normalised (Σ w = 1), children in
    order, the same points as the numba kernels.
    """
    X = np.asarray(tri, dtype=np.float64)
    x0 = np.asarray(x0, dtype=np.float64)
    cb, cw = triangle_rule(child_rule)
    bary, w = [], []
    for C in CHILDREN:
        b, ww = _subtree_rule(x0, X, C, 1, kappa, cb, cw, max_depth, max_leaves)
        bary += b
        w += ww
    return np.concatenate(bary), np.concatenate(w)


def integrate_triangle(g, tri, rule):
    """∫_T g(y) dS over the flat triangle ``tri`` (3, 3) with ``rule`` = (bary, w).

    ``g`` maps (Q, 3) points to (Q,) or (Q, k) values; returns a float or (k,) array.
    """
    bary, w = rule
    tri = np.asarray(tri, dtype=np.float64)
    area = 0.5 * np.linalg.norm(np.cross(tri[1] - tri[0], tri[2] - tri[0]))
    y = bary @ tri
    vals = np.asarray(g(y))
    return area * np.tensordot(w, vals, axes=(0, 0))


def inverse_distance_vertex_exact(tri):
    """Closed form of ∫_T dS / |y − x0| over the flat triangle ``tri`` with x0 = tri[0].

    In polar coordinates about x0 the integral is ∫ R(θ) dθ, R the distance to the opposite
    edge along direction θ: with h the distance from x0 to the line of that edge and φ the angle
    from the foot of the perpendicular, R = h / cos φ, and ∫ h/cos φ dφ = h asinh(tan φ).
    """
    x0, x1, x2 = (np.asarray(p, dtype=np.float64) for p in tri)
    e = x2 - x1
    le = np.linalg.norm(e)
    tau = e / le
    foot = x1 + np.dot(x0 - x1, tau) * tau           # foot of the perpendicular from x0
    h = np.linalg.norm(x0 - foot)
    s1, s2 = np.dot(x1 - foot, tau), np.dot(x2 - foot, tau)   # signed positions along the edge
    return h * (np.arcsinh(s2 / h) - np.arcsinh(s1 / h))
