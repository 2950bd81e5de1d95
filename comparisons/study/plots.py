"""Study-level figures: the C_eff/ℓ_eff maps, the convergence of the fit over blocks, the overview of
all cases, into results/NAME/figures/."""
import os

from .tables import case_blocks


def _key_value(s, key):
    _, k = key.split(".")
    return s.get(k) if k in s else None


def plot_map(rows, x_key, group_key, stem):
    """C_eff, C_b,eff and ℓ_eff against x_key, one line per value of group_key (PNG + PDF).

    Hollow markers: not converged (convergence check). Tumbling (C_eff = ∞) shows in C_b only.
    """
    from matplotlib.figure import Figure
    from ..plots.save import save_figure
    data = [s for _, s, _ in rows if s]
    groups = sorted({_key_value(s, group_key) for s in data if _key_value(s, group_key) is not None})
    fig = Figure(figsize=(13, 4))
    axes = [fig.add_subplot(1, 3, i + 1) for i in range(3)]
    for g in groups:
        pts = sorted((s for s in data if _key_value(s, group_key) == g), key=lambda s: _key_value(s, x_key))
        xs = [_key_value(s, x_key) for s in pts]
        for ax, k, ek in zip(axes, ("C_eff", "C_b_eff", "l_eff"), ("C_eff_err", None, "l_eff_err")):
            ys = [s.get(k) if (k == "C_b_eff" or s.get("fit_success")) else None for s in pts]
            xv = [x for x, y in zip(xs, ys) if y is not None]
            yv = [y for y in ys if y is not None]
            ev = [(s.get(ek) or 0.0) if ek else 0.0 for s, y in zip(pts, ys) if y is not None]
            conv = [bool((s.get("convergence") or {}).get("converged")) for s, y in zip(pts, ys) if y is not None]
            if not xv:
                continue
            line = ax.errorbar(xv, yv, yerr=ev, fmt="-", lw=1, capsize=2, label=f"{group_key.split('.')[1]} = {g:g}")
            col = line[0].get_color()
            ax.scatter(xv, yv, s=22, zorder=3, facecolors=[col if c else "white" for c in conv], edgecolors=col)
    for ax, lab in zip(axes, ("C_eff", "C_b,eff = C_eff/(1 + C_eff)", "ℓ_eff")):
        ax.set_xlabel(x_key.split(".")[1])
        ax.set_ylabel(lab)
        ax.grid(alpha=0.3)
    if any(s.get("C_eff") for s in data if s.get("fit_success")):
        if all(s["C_eff"] > 0 for s in data if s.get("fit_success") and s.get("C_eff") is not None):
            axes[0].set_yscale("log")
    axes[1].set_ylim(-0.02, 1.02)
    if any(ax.get_legend_handles_labels()[0] for ax in axes):
        next(ax for ax in axes if ax.get_legend_handles_labels()[0]).legend(fontsize=7, loc="best")
    fig.suptitle(f"C_eff and ℓ_eff against {x_key.split('.')[1]} (hollow: not converged)")
    return save_figure(fig, stem)


def plot_convergence(rows, stem, group_key=None, label_key=None):
    """C_eff and ℓ_eff of each case over the successive blocks of its window (PNG + PDF).

    With group_key (a "table.key" axis of a map study) one column of panels per value of it, the
    lines labelled by label_key's value; else one pair of panels for all cases."""
    from matplotlib.figure import Figure
    from ..plots.save import save_figure
    series = []
    for c, s, _ in rows:
        pts = [(0.5 * (b["t0"] + b["t1"]), b.get("C_eff"), b.get("l_eff")) for b in case_blocks(s) if b.get("fit_success")]
        if pts:
            g = _key_value(s, group_key) if group_key else None
            lab = f"{label_key.split('.')[1]} = {_key_value(s, label_key):g}" if label_key else c.name
            series.append((g, lab, pts))
    groups = sorted({g for g, _, _ in series}, key=lambda v: (v is None, v))   # [None] without group_key
    # per group a C_eff panel above its ℓ_eff panel; without groups the two side by side
    nrow, ncol = (2, max(1, len(groups))) if group_key else (1, 2)
    fig = Figure(figsize=(max(11, 3.2 * len(groups)), 6.5 if group_key else 4))
    for j, g in enumerate(groups):
        aC = fig.add_subplot(nrow, ncol, j + 1)
        al = fig.add_subplot(nrow, ncol, j + 1 + (ncol if group_key else 1))
        mine = [x for x in series if x[0] == g]
        for _, lab, pts in mine:
            t, C, l = zip(*pts)
            aC.plot(t, C, ".-", lw=0.8, label=lab)
            al.plot(t, l, ".-", lw=0.8, label=lab)
        if group_key:
            aC.set_title(f"{group_key.split('.')[1]} = {g:g}", fontsize=9)
        aC.set_ylabel("C_eff of the block")
        al.set_ylabel("ℓ_eff of the block")
        for ax in (aC, al):
            ax.set_xlabel("block centre γ̇t")
            ax.grid(alpha=0.3)
        if 0 < len(mine) <= 12:
            al.legend(fontsize=7, loc="best")
    fig.suptitle("Convergence: the Jeffery fit over successive blocks of the window")
    if group_key:
        fig.tight_layout()
    return save_figure(fig, stem)


def plot_overview(case_dirs, stem, max_points=5000):
    """Folded θ(t), y_cm(t) and z_cm(t) of several cases together (PNG + PDF)."""
    import numpy as np
    from matplotlib.figure import Figure
    from bim_capsule.io.trajectory import read_trajectory
    from ..analysis.observables import fold_theta, jeffery_angles
    from ..plots.save import save_figure, thin
    fig = Figure(figsize=(10, 8))
    axes = [fig.add_subplot(3, 1, i + 1) for i in range(3)]
    for name, d in case_dirs:
        path = os.path.join(d, "trajectory.h5")
        if not os.path.isfile(path):
            continue
        tr = read_trajectory(path)
        t = np.asarray(tr["t"], float)
        k = thin(len(t), max_points)
        th = fold_theta(jeffery_angles(tr["p"])[0])
        axes[0].plot(t[k], th[k], lw=0.7, label=name)
        axes[1].plot(t[k], tr["com"][k, 1], lw=0.8, label=name)
        axes[2].plot(t[k], tr["com"][k, 2], lw=0.8, label=name)
    for ax, lab in zip(axes, ("θ folded onto [0, π/2]", "y_cm / c", "z_cm / c")):
        ax.set_ylabel(lab)
        ax.grid(alpha=0.3)
    axes[2].set_xlabel("γ̇t")
    if axes[0].get_legend_handles_labels()[0]:
        axes[0].legend(fontsize=7, loc="best")
    fig.suptitle("All cases: θ(t), y_cm(t), z_cm(t)")
    return save_figure(fig, stem)


def plot_early(groups, stem):
    """|p_(L+1)(t) − p_L(t)| and |n_(L+1)(t) − n_L(t)| against γ̇t for each pair of successive levels,
    one column per group of cases (log scale; PNG + PDF). groups: {label: [(level, case, early)]}."""
    from matplotlib.figure import Figure
    from ..plots.save import save_figure
    from .early import pair_distance
    fig = Figure(figsize=(3.2 * len(groups) + 1, 5.5))
    for j, (label, g) in enumerate(groups.items()):
        for i, (key, name) in enumerate((("p", "|Δp|"), ("n", "|Δn|"))):
            ax = fig.add_subplot(2, len(groups), i * len(groups) + j + 1)
            for (la, _, a), (lb, _, b) in zip(g[:-1], g[1:]):
                t, d = pair_distance(a, b, key)
                ax.semilogy(t, d, lw=0.8, label=f"L{la}→L{lb}")
            ax.grid(alpha=0.3, which="both")
            ax.set_xlabel("γ̇t")
            if j == 0:
                ax.set_ylabel(f"{name} between successive levels")
            ax.set_ylim(1e-5, 2.0)
            if i == 0:
                ax.set_title(label.replace(", ", "\n"), fontsize=8)
                ax.legend(fontsize=7)
    fig.suptitle("Short-time mesh convergence: distance between the trajectories of successive levels", y=1.04)
    return save_figure(fig, stem)


def plot_repeats(spreads, stem):
    """The repeats of one start per level (ensemble.orbit_groups, every group): each run's C_eff and
    ℓ_eff ± its own standard error against the level (spread sideways), coloured by its long-time
    orbit (orbits.py's gap rule, the orbits of successive levels matched: orbit_chains), with each orbit's
    mean ± its standard error s/√n as a bar; one column per group (PNG + PDF). None without groups."""
    import numpy as np
    from matplotlib.figure import Figure
    from ..plots.save import save_figure
    from .ensemble import _orbit_name, orbit_groups
    groups = orbit_groups(spreads, split_only=False)
    if not groups:
        return None
    fig = Figure(figsize=(3.6 * len(groups) + 0.8, 6.0))
    colours = ["tab:blue", "tab:red", "tab:green", "tab:purple", "tab:orange"]
    for j, (k, (g, _, chains)) in enumerate(groups.items()):
        entries = dict(g)
        for i, (key, name) in enumerate((("C_eff", "C_eff"), ("l_eff", "ℓ_eff"))):
            ax = fig.add_subplot(2, len(groups), i * len(groups) + j + 1)
            for ci, ch in enumerate(chains):
                col = colours[ci % len(colours)]
                for lv, o in ch.items():
                    e = entries[lv]
                    vals, ses = e["values_by_key"].get(key), (e.get("se_by_key") or {}).get(key)
                    if vals is None:
                        continue
                    xs = lv + 0.25 * (np.arange(len(o["runs"])) - (len(o["runs"]) - 1) / 2) / max(1, len(o["runs"]))
                    ax.errorbar(xs + 0.06 * ci, [vals[r] for r in o["runs"]],
                                yerr=[(ses or [None] * len(vals))[r] or 0.0 for r in o["runs"]],
                                fmt="o", ms=3, lw=0.8, color=col,
                                label=f"orbit {_orbit_name(ci)}" if lv == min(ch) else None)
                    m, sd, n = o["stats"][key]
                    ax.errorbar([lv + 0.2], [m], yerr=[sd / np.sqrt(n) if sd else 0.0], fmt="_", ms=14,
                                mew=2, color=col, capsize=3)
            ax.set_xticks([lv for lv, _ in g])
            ax.set_xlabel("mesh level")
            ax.set_ylabel(name)
            if i == 0:
                C, shape, r_p, K, Ca, bending = k
                ax.set_title(f"C = {C:g}, {bending} bending\n{shape} r_p {r_p:g}, K {K:g}, Ca {Ca:g}", fontsize=8)
                ax.legend(fontsize=7)
    fig.suptitle("Repeats of one start: each run ± its own error, the orbits' means ± s/√n (bars)", y=1.02)
    return save_figure(fig, stem)


def study_figures(study, rows, results_dir, runs_dir, early=None, spreads=None):
    """The study-level figures into results_dir/NAME/figures/; returns {name: [png, pdf]}.
    early: the rows of report.early_rows, for the short-time convergence figure ([report].early);
    spreads: a ladder's run-to-run repeats (report.run_spreads), for the repeats' figure."""
    folder = os.path.join(results_dir, study.name, "figures")
    out = {}
    if early and study.report.ladder:
        from .ladder import ladder_groups
        groups = ladder_groups(early, study.report.ladder)
        if groups:
            out["early"] = plot_early(groups, os.path.join(folder, "early"))
    if spreads and study.report.ladder:
        rep = plot_repeats(spreads, os.path.join(folder, "repeats"))
        if rep:
            out["repeats"] = rep
    analysed = [r for r in rows if r[1]]
    if not analysed:
        return out
    if study.report.map:
        x, g = study.report.map
        out[f"map_{x.split('.')[1]}"] = plot_map(rows, x, g, os.path.join(folder, f"map_vs_{x.split('.')[1]}"))
        out[f"map_{g.split('.')[1]}"] = plot_map(rows, g, x, os.path.join(folder, f"map_vs_{g.split('.')[1]}"))
    if any(len(bl := case_blocks(s)) > 1
           and any(b.get("fit_success") for b in bl) for _, s, _ in rows):
        g, x = (study.report.map[1], study.report.map[0]) if study.report.map else (None, None)
        out["convergence"] = plot_convergence(rows, os.path.join(folder, "convergence"), g, x)
    show = study.report.overview if study.report.overview is not None else 2 <= len(study.cases) <= 8
    if show:
        dirs = [(c.name, os.path.join(runs_dir, study.name, c.name)) for c, s, _ in rows if s]
        stem = os.path.join(folder, "overview")
        have = [os.path.isfile(os.path.join(d, "trajectory.h5")) for _, d in dirs]
        if all(have) or not os.path.isfile(stem + ".png"):
            if any(have):
                out["overview"] = plot_overview(dirs, stem)
        else:       # some trajectories are not on this machine: keep the figure drawn from all
            out["overview"] = [stem + ".png"] + ([stem + ".pdf"] if os.path.isfile(stem + ".pdf") else [])
    return out


def plot_findings_maps(recs, stem, axis, line_key, C_values):
    """The Findings figure: C_eff (top) and ℓ_eff (bottom) against ``axis`` ("Ca" or "K"), one
    line per value of ``line_key`` (the other), one column per Skalak C, from the Ca × K map cases
    of findings.case_records: filled markers for the Jeffery-type orbits (kayaking, log-rolling),
    open markers for the folded fits of the plane-crossing and transient ones (not Jeffery
    constants), and a dashed segment where either end is one; error bars are
    findings.value_or_folded's standard errors (the sub-window s.e., else the block s.e.; none
    drawn where there is none). PNG + PDF."""
    from matplotlib.figure import Figure
    from ..plots.save import save_figure
    from .findings import cases_at_C, map_cases, value_or_folded
    fig = Figure(figsize=(4.2 * len(C_values), 7))
    axes = [[fig.add_subplot(2, len(C_values), r * len(C_values) + j + 1) for j in range(len(C_values))]
            for r in range(2)]
    for j, C in enumerate(C_values):
        m = [r for r in map_cases(cases_at_C(recs, C)) if r["cls"] not in ("no orbit", "tumbling", None)]
        for row, key, lab in ((0, "C_eff", "C_eff"), (1, "l_eff", "ℓ_eff")):
            ax = axes[row][j]
            for k, g in enumerate(sorted({r[line_key] for r in m})):
                pts = sorted((r for r in m if r[line_key] == g), key=lambda r: r[axis])
                vals = [(r[axis], *value_or_folded(r["s"], key)) for r in pts]
                vals = [v for v in vals if v[1] is not None]
                if not vals:
                    continue
                col = f"C{k % 10}"
                # segment by segment: dashed where either end is a folded fit
                for a, b in zip(vals, vals[1:]):
                    ax.plot([a[0], b[0]], [a[1], b[1]], "--" if a[3] or b[3] else "-", color=col, lw=1)
                ax.plot([], [], "-", color=col, lw=1, label=f"{line_key} = {g:g}")
                for folded in (False, True):
                    sub = [v for v in vals if v[3] is folded]
                    if sub:
                        ax.errorbar([v[0] for v in sub], [v[1] for v in sub], yerr=[v[2] or 0.0 for v in sub],
                                    fmt="o", ms=4, capsize=2, color=col, lw=1,
                                    mfc="none" if folded else col)
            ax.set_xlabel(axis)
            ax.set_ylabel(lab)
            ax.grid(alpha=0.3)
            if row == 0:
                ax.set_title(f"Skalak C = {C:g}" + ("" if m else " (no map cases yet)"))
            if ax.get_legend_handles_labels()[0]:
                ax.legend(fontsize=7)
    fig.suptitle(f"C_eff and ℓ_eff against {axis}, lines by {line_key} (error bars: standard errors; "
                 f"open markers, dashed segments: folded fits of plane-crossing orbits, not Jeffery constants)",
                 fontsize=10)
    return save_figure(fig, stem)
