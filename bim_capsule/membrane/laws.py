"""Constitutive laws of the membrane: strain-energy density W(I1, I2) per unit rest area.

Nondimensional (physics.md): W in units of the shear modulus G (G = 1), so W is a pure number
per unit rest area (area unit c²). The strain invariants are

    I1 = λ1² + λ2² − 2,   I2 = λ1² λ2² − 1

with λ1, λ2 the principal stretches. Both laws have small-strain shear modulus G; the Skalak law
has area-dilatation modulus G (1 + 2C).
"""
from dataclasses import dataclass

import numpy as np

C_RANGE = (0.0, 1000.0)

SKALAK_ID = 0          # integer law ids used by the compiled kernels (_kernels.py)
NEO_HOOKEAN_ID = 1


def _validate_C(C):
    try:
        Cf = float(C)
    except (TypeError, ValueError):
        raise ValueError(f"membrane.C must be a number in [{C_RANGE[0]}, {C_RANGE[1]}], got {C!r}")
    if not (np.isfinite(Cf) and C_RANGE[0] <= Cf <= C_RANGE[1]):
        raise ValueError(f"membrane.C must be in [{C_RANGE[0]}, {C_RANGE[1]}] (Skalak "
                         f"area-dilatation parameter; area modulus G(1 + 2C)), got {C!r}")
    return Cf


@dataclass(frozen=True)
class SkalakLaw:
    """Skalak law (physics.md): W = 1/4 [(I1² + 2 I1 − 2 I2) + C I2²], units of G.

    C : area-dilatation parameter, allowed range [0, 1000]. C > −1/2 is the mathematical bound
        for a positive area modulus G(1 + 2C); negative C is rejected because it softens the
        area response at large stretches and is not used by the studies. Default 1.
    """
    C: float = 1.0

    def __post_init__(self):
        object.__setattr__(self, "C", _validate_C(self.C))

    law_id = SKALAK_ID

    def energy(self, I1, I2):
        """Strain energy per unit rest area W(I1, I2) (units G). Arrays broadcast."""
        I1 = np.asarray(I1, dtype=float)
        I2 = np.asarray(I2, dtype=float)
        # Skalak energy, physics.md
        return 0.25 * ((I1 * I1 + 2.0 * I1 - 2.0 * I2) + self.C * I2 * I2)

    def derivatives(self, I1, I2):
        """(∂W/∂I1, ∂W/∂I2) of the Skalak energy (units G)."""
        I1 = np.asarray(I1, dtype=float)
        I2 = np.asarray(I2, dtype=float)
        return 0.5 * (I1 + 1.0), 0.5 * (self.C * I2 - 1.0)

    def principal_tensions(self, l1, l2):
        """Principal Cauchy tensions (T1, T2), force per current length (units G)."""
        return principal_tensions(l1, l2, self)


@dataclass(frozen=True)
class NeoHookeanLaw:
    """Neo-Hookean (Mooney–Rivlin thin-shell) law, physics.md:

        W = 1/2 (λ1² + λ2² + 1/(λ1² λ2²) − 3) = 1/2 (I1 − 1 + 1/(1 + I2)),  units G.
    """

    law_id = NEO_HOOKEAN_ID

    @property
    def C(self) -> float:
        """Unused by this law (0.0), kept so that the kernels take one signature."""
        return 0.0

    def energy(self, I1, I2):
        """Strain energy per unit rest area W(I1, I2) (units G). Arrays broadcast."""
        I1 = np.asarray(I1, dtype=float)
        I2 = np.asarray(I2, dtype=float)
        # neo-Hookean energy, physics.md
        return 0.5 * (I1 - 1.0 + 1.0 / (1.0 + I2))

    def derivatives(self, I1, I2):
        """(∂W/∂I1, ∂W/∂I2) of the neo-Hookean energy (units G)."""
        I1 = np.asarray(I1, dtype=float)
        I2 = np.asarray(I2, dtype=float)
        return np.full_like(I1 + I2, 0.5), -0.5 / (1.0 + I2) ** 2

    def principal_tensions(self, l1, l2):
        """Principal Cauchy tensions (T1, T2), force per current length (units G)."""
        return principal_tensions(l1, l2, self)


def principal_tensions(l1, l2, law=None):
    """Principal Cauchy tensions of a membrane law from the principal stretches.

    T1 = (1/λ2) ∂W/∂λ1, T2 = (1/λ1) ∂W/∂λ2 (references.md, "Membrane law checks"), force per
    unit current length in units of G. By the chain rule ∂W/∂λ1 = 2 λ1 (W_1 + λ2² W_2) with
    W_k = ∂W/∂I_k; for Skalak this is λ1 [λ1² − 1 + C λ2² (λ1² λ2² − 1)].

    l1, l2 : principal stretches (arrays broadcast); law : SkalakLaw (default C = 1) or
    NeoHookeanLaw.
    """
    law = SkalakLaw() if law is None else law
    l1 = np.asarray(l1, dtype=float)
    l2 = np.asarray(l2, dtype=float)
    I1 = l1 * l1 + l2 * l2 - 2.0
    I2 = (l1 * l2) ** 2 - 1.0
    W1, W2 = law.derivatives(I1, I2)
    dW1 = 2.0 * l1 * (W1 + l2 * l2 * W2)
    dW2 = 2.0 * l2 * (W1 + l1 * l1 * W2)
    return dW1 / l2, dW2 / l1


def uniaxial_lambda2(l1, law):
    """Transverse stretch λ2 of a sheet under uniaxial tension (T2 = 0) for stretch λ1.

    Skalak (references.md): λ2 = √((1 + C λ1²)/(1 + C λ1⁴)); neo-Hookean: λ2 = λ1^(−1/2).
    """
    l1 = np.asarray(l1, dtype=float)
    if isinstance(law, NeoHookeanLaw):
        return l1 ** -0.5
    return np.sqrt((1.0 + law.C * l1 ** 2) / (1.0 + law.C * l1 ** 4))


__all__ = ["SkalakLaw", "NeoHookeanLaw", "principal_tensions", "uniaxial_lambda2", "C_RANGE"]
