"""What limits the implicit integrator's step, per mesh level and bending scheme (issue 14).

    .venv/bin/python benchmarks/bench_step_limits.py                       # levels 2 3, γ̇t 0 → 10
    .venv/bin/python benchmarks/bench_step_limits.py --levels 4 --t 2 --schemes energy

The ladder's C = 1 case (curved r_p 4.8, K 0.36, Ca 0.12, C 1, κ̂_B 0.04, (α, β) = (30°, 60°),
rtol 1e-4, atol 1e-6: studies/ladder.toml) from rest over γ̇t 0 → --t, per level and bending scheme,
with the Jacobian rebuilt every 25 steps (the default) and, with --fresh, every step. Printed per
run: accepted steps and steps per γ̇t, rejected steps split into those that failed the error test
and those whose trial stage left the model's domain (the energy scheme's Voronoi area ≤ 0, or not
finite: RosenbrockW's rejected_domain), Jacobian builds, LU factorisations, the median accepted
step, wall time; and, at --samples times, the velocity's local part at the nodes,
|u_i − (a + B x_i)| (u minus its least-squares affine fit over the nodes, c γ̇): its maximum, the
maximum over the median, and the maximum's distance from the nearer tip (c). A second table gives
the tips' resolution at rest: the radius of curvature of the spheroid's tip, a²/c with
a = c/r_p, over the length of the tip's edges.
With --from DIR (a run folder: its trajectory.h5, else restart.h5), the runs start instead from that
run's checkpoint, --steps accepted steps each with the Jacobian every 25 steps and every step (the
stored J where the file has one): γ̇t advanced, wall time, γ̇t per hour, rejections, builds.

    .venv/bin/python benchmarks/bench_step_limits.py --from results/ladder/C1-L4-energy --steps 12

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


def run_row(level, scheme, t_end, jac_every, samples):
    from bim_capsule.dynamics.model import CapsuleModel
    from bim_capsule.dynamics.rosenbrock import make_implicit_stepper
    from bim_capsule.geometry.orientation import place
    cfg = ladder_config(level, scheme, t_end)
    model = CapsuleModel.from_config(cfg)
    st = make_implicit_stepper(cfg, model)
    st.jac_every = jac_every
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
    return {"level": level, "scheme": scheme, "jac_every": jac_every, "steps": c["steps"],
            "per_t": c["steps"] / t_end, "rej_err": c["rejected"] - c["rejected_domain"],
            "rej_dom": c["rejected_domain"], "jac": c["jacobians"], "lu": c["factorizations"],
            "h_med": float(np.median(hs)), "wall": wall, "u_loc": worst}


def from_checkpoint(run_dir, n_steps, jac_every):
    """Advance n_steps accepted steps from the checkpoint of run_dir's run (its configuration,
    run.jacobian_every = jac_every): {"t0", "t1", "wall", "counts" (counter increments)}."""
    from bim_capsule.dynamics.model import CapsuleModel
    from bim_capsule.dynamics.rosenbrock import make_implicit_stepper
    from bim_capsule.io.config import loads_config
    from bim_capsule.io.trajectory import read_trajectory, run_file
    path = run_file(run_dir)
    if path is None:
        raise SystemExit(f"--from: {run_dir} holds no trajectory.h5 or restart.h5")
    traj = read_trajectory(path)
    cfg = loads_config(traj["attrs"]["config"]).with_run(jacobian_every=jac_every, t_end=1e6, output_every=1e3, snapshot_every=1e3)  # no stop, no outputs
    st = make_implicit_stepper(cfg, CapsuleModel.from_config(cfg))
    st.restore({k: v for k, v in traj["checkpoint"].items() if not k.startswith("last_")})
    before, t0, w0 = dict(st.counters), st.t, time.perf_counter()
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
    ap.add_argument("--samples", type=int, default=10, help="times at which the local velocity is measured")
    ap.add_argument("--from", dest="run_dir", help="start from this run folder's checkpoint instead")
    ap.add_argument("--steps", type=int, default=12, help="with --from: accepted steps per run (default 12)")
    a = ap.parse_args()
    if not a.t > 0 or a.samples < 1 or a.steps < 1:
        ap.error("--t must be > 0, --samples ≥ 1 and --steps ≥ 1")
    from threadpoolctl import threadpool_limits
    if a.run_dir:
        print(f"from the checkpoint of {a.run_dir}, {a.steps} steps each, one thread")
        print(f"{'J every':>7} {'γ̇t from':>9} {'to':>9} {'wall s':>7} {'γ̇t/h':>7} {'rejected':>8} {'domain':>6} {'Js':>4} {'LUs':>4}")
        with threadpool_limits(limits=1, user_api="blas"):
            for every in (25, 1):
                r = from_checkpoint(a.run_dir, a.steps, every)
                c = r["counts"]
                print(f"{every:>7} {r['t0']:>9.4f} {r['t1']:>9.4f} {r['wall']:>7.0f} "
                      f"{(r['t1'] - r['t0']) / r['wall'] * 3600:>7.2f} {c['rejected']:>8} "
                      f"{c['rejected_domain']:>6} {c['jacobians']:>4} {c['factorizations']:>4}", flush=True)
        return
    rows = []
    with threadpool_limits(limits=1, user_api="blas"):
        for scheme in a.schemes:                 # compile the kernels outside the timings
            run_row(2, scheme, 0.05, 25, 1)
        for level in a.levels:
            for scheme in a.schemes:
                for jac_every in ((25, 1) if a.fresh else (25,)):
                    rows.append(run_row(level, scheme, a.t, jac_every, a.samples))
                    r = rows[-1]
                    print(f"  done: level {level} {scheme} J every {jac_every}: {r['wall']:.0f} s", flush=True)
    print(f"\nγ̇t 0 → {a.t:g}, ladder C = 1 case, one thread")
    print(f"{'level':>5} {'scheme':>7} {'J every':>7} {'steps':>6} {'/γ̇t':>6} {'rej err':>7} {'rej dom':>7} "
          f"{'Js':>5} {'LUs':>5} {'h med':>8} {'wall s':>7} {'max|u_loc|':>10} {'/median':>8} {'tip dist':>8}")
    for r in rows:
        u, ratio, d = r["u_loc"]
        print(f"{r['level']:>5} {r['scheme']:>7} {r['jac_every']:>7} {r['steps']:>6} {r['per_t']:>6.1f} "
              f"{r['rej_err']:>7} {r['rej_dom']:>7} {r['jac']:>5} {r['lu']:>5} {r['h_med']:>8.4f} "
              f"{r['wall']:>7.1f} {u:>10.3f} {ratio:>8.0f} {d:>8.3f}")
    print(f"\n{'level':>5} {'R_tip (c)':>9} {'tip edge (c)':>12} {'R_tip / edge':>12}")
    for level in a.levels:
        r_tip, length, ratio = tip_resolution(level)
        print(f"{level:>5} {r_tip:>9.4f} {length:>12.4f} {ratio:>12.2f}")


if __name__ == "__main__":
    main()
