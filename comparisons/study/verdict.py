"""Where each answer of a mesh ladder is converged to 5 % (issue 19): one verdict per group of cases
and quantity, from the long-window analyses (ladder.py) and the short-time trajectories (early.py).

    window_verdict(vals, ses)       C_eff, ℓ_eff, Δθ±/θ̄, C_b over the analysis window
    class_verdict(classes)          the orbit class per level
    early_verdict(row, floors)      p, n at a fixed time T
    mean_verdict(samples, levels)   the same for the means over repeats of one start (mean_rows: per orbit)
    verdict_lines(rows, early, times, axis)   the report section: two tables, one row per group

A level L is "converged to 5 %" when the changes from L on are shown to be that small, counting
their errors:

    window (statistical σ):  |d_k| + 2 σ(d_k) ≤ 5 % |q_ref|  for every change d_k = q_(k+1) − q_k, k ≥ L
    short time (no σ):       E_L ≤ 0.05                       the estimated distance of level L from the
                                                             limit (early.py, geometric sequence); p and
                                                             n are unit vectors, so 0.05 is 5 %

with q_ref the finest level's value (or the Richardson estimate). When the last change is itself
resolved and larger than 5 % the answer is "not converged" at the finest level; when its error
band reaches beyond 5 % without it being resolved, "undecided" with that band. The finest level is
converged only through a change that ends at it, so a ladder of two levels can at best show level 2
(and with it level 3, since the change from level 3 on is not measured: the verdict says so).
Pure functions of the analysis dictionaries and early arrays.
"""
from .early import KEYS, P_MIN, early_table, floor_distance
from .ladder import REL_TOL, Z_RESOLVED, ladder_groups, sequence, with_spread

# long-window quantities with a relative verdict (key in analysis.json, label)
WINDOW = (("C_eff", "C_eff"), ("l_eff", "ℓ_eff"), ("dtheta_plus_rel", "Δθ⁺/θ̄"),
          ("dtheta_minus_rel", "Δθ⁻/θ̄"), ("C_b_mean", "C_b"))
EARLY_KEYS = ("p", "n")       # unit vectors: an absolute 0.05 is 5 %
FLOOR_MARGIN = 3.0            # a change within this factor of the time-integration floor is not a mesh effect


def _pct(x):
    return f"{100 * x:.0f} %" if abs(x) >= 1 else f"{100 * x:.2g} %"


def _first_within(changes, scale):
    """(The coarsest level from which every change's band (change + its error term) is within
    REL_TOL of scale, the largest of those bands): changes [(level, |change|, error, band or None
    without an error)] between successive levels, coarsest first; (None, None) when the last one
    is not."""
    first, worst = None, None
    for la, _, _, band in reversed(changes):
        if band is None or band > REL_TOL * scale:
            break
        first, worst = la, band if worst is None else max(worst, band)
    return first, worst


def window_verdict(vals, ses, levels):
    """Verdict (text) of one long-window quantity: vals, ses per level (None where missing)."""
    q = sequence(vals, ses)
    have = [(lv, v, e) for lv, v, e in zip(levels, vals, ses) if v is not None]
    if len(have) < 2:
        return "–"
    ref = q["ref"][0]
    if ref == 0:
        return "–"
    scale = abs(ref)
    changes = []
    for (la, a, sa), (_, b, sb) in zip(have, have[1:]):
        sd = (sa ** 2 + sb ** 2) ** 0.5 if sa is not None and sb is not None else None
        changes.append((la, abs(b - a), sd, abs(b - a) + Z_RESOLVED * sd if sd is not None else None))
    (first, worst), last_band = _first_within(changes, scale), changes[-1][1:]
    finest = have[-1][0]
    if first is not None:
        more = f" (so level {finest} too)" if first < finest else ""
        return f"level {first}{more}: changes ≤ {_pct(worst / scale)} incl. 2σ"
    d, sd, band = last_band
    if sd is not None and d > Z_RESOLVED * sd:
        return f"not by level {finest}: last change {_pct(d / scale)} ({d / sd:.1f}σ)"
    if sd is None:
        return f"undecided: last change {_pct(d / scale)}, no error"
    return f"undecided: last change {_pct(d / scale)} ± {_pct(sd / scale)}"


def mean_verdict(samples, levels):
    """Verdict (text) of one quantity's means over repeats of one start (or of one orbit of them):
    samples (mean, s.d., runs) per level (None where missing), as window_verdict but each change
    compared by Welch's test (ensemble.welch) with Student's 97.5 % point at its ν in place of 2σ
    (few runs per level) and "not by level N" when the last change is shown (p < ensemble.P_SHOWN)."""
    from .ensemble import P_SHOWN, welch              # ensemble imports ladder, which this module does
    have = [(lv, s) for lv, s in zip(levels, samples) if s is not None]
    if len(have) < 2 or not have[-1][1][0]:
        return "–"
    scale = abs(have[-1][1][0])
    changes = []
    for (la, a), (_, b) in zip(have, have[1:]):
        w = welch(a, b) if min(a[2], b[2]) >= 2 else None
        changes.append((la, abs(b[0] - a[0]), w, abs(b[0] - a[0]) + w["t95"] * w["se"] if w else None))
    (first, worst), last = _first_within(changes, scale), changes[-1][1:]
    finest = have[-1][0]
    if first is not None:
        more = f" (so level {finest} too)" if first < finest else ""
        return f"level {first}{more}: changes ≤ {_pct(worst / scale)} incl. t·σ"
    d, w, band = last
    if w is None:
        return f"undecided: last change {_pct(d / scale)}, one run at a level"
    if w["p"] < P_SHOWN:
        return f"not by level {finest}: last change {_pct(d / scale)} (p {w['p']:.2g})"
    return f"undecided: last change {_pct(d / scale)} ± {_pct(w['t95'] * w['se'] / scale)} (t·σ)"


def mean_rows(spreads):
    """Verdict table rows of the means over repeats of one start, per orbit where a level's repeats
    split (ensemble.orbit_groups; one orbit, the plain mean, where none does): [(label, levels,
    class cell, cells per WINDOW key)]."""
    from .ensemble import _label, _orbit_name, orbit_groups
    out = []
    for k, (g, per, chains) in orbit_groups(spreads, split_only=False).items():
        levels = [lv for lv, _ in g]
        split = any(len(o) > 1 for _, o in per)
        for ci, ch in enumerate(chains):
            if len(ch) < 2:
                continue
            runs = "/".join(str(ch[lv]["stats"]["C_eff"][2]) for lv in levels if lv in ch)
            cells = [mean_verdict([ch[lv]["stats"].get(key) if lv in ch else None for lv in levels],
                                  levels) for key, _ in WINDOW]
            name = f", orbit {_orbit_name(ci)}" if split else ""
            out.append((f"{_label(k)}: repeats' means{name}", [lv for lv in levels if lv in ch],
                        f"means of {runs} runs", cells))
    return out


def class_verdict(classes):
    """The orbit class per level [(level, class)]: 'the same from level L' or the sequence."""
    if len(classes) < 2:
        return "–"
    first = None
    for i in range(len(classes) - 1, -1, -1):
        if classes[i][1] != classes[-1][1]:
            break
        first = classes[i][0]
    if first == classes[-1][0]:
        return "changes: " + ", ".join(f"L{lv} {c}" for lv, c in classes)
    return f"{classes[-1][1]} from level {first}"


def early_verdict(row, levels, floors=None):
    """Verdict (text) of p or n at one T: row of early_table; levels: the group's levels (one per
    series, the pairs between successive ones); floors: {level: time-integration floor at T}."""
    diffs = row["diffs"]
    n = next((i for i, d in enumerate(diffs) if d is None), len(diffs))
    if n == 0:
        return "–"
    if n < len(diffs):              # a finer level has not reached T: the levels that have
        diffs, levels = diffs[:n], levels[:n + 1]
        row = dict(row, err_finest=None)
    last, coarse = diffs[-1], levels[len(diffs) - 1]
    fl = (floors or {}).get(coarse)
    at_floor = fl is not None and last < FLOOR_MARGIN * fl
    if row["err_finest"] is not None:
        # distance of each level from the limit: the later changes plus the finest level's own error
        errs = [row["err_finest"] + sum(diffs[i:]) for i in range(len(levels))]
        first = None
        for i in range(len(levels) - 1, -1, -1):
            if errs[i] > REL_TOL:
                break
            first = levels[i]
        note = f"; last change within {FLOOR_MARGIN:g}× the rtol floor" if at_floor else ""
        if first is not None:
            return f"level {first}: E ≤ {errs[levels.index(first)]:.2g} (order {row['order']:.2f}){note}"
        return f"not by level {levels[-1]}: E {errs[-1]:.2g} (order {row['order']:.2f}){note}"
    if at_floor:
        return f"undecided: last change {last:.2g} at the rtol floor {fl:.2g}"
    if len(diffs) < 2:
        return f"undecided: one change (L{coarse}→L{levels[-1]}) {last:.2g}, no order"
    if row["order"] is not None:
        return (f"not shown: order {row['order']:.2f} < {P_MIN:g} (changes "
                f"{', '.join(f'{d:.2g}' for d in diffs)})")
    return f"not shown: changes {', '.join(f'{d:.2g}' for d in diffs)} do not shrink"


def verdict_lines(rows, early, times, axis="capsule.level", spreads=None):
    """Markdown lines of the verdict section. rows: [(case, analysis or None, info)]; early: [(case,
    early dict or None, floor early dict or None)] or None; times: the short-time T values;
    spreads: the run-to-run spreads counted in the errors (ladder.with_spread)."""
    L = [f"Per group: the coarsest level from which each answer is shown to be within {REL_TOL:.0%} of "
         f"the finest (or extrapolated) one. Over the analysis window: every change from that level on, "
         f"plus {Z_RESOLVED:g} of its standard errors (statistical: sub-window, and the "
         f"run-to-run spread where the mesh-convergence table gives one), within {REL_TOL:.0%}; \"not by level "
         f"N\" when the last change is resolved and larger, \"undecided\" when its error band is wider. "
         f"At short times (p, n unit vectors): the estimated distance E from the limit (previous section) "
         f"≤ {REL_TOL:g}; \"not shown\" when the changes do not shrink. Drift velocities and the trend of "
         f"C_b are near zero and get no relative verdict (see the mesh-convergence tables). Rows \"repeats' "
         f"means\": the means over repeats of one start (per orbit where a level's repeats split: the "
         f"section \"Mesh convergence of the repeats' means\"), each change with Student's 97.5 % point "
         f"at Welch's ν in place of 2 (t·σ), \"not by level N\" when the last change is shown (p < 0.05).", ""]
    groups = ladder_groups(rows, axis)
    if groups:
        L += ["| group | levels | class | " + " | ".join(n for _, n in WINDOW) + " |",
              "|---" * (len(WINDOW) + 3) + "|"]
        for label, g in groups.items():
            levels = [lv for lv, _, _ in g]
            cells = []
            for key, _ in WINDOW:
                vals, ses, _, _ = with_spread(g, key, spreads)
                cells.append(window_verdict(vals, ses, levels))
            cls = class_verdict([(lv, s.get("orbit_class") or s.get("orbit_type") or "?") for lv, _, s in g])
            L.append(f"| {label} | {', '.join(map(str, levels))} | {cls} | " + " | ".join(cells) + " |")
        for label, levels, cls, cells in mean_rows(spreads):
            L.append(f"| {label} | {', '.join(map(str, levels))} | {cls} | " + " | ".join(cells) + " |")
        L.append("")
    egroups = ladder_groups(early or [], axis) if times else {}
    if egroups:
        tight = {c.name: fl for c, _, fl in early}
        names = dict(KEYS)
        cols = [(k, T) for k in EARLY_KEYS for T in times]
        L += ["| group (short time) | levels | " + " | ".join(f"{names[k].split(' ')[0]} at {T:g}" for k, T in cols)
              + " |", "|---" * (len(cols) + 2) + "|"]
        for label, g in egroups.items():
            levels = [lv for lv, _, _ in g]
            table = {(r["key"], r["T"]): r for r in early_table([(lv, s) for lv, _, s in g], times)}
            cells = []
            for k, T in cols:
                floors = {lv: floor_distance(s, tight[c.name], k, T) for lv, c, s in g
                          if tight.get(c.name) is not None}
                cells.append(early_verdict(table[(k, float(T))], levels,
                                           {lv: f for lv, f in floors.items() if f is not None}))
            L.append(f"| {label} | {', '.join(map(str, levels))} | " + " | ".join(cells) + " |")
        L.append("")
    if len(L) == 2:
        return ["No group of cases at two or more levels yet.", ""]
    return L
