"""Stiff integrator: the Rosenbrock-W method ROS34PW2 with adaptive steps (scheme = "implicit").

ROS34PW2 (Rang & Angermann, BIT 45, 2005): 4 stages, order 3 with an embedded order-2 solution,
L-stable, stiffly accurate, and a W-method: it keeps its order with any approximation W of the
Jacobian. Each stage solves one linear system with the same matrix (I − γ h J):

    (I − γ h J) k_i = u(x_n + h Σ_j a_ij k_j) + h J Σ_j g_ij k_j,   i = 1 … 4
    x_{n+1} = x_n + h Σ b_i k_i,   error estimate  e = h Σ (b_i − b̂_i) k_i

J ≈ ∇u∞ + D·∂F/∂x (dynamics/jacobian.py) is built at the start and rebuilt only when a step is
rejected with an old Jacobian or after `jac_every` steps. In between, the capsule turns (it
tumbles in shear), and the stiff membrane modes turn with it: the old Jacobian is used in the
body's current orientation, J ≈ P J_old Pᵀ with P = blockdiag(R) and R the best-fit rotation
(Kabsch) from the positions where J_old was built to the current ones. Since P is orthogonal,
(I − γhPJ_oldPᵀ)⁻¹ = P (I − γhJ_old)⁻¹ Pᵀ: the LU factors are reused while h is unchanged (the
controller keeps h when the proposed change is within −10 … +100 %: a new LU costs about as
much as a step).
Cost per step: 4 velocity evaluations (the first is the previous step's last, reused) and 4 LU
back-substitutions.

Mixed-precision LU (``lu_precision = "mixed"``; "auto" picks it from MIXED_LU_NODES nodes on, i.e.
level 4, where the dense LU is about half the run time): (I − γhJ) is factorised in single
precision (half the time and memory of the double LU) and every solve is refined iteratively
with the residual in double precision, b − (x − γh J x), until the correction is ≤ 1e-5 of the
solution, or the next correction predicted from the contraction (|dx_k|²/|dx_{k−1}|) ≤ 1e-6 of it
(on capsule Jacobians: once). The solves then agree with the double-precision ones to ≲ 1e-6
relative (7.5e-8 at level 4, 4e-10 at level 3; benchmarks/bench_lu_layout.py, bench_lu.py;
tests/test_integrators.py), far below the tolerances: the integrator is the same W-method to
within them. Without the refinement the single-precision error (~2e-6 relative at level 2,
growing with the condition number of I − γhJ) would make the stages inconsistent with the J of
their right-hand sides.

The LU is taken in W's own memory (factor_transposed: getrf on the Fortran-ordered Wᵀ, solved with
the transposed solve) rather than on the transposing copy scipy.linalg.lu_factor makes of a
C-ordered W.

Kept mobility (``mobility_every`` > 0, with a jacobian.CapsuleJacobian): a rebuild after a rejected
step takes new force Jacobians but the mobility of the last full build, rotated with the body
(``jacobian.partial``), while that build is fewer than mobility_every accepted steps old; the kept
mobility is part of the state, so a resumed run is exact.

Near-field plan (``near_plan``: an object with anchor(x) and distortion(x), the CapsuleModel): the
single layer's near-field rules are built at an anchor x_P and reused; at the start of a step the
plan is rebuilt at the current x when distortion(x) > plan_rebuild. x_P is part of the state, so a
resumed run uses the same plans.
"""
from contextlib import nullcontext

import numpy as np
import scipy.linalg as sla
from threadpoolctl import threadpool_limits

from ..io.config import RunParams

# ROS34PW2 coefficients (Rang & Angermann 2005), Hairer–Wanner form
GAMMA = 4.3586652150845900e-01
A = np.array([[0.0, 0.0, 0.0, 0.0],
              [8.7173304301691801e-01, 0.0, 0.0, 0.0],
              [8.4457060015369423e-01, -1.1299064236484185e-01, 0.0, 0.0],
              [0.0, 0.0, 1.0, 0.0]])
G = np.array([[0.0, 0.0, 0.0, 0.0],
              [-8.7173304301691801e-01, 0.0, 0.0, 0.0],
              [-9.0338057013044082e-01, 5.4180672388095326e-02, 0.0, 0.0],
              [2.4212380706095346e-01, -1.2232505839045147e+00, 5.4526025533510214e-01, 0.0]])
B = np.array([2.4212380706095346e-01, -1.2232505839045147e+00, 1.5452602553351020e+00, 4.3586652150845900e-01])
B_HAT = np.array([3.7810903145819369e-01, -9.6042292212423178e-02, 0.5, 2.1793326075422950e-01])
ORDER_EMBEDDED = 2
#: "auto" precision of the LU: mixed from this many nodes on (level 4 icospheres: 2562)
MIXED_LU_NODES = 2000
#: threaded LU: from THREADED_LU_NODES nodes on (levels ≥ 3) the LU of I − γhJ runs on the run's numba threads
#: (make_implicit_stepper); the rest of a run keeps BLAS on one thread (dynamics/simulation.py)
THREADED_LU_NODES = 600
#: mixed-precision solves: refine until the correction is ≤ REFINE_TOL of the solution (its error is
#: then ≈ REFINE_TOL × ε_single κ(I − γhJ) or less), or until the next correction predicted from the
#: contraction, |dx_k|² / |dx_{k−1}| (dx_0 = the unrefined solution), is ≤ REFINE_PREDICT of it (the
#: iteration converges linearly, by the unrefined solve's relative error per step), at most
#: REFINE_MAX times
REFINE_TOL, REFINE_PREDICT, REFINE_MAX = 1e-5, 1e-6, 3
#: the largest |b| a single-precision solve takes (below float32's overflow, 3.4e38, with room for
#: the solve's growth); a larger right-hand side makes the solve NaN, so the step is rejected
SINGLE_MAX = 1e30


class RosenbrockW:
    """Adaptive ROS34PW2 for dx/dt = velocity(x) with an approximate Jacobian.

    velocity : (N, 3) → (N, 3);  jacobian : (N, 3) → dense (3N, 3N) ∂u/∂x (approximation)
    rtol, atol : error tolerances (mixed, RMS norm);  dt0, dt_max : first and largest step (1/γ̇)
    t_stop : the integrator never steps past t_stop;  jac_every : steps between Jacobian rebuilds
    max_growth : the largest factor by which h grows after an accepted step
    domain_cut : the step's factor after a trial stage left the model's domain or was not finite
    reject_on : exception types that velocity may raise at a trial stage whose geometry is outside
        the model's domain (e.g. membrane.DegenerateGeometry): the step is then rejected and
        retried with domain_cut × h, as for a non-finite error estimate
    lu_precision : "double", or "mixed" (single-precision LU, every solve refined in double
        precision, see the module docstring)
    lu_threads : BLAS threads of the LU factorisation (≥ 1; the solves keep the caller's)
    mobility_every : a rebuild after a rejected step calls ``jacobian.partial(x)`` (the mobility of
        the last full build, rotated, with new force Jacobians: jacobian.CapsuleJacobian) while
        that full build is fewer than mobility_every accepted steps old; 0: every build is full
    """
    name = "implicit"

    def __init__(self, velocity, jacobian, rtol=RunParams.rtol, atol=RunParams.atol, dt0=1e-3, dt_max=0.5,
                 t_stop=np.inf, jac_every=25, filter_error=True, keep_h=(0.9, 2.0),
                 near_plan=None, plan_rebuild=0.1, reject_on=(), lu_precision="double", domain_cut=0.2,
                 max_growth=4.0, lu_threads=1, mobility_every=0):
        if lu_precision not in ("double", "mixed"):
            raise ValueError(f"lu_precision must be 'double' or 'mixed', got {lu_precision!r}")
        self.velocity, self.jacobian = velocity, jacobian
        self.mixed = lu_precision == "mixed"
        try:
            ok = float(lu_threads) == int(lu_threads) and 1 <= int(lu_threads) <= 1024
        except (TypeError, ValueError):
            ok = False
        if not ok:
            raise ValueError(f"lu_threads must be a whole number in [1, 1024], got {lu_threads!r}")
        self.lu_threads = int(lu_threads)
        if not (isinstance(mobility_every, (int, np.integer)) and 0 <= mobility_every <= 10000):
            raise ValueError(f"mobility_every must be a whole number in [0, 10000], got {mobility_every!r}")
        if mobility_every and not hasattr(jacobian, "partial"):
            raise ValueError("mobility_every > 0 needs a jacobian with partial(x) and has_mobility() "
                             "(jacobian.CapsuleJacobian)")
        self.mobility_every = int(mobility_every)
        self.mobility_age = 0                   # accepted steps since the last full build
        self.rtol, self.atol, self.dt_max, self.t_stop = float(rtol), float(atol), float(dt_max), float(t_stop)
        self.h = float(dt0)
        self.jac_every = int(jac_every)
        self.max_growth = float(max_growth)
        if not self.max_growth > 1.0:
            raise ValueError(f"max_growth must be > 1, got {max_growth!r}")
        self.domain_cut = float(domain_cut)
        if not 0.0 < self.domain_cut < 1.0:
            raise ValueError(f"domain_cut must be in (0, 1), got {domain_cut!r}")
        self.filter_error = bool(filter_error)
        self.keep_h = keep_h
        #: a prototype (benchmarks/bench_step_limits.py "same", "same10"): a step rejected with an old
        #: Jacobian is tried again with a new one at the same h — where its error estimate was at most
        #: retry_same_h (inf: always), else at half h — and cut as usual only if that fails too; 0: off
        self.retry_same_h = 0.0
        self.near_plan = near_plan if plan_rebuild > 0 else None
        self.plan_rebuild = float(plan_rebuild)
        self.reject_on = tuple(reject_on)
        self.xP = None
        # rejected_domain: the rejected steps (of "rejected") whose trial stage or new state left the
        # model's domain (reject_on) or was not finite, rather than failing the error test
        # rejected_repeat: the rejected tries (of "rejected") of a step already rejected once;
        # rejected_new_j: those (of "rejected") made with a Jacobian built for them (age 0: the stale J
        # was not the cause); jacobians_partial: the builds (of "jacobians") from a kept mobility
        self.counters = {"steps": 0, "rejected": 0, "rejected_domain": 0, "rejected_repeat": 0,
                         "rejected_new_j": 0, "evaluations": 0, "jacobians": 0,
                         "jacobians_partial": 0, "factorizations": 0, "plans": 0}

    # --- state -------------------------------------------------------------------------------
    def start(self, t, x):
        """Start at time t from positions x (N, 3)."""
        self.t, self.x = float(t), np.array(x, dtype=float)
        self._anchor(self.x)
        self.u = self._f(self.x)
        self._new_jacobian()

    def state(self):
        """Everything needed to continue exactly (arrays)."""
        s = {"t": self.t, "x": self.x, "u": self.u, "h": self.h, "J": self.J, "xJ": self.xJ,
             "jac_age": self.jac_age}
        if self.xP is not None:
            s["xP"] = self.xP
        if self.mobility_every:
            s["mobility_age"] = self.mobility_age
            s.update(self.jacobian.state())     # the kept mobility "D" and its positions "xD"
        s.update({f"count_{k}": v for k, v in self.counters.items()})
        return s

    def restore(self, s):
        """Continue from a state() dictionary; one without "J" (a restart file's, io/trajectory.py)
        gets a new Jacobian at its state (then the continuation is not bitwise an uninterrupted run's)."""
        self.t, self.h, self.jac_age = float(s["t"]), float(s["h"]), int(s["jac_age"])
        self.x, self.u = np.array(s["x"]), np.array(s["u"])
        self.counters = {k: int(s.get(f"count_{k}", 0)) for k in self.counters}
        self._lu_h = None
        if self.near_plan is not None:          # the plan the stored run used (x_P), else x
            self.xP = np.array(s["xP"] if "xP" in s else s["x"])
            self.near_plan.anchor(self.xP)
        if self.mobility_every:                 # without "D" (a restart file's): the next build is full
            self.jacobian.restore(s)
            self.mobility_age = int(s.get("mobility_age", 0))
        if "J" in s:
            self.J, self.xJ = np.array(s["J"]), np.array(s["xJ"])
        else:
            self._new_jacobian()

    def stats(self):
        """Counters: steps, rejected tries (and of them those rejected because a trial state left the
        model's domain or was not finite, the second and later tries of one step, and those made
        with a Jacobian of age 0), velocity evaluations, Jacobian builds, LU factorisations,
        near-field plans; the last step size."""
        return dict(self.counters, dt_last=self.h)

    # --- internals ---------------------------------------------------------------------------
    def _f(self, x):
        self.counters["evaluations"] += 1
        return self.velocity(x)

    def _anchor(self, x):
        """(Re)build the near-field plan at x."""
        if self.near_plan is not None:
            self.xP = np.array(x)
            self.near_plan.anchor(self.xP)
            self.counters["plans"] += 1

    def _new_jacobian(self, after_rejection=False):
        if (after_rejection and self.mobility_every and self.mobility_age < self.mobility_every
                and self.jacobian.has_mobility()):
            self.J = self.jacobian.partial(self.x)           # kept mobility, new ∂F/∂x
            self.counters["jacobians_partial"] += 1
        else:
            self.J = self.jacobian(self.x)
            self.mobility_age = 0
        self.xJ = self.x.copy()
        self.counters["jacobians"] += 1
        self.jac_age = 0
        self._lu_h = None

    def _lu(self, h):
        if self._lu_h != h:
            n = self.J.shape[0]
            # W = I − γhJ, in single precision straight from J when mixed (no double temporary),
            # factorised in its own memory (factor_transposed)
            W = np.multiply(self.J, -GAMMA * h, dtype=np.float32 if self.mixed else np.float64, order="C")
            W[np.diag_indices(n)] += 1.0
            # the run's threads for the LU alone (no threadpoolctl call on small meshes' one thread)
            with (threadpool_limits(limits=self.lu_threads, user_api="blas") if self.lu_threads > 1
                  else nullcontext()):
                self._lu_factors = factor_transposed(W)
            self._lu_h = h
            self.counters["factorizations"] += 1
        return self._lu_factors

    def _solve(self, lu, b):
        """(I − γ h J)⁻¹ b for the factors lu of the current h (body frame, b (3N,)). Mixed: the
        single-precision solution refined in double precision until the correction is at most
        REFINE_TOL of the solution, or the next one predicted from the contraction at most
        REFINE_PREDICT (at most REFINE_MAX times; once on capsule Jacobians)."""
        if not self.mixed:
            return solve_factored(lu, b)
        if not np.abs(b).max() < SINGLE_MAX:     # beyond single precision (or not finite): a
            return np.full_like(b, np.nan)      # trial stage far outside the domain; rejected
        gh = GAMMA * self._lu_h
        return refined_solve(lambda v: solve_factored(lu, v), lambda x: x - gh * self._jmul(x), b)[0]

    def _jmul(self, v):
        """J v in the body frame of the Jacobian's build (v (3N,))."""
        return self.J @ v

    def _attempt(self, h):
        shape = self.x.shape
        y0 = self.x.ravel()
        lu = self._lu(h)
        # co-rotate the Jacobian with the body (node positions only; identity for other states)
        R = best_rotation(self.xJ, self.x) if shape[-1] == 3 and shape[0] > 2 else np.eye(shape[-1])
        to_body = lambda v: (v.reshape(shape) @ R).ravel()      # Pᵀ v   # noqa: E731
        to_lab = lambda v: (v.reshape(shape) @ R.T).ravel()     # P v    # noqa: E731
        k = []
        for i in range(4):
            if i == 0:
                fi = self.u.ravel()
            else:
                yi = y0 + h * sum(A[i, j] * k[j] for j in range(i) if A[i, j])
                try:
                    fi = self._f(yi.reshape(shape)).ravel()
                except self.reject_on:          # the trial stage left the model's domain: reject
                    return self.x, np.inf
            rhs = fi + h * to_lab(self._jmul(to_body(sum(G[i, j] * k[j] for j in range(i))))) if i else fi
            k.append(to_lab(self._solve(lu, to_body(rhs))))
        y1 = y0 + h * sum(B[i] * k[i] for i in range(4))
        err = h * sum((B[i] - B_HAT[i]) * k[i] for i in range(4))
        if self.filter_error:
            # damp the stiff components of the estimate, (I − γhJ)⁻¹ e (as RADAU5 does)
            err = to_lab(self._solve(lu, to_body(err)))
        scale = self.atol + self.rtol * np.maximum(np.abs(y0), np.abs(y1))
        e = float(np.sqrt(np.mean((err / scale) ** 2)))
        return y1.reshape(shape), e

    def step(self):
        """Advance one accepted step; returns (t0, x0, u0, t1, x1, u1)."""
        if self.near_plan is not None and self.near_plan.distortion(self.x) > self.plan_rebuild:
            self._anchor(self.x)
            self.u = self._f(self.x)            # u(x_n) with the new plan (consistent stages)
        tries = 0                               # rejected tries of this step so far
        while True:
            h = min(self.h, self.dt_max, self.t_stop - self.t)
            x1, e = self._attempt(h)
            ok = np.isfinite(e) and e <= 1.0
            domain = not np.isfinite(e)         # a trial stage left the model's domain, or NaN
            fac = 0.9 * (e if e > 0 else 1e-10) ** (-1.0 / (ORDER_EMBEDDED + 1)) if np.isfinite(e) else self.domain_cut
            if ok:
                try:
                    u1 = self._f(x1)
                    break
                except self.reject_on:          # the new state left the model's domain: reject
                    fac, domain = self.domain_cut, True
            self.counters["rejected"] += 1
            self.counters["rejected_domain"] += domain
            self.counters["rejected_repeat"] += tries > 0
            self.counters["rejected_new_j"] += self.jac_age == 0
            tries += 1
            stale = self.jac_age > 0
            if self.retry_same_h and stale and not domain:
                self.h = h if e <= self.retry_same_h else 0.5 * h
            else:
                self.h = h * min(1.0, max(min(0.2, self.domain_cut), fac))
            if stale:
                self._new_jacobian(after_rejection=True)
        t0, x0, u0 = self.t, self.x, self.u
        self.t = self.t + h if self.t + h < self.t_stop else self.t_stop
        self.x, self.u = x1, u1
        self.counters["steps"] += 1
        self.jac_age += 1
        self.mobility_age += 1
        # keep h (and the LU factors) for modest proposed growth
        if not self.keep_h[0] <= fac <= self.keep_h[1] or h < self.h:
            self.h = h * min(self.max_growth, max(0.2, fac))
        if self.jac_age >= self.jac_every:
            self._new_jacobian()
        return t0, x0, u0, self.t, self.x, self.u


def factor_transposed(W):
    """LU factors of the C-ordered square matrix W (overwritten), taken as those of Wᵀ: Wᵀ is
    Fortran-ordered, so LAPACK's getrf works in place instead of on a transposing copy (at level 4
    a 236 MB copy, in single precision, per factorisation). Solve with solve_factored."""
    if not W.flags.c_contiguous:
        raise ValueError("factor_transposed: W must be C-contiguous")
    return sla.lu_factor(W.T, overwrite_a=True, check_finite=False)


def solve_factored(lu, b):
    """W x = b for the factors of factor_transposed(W) (the factors are Wᵀ's: LAPACK's transposed
    solve)."""
    return sla.lu_solve(lu, b, trans=1, check_finite=False)


def refined_solve(solve, apply_w, b):
    """W x = b by a single-precision solve refined in double precision (mixed LU): solve(v) the
    single-precision solve of float32 v, apply_w(x) = W x in double. Refined until the correction
    is ≤ REFINE_TOL of the solution, or the next one predicted from the contraction, |dx_k|² /
    |dx_{k−1}| (dx_0 = the unrefined solution), ≤ REFINE_PREDICT of it; at most REFINE_MAX times.
    Returns (x, refinements). A solve that overflows gives NaN (quietly: the step is rejected)."""
    with np.errstate(over="ignore", invalid="ignore"):
        x = solve(b.astype(np.float32)).astype(np.float64)
        last = np.abs(x).max()                  # the first correction: from 0 to x
        for k in range(1, REFINE_MAX + 1):
            dx = solve((b - apply_w(x)).astype(np.float32))     # residual in double precision
            x += dx
            d, size = np.abs(dx).max(), np.abs(x).max()
            if not (d > REFINE_TOL * size and d * d > REFINE_PREDICT * size * last):
                break                           # converged (or predicted to be), or NaN
            last = d
    return x, k


def best_rotation(a, b):
    """Rotation R (3×3) minimising Σ|R(a_i − ā) − (b_i − b̄)|² (Kabsch), for point sets a, b (N, 3)."""
    H = (a - a.mean(axis=0)).T @ (b - b.mean(axis=0))
    U, _, Vt = np.linalg.svd(H)
    d = np.sign(np.linalg.det(Vt.T @ U.T))
    return Vt.T @ np.diag([1.0, 1.0, d]) @ U.T


def make_implicit_stepper(cfg, model):
    """The RosenbrockW stepper of a RunConfig for a CapsuleModel, with the coloured FD Jacobian."""
    from ..membrane import DegenerateGeometry
    from .jacobian import CapsuleJacobian, distance_coloring
    n = len(model.rest.x)
    colors, support = distance_coloring(model.faces, n)
    from ..stokes.single_layer import JACOBIAN_SCHEME
    scheme = JACOBIAN_SCHEME if cfg.run.jacobian_quadrature == "cheap" else None
    jacobian = CapsuleJacobian(model, colors, support, scheme, keep_mobility=cfg.run.mobility_every > 0)
    return RosenbrockW(model.velocity, jacobian,
                       rtol=cfg.run.rtol, atol=cfg.run.atol, dt0=min(1e-2, cfg.run.dt_max),
                       dt_max=cfg.run.dt_max, t_stop=cfg.run.t_end, jac_every=cfg.run.jacobian_every,
                       near_plan=_ModelPlan(model), plan_rebuild=cfg.run.near_plan_rebuild,
                       reject_on=(DegenerateGeometry,),
                       lu_precision=resolve_lu_precision(cfg.run.lu_precision, n),
                       lu_threads=resolve_lu_threads(n), mobility_every=cfg.run.mobility_every)


def resolve_lu_threads(n_nodes):
    """BLAS threads of the LU for a mesh of n_nodes nodes: the run's numba threads from
    THREADED_LU_NODES nodes on (where the O(N³) LU is seconds), else 1."""
    import numba
    return numba.get_num_threads() if n_nodes >= THREADED_LU_NODES else 1


def resolve_lu_precision(setting, n_nodes):
    """The LU precision ("double" or "mixed") of run.lu_precision for a mesh of n_nodes nodes:
    "auto" is mixed from MIXED_LU_NODES nodes on (RunParams has checked the setting)."""
    if setting == "auto":
        return "mixed" if n_nodes >= MIXED_LU_NODES else "double"
    return setting


class _ModelPlan:
    """The near_plan protocol of RosenbrockW for a CapsuleModel."""
    def __init__(self, model):
        self.model = model

    def anchor(self, x):
        self.model.anchor_near_plan(x)

    def distortion(self, x):
        return self.model.near_plan_distortion(x)
