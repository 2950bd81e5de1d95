"""Far-field multipoles, exact spheroid resistance functions and the [fem] table (numpy only)."""
import numpy as np
import pytest

from fem_capsule.exact import prolate_resistance_functions
from fem_capsule.farfield import (moment_basis_field, moment_weight, multipole_velocity, single_layer_far,
                                  stokeslet, stokeslet_gradient)

pytestmark = pytest.mark.fem


def test_stokeslet_gradient_by_finite_differences():
    x = np.array([[3.0, -1.0, 2.0], [0.5, 4.0, -2.5]])
    g = stokeslet_gradient(x)
    h = 1e-6
    for k in range(3):
        e = np.zeros(3)
        e[k] = h
        fd = (stokeslet(x + e) - stokeslet(x - e)) / (2 * h)
        assert np.allclose(g[..., k], fd, atol=1e-8)
    # an isotropic dipole (pressure) carries no flow
    assert np.allclose(np.einsum("nijj->ni", g), 0.0, atol=1e-14)


def test_multipoles_match_direct_quadrature_far_away():
    rng = np.random.default_rng(0)
    y = rng.normal(size=(400, 3)) * 0.3
    f = rng.normal(size=(400, 3))
    w = rng.uniform(0.5, 1.5, size=400) / 400
    F = (f * w[:, None]).sum(0)
    D = np.einsum("qj,qk,q->jk", f, y, w)
    x = np.array([[20.0, 3.0, -5.0], [-4.0, -30.0, 8.0], [6.0, 6.0, 25.0]])
    direct = single_layer_far(x, y, f, w)
    multi = multipole_velocity(x, F, D)
    assert np.abs(direct - multi).max() < 1e-3 * np.abs(direct).max()
    # the basis fields and weights are consistent: moment_l of the basis fields
    u = sum(m * moment_basis_field(l)(x) for l, m in enumerate(np.concatenate([F, D.ravel()])))
    assert np.allclose(u, multi)
    assert np.allclose(moment_weight(4)(y)[:, 0], y[:, 1])        # D_01 = ∫ f_0 y_1


@pytest.mark.parametrize("r, ref", [
    (2.0, dict(XA=0.60197, YA=0.68945, XC=0.20167, YC=0.37623, YH=0.22574, B=0.6)),
    (4.8, dict(XA=0.36415, YA=0.48105, XC=0.03075, YC=0.18998, YH=0.17417, B=0.91681)),
])
def test_exact_resistance_functions_reproduce_the_table(r, ref):
    f = prolate_resistance_functions(r)
    for k, v in ref.items():
        assert f[k] == pytest.approx(v, abs=6e-6)
    assert f["ell"] == pytest.approx(r, rel=1e-12)        # spheroid: ℓ = r
    assert prolate_resistance_functions(1.0 + 1e-4)["XA"] == pytest.approx(1.0, rel=1e-3)


def test_fem_table_validation():
    from fem_capsule.config import fem_to_dict, parse_fem
    p = parse_fem({"L": 12, "h_s": 0.1, "solver": "minres", "order": 1, "xdmf": False})
    assert p.mesh.L == 12.0 and p.mesh.order == 1 and p.solver.solver == "minres" and not p.xdmf
    assert fem_to_dict(p)["h_s"] == 0.1
    for bad, msg in [({"h_s": 5.0}, "fem.h_s"), ({"order": 3}, "fem.order"), ({"solver": "lu"}, "fem.solver"),
                     ({"L": "big"}, "fem.L"), ({"bogus": 1}, "fem.bogus"), ({"h_s": 0.1, "h_far": 0.01}, "fem.h_far"),
                     ({"far_field": "box"}, "fem.far_field"), ({"xdmf": 1}, "fem.xdmf")]:
        with pytest.raises(ValueError, match=msg.replace(".", r"\.")):
            parse_fem(bad)


def _exact_spheroid_tensors(r, d):
    """Resistance ℛ (6, 6) and strain resistance S (6, 5) of a prolate spheroid with axis d."""
    from fem_capsule.rigid import LEVI_CIVITA, strain_matrix
    f = prolate_resistance_functions(r)
    dd, P = np.outer(d, d), np.eye(3) - np.outer(d, d)
    R = np.zeros((6, 6))
    R[:3, :3] = 6 * np.pi * (f["XA"] * dd + f["YA"] * P)
    R[3:, 3:] = 8 * np.pi * (f["XC"] * dd + f["YC"] * P)
    TE = 8 * np.pi * f["YH"] * np.einsum("iab,a,c->ibc", LEVI_CIVITA, d, d)      # T = 8π YH d × (E d)
    TE = 0.5 * (TE + TE.transpose(0, 2, 1))
    return R, strain_matrix(np.zeros((3, 3, 3)), TE)


def test_rotated_resistance_gives_jeffery_at_every_orientation():
    from bim_capsule.geometry import orientation_frame
    from fem_capsule.rigid import free_motion, resistance_functions, rotate_resistance
    r = 4.8
    d0 = np.array([1.0, 0.0, 0.0])
    R0, S0 = _exact_spheroid_tensors(r, d0)
    f = prolate_resistance_functions(r)
    assert resistance_functions(R0, S0, d0)["YH"] == pytest.approx(f["YH"], rel=1e-12)
    E = np.array([[0, 0.5, 0], [0.5, 0, 0], [0, 0, 0]])
    for alpha, beta in ((0.3, 1.0), (1.2, -0.4), (0.0, 0.0)):
        Q = orientation_frame(alpha, beta)
        R1, S1 = rotate_resistance(R0, S0, Q)
        d1 = Q @ d0
        R1e, S1e = _exact_spheroid_tensors(r, d1)
        assert np.allclose(R1, R1e) and np.allclose(S1, S1e)
        U, Om = free_motion(R1, S1)
        # Jeffery: ḋ = W·d + B [E·d − (d·E·d) d], and Ω × d = ḋ
        W = np.array([[0, 0.5, 0], [-0.5, 0, 0], [0, 0, 0]])
        ddot = W @ d1 + f["B"] * (E @ d1 - (d1 @ E @ d1) * d1)
        assert np.allclose(np.cross(Om, d1), ddot, atol=1e-12) and np.allclose(U, 0)
