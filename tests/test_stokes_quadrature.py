"""Quadrature rules: polynomial exactness of the Gauss rules, the 1/r vertex-singular rules."""
from math import factorial

import numpy as np
import pytest

from bim_capsule.stokes.quadrature import (CHILDREN, TRIANGLE_RULES, adaptive_near_rule,
                                           collapsed_gauss_triangle, composite_child_rule,
                                           gauss_legendre_01, integrate_triangle,
                                           inverse_distance_vertex_exact, polar_vertex_rule,
                                           triangle_rule, vertex_singular_rule)


def _moment(a, b):
    """Mean of λ1^a λ2^b over a triangle: 2 a! b! / (a + b + 2)!."""
    return 2.0 * factorial(a) * factorial(b) / factorial(a + b + 2)


def _max_moment_error(rule, degree):
    bary, w = rule
    return max(abs(np.sum(w * bary[:, 1] ** a * bary[:, 2] ** b) - _moment(a, b))
               for a in range(degree + 1) for b in range(degree + 1 - a))


@pytest.mark.parametrize("n", range(1, 11))
def test_gauss_legendre_exact_to_degree(n):
    t, w = gauss_legendre_01(n)
    assert np.all((t > 0) & (t < 1)) and np.all(w > 0)
    for k in range(2 * n):
        assert abs(np.sum(w * t ** k) - 1.0 / (k + 1)) < 1e-15
    assert abs(np.sum(w * t ** (2 * n)) - 1.0 / (2 * n + 1)) > 1e-12      # degree is sharp


@pytest.mark.parametrize("n_points", sorted(TRIANGLE_RULES))
def test_triangle_rules_exact_to_degree(n_points):
    bary, w = triangle_rule(n_points)
    deg = TRIANGLE_RULES[n_points]
    assert bary.shape == (n_points, 3) and w.shape == (n_points,)
    assert np.all(w > 0) and np.all(bary > 0) and np.all(bary < 1)   # positive, interior
    np.testing.assert_allclose(bary.sum(axis=1), 1.0, atol=1e-15)
    assert abs(w.sum() - 1.0) < 1e-15
    assert _max_moment_error((bary, w), deg) < 2e-16 * 10
    assert _max_moment_error((bary, w), deg + 1) > 1e-8                 # degree is sharp


@pytest.mark.parametrize("n_points", sorted(TRIANGLE_RULES))
def test_triangle_rules_fully_symmetric(n_points):
    """A permutation of the vertices maps the rule onto itself."""
    bary, w = triangle_rule(n_points)
    key = lambda b, ww: sorted(map(tuple, np.round(np.column_stack([b, ww]), 13)))  # noqa: E731
    for perm in ([1, 2, 0], [1, 0, 2]):
        assert key(bary[:, perm], w) == key(bary, w)


@pytest.mark.parametrize("n", [2, 4, 6])
def test_collapsed_gauss_exact_to_degree(n):
    rule = collapsed_gauss_triangle(n)
    assert _max_moment_error(rule, 2 * n - 2) < 1e-15
    assert _max_moment_error(rule, 2 * n - 1) > 1e-10


def _triangle_with_apex(angle_deg, ratio=0.7, tilt=0.1):
    al = np.radians(angle_deg)
    return np.array([[0.0, 0.0, 0.0],
                     [np.cos(al / 2), -np.sin(al / 2), tilt],
                     [ratio * np.cos(al / 2), ratio * np.sin(al / 2), -0.5 * tilt]])


def _inv_r(x0):
    return lambda y: 1.0 / np.linalg.norm(y - x0, axis=1)


def test_closed_form_inverse_distance_against_independent_quadrature():
    """The closed form on the right triangle (0,0), (1,0), (0,1) with x0 at the right angle:
    ∫_T dS/r = √2 asinh(1) by hand; the Duffy rule (independent of the closed form) agrees."""
    tri = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]])
    # exact in closed form by hand: h = 1/√2, s = ±1/√2 → √2 asinh(1)
    assert abs(inverse_distance_vertex_exact(tri) - np.sqrt(2.0) * np.arcsinh(1.0)) < 1e-15
    # the Duffy rule cancels 1/r, and converges geometrically on this triangle
    val = integrate_triangle(_inv_r(tri[0]), tri, vertex_singular_rule(40, 2))
    assert abs(val / inverse_distance_vertex_exact(tri) - 1.0) < 1e-14


@pytest.mark.parametrize("angle", [30, 60, 90])
def test_duffy_rule_inverse_distance(angle):
    """Duffy + Gauss–Legendre: near machine precision for non-obtuse apex angles."""
    tri = _triangle_with_apex(angle)
    exact = inverse_distance_vertex_exact(tri)
    val = integrate_triangle(_inv_r(tri[0]), tri, vertex_singular_rule(16, 1))
    assert abs(val / exact - 1.0) < 1e-12


@pytest.mark.parametrize("angle", [20, 60, 100, 135, 160, 175])
def test_polar_rule_inverse_distance_to_round_off(angle):
    """The polar rule (u = asinh tan φ) integrates 1/r exactly, whatever the apex angle."""
    tri = _triangle_with_apex(angle)
    exact = inverse_distance_vertex_exact(tri)
    val = integrate_triangle(_inv_r(tri[0]), tri, polar_vertex_rule(*tri))
    assert abs(val / exact - 1.0) < 1e-14


def _stokeslet_times_linear(tri, fvals):
    """y ↦ G(x0, y)·f(y) with f linear on the triangle from vertex values fvals (3, 3)."""
    B = np.column_stack([tri[1] - tri[0], tri[2] - tri[0]])

    def g(y):
        l12 = np.linalg.lstsq(B, (y - tri[0]).T, rcond=None)[0].T
        f = np.column_stack([1.0 - l12.sum(axis=1), l12]) @ fvals
        r = tri[0] - y
        rr = np.linalg.norm(r, axis=1)
        return f / rr[:, None] + r * ((r * f).sum(axis=1) / rr ** 3)[:, None]
    return g


@pytest.mark.parametrize("angle", [60, 100, 135, 160])
def test_polar_rule_stokeslet_linear_density(angle):
    """Default polar rule vs a much finer one and vs a 1500-point Duffy rule (the two
    references agree to ~1e-14): ≤ 1e-10 relative even at a 160° apex."""
    rng = np.random.default_rng(angle)
    tri = _triangle_with_apex(angle)
    g = _stokeslet_times_linear(tri, rng.normal(size=(3, 3)))
    ref = integrate_triangle(g, tri, polar_vertex_rule(*tri, n_u=40, n_s=2, max_piece=0.5))
    ref2 = integrate_triangle(g, tri, vertex_singular_rule(1500, 2))
    assert np.abs(ref - ref2).max() < 1e-12 * np.abs(ref).max()
    val = integrate_triangle(g, tri, polar_vertex_rule(*tri))
    assert np.abs(val - ref).max() < 1e-10 * np.abs(ref).max()


def test_polar_rule_one_radial_point_is_exact_in_sigma():
    """σ-integrand of a linear density times the Stokeslet is linear: n_s = 1 equals n_s = 3."""
    tri = _triangle_with_apex(75)
    g = _stokeslet_times_linear(tri, np.random.default_rng(3).normal(size=(3, 3)))
    a = integrate_triangle(g, tri, polar_vertex_rule(*tri, n_s=1))
    b = integrate_triangle(g, tri, polar_vertex_rule(*tri, n_s=3))
    assert np.abs(a - b).max() < 1e-14 * np.abs(a).max()


def test_children_tile_the_triangle():
    """The four midpoint children have a quarter of the area each and cover the triangle."""
    assert CHILDREN.shape == (4, 3, 3)
    np.testing.assert_allclose(CHILDREN.sum(axis=2), 1.0)
    P = CHILDREN @ np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])   # corners in the plane
    e1, e2 = P[:, 1] - P[:, 0], P[:, 2] - P[:, 0]
    areas = 0.5 * np.abs(e1[:, 0] * e2[:, 1] - e1[:, 1] * e2[:, 0])   # 2-D cross product
    np.testing.assert_allclose(areas, 0.125)
    bary, w = composite_child_rule(7)
    assert abs(w.sum() - 1.0) < 1e-15 and _max_moment_error((bary, w), 5) < 1e-15


@pytest.mark.parametrize("height", [1.0, 0.5, 0.2, 0.15])
def test_adaptive_near_rule(height):
    """Target near the middle of the long edge of a thin triangle (aspect 5, distance down to
    ~0.05 of the edge length): the adaptive rule is exact for polynomials (degree 5), and
    integrates 1/r to ≤ 3e-5 of a much finer adaptive reference (measured ≤ 1e-6), where the
    7-point rule is off by 0.3 % … 20 %."""
    tri = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.5, 0.2, 0.0]])
    x0 = np.array([0.5, -height * 0.2, 0.3 * height])
    bary, w = adaptive_near_rule(x0, tri)
    assert abs(w.sum() - 1.0) < 1e-14 and np.all(w > 0)
    assert _max_moment_error((bary, w), 5) < 1e-14
    g = _inv_r(x0)
    ref = integrate_triangle(g, tri, adaptive_near_rule(x0, tri, kappa=4.0, child_rule=16,
                                                         max_depth=12, max_leaves=4096))
    ref2 = integrate_triangle(g, tri, adaptive_near_rule(x0, tri, kappa=6.0, child_rule=16,
                                                          max_depth=12, max_leaves=4096))
    assert abs(ref / ref2 - 1.0) < 1e-6
    assert abs(integrate_triangle(g, tri, (bary, w)) / ref - 1.0) < 3e-5
    assert abs(integrate_triangle(g, tri, triangle_rule(7)) / ref - 1.0) > 2e-3


def test_adaptive_near_rule_caps():
    """Depth and leaf caps bound the work even for a target on the triangle's edge."""
    tri = np.array([[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.5, 0.8, 0.0]])
    x0 = np.array([0.5, 0.0, 0.0])
    bary, w = adaptive_near_rule(x0, tri, max_depth=6, max_leaves=16)
    assert len(w) <= 4 * 16 * 7 and abs(w.sum() - 1.0) < 1e-14
    bary, w = adaptive_near_rule(x0, tri)                 # defaults: depth 6, 64 per child
    assert len(w) <= 4 * 64 * 7 and abs(w.sum() - 1.0) < 1e-14


def test_rule_argument_checks():
    with pytest.raises(ValueError):
        triangle_rule(5)
    with pytest.raises(ValueError):
        gauss_legendre_01(0)
