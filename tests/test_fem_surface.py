"""fem_capsule.surface: the analytic capsule surface agrees with bim_capsule's rest mesh and
orientation, and snapping puts points exactly on it."""
import numpy as np
import pytest

from bim_capsule.geometry import CapsuleShape, build_rest_mesh, icosphere
from bim_capsule.geometry.orientation import place
from fem_capsule.surface import AnalyticSurface, MappedSurface, TriangulatedSurface

pytestmark = pytest.mark.fem

SHAPES = [CapsuleShape("sphere", 1.0, 0.0, 3), CapsuleShape("prolate", 4.8, 0.0, 3),
          CapsuleShape("curved", 4.8, 0.36, 3)]


def _implicit(surface, x):
    """Residual of the rest-frame implicit equation x1² + (x2 + K x1²)²/a² + x3²/a² = 1."""
    left, right = surface._rest_tips()
    xi = x @ surface.rotation + 0.5 * (left + right)
    K = surface.shape.K if surface.shape.shape == "curved" else 0.0
    a = surface.a
    return xi[:, 0] ** 2 + ((xi[:, 1] + K * xi[:, 0] ** 2) ** 2 + xi[:, 2] ** 2) / a ** 2 - 1.0


@pytest.mark.parametrize("shape", SHAPES, ids=lambda s: s.shape)
@pytest.mark.parametrize("angles", [(0.0, np.pi / 2), (0.0, 0.0), (np.pi / 6, np.pi / 3)])
def test_surface_matches_bim_rest_mesh_placed(shape, angles):
    rest = build_rest_mesh(shape)
    placed = place(rest.x, rest.tips, rest.marker, *angles)
    surf = AnalyticSurface(shape, *angles)
    xs, _ = icosphere(shape.level)
    assert np.allclose(surf.from_sphere(xs), placed, atol=1e-12)
    assert np.allclose(surf.to_sphere(placed), xs, atol=1e-10)


@pytest.mark.parametrize("shape", SHAPES, ids=lambda s: s.shape)
def test_snap_lands_on_the_exact_surface(shape):
    surf = AnalyticSurface(shape, 0.4, 1.1)
    x, faces = surf.triangulation()
    mid = (x[faces[:, 0]] + x[faces[:, 1]]) / 2                     # chords: off the surface
    assert np.abs(_implicit(surf, mid)).max() > 1e-6
    snapped = surf.snap(mid)
    assert np.abs(_implicit(surf, snapped)).max() < 1e-12
    assert np.abs(snapped - mid).max() < 1e-3                      # a small move
    assert np.allclose(surf.snap(snapped), snapped, atol=1e-13)    # idempotent
    assert np.allclose(surf.axis, surf.rotation[:, 0])


def test_triangulated_surface_validation():
    xs, faces = icosphere(1)
    s = TriangulatedSurface(xs, faces)
    assert np.allclose(s.snap(xs), xs)
    tri = xs[faces[:5]]
    cen = tri.mean(axis=1)
    nrm = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    q = cen + 0.05 * nrm / np.linalg.norm(nrm, axis=1, keepdims=True)    # off the triangles
    assert np.allclose(s.snap(q), cen)                                     # back onto them
    with pytest.raises(ValueError):
        TriangulatedSurface(xs, faces + len(xs))


def test_mapped_surface_snaps_onto_the_smooth_map():
    """The analytic curved capsule given as a plain map: chord midpoints of its fine triangulation
    go exactly onto the smooth surface, near where they were, and s(x) inverts the map."""
    exact = AnalyticSurface(CapsuleShape("curved", 4.8, 0.36), 0.4, 1.1)
    surf = MappedSurface(exact.from_sphere, stl_level=4)
    x, faces = surf.triangulation()
    assert len(faces) == 20 * 4 ** 4
    mid = (x[faces[:, 0]] + x[faces[:, 1]]) / 2
    snapped = surf.snap(mid)
    assert np.abs(_implicit(exact, snapped)).max() < 1e-12         # on the smooth surface
    assert np.abs(snapped - mid).max() < 2e-3                      # a small move (chord sagitta)
    s = icosphere(3)[0]
    assert np.abs(surf.to_sphere(exact.from_sphere(s)) - s).max() < 1e-12   # nodes: exact
    assert 0.5 * exact.a < surf.radius < 2 * exact.a        # a rough estimate (default h_s only)


def test_mapped_surface_validation():
    with pytest.raises(ValueError, match="callable"):
        MappedSurface(np.eye(3))
    with pytest.raises(ValueError, match="stl_level"):
        MappedSurface(lambda s: s, stl_level=9)
    with pytest.raises(ValueError, match="finite"):
        MappedSurface(lambda s: s[:, :2])
