"""The orbit constant's approach to tumbling per mesh level: C_b per Jeffery period of runs of one
case at successive levels, compared at common times, with the observed order and a Richardson
estimate (issue 19: the straight capsule's rate of approach to tumbling).

    python tools/cb_ladder.py RUN_L2 RUN_L3 RUN_L4 [--t-max 300] [--every 25] [--l L] [--plot FILE.png]

Each RUN is a run folder (trajectory.h5, or restart.h5 of an unfinished run) of the same case at
the next level. Per run: comparisons.analysis.analyze over γ̇t [0, t-max] (t-max: the shortest
run's end by default) gives C_b = C/(1 + C) averaged over each period (between successive crossings
of φ; analysis.json's "C_b_periods"); C_b(t) is interpolated linearly between the periods' start
times to the common times every `--every` γ̇t. `--l L` uses one aspect ratio ℓ in C(θ, φ; ℓ) for every run instead of
each run's own ℓ_eff over [0, t-max]: that ℓ moves with t-max (and per level), and with it C_b at a
fixed time by up to ≈ 0.007 (level 2, t-max 400 → 542), as much as the level 3 → 4 change early on;
with one ℓ the changes are those of θ(t), φ(t) alone. Printed per time: C_b per level, the changes
d_k = C_b(L_{k+1}) − C_b(L_k), the observed order p = log₂(|d₁| / |d₂|) and the Richardson estimate
C_b(L_last) + d₂ / (2^p − 1), given where d₁, d₂ have one sign and shrink; then per level the rate
dC_b/dt of a least-squares line through the periods in [t-max / 3, t-max] (the approach to
tumbling) with the same comparison. --plot writes a figure: C_b per period against γ̇t per level,
and the changes between successive levels at the common times. Deterministic runs (no repeats): the changes are
discretisation, the time integration's own error (rtol) sets their floor (≈ 1e-4 in C_b).
"""
import argparse
import math
import sys

import numpy as np

from bim_capsule.io.trajectory import read_trajectory, run_file
from comparisons.analysis.observables import (C_b_per_period, fold_theta, jeffery_angles,
                                              orbit_constant_series, tumbling_periods)
from comparisons.analysis.summary import analyze


def cb_periods(run_dir, traj, t_max, l=None):
    """(period start times, C_b per period, level, ℓ used) of a run folder's trajectory
    (read_trajectory) over γ̇t [0, t_max]. C(t) with the aspect ratio l when given (the same for
    every run: the comparison then depends on θ(t), φ(t) only), else with the run's own ℓ_eff
    fitted over [0, t_max] (as analysis.json's C_b_periods), which moves with t_max."""
    t = np.asarray(traj["t"], float)
    if t[-1] < t_max - 1e-9:
        raise ValueError(f"{run_dir} reaches γ̇t {t[-1]:g} only, below --t-max {t_max:g}")
    keep = t <= t_max + 1e-9
    if l is None:
        part = {k: (np.asarray(v)[keep] if hasattr(v, "__len__") and len(v) == len(t) else v)
                for k, v in traj.items()}
        s = analyze(part, window=(0.0, t_max), sub_windows=False)["summary"]
        per = np.array([(a, b) for a, b in s["C_b_periods"] if a is not None and b is not None], float)
        l = s["l_for_C"]
    else:
        tk = t[keep]
        theta, phi = jeffery_angles(np.asarray(traj["p"], float)[keep])
        C_t = orbit_constant_series(fold_theta(theta), phi, l)      # physics.md: C(θ, φ; ℓ)
        per = np.column_stack(C_b_per_period(tk, C_t, tumbling_periods(tk, phi)[0]))
    if len(per) < 3:
        raise ValueError(f"{run_dir}: fewer than 3 Jeffery periods in γ̇t [0, {t_max:g}]")
    from bim_capsule.io.config import loads_config
    return per[:, 0], per[:, 1], loads_config(traj["attrs"]["config"]).capsule.level, float(l)


def order_and_limit(values):
    """(changes, observed order or None, Richardson estimate or None) of a sequence over levels."""
    d = np.diff(values)
    if len(d) < 2 or d[-2] == 0 or d[-1] == 0 or np.sign(d[-2]) != np.sign(d[-1]) or abs(d[-1]) >= abs(d[-2]):
        return d, None, None
    p = math.log2(abs(d[-2]) / abs(d[-1]))
    return d, p, values[-1] + d[-1] / (2.0 ** p - 1.0)


def plot(path, data, times):
    """C_b per period per level (left) and |C_b(L_{k+1}) − C_b(L_k)| at the common times (right),
    written atomically to path."""
    import os
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, (ax, bx) = plt.subplots(1, 2, figsize=(10, 4))
    for t, cb, lv, _ in data:
        ax.plot(t, cb, "o-", ms=3, label=f"level {lv}")
    ax.set(xlabel="γ̇t (period start)", ylabel="C_b per Jeffery period", title="approach to tumbling")
    ax.legend()
    v = np.array([[np.interp(tc, t, cb) for tc in times] for t, cb, _, _ in data])
    for k in range(len(data) - 1):
        bx.semilogy(times, np.abs(v[k + 1] - v[k]), "o-", ms=3,
                    label=f"|L{data[k + 1][2]} − L{data[k][2]}|")
    bx.set(xlabel="γ̇t", ylabel="|ΔC_b| between levels", title="change per level")
    bx.legend()
    fig.tight_layout()
    tmp = path + ".tmp.png"
    fig.savefig(tmp, dpi=120)
    plt.close(fig)
    os.replace(tmp, path)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("runs", nargs="+", help="run folders at successive levels (coarsest first)")
    ap.add_argument("--t-max", type=float, help="γ̇t compared up to (default: the shortest run's end)")
    ap.add_argument("--every", type=float, default=25.0, help="spacing of the common times (γ̇t, default 25)")
    ap.add_argument("--plot", help="write a figure (PNG) of C_b per period and the changes per level")
    ap.add_argument("--l", type=float, help="aspect ratio ℓ of C(θ, φ; ℓ) for every run (default: each run's "
                    "ℓ_eff fitted over [0, t-max], which moves with t-max)")
    a = ap.parse_args(argv)
    if len(a.runs) < 2:
        ap.error("give at least two run folders")
    if a.every <= 0 or (a.t_max is not None and a.t_max <= 0) or (a.l is not None and a.l <= 0):
        ap.error("--every, --t-max and --l must be > 0")
    trajs = [read_trajectory(run_file(r)) for r in a.runs]
    t_max = a.t_max if a.t_max is not None else min(float(tr["t"][-1]) for tr in trajs)
    try:
        data = [cb_periods(r, tr, t_max, a.l) for r, tr in zip(a.runs, trajs)]
    except ValueError as e:
        sys.exit(f"cb_ladder: {e}")
    levels = [d[2] for d in data]
    t_lo, t_hi = max(d[0][0] for d in data), min(d[0][-1] for d in data)
    times = np.arange(math.ceil(t_lo / a.every) * a.every, t_hi + 1e-9, a.every)
    print(f"C_b per Jeffery period, interpolated to common times (γ̇t {t_lo:.1f}–{t_hi:.1f}); levels {levels}; "
          "ℓ in C(θ, φ; ℓ): " + ", ".join(f"L{d[2]} {d[3]:.4f}" for d in data)
          + (" (given)" if a.l is not None else f" (each run's ℓ_eff over [0, {t_max:g}])"))
    head = " ".join(f"{'L' + str(lv):>8}" for lv in levels)
    dh = " ".join(f"{'d' + str(k + 1):>9}" for k in range(len(levels) - 1))
    print(f"{'γ̇t':>6} {head} {dh} {'order':>6} {'C_b(∞)':>8}")
    for tc in times:
        v = np.array([np.interp(tc, t, cb) for t, cb, _, _ in data])
        d, p, lim = order_and_limit(v)
        print(f"{tc:>6.0f} " + " ".join(f"{x:>8.4f}" for x in v) + " " + " ".join(f"{x:>+9.2e}" for x in d)
              + f" {('%.2f' % p) if p is not None else '–':>6} {('%.4f' % lim) if lim is not None else '–':>8}")
    if a.plot:
        plot(a.plot, data, times)
    a0 = t_max / 3.0
    rates = []
    for t, cb, _, _ in data:
        m = (t >= a0) & (t <= t_max)
        rates.append(np.polyfit(t[m], cb[m], 1)[0] if m.sum() >= 2 else np.nan)
    rates = np.array(rates)
    d, p, lim = order_and_limit(rates)
    print(f"\nrate dC_b/dt over the periods starting in γ̇t [{a0:.0f}, {t_max:.0f}] (1/γ̇): "
          + ", ".join(f"L{lv} {r:.4e}" for lv, r in zip(levels, rates)))
    print("changes " + ", ".join(f"{x:+.2e} ({x / rates[k + 1]:+.1%})" for k, x in enumerate(d))
          + (f"; order {p:.2f}, Richardson {lim:.4e}" if p is not None else "; no order (not monotone and shrinking)"))


if __name__ == "__main__":
    main()
