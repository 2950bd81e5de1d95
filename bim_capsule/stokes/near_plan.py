"""Near-field quadrature plan of the single layer: built once, reused while the shape changes little.

Which triangles are near which target node and how the near ones are subdivided (single_layer.py,
"Near triangles") is most of the cost of a velocity evaluation (≈ 70 % at level 2, r_p 4.8),
yet it changes slowly: it depends only on the *relative* geometry of each target and its
neighbourhood (it is invariant under rigid motions, and a tumbling capsule deforms slowly).
A ``NearPlan`` records those choices at one geometry, x_plan; ``single_layer(..., plan=plan)``
applies them to the current geometry: the same composite Gauss rules on the same subtriangles,
mapped onto the current triangles (barycentric points, weights scaled by the current area). The
polar rule of the triangles at the target and the base rule everywhere are computed afresh.

Exactness and error. At x = x_plan the planned evaluation *is* the plain one (to round-off,
tests/test_stokes_single_layer.py). At another x it differs only where a subdivision decision
(|x_i − c|² ≥ κ² h² for a subtriangle, or which triangles are near) would have come out otherwise:
such a subtriangle is then integrated with the 7-point rule at a distance ratio slightly below
(or above) κ. Both evaluations are composite Gauss rules for the same integral, so their
difference is of the order of their quadrature errors (≲ 2e-5 of max |u| at κ; a subtriangle
that slipped slightly below κ has an error of the same order), far below the flat-mesh
discretisation error (1e-2 … 1e-4). ``plan_distortion`` watches how far the geometry has moved
from x_plan: the largest relative change of the squared distances from each target to the
vertices of the triangles within 1.5 κ h_T of it. (The decisions for a target x_i and triangle T
are functions of the six distances of the tetrahedron (x_i, T's vertices); the watch covers the
three target–vertex ones, T's edges only through other targets' pairs: it is a monitor, and the
bound below is measured, not proved.) The implicit integrator rebuilds the plan when the
distortion exceeds ``PLAN_REBUILD`` (run.near_plan_rebuild).
Measured on the headline case (curved r_p 4.8, K 0.36, Ca 0.12, level 2, γ̇t 0 → 20, plans built
at 10 states and applied 0.25 … 4 time units later, 50 pairs): max |u_plan − u_fresh| / max |u − u∞|
≤ 1.0e-6 at distortion ≤ 0.01, ≤ 1.7e-6 at ≤ 0.05, ≤ 2.0e-6 at ≤ 0.1, 5.5e-6 at 0.53 — 10× below
the quadrature error and 10³× below the level-2 discretisation error; level 3 (γ̇t 0 → 4, 53 pairs
0.25 … 1 time unit apart): ≤ 1.5e-6 at ≤ 0.01, ≤ 3.4e-6 at ≤ 0.1 (discretisation error ~4e-3). The distortion grows by
≈ 0.02–0.07 per unit time there, so a plan at PLAN_REBUILD = 0.1 lasts ≈ 2 time units (tens of
steps); its build costs ≈ 2–3 evaluations.
"""
from typing import NamedTuple

import numpy as np

from . import _plan_kernels as PK
from .quadrature import NEAR_KAPPA

__all__ = ["NearPlan", "near_plan", "plan_distortion", "PLAN_REBUILD", "PLAN_WATCH"]

#: distortion (relative change of watched squared distances) at which the dynamics rebuild a plan
PLAN_REBUILD = 0.1
#: watched pairs: triangles whose centroid is within PLAN_WATCH · κ h_T of the target
PLAN_WATCH = 1.5


class NearPlan(NamedTuple):
    """Near-field rules of every target node (arrays; see _plan_kernels.plan_kernel).

    gptr (N+1,), gtri, grule (G,), gp (G, 2): groups of target i are gptr[i] … gptr[i+1] − 1;
    L (3, P): barycentrics λ1, λ2 and area-normalised weights of the adaptive points; its first
    points (PK.shared_size) are the four precomputed children and the negative base rule, which
    every adaptive group whose children are all far enough uses (≈ 70 % of the groups);
    cptr (N+1,), ctri (C,), cd2 (C, 3): watched pairs and their squared distances at x_plan.
    """
    n_nodes: int
    n_faces: int
    scheme_rules: tuple
    gptr: np.ndarray
    gtri: np.ndarray
    grule: np.ndarray
    gp: np.ndarray
    L: np.ndarray
    cptr: np.ndarray
    ctri: np.ndarray
    cd2: np.ndarray
    x_plan: np.ndarray

    @property
    def n_points(self):
        return self.L.shape[1]

    @property
    def nbytes(self):
        return sum(a.nbytes for a in (self.gptr, self.gtri, self.grule, self.gp, self.L,
                                      self.cptr, self.ctri, self.cd2, self.x_plan))


def _offsets(counts):
    ptr = np.zeros(len(counts) + 1, dtype=np.int64)
    np.cumsum(counts, out=ptr[1:])
    return ptr


def near_plan(x, faces):
    """The near-field plan of mesh (x (N, 3), faces (M, 3)) at its present geometry."""
    from .single_layer import _NEAR, _as_mesh, quadrature_scheme
    from . import _kernels as K
    x, faces = _as_mesh(x, faces)
    sc = quadrature_scheme(len(faces))
    _, _, cen, h2 = K.face_geometry(x, faces)
    kappa2 = _NEAR[0]
    r_list = max(kappa2, float(sc.thr2[-1])) if len(sc.thr2) else kappa2
    r_check = (PLAN_WATCH * NEAR_KAPPA) ** 2
    comp0 = int(sc.offsets[-1])
    nbase = int(sc.offsets[-1] - sc.offsets[-2])
    args = (x, faces, cen, h2, r_list, r_check, sc.thr2, comp0, _NEAR, sc.bary, sc.w, nbase)
    counts = PK.plan_counts(*args)
    gptr, pptr, cptr = (_offsets(counts[:, k]) for k in range(3))
    n_shared = PK.shared_size(_NEAR, nbase)     # L starts with the points every triangle whose
    pptr += n_shared                            # four children are all far enough shares
    G, P, C = gptr[-1], pptr[-1], cptr[-1]
    gtri, grule = np.empty(G, dtype=np.int64), np.empty(G, dtype=np.int64)
    gp, L = np.empty((G, 2), dtype=np.int64), np.empty((3, P))
    ctri, cd2 = np.empty(C, dtype=np.int64), np.empty((C, 3))
    PK.shared_points(L, sc.bary, sc.w, comp0, _NEAR, nbase)
    PK.plan_fill(*args, gptr, pptr, cptr, gtri, grule, gp, L, ctri, cd2)
    return NearPlan(len(x), len(faces), sc.rules, gptr, gtri, grule, gp, L, cptr, ctri, cd2,
                    x.copy())


def rule_table(sc):
    """Shared table (3, Q) of scheme ``sc`` (rows λ1, λ2, w): segment r (offsets[r] … offsets[r+1])
    holds regular rule r followed by the base rule with negative weights (rule r − base); the
    last segment the base rule alone, negative (− base). Returns (table, offsets)."""
    nreg = len(sc.rules)
    b0, b1 = sc.offsets[nreg - 1], sc.offsets[nreg]
    segs = [np.r_[np.arange(sc.offsets[r], sc.offsets[r + 1]), np.arange(b0, b1)]
            for r in range(nreg - 1)] + [np.arange(b0, b1)]
    sign = [np.r_[np.ones(sc.offsets[r + 1] - sc.offsets[r]), -np.ones(b1 - b0)]
            for r in range(nreg - 1)] + [-np.ones(b1 - b0)]
    idx, sign = np.concatenate(segs), np.concatenate(sign)
    table = np.ascontiguousarray(np.vstack([sc.bary[idx, 1:].T, sign * sc.w[idx]]))
    return table, _offsets([len(s) for s in segs])


def plan_distortion(plan, x, faces):
    """Largest relative change |d²/d²_plan − 1| of the watched target–vertex squared distances
    between the plan's geometry and x (dimensionless; 0 at x_plan and after rigid motions)."""
    from .single_layer import _as_mesh
    x, faces = _as_mesh(x, faces)
    return float(PK.plan_distortion(x, faces, plan.cptr, plan.ctri, plan.cd2))
