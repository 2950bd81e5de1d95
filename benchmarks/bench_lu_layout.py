"""The implicit integrator's LU in place (issue 14): factor_transposed against scipy's lu_factor on
the C-ordered W.

    .venv/bin/python benchmarks/bench_lu_layout.py                    # levels 2 3 4
    .venv/bin/python benchmarks/bench_lu_layout.py --levels 3 4 --rounds 3

W = I − γhJ is built C-ordered from J (dynamics/rosenbrock.py). LAPACK's getrf wants Fortran order,
so scipy.linalg.lu_factor(W) factorises a transposing copy of W (f2py); factor_transposed(W)
factorises Wᵀ — Fortran-ordered, the same memory — in place and solves with the transposed
solve. Per level and precision (double: levels 2–3 and run.lu_precision = "double"; single: the
mixed LU of level 4), the two alternate for --rounds rounds on the same W (a fresh copy each
time, as the integrator builds a fresh W per factorisation): the fastest wall time of each, their
ratio, the largest memory allocated during the call (tracemalloc, which sees numpy's arrays),
and the relative residual |W x − b| / |b| of a solve with each; in single precision also the
refinements the integrator's mixed solve takes with each (rosenbrock.refined_solve, as
RosenbrockW._solve) and the refined solution's error against a double-precision solve.
The capsule: the headline case (curved r_p 4.8, K 0.36, Ca 0.12, C 1, deformed as in
bench_speed.py), J from dynamics.jacobian.velocity_jacobian, h = --h. BLAS threads: --threads (default 1, as a run's LU
below level 3; a level ≥ 3 run uses its numba threads).
"""
import argparse
import os
import time
import tracemalloc

import numpy as np
import scipy.linalg as sla

from bench_speed import deformed_state, headline_config


def jacobian(level):
    from bim_capsule.dynamics.jacobian import distance_coloring, velocity_jacobian
    from bim_capsule.dynamics.model import CapsuleModel
    cfg = headline_config(level)
    model = CapsuleModel.from_config(cfg)
    x = deformed_state(model, cfg)
    colors, support = distance_coloring(model.faces, len(x))
    return velocity_jacobian(model, x, colors, support), model.velocity(x).ravel()


def measure(fn, W):
    """One factorisation of a fresh copy of W: (wall s, largest traced allocation in bytes, factors)."""
    A = W.copy()
    tracemalloc.start()
    t0 = time.perf_counter()
    lu = fn(A)
    wall = time.perf_counter() - t0
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    return wall, peak, lu


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--levels", type=int, nargs="+", default=[2, 3, 4])
    ap.add_argument("--h", type=float, default=0.05, help="step of W = I − γhJ (1/γ̇; default %(default)g)")
    ap.add_argument("--rounds", type=int, default=3, help="alternating rounds, fastest counts (default 3)")
    ap.add_argument("--threads", type=int, default=1, help="BLAS threads of the LU (default 1)")
    a = ap.parse_args()
    if a.h <= 0 or a.rounds < 1 or a.threads < 1:
        ap.error("--h must be > 0, --rounds and --threads ≥ 1")
    from threadpoolctl import threadpool_limits
    from bim_capsule.dynamics.rosenbrock import GAMMA, factor_transposed, refined_solve, solve_factored
    print(f"W = I − γhJ, h = {a.h:g}, {a.threads} BLAS thread(s), fastest of {a.rounds} alternating rounds")
    print(f"{'level':>5} {'3N':>6} {'precision':>9} {'lu_factor s':>11} {'in place s':>10} {'ratio':>6} "
          f"{'alloc MB':>9} {'in place MB':>11} {'residual':>9} {'in place':>9}")
    for level in a.levels:
        J, b = jacobian(level)
        n = J.shape[0]
        for dt in ((np.float64,) if level < 4 else ()) + (np.float32,):
            W = np.multiply(J, -GAMMA * a.h, dtype=dt, order="C")
            W[np.diag_indices(n)] += 1.0
            rows = {}
            with threadpool_limits(limits=a.threads, user_api="blas"):
                for _ in range(a.rounds):          # alternate the two, one round each per pass
                    for name, fn in (("copy", lambda A: sla.lu_factor(A, overwrite_a=True, check_finite=False)),
                                     ("in place", factor_transposed)):
                        t, m, lu = measure(fn, W)
                        old = rows.get(name, (np.inf, 0, None))
                        rows[name] = (min(t, old[0]), max(m, old[1]), lu)
            bb = b.astype(dt)
            res = {"copy": sla.lu_solve(rows["copy"][2], bb, check_finite=False),
                   "in place": solve_factored(rows["in place"][2], bb)}
            Wd = np.multiply(J, -GAMMA * a.h, order="C")
            Wd[np.diag_indices(n)] += 1.0
            r = {k: float(np.linalg.norm(Wd @ v.astype(np.float64) - b) / np.linalg.norm(b)) for k, v in res.items()}
            (tc, mc, _), (ti, mi, _) = rows["copy"], rows["in place"]
            line = (f"{level:>5} {n:>6} {np.dtype(dt).name:>9} {tc:>11.3f} {ti:>10.3f} {tc / ti:>6.2f} "
                    f"{mc / 1e6:>9.1f} {mi / 1e6:>11.1f} {r['copy']:>9.1e} {r['in place']:>9.1e}")
            if dt == np.float32:                   # the mixed solve's refinement with each
                solve = {"copy": lambda v: sla.lu_solve(rows["copy"][2], v, check_finite=False),
                         "in place": lambda v: solve_factored(rows["in place"][2], v)}
                ref = np.linalg.solve(Wd, b)
                for k in ("copy", "in place"):
                    x, its = refined_solve(solve[k], lambda v: Wd @ v, b)
                    line += (f"   {k}: {its} refinement(s), error "
                             f"{np.abs(x - ref).max() / np.abs(ref).max():.1e}")
            print(line, flush=True)
            del W, Wd, rows, res
        del J


if __name__ == "__main__":
    os.environ.setdefault("NUMBA_NUM_THREADS", "1")
    main()
