"""Benchmark of the Stokes single layer on the unit icosphere, levels 2–4.

Prints, per level: nodes, the median time of one single_layer evaluation for a *new* geometry
every call (nothing cached between calls), the time of mobility_matrix, and the three exact
sphere checks of references.md (max nodal error relative to the velocity scale):
(i) Δf = (3/2) U → u = U, (ii) Δf = 3 Ω×x → u = Ω×x, (iii) Δf = n → u = 0.

Usage: .venv/bin/python benchmarks/bench_single_layer.py [--levels 2 3 4] [--repeat 15]
"""
import argparse
import os
import time

import numba
import numpy as np

from bim_capsule.geometry import CapsuleShape, build_rest_mesh, icosphere
from bim_capsule.stokes import mobility_matrix, single_layer

U = np.array([0.3, -0.5, 0.8])
OMEGA = np.array([0.2, 0.7, -0.4])


def sphere_errors(x, f):
    u1 = single_layer(x, f, np.tile(1.5 * U, (len(x), 1)))
    u2 = single_layer(x, f, 3.0 * np.cross(OMEGA, x))
    u3 = single_layer(x, f, x.copy())
    return (np.linalg.norm(u1 - U, axis=1).max() / np.linalg.norm(U),
            np.linalg.norm(u2 - np.cross(OMEGA, x), axis=1).max() / np.linalg.norm(OMEGA),
            np.linalg.norm(u3, axis=1).max())


def median_time(fn, x, repeat):
    """Median wall and CPU (all threads) time of fn(x') over ``repeat`` calls, x' a fresh small
    deformation of x every call. CPU time is the robust figure when other jobs share the cores."""
    rng = np.random.default_rng(0)
    fn(x)                                                      # warm-up (JIT, caches)
    wall, cpu = [], []
    for _ in range(repeat):
        xk = x * (1.0 + 1e-3 * rng.uniform(-1, 1, size=(len(x), 1)))
        t0, c0 = time.perf_counter(), time.process_time()
        fn(xk)
        wall.append(time.perf_counter() - t0)
        cpu.append(time.process_time() - c0)
    return float(np.median(wall)), float(np.median(cpu))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--levels", type=int, nargs="+", default=[2, 3, 4])
    ap.add_argument("--repeat", type=int, default=15)
    args = ap.parse_args(argv)
    print(f"numba threads: {numba.get_num_threads()}, threading layer: ", end="")
    single_layer(*icosphere(1), np.zeros((42, 3)))
    print(numba.threading_layer(), "| load average %.2f %.2f %.2f" % os.getloadavg())
    head = (f"{'level':>5} {'nodes':>6} {'single_layer':>13} {'(cpu)':>10} {'mobility_matrix':>16} "
            f"{'(i) transl.':>12} {'(ii) rot.':>10} {'(iii) normal':>13}")
    print(head)
    print("-" * len(head))
    for level in args.levels:
        x, f = icosphere(level)
        d = np.random.default_rng(1).normal(size=x.shape)
        rep = args.repeat if level < 4 else max(3, args.repeat // 5)
        t_sl, c_sl = median_time(lambda xk: single_layer(xk, f, d), x, rep)
        t_m, _ = median_time(lambda xk: mobility_matrix(xk, f), x, 5 if level < 4 else 1)
        e1, e2, e3 = sphere_errors(x, f)
        print(f"{level:>5} {len(x):>6} {1e3 * t_sl:>10.2f} ms {1e3 * c_sl:>7.2f} ms "
              f"{1e3 * t_m:>13.1f} ms {e1:>12.3e} {e2:>10.3e} {e3:>13.3e}")
    print("single_layer: median wall time of one evaluation for a new geometry; (cpu): its CPU\n"
          "time summed over threads; errors relative to |U|, |Ω| a and |Δf| a/μ (references.md)")
    print("\nprolate spheroid r_p = 4.8 (the study's capsule; thin triangles, more adaptive work)")
    print(f"{'level':>5} {'nodes':>6} {'single_layer':>13} {'(cpu)':>10} {'mobility_matrix':>16}")
    for level in [lv for lv in args.levels if lv <= 3]:
        m = build_rest_mesh(CapsuleShape("prolate", 4.8, 0.0, level))
        x, f = np.array(m.x), np.array(m.faces)
        d = np.random.default_rng(1).normal(size=x.shape)
        t_sl, c_sl = median_time(lambda xk: single_layer(xk, f, d), x, args.repeat)
        t_m, _ = median_time(lambda xk: mobility_matrix(xk, f), x, 5)
        print(f"{level:>5} {len(x):>6} {1e3 * t_sl:>10.2f} ms {1e3 * c_sl:>7.2f} ms "
              f"{1e3 * t_m:>13.1f} ms")

if __name__ == "__main__":
    main()
