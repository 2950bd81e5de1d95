"""In-plane membrane forces on flat triangles (Charrier et al.; physics.md "Membrane mechanics"),
and the Membrane class that adds the bending part."""
import numpy as np
import pytest

from bim_capsule.geometry import CapsuleShape, build_rest_mesh, edge_lengths
from bim_capsule.membrane import Membrane, MembraneParams, NeoHookeanLaw, SkalakLaw
from bim_capsule.membrane.inplane import (inplane_energy, inplane_energy_reference, inplane_forces,
                                          inplane_forces_reference, inplane_reference,
                                          inplane_tensions, principal_stretches)
from bim_capsule.membrane.laws import uniaxial_lambda2

SHAPES = {
    "sphere": CapsuleShape("sphere", level=2),
    "spheroid": CapsuleShape("prolate", r_p=4.8, level=2),
    "curved": CapsuleShape("curved", r_p=4.8, K=0.36, level=2),
}
LAWS = {"skalak": SkalakLaw(1.0), "skalak-C10": SkalakLaw(10.0), "neo-hookean": NeoHookeanLaw()}


def _rotation(seed):
    q, r = np.linalg.qr(np.random.default_rng(seed).standard_normal((3, 3)))
    q = q * np.sign(np.diag(r))
    return q if np.linalg.det(q) > 0 else -q


def _deformed(shape_key, kind, seed=0):
    m = build_rest_mesh(SHAPES[shape_key])
    rng = np.random.default_rng(seed)
    h = edge_lengths(m.x, m.faces).mean()
    if kind == "random":
        x = m.x + 0.05 * h * rng.standard_normal(m.x.shape)
    else:   # stretch + shear + a little noise
        A = np.array([[1.3, 0.1, 0.0], [0.0, 0.85, 0.05], [0.0, 0.0, 1.1]])
        x = m.x @ A.T + 0.02 * h * rng.standard_normal(m.x.shape)
    return m, x


def _fd_forces(x, ref, law, h=1e-6):
    fd = np.empty_like(x)
    for i in range(len(x)):
        for r in range(3):
            xp = x.copy()
            xp[i, r] += h
            ep = inplane_energy(xp, ref, law)
            xp[i, r] -= 2 * h
            fd[i, r] = -(ep - inplane_energy(xp, ref, law)) / (2 * h)
    return fd


@pytest.mark.parametrize("kind", ["random", "stretch"])
@pytest.mark.parametrize("law_key", list(LAWS))
@pytest.mark.parametrize("shape_key", list(SHAPES))
def test_forces_are_minus_energy_gradient(shape_key, law_key, kind):
    m, x = _deformed(shape_key, kind)
    ref = inplane_reference(m.x, m.faces)
    law = LAWS[law_key]
    f = inplane_forces(x, ref, law)
    fd = _fd_forces(x, ref, law)
    err = np.abs(f - fd).max() / np.abs(f).max()
    assert err < 1e-6, err


@pytest.mark.parametrize("law_key", list(LAWS))
@pytest.mark.parametrize("shape_key", list(SHAPES))
def test_kernel_equals_numpy_reference(shape_key, law_key):
    m, x = _deformed(shape_key, "stretch", seed=3)
    ref = inplane_reference(m.x, m.faces)
    law = LAWS[law_key]
    f_k, f_np = inplane_forces(x, ref, law), inplane_forces_reference(x, ref, law)
    assert np.abs(f_k - f_np).max() <= 1e-12 * np.abs(f_np).max()
    e_k, e_np = inplane_energy(x, ref, law), inplane_energy_reference(x, ref, law)
    assert abs(e_k - e_np) <= 1e-12 * abs(e_np)


@pytest.mark.parametrize("shape_key", list(SHAPES))
def test_rest_balance_and_invariance(shape_key):
    m, x = _deformed(shape_key, "random", seed=5)
    ref = inplane_reference(m.x, m.faces)
    for law in LAWS.values():
        f = inplane_forces(x, ref, law)
        scale = np.abs(f).max()
        # zero at rest, relative to the force of a 1 % isotropic stretch
        f1 = inplane_forces(1.01 * m.x, ref, law)
        assert np.abs(inplane_forces(m.x, ref, law)).max() <= 1e-10 * np.abs(f1).max()
        # total force and torque vanish (E is invariant under rigid motions)
        assert np.linalg.norm(f.sum(0)) <= 1e-12 * np.abs(f).sum()
        r = x - x.mean(0)
        assert np.linalg.norm(np.cross(r, f).sum(0)) <= 1e-12 * (np.linalg.norm(r, axis=1)
                                                                 * np.linalg.norm(f, axis=1)).sum()
        # frame invariance: F(Rx + b) = R F(x)
        Q = _rotation(11)
        fr = inplane_forces(x @ Q.T + np.array([0.3, -2.0, 5.0]), ref, law)
        assert np.abs(fr - f @ Q.T).max() <= 1e-12 * scale
        # the energy also is invariant
        assert inplane_energy(x @ Q.T, ref, law) == pytest.approx(inplane_energy(x, ref, law),
                                                                  rel=1e-12)


def _flat_patch(nx=6, ny=4, Lx=1.5, Ly=1.0, seed=0):
    """Rectangular patch [0, Lx]×[0, Ly] of a plane, triangulated, with jittered interior nodes."""
    u, v = np.meshgrid(np.linspace(0, Lx, nx + 1), np.linspace(0, Ly, ny + 1), indexing="ij")
    uv = np.stack([u.ravel(), v.ravel()], 1)
    inner = (uv[:, 0] > 0) & (uv[:, 0] < Lx) & (uv[:, 1] > 0) & (uv[:, 1] < Ly)
    uv[inner] += 0.15 * (Lx / nx) * np.random.default_rng(seed).uniform(-1, 1, (inner.sum(), 2))
    idx = np.arange((nx + 1) * (ny + 1)).reshape(nx + 1, ny + 1)
    faces = []
    for i in range(nx):
        for j in range(ny):
            a, b, c, d = idx[i, j], idx[i + 1, j], idx[i + 1, j + 1], idx[i, j + 1]
            faces += [(a, b, c), (a, c, d)] if (i + j) % 2 else [(a, b, d), (b, c, d)]
    return uv, np.array(faces, dtype=np.int64)


@pytest.mark.parametrize("law", [SkalakLaw(0.0), SkalakLaw(1.0), SkalakLaw(10.0), NeoHookeanLaw()],
                         ids=repr)
@pytest.mark.parametrize("l1", [0.8, 1.2, 1.6])
def test_uniaxial_tension_of_a_flat_patch(law, l1):
    """Stretch a flat sheet by λ1 along e_a with the free transverse stretch λ2 (T2 = 0): the
    nodal forces on the right edge sum to −T1 λ2 L_y e_a, interior and top/bottom nodes are
    force-free, every triangle reports the tensions (T1, 0)."""
    Lx, Ly = 1.5, 1.0
    uv, faces = _flat_patch(Lx=Lx, Ly=Ly)
    Q = _rotation(2)
    ea, eb = Q[:, 0], Q[:, 1]                         # the sheet lies in a tilted plane
    x0 = uv[:, :1] * ea + uv[:, 1:] * eb + np.array([0.2, 0.1, -0.3])
    l2 = float(uniaxial_lambda2(l1, law))
    x = uv[:, :1] * l1 * ea + uv[:, 1:] * l2 * eb
    ref = inplane_reference(x0, faces)
    f = inplane_forces(x, ref, law)
    T1, T2 = law.principal_tensions(l1, l2)
    assert abs(T2) < 1e-12 * max(1.0, abs(T1))
    right = np.isclose(uv[:, 0], Lx)
    left = np.isclose(uv[:, 0], 0.0)
    sides = right | left
    tol = 1e-12 * max(abs(T1), 1e-3)
    np.testing.assert_allclose(f[right].sum(0), -T1 * l2 * Ly * ea, atol=tol)
    np.testing.assert_allclose(f[left].sum(0), T1 * l2 * Ly * ea, atol=tol)
    np.testing.assert_allclose(f[~sides], 0.0, atol=tol)         # interior, top and bottom
    # every right-edge node carries the tension of its half edge segments, along −e_a
    np.testing.assert_allclose(f[right] @ eb, 0.0, atol=tol)
    tens = inplane_tensions(x, ref, law)
    big = (T1, 0.0) if T1 >= 0 or l1 > l2 else (0.0, T1)
    np.testing.assert_allclose(np.sort(tens, 1)[:, ::-1], np.broadcast_to(sorted(big)[::-1],
                                                                          tens.shape), atol=tol)
    lam = principal_stretches(x, ref)
    np.testing.assert_allclose(lam, np.broadcast_to([max(l1, l2), min(l1, l2)], lam.shape),
                               rtol=1e-12)


def test_uniform_inflation_tensions():
    """Uniformly scaled sphere: every triangle has λ1 = λ2 = s, Skalak T = s² − 1 + C s²(s⁴ − 1)."""
    m = build_rest_mesh(SHAPES["sphere"])
    ref = inplane_reference(m.x, m.faces)
    for C in (0.0, 1.0, 5.0):
        s = 1.07
        tens = inplane_tensions(s * m.x, ref, SkalakLaw(C))
        np.testing.assert_allclose(tens, s * s - 1 + C * s * s * (s ** 4 - 1), rtol=1e-12)


def test_membrane_class():
    m, x = _deformed("curved", "stretch")
    for params in (MembraneParams(), MembraneParams(law="neo-hookean", kappa_b=0.1),
                   MembraneParams(C=10.0, kappa_b=0.0)):
        mem = Membrane(m.x, m.faces, params)
        law = params.make_law()
        ref = inplane_reference(m.x, m.faces)
        fi, fb, f = mem.inplane_forces(x), mem.bending_forces(x), mem.forces(x)
        np.testing.assert_allclose(fi, inplane_forces_reference(x, ref, law), rtol=0,
                                   atol=1e-12 * np.abs(fi).max())
        np.testing.assert_allclose(f, fi + fb, rtol=0, atol=1e-12 * np.abs(f).max())
        e_in, e_b = mem.energy(x)
        assert e_in == pytest.approx(inplane_energy_reference(x, ref, law), rel=1e-12)
        assert (e_b == 0.0) == (params.kappa_b == 0.0) and e_b >= 0.0
        assert np.abs(mem.forces(m.x)).max() <= 1e-10 * np.abs(f).max()
        assert mem.energy(m.x) == (pytest.approx(0.0, abs=1e-14), 0.0)
    with pytest.raises(ValueError, match="shape"):
        mem.forces(x[:-1])
    bal = Membrane(m.x, m.faces, MembraneParams(kappa_b=1.0), balance_bending=True)
    fb = bal.bending_forces(x)
    r = x - x.mean(0)
    assert np.linalg.norm(fb.sum(0)) <= 1e-12 * np.abs(fb).sum()
    assert np.linalg.norm(np.cross(r, fb).sum(0)) <= 1e-12 * (np.linalg.norm(r, axis=1)
                                                              * np.linalg.norm(fb, axis=1)).sum()
