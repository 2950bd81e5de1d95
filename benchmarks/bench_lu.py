"""Double against mixed-precision LU of the implicit integrator (run.lu_precision; issue 14).

    .venv/bin/python benchmarks/bench_lu.py                      # levels 2 3 4, stiff run at level 4
    .venv/bin/python benchmarks/bench_lu.py --levels 2 3 --stiff-t 0

1. Linear algebra, per level: the approximate Jacobian J of the headline capsule (curved r_p 4.8,
   K 0.36, Ca 0.12, C 1, deformed as in bench_speed.py) and W = I − γhJ at --h: wall time of the
   LU (double: scipy getrf in float64; mixed: in float32; fastest of 5 at levels ≤ 3, of 2 at
   level 4), of one solve (fastest of 5; mixed: with its refinement, which costs J·x products in
   double), the LU's memory, and the mixed solve's error
   max |k_mixed − k_double| / max |k_double| for a velocity-like right-hand side.
2. Stiff run: the headline case at --stiff-level from rest, γ̇t 0 → --stiff-t, once with
   run.lu_precision = "double" and once "mixed", in this process one after the other (after a
   warm-up run): wall time, steps, rejected steps, evaluations, Jacobian builds, LU
   factorisations, the ratio of the wall times, and max |Δp|, max |Δn| between the two runs.
The stiff runs are one measurement each (the machine may be busy: compare the ratios, measured
side by side). BLAS runs on one thread, as in a run (threadpoolctl).
"""
import argparse
import os
import time

import numpy as np
import scipy.linalg as sla

from bench_speed import deformed_state, headline_config


def linear_algebra_row(level, h, lu_repeat):
    from bim_capsule.dynamics.jacobian import distance_coloring, velocity_jacobian
    from bim_capsule.dynamics.model import CapsuleModel
    from bim_capsule.dynamics.rosenbrock import RosenbrockW
    cfg = headline_config(level)
    model = CapsuleModel.from_config(cfg)
    x = deformed_state(model, cfg)
    colors, support = distance_coloring(model.faces, len(x))
    J = velocity_jacobian(model, x, colors, support)
    b = model.velocity(x).ravel()
    row = {"level": level, "unknowns": J.shape[0]}
    sol = {}
    for p in ("double", "mixed"):
        s = RosenbrockW(model.velocity, lambda _: J, lu_precision=p)
        s.J = J
        lu_s = []
        for _ in range(lu_repeat):
            s._lu_h = None
            t0 = time.perf_counter()
            lu = s._lu(h)
            lu_s.append(time.perf_counter() - t0)
        row[f"lu_{p}_s"] = min(lu_s)
        row[f"lu_{p}_mb"] = lu[0].nbytes / 1e6
        solve_s = []
        for _ in range(5):
            t0 = time.perf_counter()
            sol[p] = s._solve(lu, b)
            solve_s.append(time.perf_counter() - t0)
        row[f"solve_{p}_ms"] = 1e3 * min(solve_s)
    row["solve_err"] = np.abs(sol["mixed"] - sol["double"]).max() / np.abs(sol["double"]).max()
    return row


def stiff_row(level, t_end, precision):
    from bim_capsule.dynamics.simulation import simulate
    t0 = time.perf_counter()
    tr = simulate(headline_config(level, t_end=t_end, lu_precision=precision), progress=False)
    wall = time.perf_counter() - t0
    st = {k[6:]: v for k, v in tr["attrs"].items() if k.startswith("stats_")}
    return {"wall_s": wall, **st}, tr


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--levels", type=int, nargs="+", default=[2, 3, 4])
    ap.add_argument("--h", type=float, default=0.05, help="step of W = I − γhJ (1/γ̇; default %(default)g)")
    ap.add_argument("--stiff-level", type=int, default=4)
    ap.add_argument("--stiff-t", type=float, default=1.0, help="0: no stiff run")
    a = ap.parse_args(argv)
    from threadpoolctl import threadpool_limits
    print(f"LU benchmark: headline capsule, W = I − γhJ at h = {a.h:g}; one BLAS thread; "
          "load average %.2f %.2f %.2f" % os.getloadavg(), flush=True)
    with threadpool_limits(limits=1, user_api="blas"):
        rows = [linear_algebra_row(lv, a.h, 2 if lv >= 4 else 5) for lv in a.levels]
        head = (f"{'level':>5} {'unknowns':>8} {'LU double s':>11} {'mixed s':>8} {'ratio':>6} "
                f"{'LU MB double':>12} {'mixed':>6} {'solve double ms':>15} {'mixed ms':>9} "
                f"{'mixed solve rel err':>19}")
        print("\n" + head + "\n" + "-" * len(head))
        for r in rows:
            print(f"{r['level']:>5} {r['unknowns']:>8} {r['lu_double_s']:>11.3f} {r['lu_mixed_s']:>8.3f} "
                  f"{r['lu_double_s'] / r['lu_mixed_s']:>6.2f} {r['lu_double_mb']:>12.0f} "
                  f"{r['lu_mixed_mb']:>6.0f} {r['solve_double_ms']:>15.2f} {r['solve_mixed_ms']:>9.2f} "
                  f"{r['solve_err']:>19.1e}", flush=True)
        if a.stiff_t <= 0:
            return
        stiff_row(a.stiff_level, 0.05, "mixed")                    # warm-up (JIT caches)
        runs = {p: stiff_row(a.stiff_level, a.stiff_t, p) for p in ("double", "mixed")}
    (d, trd), (m, trm) = runs["double"], runs["mixed"]
    print(f"\nstiff run, headline case, level {a.stiff_level}, γ̇t 0 → {a.stiff_t:g}, run defaults "
          "otherwise (rtol 2.5e-5)")
    keys = ("wall_s", "steps", "rejected", "evaluations", "jacobians", "factorizations")
    head = f"{'lu_precision':>12} " + " ".join(f"{k:>14}" for k in keys)
    print(head + "\n" + "-" * len(head))
    for name, r in (("double", d), ("mixed", m)):
        print(f"{name:>12} " + " ".join(f"{r[k]:>14.1f}" if k == "wall_s" else f"{int(r[k]):>14d}"
                                        for k in keys))
    print(f"wall ratio double/mixed {d['wall_s'] / m['wall_s']:.2f}; max |Δp| {np.abs(trd['p'] - trm['p']).max():.1e}, "
          f"max |Δn| {np.abs(trd['n'] - trm['n']).max():.1e} between the two runs")


if __name__ == "__main__":
    main()
