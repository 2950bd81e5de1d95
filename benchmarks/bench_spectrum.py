"""How stiff is the capsule, per level (issue 14): the largest eigenvalues of the velocity Jacobian
J = ∂u/∂x, and what an explicit scheme would pay for them.

    .venv/bin/python benchmarks/bench_spectrum.py                                   # levels 2 3, at rest
    .venv/bin/python benchmarks/bench_spectrum.py --from results/ladder/C1-L4-meyer # a run's checkpoint

J is the implicit integrator's own (jacobian.velocity_jacobian: ∇u∞ + D·∂F/∂x, the bending balance
included); its eigenvalues of largest modulus by ARPACK (scipy.sparse.linalg.eigs on the dense J).
The capsule: the ladder's C = 1 case (bench_step_limits.ladder_config, Meyer or --scheme energy) at
its start, or the state of a run folder's checkpoint (--from; its own config). Printed per level:
|λ|max and the imaginary part beside it (the stiff modes are the membrane's elastic and bending
relaxation: real and negative), one velocity evaluation (one thread, near-field plan anchored, as
the implicit integrator calls it), the step h (--h per level: the implicit runs' mean step, README
"Where a run stands"; with --from the run's own t / steps), h|λ|max, and

* the stages a second-order stabilised explicit method needs for h: ROCK2's real stability
  interval is ≈ 0.81 s² (Abdulle & Medovikov 2001), so s = ⌈√(h|λ| / 0.81)⌉, one evaluation per
  stage (+ 2 for the finishing procedure), and the seconds per step that costs;
* the largest stable step of the study's explicit AB2 (real stability interval [−1, 0], so
  h < 1/|λ|max) against the study's step 0.02 Ca l_min (ab2.ab2_step_size).

These set a floor under any explicit scheme at the accuracy-limited step h. Beside it, measured in
the same process from the same state: the implicit integrator's (ROS34PW2, the run's settings)
seconds per step over γ̇t --implicit-t (default 5 at level 2, 3 at level 3, none at level 4, where a
stretch long enough to amortise the first Jacobian build and LU costs minutes; the stretch's first
build and LU are in its time), whose mean step is then the h of the explicit estimate, and the
ratio explicit / implicit per step (= per γ̇t: the same h).
"""
import argparse
import math
import os
import time

os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import scipy.sparse.linalg as spla  # noqa: E402

#: mean implicit step per level (1/γ̇): 1 / (steps per γ̇t) of the headline runs (README, 2026-12-24)
MEAN_STEP = {2: 1 / 12.6, 3: 1 / 14.0, 4: 1 / 27.6}
#: γ̇t of the implicit integrator's timed stretch per level (0: not timed)
IMPLICIT_T = {2: 5.0, 3: 3.0, 4: 0.0}
#: ROCK2's real stability interval per stage² (Abdulle & Medovikov, Numer. Math. 90, 2001)
ROCK2_BETA = 0.81


def state(level, scheme, run_dir):
    """(cfg, model, x, h): the ladder's C = 1 case at its start with the level's mean step, or a run
    folder's checkpoint (its own config) with the run's mean step t / steps."""
    from bim_capsule.dynamics.model import CapsuleModel
    from bim_capsule.geometry.orientation import place
    if run_dir:
        from bim_capsule.io.config import loads_config
        from bim_capsule.io.trajectory import read_trajectory, run_file
        traj = read_trajectory(run_file(run_dir))
        cfg = loads_config(traj["attrs"]["config"])
        ck = traj["checkpoint"]
        return cfg, CapsuleModel.from_config(cfg), np.array(ck["x"]), float(ck["t"]) / int(ck["count_steps"])
    from bench_step_limits import ladder_config
    cfg = ladder_config(level, scheme, 1.0)
    model = CapsuleModel.from_config(cfg)
    x = place(model.rest.x, model.rest.tips, model.rest.marker, cfg.initial.alpha, cfg.initial.beta)
    return cfg, model, x, MEAN_STEP.get(level, MEAN_STEP[4])


def largest_eigenvalues(J, k):
    """The k eigenvalues of the dense J of largest modulus, largest first (ARPACK)."""
    op = spla.LinearOperator(J.shape, matvec=lambda v: J @ v, dtype=float)
    w = spla.eigs(op, k=k, which="LM", return_eigenvectors=False, tol=1e-6, maxiter=10000)
    return w[np.argsort(-np.abs(w))]


def evaluation_seconds(model, x, repeat):
    """Best wall time of model.velocity(x) (s) over `repeat` calls, with the near plan anchored."""
    model.anchor_near_plan(x)
    model.velocity(x)                                  # compile / warm
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        model.velocity(x)
        best = min(best, time.perf_counter() - t0)
    return best


def implicit_seconds_per_step(cfg, model, x, t_span):
    """(seconds per step, mean step) of the implicit integrator from x over t_span (γ̇t), with the
    run settings of cfg (the state's config)."""
    from bim_capsule.dynamics.rosenbrock import make_implicit_stepper
    cfg = cfg.with_run(t_end=t_span)
    model.anchor_near_plan(None)
    st = make_implicit_stepper(cfg, model)
    t0 = time.perf_counter()
    st.start(0.0, x)
    t = 0.0
    while t < t_span - 1e-12:
        t = st.step()[3]
    n = st.stats()["steps"]
    return (time.perf_counter() - t0) / n, t / n


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--levels", type=int, nargs="+", default=[2, 3])
    ap.add_argument("--scheme", default="meyer", choices=["meyer", "energy"], help="bending scheme at rest")
    ap.add_argument("--from", dest="run_dir", help="take the state from this run folder's checkpoint")
    ap.add_argument("--k", type=int, default=6, help="eigenvalues to find (default 6)")
    ap.add_argument("--repeat", type=int, default=5, help="evaluation timing: best of this many")
    ap.add_argument("--implicit-t", type=float, help="γ̇t of the timed implicit stretch (0: none; default "
                    "per level: 5, 3, 0 at levels 2, 3, 4)")
    a = ap.parse_args()
    if a.k < 1 or a.repeat < 1:
        ap.error("--k and --repeat must be ≥ 1")
    if a.implicit_t is not None and not 0 <= a.implicit_t <= 100:
        ap.error("--implicit-t must lie in [0, 100]")
    if any(lv < 0 or lv > 5 for lv in a.levels):
        ap.error("--levels must lie in 0..5")
    from threadpoolctl import threadpool_limits
    from bim_capsule.dynamics.ab2 import ab2_step_size
    from bim_capsule.dynamics.jacobian import distance_coloring, velocity_jacobian
    print("J = ∂u/∂x of the implicit integrator; one thread; h the implicit integrator's mean step (1/γ̇):")
    print("measured over the timed stretch where there is one, else the level's long-run mean (MEAN_STEP) or the run's")
    print(f"{'level':>5} {'nodes':>6} {'|λ|max':>9} {'Im λ':>8} {'λ_k/λ_1':>8} {'eval ms':>8} {'h':>7} "
          f"{'h|λ|':>8} {'ROCK2 s':>8} {'expl. s/step':>12} {'impl. s/step':>12} {'ratio':>6} "
          f"{'AB2 h<':>9} {'study dt':>9}")
    with threadpool_limits(limits=1, user_api="blas"):
        for level in ([None] if a.run_dir else a.levels):
            cfg, model, x, h = state(level, a.scheme, a.run_dir)
            n = len(x)
            colors, support = distance_coloring(model.faces, n)
            J = velocity_jacobian(model, x, colors, support)
            w = largest_eigenvalues(J, a.k)
            del J
            lam = abs(w[0])
            ev = evaluation_seconds(model, x, a.repeat)
            lv = cfg.capsule.level
            span = a.implicit_t if a.implicit_t is not None else IMPLICIT_T.get(lv, 0.0)
            si = None
            if span > 0:                   # the timed stretch's own mean step replaces the default h
                si, h = implicit_seconds_per_step(cfg, model, x, span)
            s = math.ceil(math.sqrt(h * lam / ROCK2_BETA))
            expl = (s + 2) * ev
            impl = f"{si:>12.3g} {expl / si:>6.1f}" if si else f"{'–':>12} {'–':>6}"
            print(f"{lv:>5} {n:>6} {lam:>9.3g} {w[0].imag:>8.2g} {abs(w[-1]) / lam:>8.2f} {1e3 * ev:>8.2f} "
                  f"{h:>7.3g} {h * lam:>8.3g} {s:>8d} {expl:>12.3g} {impl} {1 / lam:>9.2g} "
                  f"{ab2_step_size(x, model.Ca):>9.2g}")


if __name__ == "__main__":
    main()
