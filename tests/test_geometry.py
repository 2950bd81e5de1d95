"""Geometry: icosphere counts and orientation, shapes of physics.md, mesh metrics."""
import numpy as np
import pytest

from bim_capsule.geometry import (CapsuleShape, build_rest_mesh, edges, enclosed_volume,
                                  face_normals, icosphere, mesh_statistics, n_faces, n_nodes,
                                  nodal_areas, one_rings, surface_area, triangle_quality,
                                  volume_centroid)
from bim_capsule.geometry.topology import is_closed_manifold


@pytest.mark.parametrize("level", range(0, 6))
def test_icosphere_counts_and_orientation(level):
    x, f = icosphere(level)
    assert len(x) == n_nodes(level) == 10 * 4 ** level + 2
    assert len(f) == n_faces(level) == 20 * 4 ** level
    assert len(edges(f)) == 30 * 4 ** level
    assert is_closed_manifold(f)
    np.testing.assert_allclose(np.linalg.norm(x, axis=1), 1.0, atol=1e-14)
    # outward orientation: face normal · centroid > 0 everywhere
    assert (np.einsum("ij,ij->i", face_normals(x, f), x[f].mean(1)) > 0).all()
    np.testing.assert_array_equal(x[0], [1, 0, 0])
    np.testing.assert_array_equal(x[1], [-1, 0, 0])
    if level >= 1:
        assert np.any(np.all(np.abs(x - [0, 1, 0]) < 1e-15, axis=1))


def test_icosphere_rejects_bad_level():
    with pytest.raises(ValueError, match="level"):
        icosphere(7)
    with pytest.raises(ValueError, match="level"):
        icosphere(-1)


def test_sphere_volume_area_converge():
    err_v = [abs(enclosed_volume(*icosphere(L)) - 4 * np.pi / 3) for L in (2, 3, 4)]
    err_a = [abs(surface_area(*icosphere(L)) - 4 * np.pi) for L in (2, 3, 4)]
    # flat triangles: second-order convergence in the edge length (factor ≈ 4 per level)
    for e in (err_v, err_a):
        assert 3.5 < e[0] / e[1] < 4.5 and 3.5 < e[1] / e[2] < 4.5


def test_prolate_shape_and_tips():
    m = build_rest_mesh(CapsuleShape("prolate", r_p=4.8, level=3))
    a = 1 / 4.8
    r = (m.x[:, 0]) ** 2 + (m.x[:, 1] / a) ** 2 + (m.x[:, 2] / a) ** 2
    np.testing.assert_allclose(r, 1.0, atol=1e-13)
    np.testing.assert_allclose(m.x[m.tips[0]], [-1, 0, 0])
    np.testing.assert_allclose(m.x[m.tips[1]], [1, 0, 0])
    np.testing.assert_allclose(m.x[m.marker], [0, a, 0])
    assert m.x[m.tips[0], 0] == m.x[:, 0].min() and m.x[m.tips[1], 0] == m.x[:, 0].max()
    # volume of a spheroid 4/3 π c a², within the level-3 flat-triangle error
    assert abs(enclosed_volume(m.x, m.faces) / (4 / 3 * np.pi * a * a) - 1) < 0.01


def test_curved_shape_matches_physics_map():
    K = 0.36
    m = build_rest_mesh(CapsuleShape("curved", r_p=4.8, K=K, level=2))
    p = build_rest_mesh(CapsuleShape("prolate", r_p=4.8, level=2))
    np.testing.assert_allclose(m.x[:, 0], p.x[:, 0])
    np.testing.assert_allclose(m.x[:, 2], p.x[:, 2])
    np.testing.assert_allclose(m.x[:, 1], p.x[:, 1] - K * p.x[:, 0] ** 2)
    # the ends move towards −y, the marker (mid-body, +y) stays: the capsule bows towards +y
    assert m.x[m.tips[0], 1] == pytest.approx(-K) and m.x[m.tips[1], 1] == pytest.approx(-K)
    np.testing.assert_allclose(m.x[m.marker], [0, 1 / 4.8, 0])
    # the shear map has unit Jacobian: same enclosed volume as the spheroid
    assert enclosed_volume(m.x, m.faces) == pytest.approx(enclosed_volume(p.x, p.faces), rel=1e-3)


def test_folding_curvature_rejected_with_clear_error():
    with pytest.raises(ValueError, match="capsule.K"):
        build_rest_mesh(CapsuleShape("curved", r_p=4.8, K=1.0, level=2))
    with pytest.raises(ValueError, match=r"capsule.K must be in"):
        CapsuleShape("curved", r_p=4.8, K=5.0)
    with pytest.raises(ValueError, match="capsule.r_p"):
        CapsuleShape("prolate", r_p=0.5)
    with pytest.raises(ValueError, match="capsule.shape"):
        CapsuleShape("banana")


def test_centroid_volume_translate():
    m = build_rest_mesh(CapsuleShape("curved", r_p=4.8, K=0.36, level=2))
    shift = np.array([0.3, -1.2, 2.0])
    c0 = volume_centroid(m.x, m.faces)
    np.testing.assert_allclose(volume_centroid(m.x + shift, m.faces), c0 + shift, atol=1e-12)
    assert enclosed_volume(m.x + shift, m.faces) == pytest.approx(enclosed_volume(m.x, m.faces), rel=1e-12)
    # the curved body's centroid lies on the concave (−y) side of the tip chord's midpoint? no:
    # the mid-body stays, the ends go down: centroid y < 0, x = z = 0 by symmetry
    assert c0[1] < 0 and abs(c0[0]) < 1e-12 and abs(c0[2]) < 1e-12


def test_nodal_areas_sum_and_rings():
    x, f = icosphere(3)
    assert nodal_areas(x, f).sum() == pytest.approx(surface_area(x, f), rel=1e-14)
    rings = one_rings(f)
    deg = np.array([len(r) for r in rings])
    assert (deg == 5).sum() == 12 and set(np.unique(deg)) == {5, 6}
    q = triangle_quality(x, f)
    assert 0.9 < q.min() <= q.max() <= 1.0 + 1e-12
    s = mesh_statistics(x, f)
    assert s["nodes"] == 642 and s["edge_min"] < s["edge_max"]


@pytest.mark.parametrize("alpha,beta", [(0.0, np.pi / 2), (0.0, 0.0), (0.0, np.pi / 6), (np.pi / 6, np.pi / 3)])
def test_initial_orientation(alpha, beta):
    from bim_capsule.geometry import body_normal, end_to_end, place
    m = build_rest_mesh(CapsuleShape("curved", r_p=4.8, K=0.36, level=2))
    x = place(m.x, m.tips, m.marker, alpha, beta)
    p = end_to_end(x, m.tips)
    n = body_normal(x, m.tips, m.marker)
    np.testing.assert_allclose(p, [np.cos(alpha), 0, np.sin(alpha)], atol=1e-13)
    n_prime = np.array([-np.sin(alpha), 0, np.cos(alpha)])
    np.testing.assert_allclose(n, np.cos(beta) * n_prime + np.sin(beta) * np.array([0, 1, 0]), atol=1e-13)
    np.testing.assert_allclose(0.5 * (x[m.tips[0]] + x[m.tips[1]]), 0, atol=1e-14)
    # rigid motion: all pairwise distances kept
    np.testing.assert_allclose(np.linalg.norm(x[5] - x[17]), np.linalg.norm(m.x[5] - m.x[17]), rtol=1e-13)
    if (alpha, beta) == (0.0, np.pi / 2):
        np.testing.assert_allclose(x, m.x - 0.5 * (m.x[m.tips[0]] + m.x[m.tips[1]]), atol=1e-14)
    # the convex side: the marker sits on the +n side of the tip chord for a curved capsule
    assert np.dot(x[m.marker], n) > 0


def test_second_moments_and_taylor_deformation_of_ellipsoid():
    from bim_capsule.geometry.metrics import taylor_deformation, volume_second_moment
    x, f = icosphere(4)
    axes = np.array([1.3, 0.8, 0.6])
    th = 0.4
    R = np.array([[np.cos(th), -np.sin(th), 0], [np.sin(th), np.cos(th), 0], [0, 0, 1]])
    y = (x * axes) @ R.T + [0.2, -0.1, 0.5]
    m = volume_second_moment(y, f)
    # ellipsoid: ∫ x² dV / V = a²/5
    np.testing.assert_allclose(np.sort(np.linalg.eigvalsh(m) * 5), np.sort(axes ** 2), rtol=3e-3)
    D, incl = taylor_deformation(y, f)
    assert D == pytest.approx((1.3 - 0.8) / (1.3 + 0.8), rel=3e-3)
    assert incl == pytest.approx(th, abs=2e-3)
