"""Speed of the velocity evaluation and of a short stiff run: this tree against an old commit (issue 14).

    .venv/bin/python benchmarks/bench_speed.py                         # levels 2 3 4, stiff 0→10
    .venv/bin/python benchmarks/bench_speed.py --levels 2 3 --stiff-t 0

The old code is a git worktree of --old-commit (default 6b90051, the commit before issue 14) at
--old (created with `git worktree add --detach` if missing). Each code version runs in its own
subprocess with PYTHONPATH set to its tree (so each imports its own bim_capsule), the two
alternating for --rounds rounds on the same cases; the table takes each figure's minimum over the
rounds (other jobs on the machine only ever add time).

Velocity evaluation: the headline capsule (curved, r_p 4.8, K 0.36, Ca 0.12, C 1, κ̂_B 0.04,
(α, β) = (0, π/6)) placed at its initial orientation and deformed smoothly (a state like those
of a run). CapsuleModel.velocity (membrane forces, single layer, volume correction) and
single_layer alone, fastest of --repeat calls (per round; then the fastest round). The new code evaluates as the implicit integrator
does: with a near-field plan built at another state, the same deformation at half the amplitude
(a plan distortion about half the rebuild threshold, as mid-way between the integrator's rebuilds).
"max rel diff": max |u_new − u_old| / max |u_old − u∞| at the same positions.

Stiff run: the headline case at level --stiff-level, γ̇t 0 → --stiff-t at each code's defaults
(tolerance; near-field plan: reused since 2026-12-21, fresh rules before), output every 0.05,
old and new alternating for --stiff-rounds rounds: wall time, steps, rejected steps, velocity
evaluations, Jacobian builds, LU factorisations, near-field plans, peak RSS, and
the accuracy: max |Δp|, max |Δn| over the run against the same level at rtol --ref-rtol (1e-7,
atol rtol/100, new code, fresh near-field rules), and between old and new.
"""
import argparse
import json
import os
import tempfile
import time

import numpy as np

from tree_worker import ensure_old_tree, run_in_tree

HERE = os.path.dirname(os.path.abspath(__file__))
THREADS = None          # --threads: NUMBA_NUM_THREADS of the workers
ROOT = os.path.dirname(HERE)


def headline_config(level, **run):
    from bim_capsule.io.config import parse_config
    raw = {"capsule": {"shape": "curved", "r_p": 4.8, "K": 0.36, "level": level},
           "membrane": {"law": "skalak", "Ca": 0.12, "C": 1.0, "kappa_b": 0.04},
           "initial": {"alpha": 0.0, "beta": float(np.pi / 6)},
           "run": {"output_every": 0.05, "snapshot_every": 1e6, **run}}
    return parse_config(raw)


def deformed_state(model, cfg, amplitude=0.03):
    """The initial placement plus a smooth deformation of a few per cent (deterministic)."""
    from bim_capsule.geometry.orientation import place
    r = model.rest
    x = place(r.x, r.tips, r.marker, cfg.initial.alpha, cfg.initial.beta)
    return x + amplitude * np.column_stack([0.3 * np.sin(3 * x[:, 1]), x[:, 0] * x[:, 2],
                                            np.cos(2 * x[:, 0]) * x[:, 1]])


def min_ms(fn, repeat):
    """Fastest of ``repeat`` calls (ms): wall time and CPU time of the process (all threads).
    Other jobs on the machine only ever add time; CPU time is the steadier figure under load."""
    fn()
    ts, cs = [], []
    for _ in range(repeat):
        t0, c0 = time.perf_counter(), time.process_time()
        fn()
        ts.append(time.perf_counter() - t0)
        cs.append(time.process_time() - c0)
    return 1e3 * float(np.min(ts)), 1e3 * float(np.min(cs))


def peak_rss_mb():
    import resource
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def worker_velocity(levels, repeat, out):
    import bim_capsule
    from bim_capsule.dynamics.model import CapsuleModel
    from bim_capsule.stokes import nodal_density, single_layer
    res = {"bim_capsule": bim_capsule.__file__, "levels": {}}
    arrays = {}
    for level in levels:
        cfg = headline_config(level)
        model = CapsuleModel.from_config(cfg)
        x = deformed_state(model, cfg)
        f = np.array(model.faces)
        rep = repeat if level < 4 else max(3, repeat // 8)
        row = {}
        if hasattr(model, "anchor_near_plan"):                  # the new code: a reused plan
            x_plan = deformed_state(model, cfg, 0.015)       # half the deformation
            model.anchor_near_plan(x_plan)                    # warm-up (JIT caches)
            t0 = time.perf_counter()
            model.anchor_near_plan(x_plan)
            row["plan_ms"] = 1e3 * (time.perf_counter() - t0)
            row["distortion"] = model.near_plan_distortion(x)
            plan = model._near["plan"]
            row["plan_mb"] = plan.nbytes / 1e6
            sl = lambda d: single_layer(x, f, d, plan=plan)   # noqa: E731
        else:
            sl = lambda d: single_layer(x, f, d)              # noqa: E731
        d = nodal_density(x, f, model.membrane.forces(x))
        row["velocity_ms"], row["velocity_cpu_ms"] = min_ms(lambda: model.velocity(x), rep)
        row["single_layer_ms"], row["single_layer_cpu_ms"] = min_ms(lambda: sl(d), rep)
        row["rss_mb"] = peak_rss_mb()
        arrays[f"u{level}"] = model.velocity(x)
        arrays[f"x{level}"] = x
        res["levels"][str(level)] = row
    np.savez(out, **arrays)
    return res


def worker_stiff(level, t_end, out, rtol=None):
    import bim_capsule
    from bim_capsule.dynamics.simulation import simulate
    # the reference: tight tolerance and fresh near-field rules at every evaluation (no plan), so
    # that the accuracy figures include the reused plan's error where a code version reuses it
    tol = {} if rtol is None else {"rtol": rtol, "atol": rtol / 100, "near_plan_rebuild": 0.0}
    simulate(headline_config(level, t_end=0.05), progress=False)      # warm-up (JIT caches)
    t0 = time.perf_counter()
    tr = simulate(headline_config(level, t_end=t_end, **tol), progress=False)
    wall = time.perf_counter() - t0
    st = {k[6:]: v for k, v in tr["attrs"].items() if k.startswith("stats_")}
    st = {k: (float(v) if isinstance(v, (float, np.floating)) else int(v)) for k, v in st.items()}
    np.savez(out, p=tr["p"], n=tr["n"], t=tr["t"])
    return {"bim_capsule": bim_capsule.__file__, "wall_s": wall, "stats": st,
            "rss_mb": peak_rss_mb()}


def run_worker(tree, args, out):
    return run_in_tree(tree, __file__, ["--out", out] + args, THREADS)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--levels", type=int, nargs="+", default=[2, 3, 4])
    ap.add_argument("--repeat", type=int, default=25)
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--stiff-t", type=float, default=10.0, help="0: no stiff run")
    ap.add_argument("--stiff-level", type=int, default=2)
    ap.add_argument("--stiff-rounds", type=int, default=2)
    ap.add_argument("--ref-rtol", type=float, default=1e-7,
                    help="accuracy reference: the new code at this rtol (atol rtol/100); 0: none")
    ap.add_argument("--threads", type=int, default=None,
                    help="NUMBA_NUM_THREADS for the workers (default: numba's, all cores)")
    ap.add_argument("--old", default="/tmp/wt-old")
    ap.add_argument("--old-commit", default="6b90051")
    ap.add_argument("--worker", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--worker-rtol", type=float, default=None, help=argparse.SUPPRESS)
    ap.add_argument("--stiff", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--out", help=argparse.SUPPRESS)
    a = ap.parse_args(argv)
    if a.worker:
        res = (worker_stiff(a.stiff_level, a.stiff_t, a.out, a.worker_rtol) if a.stiff
               else worker_velocity(a.levels, a.repeat, a.out))
        print(json.dumps(res))
        return
    import numba
    global THREADS
    THREADS = a.threads
    old, new = ensure_old_tree(a.old, a.old_commit), os.path.realpath(ROOT)
    print(f"old: {old} ({a.old_commit}); new: {new}; numba threads {a.threads or numba.get_num_threads()}, "
          f"NUMBA_THREADING_LAYER={os.environ.get('NUMBA_THREADING_LAYER', '(default)')}; "
          "load average %.2f %.2f %.2f" % os.getloadavg(), flush=True)
    tmp = tempfile.mkdtemp(prefix="bench_speed_")
    vel = {"old": [], "new": []}
    for r in range(a.rounds):
        for name, tree in (("old", old), ("new", new)) if r % 2 == 0 else (("new", new), ("old", old)):
            out = os.path.join(tmp, f"vel_{name}.npz")
            vel[name].append(run_worker(tree, ["--levels", *map(str, a.levels), "--repeat", str(a.repeat)], out))
            print(f"  round {r + 1} {name}: done", flush=True)
    U = {k: np.load(os.path.join(tmp, f"vel_{k}.npz")) for k in vel}
    best = lambda k, lv, f: min(res["levels"][str(lv)][f] for res in vel[k])   # noqa: E731
    print("\nvelocity evaluation, curved r_p 4.8 headline capsule (ms, fastest call of all rounds; "
          "cpu: process CPU time, all threads)")
    head = (f"{'level':>5} {'nodes':>6} {'velocity old':>13} {'new':>7} {'ratio':>6} {'cpu old':>8} "
            f"{'new':>7} {'ratio':>6} {'single_layer old':>17} {'new':>7} {'ratio':>6} "
            f"{'cpu ratio':>9} {'max rel diff':>13} {'plan build':>11} {'plan MB':>8} {'distortion':>10}")
    print(head)
    print("-" * len(head))
    for lv in a.levels:
        uo, un, x = U["old"][f"u{lv}"], U["new"][f"u{lv}"], U["old"][f"x{lv}"]
        uinf = np.zeros_like(x)
        uinf[:, 0] = x[:, 1]
        rel = np.abs(un - uo).max() / np.abs(uo - uinf).max()
        v = {k: (best("old", lv, k), best("new", lv, k)) for k in
             ("velocity_ms", "velocity_cpu_ms", "single_layer_ms", "single_layer_cpu_ms")}
        nr = vel["new"][0]["levels"][str(lv)]
        (vo, vn), (co, cn), (so, sn), (sco, scn) = v.values()
        print(f"{lv:>5} {len(x):>6} {vo:>13.2f} {vn:>7.2f} {vo / vn:>6.2f} {co:>8.2f} {cn:>7.2f} "
              f"{co / cn:>6.2f} {so:>17.2f} {sn:>7.2f} {so / sn:>6.2f} {sco / scn:>9.2f} {rel:>13.2e} "
              f"{best('new', lv, 'plan_ms'):>8.1f} ms {nr['plan_mb']:>8.1f} {nr['distortion']:>10.3f}")
    print("(new: plan built at half the deformation and used at x, as between the integrator's "
          "rebuilds; max rel diff = max|u_new − u_old| / max|u_old − u∞|)")
    if a.stiff_t > 0:
        st = {"old": [], "new": []}
        stiff_args = ["--stiff", "--stiff-level", str(a.stiff_level), "--stiff-t", str(a.stiff_t)]
        for r in range(a.stiff_rounds):
            for name, tree in (("old", old), ("new", new)) if r % 2 == 0 else (("new", new), ("old", old)):
                out = os.path.join(tmp, f"stiff_{name}.npz")
                res = run_worker(tree, stiff_args, out)
                res["traj"] = dict(np.load(out))
                st[name].append(res)
                print(f"  stiff round {r + 1} {name}: {res['wall_s']:.1f} s", flush=True)
        ref = None
        if a.ref_rtol > 0:
            out = os.path.join(tmp, "stiff_ref.npz")
            ref = run_worker(new, stiff_args + ["--worker-rtol", str(a.ref_rtol)], out)
            ref["traj"] = dict(np.load(out))
            print(f"  reference (new code, rtol {a.ref_rtol:g}): {ref['wall_s']:.1f} s", flush=True)
        best = {k: min(v, key=lambda r: r["wall_s"]) for k, v in st.items()}
        print(f"\nheadline stiff run, level {a.stiff_level}, γ̇t 0 → {a.stiff_t:g}, default tolerance "
              f"(wall: min over {a.stiff_rounds} rounds)")
        head = (f"{'code':>4} {'wall s':>8} {'steps':>6} {'rejected':>8} {'evals':>6} {'Jacobians':>9} "
                f"{'LUs':>5} {'plans':>5} {'s/eval':>8} {'s/step':>8} {'peak RSS MB':>11}"
                + (f" {'max|Δp| ref':>12} {'max|Δn| ref':>12}" if ref else ""))
        print(head)
        print("-" * len(head))
        for name in ("old", "new"):
            b = best[name]
            s_, w = b["stats"], b["wall_s"]
            line = (f"{name:>4} {w:>8.2f} {s_['steps']:>6} {s_['rejected']:>8} {s_['evaluations']:>6} "
                    f"{s_['jacobians']:>9} {s_['factorizations']:>5} {s_.get('plans', 0):>5} "
                    f"{w / s_['evaluations']:>8.4f} {w / s_['steps']:>8.4f} {b['rss_mb']:>11.0f}")
            if ref:
                k = min(len(b["traj"]["p"]), len(ref["traj"]["p"]))
                line += (f" {np.abs(b['traj']['p'][:k] - ref['traj']['p'][:k]).max():>12.2e}"
                         f" {np.abs(b['traj']['n'][:k] - ref['traj']['n'][:k]).max():>12.2e}")
            print(line)
        po, pn = best["old"]["traj"]["p"], best["new"]["traj"]["p"]
        no, nn = best["old"]["traj"]["n"], best["new"]["traj"]["n"]
        k = min(len(po), len(pn))
        print(f"ratio old/new wall: {best['old']['wall_s'] / best['new']['wall_s']:.2f}; "
              f"max |p_new − p_old| {np.abs(pn[:k] - po[:k]).max():.2e}, "
              f"max |n_new − n_old| {np.abs(nn[:k] - no[:k]).max():.2e} over [0, {a.stiff_t:g}]"
              + (f"; ref = new code at rtol {a.ref_rtol:g}, atol {a.ref_rtol / 100:g}, fresh near-field "
                 f"rules" if ref else ""))


if __name__ == "__main__":
    main()
