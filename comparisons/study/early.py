"""Short-time mesh convergence (issue 19): one case's trajectories at successive mesh levels compared
over γ̇t ∈ [0, T] while they still follow each other.

    extract_early(path, t_max)          t, p, n, com of a trajectory file up to t_max, every EVERY γ̇t
    refresh_early(run_dir, out_dir, t)  out_dir/early.h5 from run_dir/trajectory.h5 when it adds samples
    read_early(out_dir, name)           the arrays of out_dir/early.h5 (or of the floor file), or None
    pair_distance(a, b, key)            |q_b(t) − q_a(t)| on the sample times the two share
    early_table(series, times)          e_L(T) per level pair, the observed order, the error estimates
    early_lines(rows, times, axis)      the report section: one table per group of cases

A long-window answer (C_eff over γ̇t 750–1500) carries the orbit's wander as a statistical error and,
at C = 50, a sensitivity to O(tolerance) perturbations; a level-4 run of that length costs days. The
state at a fixed, early time is a deterministic function of the mesh, so its convergence needs no
error bar and only short level-4 runs. For a unit vector q (p, n) or the centre of mass (units c):

    e_L(T) = max_{t ≤ T} |q_{L+1}(t) − q_L(t)|          the change from level L to L + 1
    p(T)   = log2(e_2(T) / e_3(T))                        observed order (edge length halves per level)
    E_4(T) ≈ e_3(T) / (2^p − 1),  E_2(T) ≈ e_2 + e_3 + E_4    error of level 4 and of level 2 against the
                                                          limit, for a geometric sequence (p ≥ P_MIN)

The differences are only meaningful above the time-integration error of the runs (rtol): where a
case's folder also holds FLOOR_FILE, the same run at a tighter tolerance (tools/early_from_run.py
--floor), the table gives that distance beside them as the floor. Pure functions apart from the
HDF5 reading and the atomic write.
"""
import math
import os
import warnings

import numpy as np

from bim_capsule.io.atomic import atomic_path

from .ladder import ladder_groups

EARLY_FILE = "early.h5"
FLOOR_FILE = "early-tight.h5"  # the same case at a tighter rtol: the time-integration floor
EVERY = 0.25                  # γ̇t between kept samples (the runs' outputs every 0.05: every 5th)
KEYS = (("p", "p (end-to-end)"), ("n", "n (body normal)"), ("com", "centre of mass (c)"))
_T_DIGITS = 6                 # sample times are matched after rounding to 1e-6
P_MIN = 0.5                   # slower apparent orders give no error estimate (E → ∞ as p → 0)


def _open(path):
    import h5py
    try:
        return h5py.File(path, "r", locking=False)
    except TypeError:           # h5py < 3.5 has no locking argument
        return h5py.File(path, "r")


def extract_early(path, t_max):
    """{"t", "p", "n", "com"} of trajectory file `path` for t ≤ t_max (γ̇t), thinned to about one
    sample per EVERY γ̇t (a whole number of output intervals), plus "t_last" (the file's last time)
    and "source" (its git revision and configuration text, for the record)."""
    if not t_max > 0:
        raise ValueError(f"t_max must be > 0 (γ̇t), got {t_max!r}")
    with _open(path) as f:
        t = f["t"][()]
        dt = float(np.median(np.diff(t[:50]))) if t.size > 1 else EVERY
        stride = max(1, int(round(EVERY / dt)))
        keep = np.nonzero(t <= t_max + 1e-9)[0][::stride]
        out = {"t": t[keep]}
        for k, _ in KEYS:
            out[k] = f[k][()][keep]
        attrs = dict(f.attrs)
    out["t_last"] = float(t[-1]) if t.size else 0.0
    out["source"] = f"git {attrs.get('git_revision', '?')}; " + str(attrs.get("config", ""))
    return out


def read_early(out_dir, name=EARLY_FILE):
    """The arrays of out_dir/NAME ({"t", "p", "n", "com", "t_last", "source"}), or None."""
    path = os.path.join(out_dir, name)
    if not os.path.isfile(path):
        return None
    with _open(path) as f:
        out = {k: f[k][()] for k in ("t",) + tuple(k for k, _ in KEYS)}
        out["t_last"] = float(f.attrs["t_last"])
        out["source"] = str(f.attrs.get("source", ""))
    return out


def write_early(out_dir, data, name=EARLY_FILE):
    """out_dir/NAME from `data` (as extract_early returns it), written atomically."""
    import h5py
    path = os.path.join(out_dir, name)
    with atomic_path(path) as tmp:
        with h5py.File(tmp, "w") as f:
            for k in ("t",) + tuple(k for k, _ in KEYS):
                f.create_dataset(k, data=np.asarray(data[k], dtype=float))
            f.attrs["t_last"] = float(data["t_last"])
            f.attrs["source"] = data.get("source", "")
            f.attrs["every"] = EVERY
    return path


def refresh_early(run_dir, out_dir, t_max, name=EARLY_FILE):
    """Write out_dir/NAME from run_dir/trajectory.h5 (or its restart.h5, bim_capsule.io.trajectory
    .run_file) up to t_max (γ̇t) when there is no early file yet or the run now reaches further (up
    to t_max) than the one it was taken from; keep it otherwise (also when the run is not on this
    machine). Returns True if written."""
    from bim_capsule.io.trajectory import run_file
    traj = run_file(run_dir)
    if traj is None:
        return False
    try:
        old = read_early(out_dir, name)
        data = extract_early(traj, t_max)
    except (OSError, KeyError) as e:        # an unreadable file: say so, keep what is there
        warnings.warn(f"{traj}: early samples not taken ({type(e).__name__}: {e})")
        return False
    if old is not None and min(data["t_last"], t_max) <= min(old["t_last"], t_max) + 1e-9:
        return False
    os.makedirs(out_dir, exist_ok=True)
    write_early(out_dir, data, name)
    return True


def pair_distance(a, b, key):
    """(t, |q_b(t) − q_a(t)|) on the sample times both series hold (matched to 1e-6 γ̇t)."""
    ta, tb = np.round(a["t"], _T_DIGITS), np.round(b["t"], _T_DIGITS)
    common, ia, ib = np.intersect1d(ta, tb, return_indices=True)
    return a["t"][ia], np.linalg.norm(np.asarray(b[key])[ib] - np.asarray(a[key])[ia], axis=1)


def _max_until(t, d, T):
    """max of d over t ≤ T, or None when the samples do not reach T."""
    if t.size == 0 or t[-1] < T - 1e-9:
        return None
    return float(d[t <= T + 1e-9].max())


def early_table(series, times):
    """Short-time convergence of one group. series: [(level, early dict)] sorted by level; times: T
    values (γ̇t). Returns [{"key", "T", "diffs": [e_L or None per pair], "order", "err_finest",
    "err_coarsest"}] per quantity and T; the order needs three levels and a shrinking difference
    (e_3 < e_2), the error estimates also an order ≥ P_MIN; else None."""
    out = []
    for key, _ in KEYS:
        for T in times:
            diffs = [_max_until(*pair_distance(a, b, key), T)
                     for (_, a), (_, b) in zip(series[:-1], series[1:])]
            row = {"key": key, "T": float(T), "diffs": diffs, "order": None,
                   "err_finest": None, "err_coarsest": None}
            if len(diffs) >= 2 and None not in diffs[-2:] and 0 < diffs[-1] < diffs[-2]:
                p = row["order"] = math.log2(diffs[-2] / diffs[-1])
                if p >= P_MIN:
                    row["err_finest"] = diffs[-1] / (2.0 ** p - 1.0)
                    if None not in diffs:
                        row["err_coarsest"] = sum(diffs) + row["err_finest"]
            out.append(row)
    return out


def _g(x):
    return "–" if x is None else f"{x:.2g}"


def floor_distance(run, tight, key, T):
    """max_{t ≤ T} |q(t) − q_tight(t)|: the time-integration error of `run` against the same case at
    a tighter tolerance (early dicts), or None when either does not reach T."""
    return _max_until(*pair_distance(run, tight, key), T)


def early_lines(rows, times, axis="capsule.level"):
    """Markdown lines of the short-time convergence section. rows: [(case, early dict or None,
    floor early dict or None)] (read_early of each case's EARLY_FILE and FLOOR_FILE); times: the T
    values (γ̇t); axis: the refinement "table.key"."""
    tight = {c.name: fl for c, _, fl in rows}
    groups = ladder_groups(rows, axis)
    if not groups:
        return ["No group of cases with early trajectories at two or more levels yet.", ""]
    L = [f"The trajectories of each group's levels compared over γ̇t ∈ [0, T]: e the largest distance "
         f"|q_(L+1)(t) − q_L(t)| between successive levels up to T (p, n unit vectors; the centre of mass "
         f"in c), sampled every {EVERY:g} γ̇t; p = log₂(e₂/e₃) the observed order and E the estimated "
         f"distance of the finest and of the coarsest level from the limit (geometric sequence), given "
         f"when the last difference shrinks (E only for p ≥ {P_MIN:g}). No statistical error: each entry "
         f"is one deterministic pair of runs, meaningful above the runs' time-integration error: "
         f"\"floor\" is the distance of a level's "
         f"run from the same case at a tighter rtol (CASE/{FLOOR_FILE}, where there is one; the level "
         f"named). A level whose run has not reached T gives –. Each case's samples are in "
         f"CASE/{EARLY_FILE}.", ""]
    for label, g in groups.items():
        levels = [lv for lv, _, _ in g]
        reach = ", ".join(f"L{lv} {c.name} to γ̇t {s['t'][-1]:.0f}" for lv, c, s in g)
        pairs = [f"L{a}→L{b}" for a, b in zip(levels[:-1], levels[1:])]
        floors = [(lv, s, tight[c.name]) for lv, c, s in g if tight.get(c.name) is not None]
        L += [f"**{label}** ({reach})", "",
              "| quantity | T | " + " | ".join(f"e {pr}" for pr in pairs)
              + " | p | E finest | E coarsest | floor |", "|---" * (len(pairs) + 6) + "|"]
        names = dict(KEYS)
        for r in early_table([(lv, s) for lv, _, s in g], times):
            order = "–" if r["order"] is None else f"{r['order']:.2f}"
            fl = "; ".join(f"{_g(floor_distance(s, ft, r['key'], r['T']))} (L{lv})" for lv, s, ft in floors) or "–"
            L.append(f"| {names[r['key']]} | {r['T']:g} | " + " | ".join(_g(d) for d in r["diffs"])
                     + f" | {order} | {_g(r['err_finest'])} | {_g(r['err_coarsest'])} | {fl} |")
        L.append("")
    return L
