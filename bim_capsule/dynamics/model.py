"""The capsule in shear: node velocities from positions (physics.md, boundary integral equation).

    u(x_i) = u∞(x_i) + 1/(8π Ca) ∫_S G(x_i, y)·Δf(y) dS(y),   u∞ = (y, 0, 0)

Δf is the membrane's force per area on the fluid (in-plane Skalak/neo-Hookean plus Helfrich
bending) in units of G, interpolated linearly from nodal values F_i / A_i (barycentric A_i).
"""
from dataclasses import dataclass

import numpy as np

from ..geometry.shapes import RestMesh, build_rest_mesh
from ..membrane import Membrane
from ..stokes import mobility_matrix, nodal_density, single_layer


def shear_flow(x):
    """Undisturbed simple shear u∞ = (y, 0, 0) at points x (N, 3) (units γ̇c)."""
    u = np.zeros_like(x)
    u[:, 0] = x[:, 1]
    return u


SHEAR_GRADIENT = np.array([[0.0, 1.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])   # ∂u∞_i/∂x_j


@dataclass(frozen=True)
class CapsuleModel:
    """Rest mesh, membrane mechanics and capillary number Ca = ηγ̇c/G of one capsule."""
    rest: RestMesh
    membrane: Membrane
    Ca: float

    @classmethod
    def from_config(cls, cfg):
        """Build the model of a RunConfig (bim_capsule.io.config)."""
        rest = build_rest_mesh(cfg.capsule)
        return cls(rest=rest, membrane=Membrane(rest.x, rest.faces, cfg.membrane), Ca=cfg.Ca)

    @property
    def faces(self):
        return self.rest.faces

    def velocity(self, x):
        """Node velocities (N, 3) in units of γ̇c for node positions x (N, 3) in units of c."""
        F = self.membrane.forces(x)
        return shear_flow(x) + single_layer(x, self.faces, nodal_density(x, self.faces, F)) / self.Ca

    def disturbance_matrix(self, x):
        """Dense (3N, 3N) matrix D with u − u∞ = D · F.ravel() for nodal forces F (mobility / Ca)."""
        from ..geometry.metrics import nodal_areas
        M = mobility_matrix(x, self.faces)
        return M / (self.Ca * np.repeat(nodal_areas(x, self.faces), 3))[None, :]
