"""Cost of one build of the implicit integrator's Jacobian, this tree against an old commit (issue 14).

    .venv/bin/python benchmarks/bench_jacobian.py                          # levels 2 3 4
    .venv/bin/python benchmarks/bench_jacobian.py --levels 4 --rounds 3 --old-commit 1e664be

J = ∇u∞ + D(x)·(K_in + (I − Π) K_b) (bim_capsule/dynamics/jacobian.py) for the headline capsule
(curved r_p 4.8, K 0.36, Ca 0.12, C 1, κ̂_B 0.04, Meyer bending with its balance, (α, β) = (0, π/6),
deformed smoothly as in bench_speed.py), per level: the whole build (velocity_jacobian) and its
parts — the coloured force Jacobians (force_jacobian), the dense mobility (disturbance_matrix) and
the rest (the product D·K, the balance's rank-6 correction, ∇u∞), as the build minus the two —
the fastest of --rounds rounds, old and new alternating, each in its own process (tree_worker.py);
peak RSS of the process; and max |J_new v − J_old v| / max |J_old v| for a fixed random v.
One thread (numba and BLAS) unless --threads. The old code is a git worktree of --old-commit
(default 1e664be, the commit before the blocked D·K) at --old (made if missing).
"""
import argparse
import json
import os
import resource
import sys
import time

import numpy as np

from tree_worker import ensure_old_tree, run_in_tree

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)


def worker(level, repeat):
    from threadpoolctl import threadpool_limits
    import bim_capsule
    from bim_capsule.dynamics.jacobian import distance_coloring, force_jacobian, velocity_jacobian
    from bim_capsule.dynamics.model import CapsuleModel
    from bench_speed import deformed_state, headline_config
    cfg = headline_config(level)
    model = CapsuleModel.from_config(cfg)
    x = deformed_state(model, cfg)
    colors, support = distance_coloring(model.faces, len(x))
    best = {"build": np.inf, "forces": np.inf, "mobility": np.inf}
    with threadpool_limits(limits=int(os.environ.get("BENCH_BLAS_THREADS", "1")), user_api="blas"):
        velocity_jacobian(model, x, colors, support)          # compile and warm the caches
        for _ in range(repeat):
            t = time.perf_counter()
            force_jacobian(model.membrane.local_force_parts, x, colors, support)
            best["forces"] = min(best["forces"], time.perf_counter() - t)
            t = time.perf_counter()
            model.disturbance_matrix(x)
            best["mobility"] = min(best["mobility"], time.perf_counter() - t)
            t = time.perf_counter()
            J = velocity_jacobian(model, x, colors, support)
            best["build"] = min(best["build"], time.perf_counter() - t)
    v = np.random.default_rng(7).standard_normal(J.shape[0])
    return dict(best, Jv=(J @ v).tolist(), rss_mb=resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
                bim_capsule=os.path.dirname(bim_capsule.__file__))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--levels", type=int, nargs="+", default=[2, 3, 4])
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--repeat", type=int, default=2, help="builds per round (fastest counts)")
    ap.add_argument("--old-commit", default="1e664be")
    ap.add_argument("--old", default="/tmp/wt-jacobian")
    ap.add_argument("--threads", type=int, default=1, help="numba and BLAS threads of the workers")
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--level", type=int, help=argparse.SUPPRESS)
    a = ap.parse_args()
    if a.worker:
        print(json.dumps(worker(a.level, a.repeat)))
        return
    if a.rounds < 1 or a.repeat < 1 or a.threads < 1 or any(lv < 1 or lv > 5 for lv in a.levels):
        ap.error("--rounds, --repeat and --threads must be ≥ 1, --levels in 1 … 5")
    os.environ["BENCH_BLAS_THREADS"] = str(a.threads)
    trees = {"old": ensure_old_tree(a.old, a.old_commit), "new": os.path.realpath(ROOT)}
    load = os.getloadavg()
    print(f"old: {a.old} ({a.old_commit}); new: {ROOT}; threads {a.threads}; "
          f"load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}", flush=True)
    rows = []
    for level in a.levels:
        res = {"old": [], "new": []}
        for r in range(a.rounds):
            for name, tree in trees.items():
                res[name].append(run_in_tree(tree, __file__, ["--level", str(level), "--repeat", str(a.repeat)],
                                             a.threads))
                print(f"  level {level} round {r + 1} {name}: build {res[name][-1]['build']:.3f} s", flush=True)
        best = {k: {q: min(x[q] for x in v) for q in ("build", "forces", "mobility", "rss_mb")}
                for k, v in res.items()}
        jo, jn = np.array(res["old"][0]["Jv"]), np.array(res["new"][0]["Jv"])
        rows.append((level, best, float(np.abs(jn - jo).max() / np.abs(jo).max())))
    print(f"\nJacobian build, headline capsule, fastest of {a.rounds} rounds × {a.repeat} (s); rest = build − forces − mobility")
    print(f"{'level':>5} {'build old':>9} {'new':>7} {'ratio':>6} {'forces old':>10} {'new':>6} "
          f"{'mobility old':>12} {'new':>6} {'rest old':>8} {'new':>6} {'ratio':>6} {'RSS MB old':>10} {'new':>6} {'max rel |ΔJv|':>13}")
    for level, b, d in rows:
        ro = b["old"]["build"] - b["old"]["forces"] - b["old"]["mobility"]
        rn = b["new"]["build"] - b["new"]["forces"] - b["new"]["mobility"]
        print(f"{level:>5} {b['old']['build']:>9.3f} {b['new']['build']:>7.3f} {b['old']['build'] / b['new']['build']:>6.2f} "
              f"{b['old']['forces']:>10.3f} {b['new']['forces']:>6.3f} {b['old']['mobility']:>12.3f} "
              f"{b['new']['mobility']:>6.3f} {ro:>8.3f} {rn:>6.3f} {ro / rn if rn > 0 else float('nan'):>6.2f} "
              f"{b['old']['rss_mb']:>10.0f} {b['new']['rss_mb']:>6.0f} {d:>13.2e}")


if __name__ == "__main__":
    sys.exit(main())
