"""What limits the implicit integrator's step, per mesh level and bending scheme (issue 14).

    .venv/bin/python benchmarks/bench_step_limits.py                       # levels 2 3, γ̇t 0 → 10
    .venv/bin/python benchmarks/bench_step_limits.py --levels 4 --t 2 --schemes energy

The ladder's C = 1 case (curved r_p 4.8, K 0.36, Ca 0.12, C 1, κ̂_B 0.04, (α, β) = (30°, 60°),
rtol 1e-4, atol 1e-6: studies/ladder.toml) from rest over γ̇t 0 → --t, per level and bending scheme,
with the Jacobian rebuilt every 25 steps (the default) and, with --fresh, every step, or with the
policies named by --policies (POLICIES: also the force Jacobians alone afresh every step, all or the
tips' (ForceRefresh, a diagnostic), or used in solves iterated on the old LU (RefreshedSolve, a
prototype); a smaller growth of h per step; a milder cut of h after a trial stage left the domain;
J from the mobility's near field only, cut sharply or tapered (NearMobility: would a sparse W do?);
a step rejected with an old J retried at the same h with a new one (same, same10)). Printed per run: accepted steps and steps per γ̇t, rejected steps split into those that failed the error test
and those whose trial stage left the model's domain (the energy scheme's Voronoi area ≤ 0, or not
finite: RosenbrockW's rejected_domain), Jacobian builds, LU factorisations, the median accepted
step, wall time; and, at --samples times, the velocity's local part at the nodes,
|u_i − (a + B x_i)| (u minus its least-squares affine fit over the nodes, c γ̇): its maximum, the
maximum over the median, and the maximum's distance from the nearer tip (c). A second table gives
the tips' resolution at rest: the radius of curvature of the spheroid's tip, a²/c with
a = c/r_p, over the length of the tip's edges.
With --from DIR (a run folder: its trajectory.h5, else restart.h5), the runs start instead from that
run's checkpoint, --steps accepted steps (or --span γ̇t: the same interval for every policy) each
with the Jacobian every 25 steps and every step, or --policies (the stored J where the file has one): γ̇t advanced, wall time, γ̇t per hour, rejections, builds.

    .venv/bin/python benchmarks/bench_step_limits.py --from results/ladder/C1-L4-energy --steps 12
    .venv/bin/python benchmarks/bench_step_limits.py --levels 3 --policies 25 1 K tipK Kgm g2
    .venv/bin/python benchmarks/bench_step_limits.py --from results/ladder/C1-L4-meyer --span 4 --policies 25 same10

One thread (numba and BLAS), one measurement each: the machine may be busy, compare the step counts.
"""
import argparse
import os
import time

os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import numpy as np  # noqa: E402


def ladder_config(level, scheme, t_end):
    from bim_capsule.io.config import parse_config
    return parse_config({
        "capsule": {"shape": "curved", "r_p": 4.8, "K": 0.36, "level": level},
        "membrane": {"law": "skalak", "Ca": 0.12, "C": 1.0, "kappa_b": 0.04, "bending_scheme": scheme},
        "initial": {"alpha_deg": 30.0, "beta_deg": 60.0},
        "run": {"scheme": "implicit", "t_end": t_end, "rtol": 1e-4, "atol": 1e-6, "near_plan_rebuild": 0.1}})


def local_velocity(u, x):
    """|u_i − (a + B x_i)| (N,): the velocity minus its least-squares affine fit over the nodes."""
    X = np.c_[np.ones(len(x)), x]
    coef = np.linalg.lstsq(X, u, rcond=None)[0]
    return np.linalg.norm(u - X @ coef, axis=1)


class _StepperHook:
    """Base of the diagnostic policies below: takes over a RosenbrockW stepper's full Jacobian build
    (keeping its parts: the mobility D, the force Jacobians K, the balance projector, where built)
    and its step (the subclass's ``step`` calls the stepper's own, then acts)."""

    def __init__(self, stepper, model):
        from bim_capsule.dynamics.jacobian import distance_coloring
        self.st, self.model = stepper, model
        self.colors, self.support = distance_coloring(model.faces, len(model.rest.x))
        self.cols = None
        self.refreshes = 0
        stepper.jacobian = self._full
        self._step = stepper.step
        stepper.step = self.step

    def _parts(self, x):
        from bim_capsule.dynamics.jacobian import force_jacobian
        return force_jacobian(self.model.membrane.local_force_parts, x, self.colors, self.support)

    def _full(self, x):
        from bim_capsule.dynamics.jacobian import assemble_jacobian, rigid_mode_projector
        from bim_capsule.geometry.curvature import mixed_voronoi_areas
        self.D = self.model.disturbance_matrix(x)
        self.K = self._parts(x)
        self.xD = x.copy()
        mem = self.model.membrane
        self.UV = (rigid_mode_projector(x, mixed_voronoi_areas(x, self.model.faces))
                   if mem.balance_bending and mem.params.kappa_b > 0 else None)
        self.dK = None
        return assemble_jacobian(self.model, x, self.D, *self.K)


class ForceRefresh(_StepperHook):
    """A diagnostic Jacobian policy on a RosenbrockW stepper (not the solver's): the full J (mobility
    D and force Jacobians K) is built as usual (every jac_every steps and after rejections), and after
    every other accepted step J is re-assembled at the new state from D rotated with the body
    (P D Pᵀ, P = blockdiag(R) of the best-fit rotation since D was built) and force Jacobians taken
    afresh there: all of them (``tip_nodes`` None), or only the rows of the forces at ``tip_nodes``
    (the others: the old K rotated; new columns, or rows and columns, mix two states within a row
    and were worse). A new LU follows each re-assembly. Which part of a stale J limits the step: if
    this recovers the step counts of a J built every step, the stale part is the membrane's local
    stiffness ∂F/∂x (and, with tip_nodes, the tips'), not the mobility."""

    def __init__(self, stepper, model, tip_nodes=None):
        super().__init__(stepper, model)
        if tip_nodes is not None:
            on = np.zeros(3 * len(model.rest.x))
            on[(3 * np.asarray(tip_nodes)[:, None] + np.arange(3)).ravel()] = 1.0
            self.cols = on

    def step(self):
        out = self._step()
        st = self.st
        if st.jac_age > 0:                    # not just rebuilt in full: re-assemble at st.x
            import scipy.sparse as sp
            from bim_capsule.dynamics.jacobian import assemble_jacobian, rotate_blocks
            from bim_capsule.dynamics.rosenbrock import best_rotation
            R = best_rotation(self.xD, st.x)
            n = len(st.x)
            D = rotate_blocks(self.D, R)
            K = self._parts(st.x)
            if self.cols is not None:          # afresh only the rows of the tip nodes' forces
                P = sp.kron(sp.identity(n), sp.csr_matrix(R), format="csr")
                S = sp.diags(self.cols)
                K = tuple(k_rot + S @ d
                          for k_rot, d in ((P @ k_old @ P.T, k_new - P @ k_old @ P.T)
                                           for k_old, k_new in zip(self.K, K)))
            st.J = assemble_jacobian(self.model, st.x, D, *K)
            st.xJ = st.x.copy()
            st._lu_h = None                   # a new LU at the next attempt
            self.refreshes += 1
        return out


class RefreshedSolve(_StepperHook):
    """A diagnostic solver policy on a RosenbrockW stepper (a prototype, not the solver's): J's
    mobility D and its LU stay those of the last full build (rotated with the body), but after
    every accepted step the force Jacobians are taken afresh at the new state, and every stage
    solves (I − γh J_new) k = b with J_new = J + D ΔK (ΔK = the change of the force Jacobians since
    the build, in the build's body frame; the bending balance's projector applied to ΔK_b) by
    fixed-point iteration preconditioned with the old LU, k ← k + W_old⁻¹ (b − W_new k), until the
    correction is ≤ tol of k (at most max_iter). The explicit J-term of the stages uses J_new too.
    Counts the iterations."""

    def __init__(self, stepper, model, tol=1e-6, max_iter=20, krylov=False):
        super().__init__(stepper, model)
        self.tol, self.max_iter, self.krylov = tol, max_iter, krylov
        self.iterations = self.solves = self.unconverged = 0
        stepper._solve = self._solve
        stepper._jmul = self._jmul

    def step(self):
        out = self._step()
        st = self.st
        if st.jac_age > 0:                    # the force Jacobians afresh, in the build's body frame
            import scipy.sparse as sp
            from bim_capsule.dynamics.rosenbrock import best_rotation
            R = best_rotation(st.xJ, st.x)
            P = sp.kron(sp.identity(len(st.x)), sp.csr_matrix(R), format="csr")
            self.dK = tuple((P.T @ k_new @ P - k_old).tocsr() for k_new, k_old in zip(self._parts(st.x), self.K))
            self.refreshes += 1
        return out

    def _jmul(self, v):
        """J_new v in the build's body frame."""
        out = self.st.J @ v
        if self.dK is not None:
            w = self.dK[0] @ v
            wb = self.dK[1] @ v
            if self.UV is not None:
                U, V = self.UV
                wb = wb - U @ (V @ wb)
            out += self.D @ (w + wb)
        return out

    def _solve(self, lu, b):
        from bim_capsule.dynamics.rosenbrock import GAMMA, solve_factored
        st = self.st
        dt = np.float32 if st.mixed else np.float64
        x = solve_factored(lu, b.astype(dt)).astype(np.float64)
        if self.dK is None and not st.mixed:
            return x
        self.solves += 1
        if self.krylov and self.dK is not None:
            return self._gmres(lu, b, x, dt)
        for k in range(self.max_iter):
            r = b - (x - GAMMA * st._lu_h * self._jmul(x))
            dx = solve_factored(lu, r.astype(dt))
            x += dx
            self.iterations += 1
            if np.abs(dx).max() <= self.tol * np.abs(x).max():
                break
        else:
            self.unconverged += 1
        return x

    def _gmres(self, lu, b, x0, dt):
        """Right-preconditioned GMRES (no restart) on W_new y = b, y = M z, M = W_old⁻¹ (the old LU):
        k ← M z; stops when |b − W_new y| ≤ tol |b| (at most max_iter iterations)."""
        from bim_capsule.dynamics.rosenbrock import GAMMA, solve_factored
        st = self.st
        gh = GAMMA * st._lu_h
        M = lambda v: solve_factored(lu, v.astype(dt)).astype(np.float64)  # noqa: E731
        A = lambda y: y - gh * self._jmul(y)                                                    # noqa: E731
        y = x0
        r = b - A(y)
        beta = np.linalg.norm(r)
        nb = np.linalg.norm(b)
        if beta <= self.tol * nb:
            return y
        m = self.max_iter
        V = np.zeros((m + 1, len(b)))
        Z = np.zeros((m, len(b)))
        H = np.zeros((m + 1, m))
        V[0] = r / beta
        for j in range(m):
            Z[j] = M(V[j])
            w = A(Z[j])
            for i in range(j + 1):                      # modified Gram–Schmidt
                H[i, j] = V[i] @ w
                w -= H[i, j] * V[i]
            H[j + 1, j] = np.linalg.norm(w)
            self.iterations += 1
            e1 = np.zeros(j + 2)
            e1[0] = beta
            c = np.linalg.lstsq(H[:j + 2, :j + 1], e1, rcond=None)[0]
            res = np.linalg.norm(H[:j + 2, :j + 1] @ c - e1)
            if res <= self.tol * nb or H[j + 1, j] == 0.0:
                break
            V[j + 1] = w / H[j + 1, j]
        else:
            self.unconverged += 1
        return y + c @ Z[:j + 1]


def wendland(r):
    """φ(r) = (1 − r)⁴₊ (4r + 1), Wendland's C² function: 1 at 0, 0 from 1 on, positive definite in 3-D."""
    return np.clip(1.0 - r, 0.0, None) ** 4 * (4.0 * r + 1.0)


class NearMobility(_StepperHook):
    """A diagnostic Jacobian policy (a prototype, not the solver's): every full build keeps only the
    near field of the mobility, the 3×3 blocks D_ij of node pairs closer than ``radius`` mean edge
    lengths at the build's positions (the rest zero), J = ∇u∞ + D_near·(K_in + (I − Π)K_b). Such a J
    is sparse; if the step counts stay those of the full J, the stiff modes are local enough for a
    sparse W (no dense mobility, no dense LU). Here the sparse J is still factorised densely: the
    step counts are the question, not the time. ``fill`` records the kept fraction of the blocks."""

    def __init__(self, stepper, model, radius, taper=False):
        super().__init__(stepper, model)
        self.taper = taper
        from bim_capsule.geometry.topology import edges
        e = edges(model.faces)
        x = model.rest.x
        self.h = float(np.linalg.norm(x[e[:, 0]] - x[e[:, 1]], axis=1).mean())
        self.radius = radius
        self.fill = []

    def step(self):
        return self._step()

    def _full(self, x):
        from bim_capsule.dynamics.jacobian import assemble_jacobian
        n = len(x)
        D = self.model.disturbance_matrix(x)
        r = np.linalg.norm(x[:, None, :] - x[None, :, :], axis=2) / (self.radius * self.h)
        self.fill.append(float((r < 1.0).mean()))
        # the cut: sharp, or (taper) the Wendland C² function (1 − r)⁴(4r + 1), positive definite in
        # 3-D, so that D ∘ taper keeps D's positivity (Schur product theorem)
        w = wendland(r) if self.taper else (r < 1.0).astype(float)
        D = (D.reshape(n, 3, n, 3) * w[:, None, :, None]).reshape(3 * n, 3 * n)
        return assemble_jacobian(self.model, x, D, *self._parts(x))


def tip_nodes(rest, radius):
    """Nodes of the rest shape within ``radius`` (c) of either tip."""
    d = np.linalg.norm(rest.x[:, None, :] - rest.x[np.asarray(rest.tips)][None, :, :], axis=2)
    return np.flatnonzero(d.min(axis=1) < radius)


#: Jacobian and step policies: (jac_every, max_growth, domain_cut, refresh: None, "all", "tips",
#: "iterate", "gmres")
POLICIES = {"25": (25, 4.0, 0.2, None),         # the defaults
            "1": (1, 4.0, 0.2, None),           # J every step
            "K": (25, 4.0, 0.2, "all"),         # J every 25 steps, force Jacobians every step (ForceRefresh)
            "tipK": (25, 4.0, 0.2, "tips"),     # … the tip nodes' rows every step
            "Kit": (25, 4.0, 0.2, "iterate"),   # force Jacobians every step, solves iterated on the old
            "Kgm": (25, 4.0, 0.2, "gmres"),     # LU, or by GMRES preconditioned with it (RefreshedSolve)
            "g2": (25, 2.0, 0.2, None),         # h grows at most 2× per step (not 4×)
            "g15": (25, 1.5, 0.2, None),
            "cut5": (25, 4.0, 0.5, None),       # h × 0.5 (not 0.2) after a trial stage left the domain
            "1cut5": (1, 4.0, 0.5, None),
            "Krej": (25, 4.0, 0.2, "reuseD"),   # run.mobility_every = 25: a rebuild after a rejection keeps the
                                                # rotated mobility of the last full build (≤ 25 steps old)
            "near2": (25, 4.0, 0.2, 2.0),       # J from the mobility's near field only (NearMobility):
            "near4": (25, 4.0, 0.2, 4.0),       # node pairs closer than 2, 4, 8, 16 mean edge lengths
            "near8": (25, 4.0, 0.2, 8.0),
            "near16": (25, 4.0, 0.2, 16.0),
            "taper4": (25, 4.0, 0.2, -4.0),     # … the near field tapered smoothly to zero at 4, 8 edge lengths
            "taper8": (25, 4.0, 0.2, -8.0),     # (a negative radius: NearMobility(taper=True))
            "taper3": (25, 4.0, 0.2, -3.0),
            "taper2": (25, 4.0, 0.2, -2.0),
            "1taper4": (1, 4.0, 0.2, -4.0),     # … and rebuilt every step
            "1taper2": (1, 4.0, 0.2, -2.0),
            "keep3": (25, 4.0, 0.2, "keep3"),   # h kept (the LU reused) while the proposed change is within
            "keep4": (25, 4.0, 0.2, "keep4"),   # −10 … +200 % / −10 … +300 % (the default: −10 … +100 %)
            "same": (25, 4.0, 0.2, "same"),     # a step rejected with an old J is retried at the same h with a
            "same10": (25, 4.0, 0.2, "same10")}  # new one (RosenbrockW.retry_same_h; cut only if that fails);
                                                # same10: at the same h where e ≤ 10, else at h / 2
KEEP_H = {"keep3": (0.9, 3.0), "keep4": (0.9, 4.0)}


def configure(st, model, policy, tip_radius=0.1):
    """Apply POLICIES[policy] to the stepper st of model; returns its ForceRefresh or None."""
    every, growth, cut, refresh = POLICIES[policy]
    st.jac_every, st.max_growth, st.domain_cut = every, growth, cut
    if refresh is None:
        return None
    if refresh in KEEP_H:
        st.keep_h = KEEP_H[refresh]
        return None
    if refresh in ("same", "same10"):
        st.retry_same_h = np.inf if refresh == "same" else 10.0
        return None
    if isinstance(refresh, float):
        return NearMobility(st, model, abs(refresh), taper=refresh < 0)
    if refresh in ("iterate", "gmres"):
        return RefreshedSolve(st, model, krylov=refresh == "gmres")
    if refresh == "reuseD":                   # the solver's own (RosenbrockW.mobility_every)
        st.mobility_every, st.jacobian.keep_mobility = 25, True
        return None
    return ForceRefresh(st, model, tip_nodes(model.rest, tip_radius) if refresh == "tips" else None)


def run_row(level, scheme, t_end, policy, samples, tip_radius=0.1):
    """One run from rest with the Jacobian and step policy ``policy`` (POLICIES)."""
    from bim_capsule.dynamics.model import CapsuleModel
    from bim_capsule.dynamics.rosenbrock import make_implicit_stepper
    from bim_capsule.geometry.orientation import place
    cfg = ladder_config(level, scheme, t_end)
    model = CapsuleModel.from_config(cfg)
    st = make_implicit_stepper(cfg, model)
    refresh = configure(st, model, policy, tip_radius)
    tips = np.array(model.rest.tips)
    x0 = place(model.rest.x, model.rest.tips, model.rest.marker, cfg.initial.alpha, cfg.initial.beta)
    t_sample = list(np.linspace(t_end / samples, t_end, samples))
    worst = (0.0, 0.0, np.nan)           # (max |u_loc|, max / median, distance to tip)
    hs = []
    t0 = time.perf_counter()
    st.start(0.0, x0)
    while st.t < t_end - 1e-12:
        t_a, _, _, t_b, x, u = st.step()
        hs.append(t_b - t_a)
        while t_sample and t_b >= t_sample[0] - 1e-12:
            t_sample.pop(0)
            loc = local_velocity(u, x)
            i = int(loc.argmax())
            if loc[i] > worst[0]:
                d_tip = float(np.min(np.linalg.norm(x[tips] - x[i], axis=1)))
                worst = (float(loc[i]), float(loc[i] / np.median(loc)), d_tip)
    wall = time.perf_counter() - t0
    c = st.stats()
    return {"level": level, "scheme": scheme, "policy": policy, "steps": c["steps"],
            "refreshes": refresh.refreshes if refresh else c.get("jacobians_partial", 0),
            "iter": (f"{refresh.iterations / max(refresh.solves, 1):.2f} iterations per solve, "
                     f"{refresh.unconverged} unconverged" if isinstance(refresh, RefreshedSolve) else None),
            "fill": float(np.mean(refresh.fill)) if isinstance(refresh, NearMobility) else None,
            "tip_nodes": int(refresh.cols.sum() // 3) if refresh is not None and refresh.cols is not None else 0,
            "per_t": c["steps"] / t_end, "rej_err": c["rejected"] - c["rejected_domain"],
            "rej_dom": c["rejected_domain"], "jac": c["jacobians"], "lu": c["factorizations"],
            "h_med": float(np.median(hs)), "wall": wall, "u_loc": worst}


def from_checkpoint(run_dir, n_steps, policy, span=None):
    """Advance n_steps accepted steps (or, with span, until γ̇t has grown by span: the same interval
    for every policy) from the checkpoint of run_dir's run (its configuration, with the Jacobian and
    step policy ``policy``): {"t0", "t1", "steps", "wall", "counts" (counter increments)}."""
    from bim_capsule.dynamics.model import CapsuleModel
    from bim_capsule.dynamics.rosenbrock import make_implicit_stepper
    from bim_capsule.io.config import loads_config
    from bim_capsule.io.trajectory import read_trajectory, run_file
    path = run_file(run_dir)
    if path is None:
        raise SystemExit(f"--from: {run_dir} holds no trajectory.h5 or restart.h5")
    traj = read_trajectory(path)
    cfg = loads_config(traj["attrs"]["config"]).with_run(t_end=1e6, output_every=1e3, snapshot_every=1e3)  # no stop, no outputs
    model = CapsuleModel.from_config(cfg)
    st = make_implicit_stepper(cfg, model)
    configure(st, model, policy)
    st.restore({k: v for k, v in traj["checkpoint"].items() if not k.startswith("last_")})
    before, t0, w0 = dict(st.counters), st.t, time.perf_counter()
    if span:
        st.t_stop = t0 + span
        while st.t < st.t_stop - 1e-12:
            st.step()
    else:
        for _ in range(n_steps):
            st.step()
    return {"t0": t0, "t1": st.t, "wall": time.perf_counter() - w0,
            "counts": {k: st.counters[k] - before[k] for k in st.counters}}


def tip_resolution(level, r_p=4.8):
    """(R_tip, mean length of the tip's edges, their ratio) of the straight spheroid at rest (c)."""
    from bim_capsule.dynamics.model import CapsuleModel
    from bim_capsule.geometry.topology import edges
    cfg = ladder_config(level, "meyer", 1.0)
    rest = CapsuleModel.from_config(cfg).rest
    e = edges(rest.faces)
    tip = rest.tips[1]
    at_tip = e[(e[:, 0] == tip) | (e[:, 1] == tip)]
    length = float(np.linalg.norm(rest.x[at_tip[:, 0]] - rest.x[at_tip[:, 1]], axis=1).mean())
    r_tip = (1.0 / r_p) ** 2
    return r_tip, length, r_tip / length


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--levels", type=int, nargs="+", default=[2, 3])
    ap.add_argument("--schemes", nargs="+", default=["meyer", "energy"], choices=["meyer", "energy"])
    ap.add_argument("--t", type=float, default=10.0, help="γ̇t of each run (default 10)")
    ap.add_argument("--fresh", action="store_true", help="also run each case with the Jacobian rebuilt every step")
    ap.add_argument("--policies", nargs="+", choices=list(POLICIES),
                    help="Jacobian and step policies to run (POLICIES; default 25, and 1 with --fresh; with "
                         "--from: 25 1): K / tipK re-assemble J every step from the mobility of the last full "
                         "build (rotated) and new force Jacobians, all or the tip nodes' rows (ForceRefresh; "
                         "diagnostic), Kit / Kgm: the same force Jacobians used by iterating the solves on the old "
                         "LU (RefreshedSolve, a prototype); g2 / g15: h grows at most 2× / 1.5× per step; "
                         "cut5: h × 0.5 after a trial stage left the domain; Krej: run.mobility_every = 25, a "
                         "rebuild after a rejection keeps the rotated mobility of the last full one (≤ 25 "
                         "steps old) and takes new force Jacobians ('K only' counts those); nearR / taperR: J "
                         "from the mobility's blocks within R mean edge lengths, cut sharply / tapered "
                         "(Wendland), 1taperR: the same rebuilt every step (NearMobility); keep3 / keep4: h (and "
                         "its LU) kept while the proposed change is within −10 … +200 %% / +300 %% (default +100 %%); "
                         "same / same10: a step rejected with an old J retried with a new one at the same h (same10: "
                         "where e ≤ 10, else at h/2; RosenbrockW.retry_same_h)")
    ap.add_argument("--tip-radius", type=float, default=0.1,
                    help="tipK: nodes within this distance of a tip at rest (c, default 0.1)")
    ap.add_argument("--samples", type=int, default=10, help="times at which the local velocity is measured")
    ap.add_argument("--from", dest="run_dir", help="start from this run folder's checkpoint instead")
    ap.add_argument("--steps", type=int, default=12, help="with --from: accepted steps per run (default 12)")
    ap.add_argument("--span", type=float, help="with --from: run each policy over this γ̇t from the checkpoint "
                                               "instead of --steps steps (the same interval for all)")
    a = ap.parse_args()
    if not a.t > 0 or a.samples < 1 or a.steps < 1:
        ap.error("--t must be > 0, --samples ≥ 1 and --steps ≥ 1")
    from threadpoolctl import threadpool_limits
    if a.run_dir:
        each = f"over γ̇t {a.span:g}" if a.span else f"{a.steps} steps"
        print(f"from the checkpoint of {a.run_dir}, {each} each, one thread")
        print(f"{'policy':>7} {'γ̇t from':>9} {'to':>9} {'steps':>5} {'wall s':>7} {'γ̇t/h':>7} {'rejected':>8} "
              f"{'domain':>6} {'Js':>4} {'LUs':>4}")
        with threadpool_limits(limits=1, user_api="blas"):
            for policy in a.policies or ["25", "1"]:
                r = from_checkpoint(a.run_dir, a.steps, policy, a.span)
                c = r["counts"]
                print(f"{policy:>7} {r['t0']:>9.4f} {r['t1']:>9.4f} {c['steps']:>5} {r['wall']:>7.0f} "
                      f"{(r['t1'] - r['t0']) / r['wall'] * 3600:>7.2f} {c['rejected']:>8} "
                      f"{c['rejected_domain']:>6} {c['jacobians']:>4} {c['factorizations']:>4}", flush=True)
        return
    rows = []
    with threadpool_limits(limits=1, user_api="blas"):
        for scheme in a.schemes:                 # compile the kernels outside the timings
            run_row(2, scheme, 0.05, "25", 1)
        policies = a.policies or (["25", "1"] if a.fresh else ["25"])
        for level in a.levels:
            for scheme in a.schemes:
                for policy in policies:
                    rows.append(run_row(level, scheme, a.t, policy, a.samples, a.tip_radius))
                    r = rows[-1]
                    print(f"  done: level {level} {scheme} J policy {policy}: {r['wall']:.0f} s"
                          + (f" ({r['tip_nodes']} tip nodes)" if r["tip_nodes"] else "")
                          + (f" ({r['iter']})" if r.get("iter") else "")
                          + (f" (mobility blocks kept: {r['fill']:.3f})" if r.get("fill") else ""), flush=True)
    print(f"\nγ̇t 0 → {a.t:g}, ladder C = 1 case, one thread")
    print(f"{'level':>5} {'scheme':>7} {'J':>5} {'steps':>6} {'/γ̇t':>6} {'rej err':>7} {'rej dom':>7} "
          f"{'Js':>5} {'K only':>6} {'LUs':>5} {'h med':>8} {'wall s':>7} {'max|u_loc|':>10} {'/median':>8} {'tip dist':>8}")
    for r in rows:
        u, ratio, d = r["u_loc"]
        print(f"{r['level']:>5} {r['scheme']:>7} {r['policy']:>5} {r['steps']:>6} {r['per_t']:>6.1f} "
              f"{r['rej_err']:>7} {r['rej_dom']:>7} {r['jac']:>5} {r['refreshes']:>6} {r['lu']:>5} {r['h_med']:>8.4f} "
              f"{r['wall']:>7.1f} {u:>10.3f} {ratio:>8.0f} {d:>8.3f}")
    print(f"\n{'level':>5} {'R_tip (c)':>9} {'tip edge (c)':>12} {'R_tip / edge':>12}")
    for level in a.levels:
        r_tip, length, ratio = tip_resolution(level)
        print(f"{level:>5} {r_tip:>9.4f} {length:>12.4f} {ratio:>12.2f}")


if __name__ == "__main__":
    main()
