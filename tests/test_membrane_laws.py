"""Membrane laws: Skalak and neo-Hookean energies, derivatives, tensions, validation (physics.md,
references.md "Membrane law checks")."""
import numpy as np
import pytest

from bim_capsule.membrane import MembraneParams, NeoHookeanLaw, SkalakLaw, principal_tensions
from bim_capsule.membrane import _kernels
from bim_capsule.membrane.laws import uniaxial_lambda2

LAWS = [SkalakLaw(0.0), SkalakLaw(1.0), SkalakLaw(10.0), NeoHookeanLaw()]
rng = np.random.default_rng(7)
L1 = rng.uniform(0.6, 1.8, 50)
L2 = rng.uniform(0.6, 1.8, 50)


def _inv(l1, l2):
    return l1 ** 2 + l2 ** 2 - 2.0, (l1 * l2) ** 2 - 1.0


def test_energies_in_stretches():
    I1, I2 = _inv(L1, L2)
    for C in (0.0, 1.0, 7.5):
        w = 0.25 * ((I1 ** 2 + 2 * I1 - 2 * I2) + C * I2 ** 2)
        np.testing.assert_allclose(SkalakLaw(C).energy(I1, I2), w, rtol=1e-14)
    w_nh = 0.5 * (L1 ** 2 + L2 ** 2 + 1.0 / (L1 ** 2 * L2 ** 2) - 3.0)
    np.testing.assert_allclose(NeoHookeanLaw().energy(I1, I2), w_nh, rtol=1e-13)


@pytest.mark.parametrize("law", LAWS, ids=repr)
def test_zero_at_rest_and_derivatives_by_finite_differences(law):
    assert law.energy(0.0, 0.0) == 0.0
    I1, I2 = _inv(L1, L2)
    h = 1e-6
    d1 = (law.energy(I1 + h, I2) - law.energy(I1 - h, I2)) / (2 * h)
    d2 = (law.energy(I1, I2 + h) - law.energy(I1, I2 - h)) / (2 * h)
    W1, W2 = law.derivatives(I1, I2)
    np.testing.assert_allclose(W1, d1, rtol=1e-8, atol=1e-9)
    np.testing.assert_allclose(W2, d2, rtol=1e-8, atol=1e-9)


@pytest.mark.parametrize("law", LAWS, ids=repr)
def test_small_strain_moduli(law):
    """Shear modulus G = 1 for both laws; area modulus K = G(1 + 2C) (Skalak), 3G (neo-Hookean).

    Pure shear (λ1 = 1 + e, λ2 = 1/(1 + e)): W ≈ 2 G e²; isotropic (λ = 1 + e): W ≈ 2 K e².
    """
    e = 1e-4
    W = float(law.energy(*_inv(1 + e, 1 / (1 + e))))
    assert W == pytest.approx(2 * e * e, rel=1e-3)
    K = 1 + 2 * law.C if isinstance(law, SkalakLaw) else 3.0
    W = float(law.energy(*_inv(1 + e, 1 + e)))
    assert W == pytest.approx(2 * K * e * e, rel=1e-3)


@pytest.mark.parametrize("C", [0.0, 0.5, 1.0, 10.0, 100.0])
def test_skalak_tension_formula_and_uniaxial(C):
    law = SkalakLaw(C)
    T1, T2 = principal_tensions(L1, L2, law)
    # references.md: ∂W/∂λ1 = λ1 [λ1² − 1 + C λ2² (λ1² λ2² − 1)], T1 = (1/λ2) ∂W/∂λ1
    dW1 = L1 * (L1 ** 2 - 1 + C * L2 ** 2 * (L1 ** 2 * L2 ** 2 - 1))
    np.testing.assert_allclose(T1, dW1 / L2, rtol=1e-13)
    dW2 = L2 * (L2 ** 2 - 1 + C * L1 ** 2 * (L1 ** 2 * L2 ** 2 - 1))
    np.testing.assert_allclose(T2, dW2 / L1, rtol=1e-13)
    # ∂W/∂λ1 by finite differences of W(λ1, λ2)
    h = 1e-6
    fd = (law.energy(*_inv(L1 + h, L2)) - law.energy(*_inv(L1 - h, L2))) / (2 * h)
    np.testing.assert_allclose(fd, dW1, rtol=1e-7, atol=1e-9)
    # uniaxial tension: λ2 = √((1 + C λ1²)/(1 + C λ1⁴)) makes T2 vanish
    l1 = np.linspace(0.7, 2.0, 27)
    l2 = np.sqrt((1 + C * l1 ** 2) / (1 + C * l1 ** 4))
    np.testing.assert_allclose(uniaxial_lambda2(l1, law), l2, rtol=1e-15)
    T1u, T2u = law.principal_tensions(l1, l2)
    np.testing.assert_allclose(T2u, 0.0, atol=1e-12 * max(1.0, C))
    np.testing.assert_allclose(T1u, l1 * (l1 ** 2 - 1 + C * l2 ** 2 * (l1 ** 2 * l2 ** 2 - 1)) / l2,
                               rtol=1e-13, atol=1e-13 * max(1.0, C))


def test_neo_hookean_uniaxial():
    law = NeoHookeanLaw()
    l1 = np.linspace(0.7, 2.0, 27)
    l2 = uniaxial_lambda2(l1, law)
    T1, T2 = law.principal_tensions(l1, l2)
    np.testing.assert_allclose(T2, 0.0, atol=1e-13)
    # W = ½(λ1² + λ2² + λ1⁻²λ2⁻² − 3): ∂W/∂λ1 = λ1 − λ1⁻³ λ2⁻²
    np.testing.assert_allclose(T1, (l1 - l1 ** -3 * l2 ** -2) / l2, rtol=1e-13)


def test_kernels_equal_numpy_laws():
    I1, I2 = _inv(L1, L2)
    for law in LAWS:
        for a, b, c in zip(I1, I2, law.energy(I1, I2)):
            assert _kernels.law_energy(law.law_id, law.C, a, b) == pytest.approx(c, rel=1e-13,
                                                                                 abs=1e-15)
        W1, W2 = law.derivatives(I1, I2)
        for k in range(len(I1)):
            d1, d2 = _kernels.law_derivatives(law.law_id, law.C, I1[k], I2[k])
            assert d1 == pytest.approx(W1[k], rel=1e-13) and d2 == pytest.approx(W2[k], rel=1e-13)


def test_validation_messages():
    for bad in (-0.1, 1001.0, float("nan"), "x"):
        with pytest.raises(ValueError, match=r"membrane\.C.*\[0\.0, 1000\.0\]"):
            SkalakLaw(bad)
        with pytest.raises(ValueError, match=r"membrane\.C"):
            MembraneParams(C=bad)
    with pytest.raises(ValueError, match=r"membrane\.law.*skalak.*neo-hookean"):
        MembraneParams(law="mooney")
    for bad in (-1e-3, 10.5, float("inf")):
        with pytest.raises(ValueError, match=r"membrane\.kappa_b.*\[0\.0, 10\.0\]"):
            MembraneParams(kappa_b=bad)
    p = MembraneParams()
    assert (p.law, p.C, p.kappa_b) == ("skalak", 1.0, 0.04)
    assert isinstance(MembraneParams(law="neo-hookean").make_law(), NeoHookeanLaw)
    assert MembraneParams(C=3).make_law() == SkalakLaw(3.0)
