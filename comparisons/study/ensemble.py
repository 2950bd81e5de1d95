"""Mesh convergence of the repeats' means (issue 19): where one start's long-time orbit moves with
perturbations of the size of the numerics (C = 50: c50-robustness), one run per level cannot show
convergence, but the mean over the repeats of that start at each level can.

    sample(e, key)                       (mean, s, runs) of one level's repeats (orbits.mean_sample)
    ensemble_groups(spreads)             the same physics with repeats at two or more levels
    welch(a, b)                          the change of the mean between two levels, its error, p
    rank_p(xs, ys)                       the Mann–Whitney p-value: a check that assumes no normality
    ensemble_lines(spreads)              the report section: one table per group
    scheme_groups, scheme_lines          the bending schemes' means side by side at each level
    orbit_groups, orbit_lines            the same per long-time orbit where a level's repeats split
    orbit_changes                        (orbits.py's gap rule) into two or more orbits
    scheme_orbit_lines                   the bending schemes side by side per orbit

The repeats of a level are findings.run_to_run's: runs of one start that differ only in numerics
or by a start at most REPEAT_DEG away, in any study (at least two). For a quantity q with values
q_i over the n_L runs of level L (each run's own sub-window noise is in their scatter):

    q̄_L = mean q_i,  s_L = max(sample s.d., rms σ_i),  σ_L = s_L / √n_L  the mean's standard error
    d = q̄_(L+1) − q̄_L,  σ_d = √(σ_L² + σ_(L+1)²)                    Welch's two-sample comparison
    ν = σ_d⁴ / Σ σ_L⁴ / (n_L − 1)                                    its degrees of freedom
    t = d / σ_d, p = 2 P(T_ν > |t|)                                  Student's t with ν degrees

A change is shown when p < P_SHOWN = 0.05; level L is within 5 % (ladder.REL_TOL) when |d| + t_0.975,ν σ_d ≤ 5 % |q̄_(L+1)|
(the 95 % band of the change, Student's rather than 2σ: with 2 or 3 runs per level ν is small).
σ_i is run i's own (sub-window) standard error: a mean is known no better than its runs' own
window noise allows, even where they scatter less (orbits.mean_sample).
Pure functions of run_to_run's entries; units those of the quantities.
"""
import math

from .findings import SPREAD_KEYS
from .ladder import REL_TOL
from .orbits import Z_SPLIT, mean_sample, orbit_chains, orbit_samples

P_SHOWN = 0.05               # a change of the mean is shown below this two-sided p-value
LABELS = {"C_eff": "C_eff", "l_eff": "ℓ_eff", "dtheta_plus_rel": "Δθ⁺/θ̄",
          "dtheta_minus_rel": "Δθ⁻/θ̄", "C_b_mean": "C_b"}


def sample(e, key):
    """(mean, s, runs) of quantity key in a run_to_run entry e (orbits.mean_sample: s the larger of
    the runs' sample s.d. and the rms of their own errors), or None without it."""
    xs = (e.get("values_by_key") or {}).get(key)
    return None if not xs else mean_sample(xs, (e.get("se_by_key") or {}).get(key))


def _mean_cell(st):
    """"mean ± s.e. [runs]" of a sample (mean, s.d., n), "–" without one."""
    return "–" if st is None else f"{st[0]:.4g} ± {st[1] / math.sqrt(st[2]):.2g} [{st[2]}]"


def ensemble_groups(spreads):
    """{(C, shape, r_p, K, Ca, bending): [(level, entry)] sorted by level} for the physical
    parameters (findings.physics_key without the level) whose repeats (run_to_run entries with
    "mean_by_key") exist at two or more levels."""
    groups = {}
    for key, e in (spreads or {}).items():
        if e.get("mean_by_key") and key[5] is not None:
            groups.setdefault(key[:5] + key[6:], []).append((key[5], e))
    return {k: sorted(g, key=lambda t: t[0]) for k, g in groups.items() if len(g) >= 2}


def welch(a, b):
    """Change of the mean from sample a to sample b, each (mean, s.d., n) with n ≥ 2: {"d", "se",
    "nu" (Welch's degrees of freedom), "t", "p" (two-sided), "t95" (Student's 97.5 % point at nu)}.
    se 0 (identical runs): p 0 for a change, 1 without."""
    from scipy import stats
    (ma, sa, na), (mb, sb, nb) = a, b
    va, vb = sa * sa / na, sb * sb / nb
    se = math.sqrt(va + vb)
    d = mb - ma
    if se == 0.0:
        return {"d": d, "se": 0.0, "nu": math.inf, "t": math.copysign(math.inf, d) if d else 0.0,
                "p": 0.0 if d else 1.0, "t95": 1.96}
    nu = (va + vb) ** 2 / (va * va / (na - 1) + vb * vb / (nb - 1))
    t = d / se
    return {"d": d, "se": se, "nu": nu, "t": t, "p": float(2.0 * stats.t.sf(abs(t), nu)),
            "t95": float(stats.t.ppf(0.975, nu))}


def rank_p(xs, ys):
    """Two-sided p-value of the Mann–Whitney rank test of samples xs, ys (exact where scipy can):
    a check of Welch's p that does not assume normal scatter (the C = 50 orbits fall into
    clusters); None when either sample is missing."""
    if not xs or not ys:
        return None
    from scipy import stats
    return float(stats.mannwhitneyu(xs, ys, alternative="two-sided").pvalue)


def level_changes(spreads, key="C_eff"):
    """The change of quantity key's mean between successive levels of each group (ensemble_groups):
    [{"model": (C, shape, r_p, K, Ca, bending), "lo", "hi" (levels), "a", "b" ((mean, s.d., n) of
    each), "cases_lo", "cases_hi", and welch's "d", "se", "nu", "t", "p", "t95"}]; levels without
    the quantity are skipped."""
    out = []
    for k, g in ensemble_groups(spreads).items():
        have = [(lv, e, st) for lv, e in g if (st := sample(e, key)) is not None]
        for (la, ea, a), (lb, eb, b) in zip(have, have[1:]):
            out.append(dict(welch(a, b), model=k, lo=la, hi=lb, a=a, b=b, cases_lo=ea["cases"],
                            cases_hi=eb["cases"]))
    return out


def scheme_groups(spreads):
    """{(C, shape, r_p, K, Ca): {level: {bending scheme: entry}}} for the physical parameters with
    repeats (run_to_run entries with "mean_by_key") of two or more bending schemes at one level."""
    out = {}
    for key, e in (spreads or {}).items():
        if e.get("mean_by_key") and key[5] is not None:
            out.setdefault(key[:5], {}).setdefault(key[5], {})[key[6]] = e
    return {k: {lv: s for lv, s in sorted(g.items()) if len(s) >= 2}
            for k, g in out.items() if any(len(s) >= 2 for s in g.values())}


def scheme_lines(spreads):
    """Markdown lines comparing the bending schemes' means at each level (scheme_groups): per
    quantity and level, each scheme's mean ± s.e. [runs] and the difference (second − first scheme,
    in the order meyer, energy) with Welch's t, ν and p."""
    groups = scheme_groups(spreads)
    if not groups:
        return []
    L = ["The same means, the bending schemes side by side at each level (Welch's test as above): "
         "whether the answer depends on the discretisation of the bending force, and whether that "
         "difference shrinks with the mesh.", ""]
    for k, g in groups.items():
        C, shape, r_p, K, Ca = k
        schemes = sorted({b for s in g.values() for b in s}, key=lambda b: (b != "meyer", b))
        L += [f"**C = {C:g}, {shape} r_p {r_p:g}, K {K:g}, Ca {Ca:g}: {' against '.join(schemes)}**", "",
              "| quantity | level | " + " | ".join(schemes) + " | difference (t, ν, p) |",
              "|---" * (len(schemes) + 3) + "|"]
        for key in SPREAD_KEYS:
            for lv, s in g.items():
                st = [sample(s[b], key) if b in s else None for b in schemes]
                have = [x for x in st if x is not None]
                if len(have) < 2:
                    continue
                cells = [_mean_cell(x) for x in st]
                L.append(f"| {LABELS[key]} | {lv} | " + " | ".join(cells) + f" | {_scheme_diff(*have[:2])} |")
        L.append("")
    return L


def _scheme_diff(a, b):
    """The difference cell of two schemes' samples a, b ((mean, s, n) each): b − a in per cent of
    a with Welch's t, ν, p and whether they differ (p < P_SHOWN); "–" where a's mean is 0."""
    if not a[0]:
        return "–"
    w = welch(a, b)
    return (f"{100 * w['d'] / abs(a[0]):+.1f} % ({w['t']:+.1f}, {w['nu']:.1f}, {w['p']:.2g}); "
            + ("differ" if w["p"] < P_SHOWN else "no difference shown"))


def _label(k):
    C, shape, r_p, K, Ca, bending = k
    return f"C = {C:g}, {bending} bending, {shape} r_p {r_p:g}, K {K:g}, Ca {Ca:g}"


def ensemble_lines(spreads):
    """Markdown lines of the section: per group (ensemble_groups), one row per quantity with the
    mean ± its standard error [runs] at each level, the change between successive levels in
    standard errors with Welch's ν and p, and whether each change is shown and within 5 %."""
    groups = ensemble_groups(spreads)
    if not groups:
        return ["No physical parameters with repeats of one start at two or more levels yet.", ""]
    L = ["Where one start was run several times at a level (other numerics, or starts at most "
         "2° apart, any study: the run-to-run repeats of the mesh-convergence section), the mean of "
         "each quantity over those runs ± its standard error s/√n [n runs], s the larger of the runs' "
         "sample standard deviation and the rms of their own (sub-window) errors: a mean is known no "
         "better than its runs' window noise allows, even where they scatter less (runs of nearly one "
         "trajectory, e.g. a start and its mirror image, are not independent). Change: the next "
         "level's mean minus this one's, over its standard error (Welch), with Welch's degrees of "
         f"freedom ν and the two-sided p-value (Student's t); \"shown\" when p < {P_SHOWN:g}; \"rank p\" "
         "the Mann–Whitney test's, a check that does not assume normal scatter (with 3 and 7 runs "
         "it is at least 0.017, with 3 and 3 0.1). "
         f"Within {REL_TOL:.0%}: the change plus Student's 97.5 % point times its standard error "
         f"within {REL_TOL:.0%} of the finer level's mean. With 2–3 runs per level ν is small and "
         "the bands wide: this says whether the mesh moves the distribution of long-time orbits "
         "by more than the runs scatter.", ""]
    for k, g in groups.items():
        levels = [lv for lv, _ in g]
        runs = "; ".join(f"level {lv}: {', '.join(e['cases'])}" for lv, e in g)
        L += [f"**{_label(k)}** ({runs})", "",
              "| quantity | " + " | ".join(f"level {lv}" for lv in levels)
              + " | change per level (t, ν, p; rank p) | verdict |", "|---" * (len(levels) + 3) + "|"]
        for key in SPREAD_KEYS:
            stats_ = [sample(e, key) for _, e in g]
            if None in stats_:
                continue
            values = [(e.get("values_by_key") or {}).get(key) for _, e in g]
            cells = [_change_cells(la, lb, a, b, xa, xb) for la, lb, a, b, xa, xb
                     in zip(levels, levels[1:], stats_, stats_[1:], values, values[1:])]
            L.append(f"| {LABELS[key]} | " + " | ".join(_mean_cell(x) for x in stats_) + " | "
                     + "; ".join(c for c, _ in cells) + " | " + "; ".join(v for _, v in cells) + " |")
        L.append("")
    return L + orbit_lines(spreads)


def _change_cells(la, lb, a, b, xa, xb):
    """(change, verdict) cells of the change of a mean from level la's sample a to level lb's b
    (each (mean, s.d., n)), xa, xb their runs' values (for the rank test): the change in per cent
    with Welch's t, ν, p and the rank p; whether it is shown and whether it is within REL_TOL."""
    w = welch(a, b)
    rp = rank_p(xa, xb)
    change = (f"{100 * w['d'] / abs(a[0]):+.1f} % ({w['t']:+.1f}, {w['nu']:.1f}, "
              f"{w['p']:.2g}; rank p {'–' if rp is None else f'{rp:.2g}'})" if a[0] else "–")
    band = abs(w["d"]) + w["t95"] * w["se"]
    shown = "shown" if w["p"] < P_SHOWN else "not shown"
    five = ("–" if not b[0] else f"within {REL_TOL:.0%}" if band <= REL_TOL * abs(b[0]) else
            f"within {REL_TOL:.0%} not shown (change + t·σ = {100 * band / abs(b[0]):.0f} %)")
    return change, f"L{la}→L{lb}: change {shown}; {five}"


def orbit_groups(spreads, split_only=True):
    """{model (as ensemble_groups): (g, levels, chains)}: g the group's [(level, entry)], levels
    [(level, orbits)] (orbits.orbit_samples, the gap rule), chains orbits.orbit_chains of them; for
    the groups where the repeats of at least one level fall into two or more orbits, or with
    split_only False for every group of ensemble_groups."""
    out = {}
    for k, g in ensemble_groups(spreads).items():
        levels = [(lv, orbit_samples(e, SPREAD_KEYS)) for lv, e in g]
        if not split_only or any(len(o) > 1 for _, o in levels):
            out[k] = (g, levels, orbit_chains(levels))
    return out


def _orbit_name(i):
    return chr(ord("A") + i) if i < 26 else f"#{i + 1}"


def _gaps_text(entry, orbits):
    """How a level's runs split: each split gap in C_eff and in combined own errors, and the
    largest gap that did not split."""
    v, e = entry["values_by_key"]["C_eff"], (entry.get("se_by_key") or {}).get("C_eff") or [None] * entry["n"]
    order = sorted(range(len(v)), key=lambda i: v[i])
    first = {o["runs"][0] for o in orbits[1:]}
    split, kept = [], []
    for i, j in zip(order, order[1:]):
        z = (v[j] - v[i]) / math.hypot(e[i], e[j]) if e[i] and e[j] else None
        (split if j in first else kept).append((v[i], v[j], z))
    zs = [z for _, _, z in kept if z is not None]
    txt = [f"{a:.3g} | {b:.3g} ({b - a:.2g} = {z:.1f}σ)" for a, b, z in split]
    return (("split at " + ", ".join(txt) if txt else "one orbit")
            + (f"; largest gap within an orbit {max(zs):.1f}σ" if zs else ""))


def orbit_lines(spreads):
    """Markdown lines of the per-orbit means (orbit_groups): the gap rule, and per group how each
    level's runs split, one table with each orbit's mean ± s.e. [runs] per level and its change per
    level (as ensemble_lines), and the runs of each orbit; [] where no level splits."""
    groups = orbit_groups(spreads)
    if not groups:
        return []
    L = ["**Per orbit.** Where a level's repeats reached different long-time orbits, their mean mixes "
         "orbits. The gap rule (comparisons/study/orbits.py): sorted by C_eff, two neighbouring runs "
         f"belong to different orbits when they are more than {Z_SPLIT:g}√(σ_i² + σ_j²) apart, σ each "
         "run's own standard error (two runs of one orbit, each off by its own normal error, are that "
         "far apart with probability 0.27 %); the other quantities follow that split. Each group's "
         "line gives the gaps that split (in those σ) and the largest that did not: any threshold "
         "between the two gives the same orbits. The orbits of successive levels are matched one to "
         "one by the closest mean C_eff; an orbit without a partner is shown at its own level only. "
         "Means, changes and verdicts as above.", ""]
    for k, (g, levels, chains) in groups.items():
        lvs = [lv for lv, _ in levels]
        ent = dict(g)
        how = "; ".join(f"level {lv}: {len(o)} orbit{'s' if len(o) > 1 else ''} of "
                        f"{' + '.join(str(len(x['runs'])) for x in o)} runs, {_gaps_text(ent[lv], o)}"
                        for lv, o in levels)
        L += [f"**{_label(k)}, per orbit** ({how})", "",
              "| orbit | quantity | " + " | ".join(f"level {lv}" for lv in lvs)
              + " | change per level (t, ν, p; rank p) | verdict |", "|---" * (len(lvs) + 4) + "|"]
        for ci, ch in enumerate(chains):
            for key in SPREAD_KEYS:
                st = [ch[lv]["stats"].get(key) if lv in ch else None for lv in lvs]
                if all(x is None for x in st):
                    continue
                changes, verdicts = [], []
                for la, lb in zip(lvs, lvs[1:]):
                    if la not in ch or lb not in ch:
                        continue
                    a, b = ch[la]["stats"].get(key), ch[lb]["stats"].get(key)
                    if a is None or b is None:
                        continue
                    if a[2] < 2 or b[2] < 2:
                        changes.append(f"L{la}→L{lb}: – (one run)")
                        continue
                    c, v = _change_cells(la, lb, a, b, ch[la]["values"][key], ch[lb]["values"][key])
                    changes.append(c)
                    verdicts.append(v)
                L.append(f"| {_orbit_name(ci)} | {LABELS[key]} | " + " | ".join(_orbit_cell(x) for x in st)
                         + " | " + ("; ".join(changes) or f"– (orbit found at level {min(ch)} only)") + " | "
                         + ("; ".join(verdicts) or "–") + " |")
        L += [""] + ["- orbit " + _orbit_name(ci) + ": " + "; ".join(
            f"level {lv}: {', '.join(ch[lv]['cases'])}" for lv in lvs if lv in ch) for ci, ch in enumerate(chains)] + [""]
    return L


def scheme_orbit_lines(spreads):
    """Markdown lines comparing the bending schemes per orbit (as scheme_lines, per orbit) at each
    level where either scheme's repeats split into two or more orbits (orbits.py): at one level the
    orbits of the two schemes are matched one to one by the closest mean C_eff (orbit_chains with
    the schemes in place of levels); [] where no such level exists."""
    L = []
    for k, g in scheme_groups(spreads).items():
        rows = []
        for lv, s in g.items():
            schemes = sorted(s, key=lambda b: (b != "meyer", b))[:2]
            orbits = [(b, orbit_samples(s[b], SPREAD_KEYS)) for b in schemes]
            if all(len(o) < 2 for _, o in orbits):
                continue
            for ch in orbit_chains(orbits):
                if len(ch) < 2:
                    continue
                for key in SPREAD_KEYS:
                    a, b = (ch[x]["stats"].get(key) for x in schemes)
                    if a is None or b is None:
                        continue
                    diff = _scheme_diff(a, b) if min(a[2], b[2]) >= 2 and a[0] else "– (one run)"
                    rows.append(f"| {LABELS[key]} | {lv} | {_orbit_cell(a)} | {_orbit_cell(b)} | {diff} |")
        if rows:
            C, shape, r_p, K, Ca = k
            L += [f"**C = {C:g}, {shape} r_p {r_p:g}, K {K:g}, Ca {Ca:g}: the schemes per orbit** (at each "
                  "level where a scheme's repeats split, the two schemes' orbits matched by the closest "
                  "mean C_eff; orbits without a partner left out)", "",
                  "| quantity | level | meyer | energy | difference (t, ν, p) |", "|---" * 5 + "|"] + rows + [""]
    return L


def _orbit_cell(st):
    """An orbit's "mean ± s.e. [runs]" (one run: its value [1]), "–" without one."""
    if st is None:
        return "–"
    return f"{st[0]:.4g} [1]" if st[2] < 2 else _mean_cell(st)


def orbit_changes(spreads, key="C_eff"):
    """Per orbit (orbit_groups) the change of quantity key's mean between successive levels where
    the orbit has at least two runs at both: [{"model", "orbit" (letter), "lo", "hi", "a", "b",
    "cases_lo", "cases_hi", and welch's keys}], and the orbits found at one level only as
    {"model", "orbit", "only" (level), "a", "cases"}."""
    out = []
    for k, (_, levels, chains) in orbit_groups(spreads).items():
        lvs = [lv for lv, _ in levels]
        for ci, ch in enumerate(chains):
            if len(ch) == 1:
                (lv, o), = ch.items()
                out.append({"model": k, "orbit": _orbit_name(ci), "only": lv, "a": o["stats"][key],
                            "cases": o["cases"]})
            for la, lb in zip(lvs, lvs[1:]):
                if la in ch and lb in ch and min(ch[la]["stats"][key][2], ch[lb]["stats"][key][2]) >= 2:
                    a, b = ch[la]["stats"][key], ch[lb]["stats"][key]
                    out.append(dict(welch(a, b), model=k, orbit=_orbit_name(ci), lo=la, hi=lb, a=a, b=b,
                                    cases_lo=ch[la]["cases"], cases_hi=ch[lb]["cases"]))
    return out
