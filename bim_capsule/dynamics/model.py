"""The capsule in shear: node velocities from positions (physics.md, boundary integral equation).

    u(x_i) = u∞(x_i) + 1/(8π Ca) ∫_S G(x_i, y)·Δf(y) dS(y),   u∞ = (y, 0, 0)

Δf is the membrane's force per area on the fluid (in-plane Skalak/neo-Hookean plus Helfrich
bending) in units of G, interpolated linearly from nodal values F_i / A_i (barycentric A_i).

Volume correction (run.volume_correction, on by default): the exact flow conserves the enclosed
volume, the flat-triangle single layer only approximately (measured ≈ −1.2·10⁻⁴ per unit time for
the curved capsule at level 2). With the correction the node velocities get a uniform-normal
component along ∇V (the discrete volume gradient, ∂V/∂x_i = ⅓ Σ_faces∋i area vectors),

    u ← u − λ ∇V,   λ = (∇V·u + (V − V0)/τ) / |∇V|²,   τ = 1/γ̇,

so that dV/dt = −(V − V0)/τ: the volume stays at its rest value V0 instead of drifting.

Near-field plan (stokes/near_plan.py): after ``anchor_near_plan(x_P)`` the single layer takes its
near-field rules (which triangles are near which node, their subdivision) from the plan built at
x_P instead of choosing them afresh; the implicit integrator anchors it and rebuilds it when
``near_plan_distortion`` grows past run.near_plan_rebuild. Without an anchor (AB2, analysis) every
evaluation chooses its rules afresh.
"""
from dataclasses import dataclass, field

import numpy as np

from ..geometry._fused import surface_pass
from ..geometry.metrics import enclosed_volume, face_area_vectors
from ..geometry.shapes import RestMesh, build_rest_mesh
from ..membrane import Membrane
from ..stokes import mobility_matrix, nodal_density, single_layer
from ..stokes.near_plan import near_plan, plan_distortion
from ..stokes.shear_flow import shear_flow


def volume_gradient(x, faces):
    """∂V/∂x_i of the enclosed volume: one third of the summed area vectors of the faces at i, (N, 3)."""
    av = face_area_vectors(x, faces) / 3.0
    g = np.zeros_like(x)
    for k in range(3):
        np.add.at(g, faces[:, k], av)
    return g


def hold_volume(x, faces, u, volume0, tau=1.0):
    """Velocity corrected along ∇V so that dV/dt = −(V − V0)/τ (see the module docstring)."""
    g = volume_gradient(x, faces)
    lam = (np.einsum("ij,ij->", g, u) + (enclosed_volume(x, faces) - volume0) / tau) / np.einsum("ij,ij->", g, g)
    return u - lam * g


@dataclass(frozen=True)
class CapsuleModel:
    """Rest mesh, membrane mechanics and capillary number Ca = ηγ̇c/G of one capsule."""
    rest: RestMesh
    membrane: Membrane
    Ca: float
    volume0: float = None            # rest volume to hold (None: no volume correction)
    volume_relaxation: float = 1.0   # τ of the correction (units 1/γ̇)
    _near: dict = field(default_factory=dict, init=False, repr=False, compare=False)

    @classmethod
    def from_config(cls, cfg):
        """Build the model of a RunConfig (bim_capsule.io.config)."""
        rest = build_rest_mesh(cfg.capsule)
        v0 = enclosed_volume(rest.x, rest.faces) if cfg.run.volume_correction else None
        return cls(rest=rest, membrane=Membrane(rest.x, rest.faces, cfg.membrane), Ca=cfg.Ca, volume0=v0)

    @property
    def faces(self):
        return self.rest.faces

    def anchor_near_plan(self, x):
        """Build the single layer's near-field plan at positions x (N, 3); later velocity calls
        use it. x = None drops it (every evaluation then chooses its rules afresh)."""
        if x is None:
            self._near.pop("plan", None)
        else:
            self._near["plan"] = near_plan(x, self.faces)

    def near_plan_distortion(self, x):
        """How far x has moved from the anchored plan's geometry (near_plan.plan_distortion);
        inf without a plan."""
        plan = self._near.get("plan")
        return np.inf if plan is None else plan_distortion(plan, x, self.faces)

    def velocity(self, x):
        """Node velocities (N, 3) in units of γ̇c for node positions x (N, 3) in units of c."""
        x = np.ascontiguousarray(x, dtype=np.float64)
        faces = self._faces64
        F = self.membrane.forces(x)
        # nodal areas A_i, node normals, ∇V and V in one pass (as nodal_density, node_normals,
        # volume_gradient, enclosed_volume)
        area, normals, g, volume = surface_pass(x, faces)
        d = F / area[:, None]                                     # Δf_i = F_i / A_i
        u = shear_flow(x) + single_layer(x, faces, d, normals=normals,
                                         plan=self._near.get("plan")) / self.Ca
        if self.volume0 is not None:                              # hold_volume
            lam = ((np.einsum("ij,ij->", g, u) + (volume - self.volume0) / self.volume_relaxation)
                   / np.einsum("ij,ij->", g, g))
            u = u - lam * g
        return u

    @property
    def _faces64(self):
        f = self._near.get("faces")
        if f is None:
            f = self._near["faces"] = np.ascontiguousarray(self.faces, dtype=np.int64)
        return f

    def disturbance_matrix(self, x, scheme=None):
        """Dense (3N, 3N) matrix D with u − u∞ = D · F.ravel() for nodal forces F (mobility / Ca).
        ``scheme``: the mobility's regular rules (single_layer.mobility_matrix)."""
        from ..geometry.metrics import nodal_areas
        M = mobility_matrix(x, self.faces, scheme=scheme)
        M /= (self.Ca * np.repeat(nodal_areas(x, self.faces), 3))[None, :]     # in place: 72 N² bytes
        return M
