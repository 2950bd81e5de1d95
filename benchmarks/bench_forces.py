"""Time one Membrane.forces(x) call (in-plane + bending) at icosphere levels 2–5.

Curved capsule r_p = 4.8, K = 0.36 (the study's shape), Skalak C = 1, κ_b = 0.04, a mildly
deformed configuration. Median of repeats after a warm-up call (numba compiled or cached).
Usage: python benchmarks/bench_forces.py [--repeats N]
"""
import argparse
import platform
import time

import numpy as np

from bim_capsule.geometry import CapsuleShape, build_rest_mesh
from bim_capsule.membrane import Membrane, MembraneParams

TARGETS_MS = {2: 0.5, 4: 10.0}


def _median_ms(fn, x, repeats):
    fn(x)                                               # warm-up
    ts = []
    for _ in range(repeats):
        t = time.perf_counter()
        fn(x)
        ts.append(time.perf_counter() - t)
    return 1e3 * float(np.median(ts))


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--repeats", type=int, default=200)
    args = ap.parse_args(argv)
    print(f"Membrane.forces timing, curved capsule r_p 4.8 K 0.36, Skalak C 1, kappa_b 0.04 "
          f"({platform.processor() or platform.machine()}, single thread)")
    print(f"{'level':>5} {'nodes':>6} {'faces':>6} {'forces ms':>10} {'in-plane ms':>12} "
          f"{'bending ms':>11} {'target ms':>10}  ok")
    for level in (2, 3, 4, 5):
        m = build_rest_mesh(CapsuleShape("curved", r_p=4.8, K=0.36, level=level))
        mem = Membrane(m.x, m.faces, MembraneParams())
        x = m.x @ np.diag([1.05, 0.97, 0.99]) + 0.01 * np.sin(3 * m.x)
        reps = max(10, args.repeats // 4 ** max(0, level - 2))
        t_all = _median_ms(mem.forces, x, reps)
        t_in = _median_ms(mem.inplane_forces, x, reps)
        t_b = _median_ms(mem.bending_forces, x, reps)
        tgt = TARGETS_MS.get(level)
        ok = "" if tgt is None else ("yes" if t_all <= tgt else "NO")
        print(f"{level:>5} {len(m.x):>6} {len(m.faces):>6} {t_all:>10.3f} {t_in:>12.3f} "
              f"{t_b:>11.3f} {'-' if tgt is None else tgt:>10}  {ok}")


if __name__ == "__main__":
    main()
