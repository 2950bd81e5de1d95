"""Mesh convergence of the repeats' means (issue 19): where one start's long-time orbit moves with
perturbations of the size of the numerics (C = 50: c50-robustness), one run per level cannot show
convergence, but the mean over the repeats of that start at each level can.

    sample(e, key)                       (mean, s.d., runs) of one level's repeats
    ensemble_groups(spreads)             the same physics with repeats at two or more levels
    welch(a, b)                          the change of the mean between two levels, its error, p
    rank_p(xs, ys)                       the Mann–Whitney p-value: a check that assumes no normality
    ensemble_lines(spreads)              the report section: one table per group
    scheme_groups, scheme_lines          the bending schemes' means side by side at each level

The repeats of a level are findings.run_to_run's: runs of one start that differ only in numerics
or by a start at most REPEAT_DEG away, in any study (at least two). For a quantity q with values
q_i over the n_L runs of level L (each run's own sub-window noise is in their scatter):

    q̄_L = mean q_i,  s_L = sample s.d.,  σ_L = s_L / √n_L           the standard error of the mean
    d = q̄_(L+1) − q̄_L,  σ_d = √(σ_L² + σ_(L+1)²)                    Welch's two-sample comparison
    ν = σ_d⁴ / Σ σ_L⁴ / (n_L − 1)                                    its degrees of freedom
    t = d / σ_d, p = 2 P(T_ν > |t|)                                  Student's t with ν degrees

A change is shown when p < P_SHOWN = 0.05; level L is within 5 % (ladder.REL_TOL) when |d| + t_0.975,ν σ_d ≤ 5 % |q̄_(L+1)|
(the 95 % band of the change, Student's rather than 2σ: with 2 or 3 runs per level ν is small).
Pure functions of run_to_run's entries; units those of the quantities.
"""
import math

from .findings import SPREAD_KEYS
from .ladder import REL_TOL

P_SHOWN = 0.05               # a change of the mean is shown below this two-sided p-value
LABELS = {"C_eff": "C_eff", "l_eff": "ℓ_eff", "dtheta_plus_rel": "Δθ⁺/θ̄",
          "dtheta_minus_rel": "Δθ⁻/θ̄", "C_b_mean": "C_b"}


def sample(e, key):
    """(mean, sample s.d., runs) of quantity key in a run_to_run entry e, or None without it."""
    m, sd = (e.get("mean_by_key") or {}).get(key), (e.get("by_key") or {}).get(key)
    return None if m is None or sd is None else (m, sd, e["n"])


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
                w = welch(have[0], have[1])
                diff = (f"{100 * w['d'] / abs(have[0][0]):+.1f} % ({w['t']:+.1f}, {w['nu']:.1f}, {w['p']:.2g}); "
                        + ("differ" if w["p"] < P_SHOWN else "no difference shown")) if have[0][0] else "–"
                L.append(f"| {LABELS[key]} | {lv} | " + " | ".join(cells) + f" | {diff} |")
        L.append("")
    return L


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
         "each quantity over those runs ± its standard error s/√n [n runs], s the runs' sample "
         "standard deviation (each run's own window noise is in that scatter). Change: the next "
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
            cells = [_mean_cell(x) for x in stats_]
            values = [(e.get("values_by_key") or {}).get(key) for _, e in g]
            changes, verdicts = [], []
            for i, ((la, a), (lb, b)) in enumerate(zip(zip(levels, stats_), zip(levels[1:], stats_[1:]))):
                w = welch(a, b)
                rp = rank_p(values[i], values[i + 1])
                changes.append(f"{100 * w['d'] / abs(a[0]):+.1f} % ({w['t']:+.1f}, {w['nu']:.1f}, "
                               f"{w['p']:.2g}; rank p {'–' if rp is None else f'{rp:.2g}'})" if a[0] else "–")
                band = abs(w["d"]) + w["t95"] * w["se"]
                shown = "shown" if w["p"] < P_SHOWN else "not shown"
                five = ("–" if not b[0] else f"within {REL_TOL:.0%}" if band <= REL_TOL * abs(b[0]) else
                        f"within {REL_TOL:.0%} not shown (change + t·σ = {100 * band / abs(b[0]):.0f} %)")
                verdicts.append(f"L{la}→L{lb}: change {shown}; {five}")
            L.append(f"| {LABELS[key]} | " + " | ".join(cells) + " | " + "; ".join(changes)
                     + " | " + "; ".join(verdicts) + " |")
        L.append("")
    return L
