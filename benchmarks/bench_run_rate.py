"""Run rate of the headline case per level, and the LU on one thread against the run's threads.

    .venv/bin/python benchmarks/bench_run_rate.py                          # levels 2 3 4, short windows
    NUMBA_NUM_THREADS=2 .venv/bin/python benchmarks/bench_run_rate.py --levels 3 4 --t 4 0.3 --rounds 2

The headline case (curved r_p 4.8, K 0.36, Ca 0.12, C 1, κ̂_B 0.04, (α, β) = (0, π/6), the
default tolerance, output every 0.05) from rest, γ̇t 0 → T at each level (--t: one T for all levels,
or one per level), in this process after a warm-up run, with this process's numba threads. Per
level and round, the LU of I − γhJ once on one BLAS thread ("1") and once on the run's threads
("run", rosenbrock.THREADED_LU_NODES lowered so that every level gets it), alternating which goes
first: wall time, steps, rejected steps, evaluations, Jacobians, LUs, seconds and steps per γ̇t,
peak RSS of the process, the wall-time ratio (fastest round of each) and max |Δp| between the two
(round-off only: the same steps). The default (rosenbrock.THREADED_LU_NODES) uses "run" from 600
nodes on (levels ≥ 3). Other jobs on the machine only ever add time: run it on an idle machine.
"""
import argparse
import os
import resource
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from bench_speed import headline_config  # noqa: E402


def one_run(level, t_end, lu_threads):
    """(wall s, counters, final p) of the headline case with the LU on one thread or the run's."""
    import bim_capsule.dynamics.rosenbrock as rb
    from bim_capsule.dynamics.simulation import simulate
    saved = rb.THREADED_LU_NODES
    rb.THREADED_LU_NODES = 10 ** 9 if lu_threads == "1" else 0
    try:
        t0 = time.perf_counter()
        tr = simulate(headline_config(level, t_end=t_end), progress=False)
        wall = time.perf_counter() - t0
    finally:
        rb.THREADED_LU_NODES = saved
    st = {k[6:]: int(v) for k, v in tr["attrs"].items() if k.startswith("stats_") and "dt" not in k}
    return wall, st, np.asarray(tr["p"][-1])


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--levels", type=int, nargs="+", default=[2, 3, 4])
    ap.add_argument("--t", type=float, nargs="+", default=[20.0, 4.0, 0.3],
                    help="γ̇t of each level's window (one value: all levels)")
    ap.add_argument("--rounds", type=int, default=1)
    a = ap.parse_args(argv)
    if len(a.t) not in (1, len(a.levels)):
        ap.error(f"--t takes one value or one per level ({len(a.levels)}), got {len(a.t)}")
    if a.rounds < 1:
        ap.error(f"--rounds must be >= 1, got {a.rounds}")
    import numba
    from bim_capsule.dynamics.simulation import simulate
    T = a.t * len(a.levels) if len(a.t) == 1 else a.t
    print(f"numba threads {numba.get_num_threads()}; load average %.2f %.2f %.2f" % os.getloadavg(), flush=True)
    rows = []
    for level, t_end in zip(a.levels, T):
        simulate(headline_config(level, t_end=0.02), progress=False)        # warm-up (JIT caches)
        res = {"1": [], "run": []}
        for r in range(a.rounds):
            for mode in ("1", "run") if r % 2 == 0 else ("run", "1"):
                res[mode].append(one_run(level, t_end, mode))
                print(f"  level {level} round {r + 1} LU threads {mode}: {res[mode][-1][0]:.1f} s", flush=True)
        rows.append((level, t_end, res, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024))
    head = (f"{'level':>5} {'γ̇t':>6} {'LU thr':>6} {'wall s':>8} {'steps':>6} {'rej':>5} {'evals':>6} "
            f"{'Js':>4} {'LUs':>4} {'s/γ̇t':>8} {'steps/γ̇t':>9} {'RSS MB':>7} {'ratio 1/run':>11} {'max|Δp|':>9}")
    print("\nheadline case from rest, default tolerance (wall: fastest of the rounds; RSS: the process's "
          "peak so far)")
    print(head)
    print("-" * len(head))
    for level, t_end, res, rss in rows:
        best = {m: min(v, key=lambda e: e[0]) for m, v in res.items()}
        ratio = best["1"][0] / best["run"][0]
        dp = np.abs(best["1"][2] - best["run"][2]).max()
        for m in ("1", "run"):
            w, st, _ = best[m]
            print(f"{level:>5} {t_end:>6g} {m:>6} {w:>8.1f} {st['steps']:>6} {st['rejected']:>5} "
                  f"{st['evaluations']:>6} {st['jacobians']:>4} {st['factorizations']:>4} {w / t_end:>8.3f} "
                  f"{st['steps'] / t_end:>9.1f} {rss:>7.0f}"
                  + (f" {ratio:>11.2f} {dp:>9.1e}" if m == "run" else ""))


if __name__ == "__main__":
    main()
