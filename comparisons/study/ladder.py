"""Mesh convergence of a study's answers (issue 19): the same case at successive mesh levels.

    ladder_groups(rows, axis)        cases alike in every override but the refinement axis
    sequence(values, ratio)          differences, observed order, Richardson estimate, verdicts
    with_spread(g, key, spreads)     values and errors per level, the run-to-run spread included
    ladder_lines(rows, axis)         the report section: one table per group of cases

A level is one icosphere subdivision: the edge length halves, so the refinement ratio is 2.
For a quantity q_L (L = 2, 3, 4) with standard errors σ_L (the sub-window ones of the orbit
analysis; the statistical error of a finite window, not the discretisation error):

    d_L = q_{L+1} − q_L,  σ(d_L) = √(σ_L² + σ_{L+1}²)      a difference is resolved when |d| > 2σ(d)
    p = log2(d_2 / d_3)                                     observed order, when d_2, d_3 are resolved,
                                                            of one sign and |d_3| < |d_2| (monotone)
    q_∞ = q_4 + d_3 / (2^p − 1)                             Richardson estimate (its ± by sampling the
                                                            q_L within their errors)

Where repeats of one start at a level's physical parameters give a run-to-run spread of C_eff,
ℓ_eff, Δθ±/θ̄ or C_b (findings.run_to_run: runs that differ only in numerics or by a start ≤ 2°
away, in any study), that spread is part of σ_L, in quadrature, as in the Findings' mesh
comparison: a level without MIN_REPEATS such runs is taken to scatter as the nearest level with them
does, or as its own two runs do where they differ more (findings.counted_spread). One run's
sub-window error alone understates how far another run of the same case lands.

The reference for "converged to 5 %" is q_∞ when there is one, else the finest level's value; a
level is converged when |q_L − q_ref| ≤ 5 % of |q_ref| and the finest difference is resolved or
itself within 5 %. Level 2's distance from the reference is also given in units of its own σ.
Pure functions of the analysis dictionaries; units those of the quantities.
"""
import math

import numpy as np

from .findings import MIN_REPEATS, counted_spread, physics_key, value_or_folded as value

REL_TOL = 0.05                # "converged to 5 %"
Z_RESOLVED = 2.0              # a difference is resolved beyond this many standard errors
RATIO = 2.0                   # refinement ratio of one icosphere level (edge length halves)
N_SAMPLES = 4000              # samples of the Richardson estimate's error
NO_REL = ("C_b_trend", "com_y_drift", "com_z_drift")    # near zero: no "within 5 %" verdict

# (key in analysis.json, label): C_eff/ℓ_eff fall back to their folded values (plane-crossing)
QUANTITIES = (("C_eff", "C_eff"), ("l_eff", "ℓ_eff"), ("dtheta_plus_rel", "Δθ⁺/θ̄"),
              ("dtheta_minus_rel", "Δθ⁻/θ̄"), ("C_b_mean", "C_b"), ("C_b_trend", "C_b change over the window"),
              ("com_y_drift", "v_y (c γ̇)"), ("com_z_drift", "v_z (c γ̇)"))


def ladder_groups(rows, axis="capsule.level"):
    """{label: [(level, case, analysis)] sorted by level} for the cases of rows [(case, s, info)]
    that share every override but ``axis`` (a "table.key"), with two or more levels analysed."""
    groups = {}
    for c, s, _ in rows:
        over = dict(getattr(c, "overrides", {}) or {})
        if axis not in over or s is None:
            continue
        key = tuple(sorted((k, v) for k, v in over.items() if k != axis))
        groups.setdefault(key, []).append((over[axis], c, s))
    out = {}
    for key, g in groups.items():
        if len(g) >= 2:
            label = ", ".join(f"{k.split('.')[-1]} = {v}" for k, v in key) or "all"
            out[label] = sorted(g, key=lambda t: t[0])
    return out


def own_spread(spreads, s, key, pair=False):
    """The run-to-run spread of quantity key at the physical parameters of analysis s from at least
    findings.MIN_REPEATS runs (pair=True: from two runs only; an entry without "n" counts as full),
    or None."""
    e = (spreads or {}).get(physics_key(s)) or {}
    if (e.get("n", MIN_REPEATS) < MIN_REPEATS) != pair:
        return None
    return (e.get("by_key") or {}).get(key)


def level_spreads(g, key, spreads=None):
    """(sds, sources) per level of a group g [(level, case, analysis)] for quantity key: the
    run-to-run spread counted at each level and where it comes from (findings.counted_spread: "own"
    from MIN_REPEATS runs, "pair" its own two runs where they scatter more than the nearest level's,
    "other" the nearest level's with MIN_REPEATS runs), None for a folded value or without any."""
    folded = [value(s, key)[2] for _, _, s in g]
    own = [None if f else own_spread(spreads, s, key) for (_, _, s), f in zip(g, folded)]
    pair = [None if f else own_spread(spreads, s, key, pair=True) for (_, _, s), f in zip(g, folded)]
    have = [i for i, d in enumerate(own) if d is not None]
    out = [(None, None) if f else
           counted_spread(own[i], pair[i], own[min(have, key=lambda j: abs(j - i))] if have else None)
           for i, f in enumerate(folded)]
    return [d for d, _ in out], [src for _, src in out]


def with_spread(g, key, spreads=None):
    """(vals, ses, sds, folded) per level of a group g [(level, case, analysis)] for quantity key:
    ses the sub-window standard errors with the run-to-run spread sds in quadrature where
    ``spreads`` ({findings.physics_key: run_to_run entry}) gives one for a level (level_spreads;
    findings.SPREAD_KEYS: C_eff, ℓ_eff, Δθ±/θ̄, C_b; not for a folded value); sds None where none
    (ses then the sub-window errors)."""
    return _with_spread(g, key, spreads)[:4]


def _with_spread(g, key, spreads):
    """with_spread's tuple and, last, the spreads' sources (level_spreads)."""
    vs = [value(s, key) for _, _, s in g]
    vals, ses, folded = [v for v, _, _ in vs], [e for _, e, _ in vs], [f for _, _, f in vs]
    sds, sources = level_spreads(g, key, spreads)
    ses = [e if e is None or d is None else math.hypot(e, d) for e, d in zip(ses, sds)]
    return vals, ses, sds, folded, sources


def sequence(vals, ses, ratio=RATIO, seed=0):
    """Convergence of q over successive levels: vals, ses lists (None where missing).

    Returns {"diffs": [(d, σ_d, resolved)], "order": p or None, "q_inf": (q, σ) or None,
    "ref": (q, kind) with kind "Richardson" or "finest", "within": [bool per level],
    "first_within": index of the first level from which every finer one is within REL_TOL, or None}."""
    n = len(vals)
    diffs = []
    for i in range(n - 1):
        a, b, sa, sb = vals[i], vals[i + 1], ses[i], ses[i + 1]
        if a is None or b is None:
            diffs.append((None, None, None))
            continue
        sd = math.hypot(sa, sb) if sa is not None and sb is not None else None
        diffs.append((b - a, sd, None if sd is None else abs(b - a) > Z_RESOLVED * sd))
    out = {"diffs": diffs, "order": None, "q_inf": None, "ref": None, "within": [None] * n,
           "first_within": None}
    if n >= 3 and all(d[0] is not None for d in diffs[-2:]):
        (d2, _, r2), (d3, _, r3) = diffs[-2:]
        if r2 and r3 and d2 * d3 > 0 and abs(d3) < abs(d2):
            p = math.log(d2 / d3) / math.log(ratio)
            q = vals[-1] + d3 / (ratio ** p - 1.0)
            rng = np.random.default_rng(seed)
            qs = [rng.normal(v, e, N_SAMPLES) for v, e in zip(vals[-3:], ses[-3:])]
            e2, e3 = qs[1] - qs[0], qs[2] - qs[1]
            ok = (e2 * e3 > 0) & (np.abs(e3) < np.abs(e2))
            pp = np.log(e2[ok] / e3[ok]) / math.log(ratio)
            qi = qs[2][ok] + e3[ok] / (ratio ** pp - 1.0)
            se = float(np.std(qi)) if ok.sum() > 10 else None
            out.update(order=p, q_inf=(q, se))
    fin = [(i, v) for i, v in enumerate(vals) if v is not None]
    if not fin:
        return out
    if out["q_inf"] is not None:
        ref = (out["q_inf"][0], "Richardson")
    else:
        ref = (fin[-1][1], "finest")
    out["ref"] = ref
    scale = abs(ref[0])
    out["within"] = [None if v is None or scale == 0 else abs(v - ref[0]) <= REL_TOL * scale for v in vals]
    if ref[1] == "finest":
        # the finest level is only "converged" when its own last step is within the tolerance
        last = diffs[-1][0] if diffs else None
        if last is None or abs(last) > REL_TOL * scale:
            out["within"][fin[-1][0]] = None
    first = None
    for i in range(n - 1, -1, -1):
        if out["within"][i]:
            first = i
        else:
            break
    out["first_within"] = first
    return out


def _pm(v, se, spec=".4g"):
    if v is None:
        return "–"
    return f"{v:{spec}}" + ("" if se is None else f" ± {se:.2g}")


MARK = {"own": "", "other": "*", "pair": "†"}     # where a level's run-to-run spread comes from


def spread_cell(v, e, sd, source, folded):
    """A level's cell: value ± sub-window s.e., the run-to-run spread beside it, marked by its
    source (MARK: "*" the nearest level's, this one has fewer than MIN_REPEATS runs; "†" the
    standard deviation of this level's own two runs, larger than the nearest level's)."""
    return (_pm(v, e) + (" (folded)" if folded else "")
            + ("" if sd is None or v is None else f" (± {sd:.2g} runs{MARK[source]})"))


def ladder_lines(rows, axis="capsule.level", spreads=None):
    """Markdown lines of the mesh-convergence section: per group of cases, one row per quantity
    with its value ± s.e. at each level, the differences in standard errors, the observed order
    and Richardson estimate, level 2's distance from the reference in its own σ, and from which
    level on the quantity is within 5 %. spreads: {findings.physics_key: run_to_run entry} (the
    run-to-run spreads of every study's repeats), counted in the errors (with_spread)."""
    groups = ladder_groups(rows, axis)
    if not groups:
        return ["No group of cases analysed at two or more levels yet.", ""]
    L = [f"Per group of cases that differ only in {axis}: each quantity ± its sub-window standard error "
         f"(statistical, not discretisation); Δ the change to the next level over its standard error "
         f"(resolved beyond {Z_RESOLVED:g}); p = log₂(d₂/d₃) the observed order and q_∞ the Richardson "
         f"estimate, given only when the last two differences are resolved, of one sign and shrinking; "
         f"the reference is q_∞, else the finest level; \"central 5 % from\" the coarsest level from "
         f"which every finer one is within {REL_TOL:.0%} of the reference (a finest level counts only "
         f"when its own last change is within {REL_TOL:.0%}), central values only — the verdict section "
         f"below also counts the errors; \"L2 off by\" level 2's distance from the reference in units "
         f"of level 2's own standard error. \"(± s runs)\": the run-to-run spread of the quantity at "
         f"that level's parameters (repeats of one start with other numerics, any study, at least "
         f"{MIN_REPEATS} runs; \"*\" taken from the nearest level with them; \"†\" the standard deviation "
         f"of this level's own two runs, where it is larger than the nearest level's), in quadrature in "
         f"every σ of that row.", ""]
    for label, g in groups.items():
        levels = [lv for lv, _, _ in g]
        classes = ", ".join(f"L{lv} {s.get('orbit_class') or s.get('orbit_type') or '?'}" for lv, _, s in g)
        L += [f"**{label}** (cases {', '.join(c.name for _, c, _ in g)}; classes: {classes})", "",
              "| quantity | " + " | ".join(f"level {lv}" for lv in levels)
              + " | Δ/σ per level | p | q_∞ | reference | L2 off by | central 5 % from |",
              "|---" * (len(levels) + 7) + "|"]
        for key, name in QUANTITIES:
            vals, ses, sds, folded, sources = _with_spread(g, key, spreads)
            if all(v is None for v in vals):
                continue
            q = sequence(vals, ses)
            cells = [spread_cell(v, value(s, key)[1], sd, src, f)
                     for (_, _, s), v, sd, src, f in zip(g, vals, sds, sources, folded)]
            dz = ", ".join("–" if d is None or sd in (None, 0) else f"{d / sd:+.1f}" for d, sd, _ in q["diffs"])
            ref = q["ref"]
            l2 = next((i for i, lv in enumerate(levels) if lv == 2), None)
            off = ("–" if l2 is None or ref is None or vals[l2] is None or not ses[l2]
                   else f"{(vals[l2] - ref[0]) / ses[l2]:+.1f}σ")
            first = q["first_within"]
            five = ("–" if key in NO_REL else
                    "not within 5 %" if first is None else f"level {levels[first]}")
            L.append(f"| {name} | " + " | ".join(cells) + f" | {dz} | "
                     + ("–" if q["order"] is None else f"{q['order']:.2g}") + " | "
                     + ("–" if q["q_inf"] is None else _pm(*q["q_inf"])) + " | "
                     + ("–" if ref is None else f"{ref[0]:.4g} ({ref[1]})") + f" | {off} | {five} |")
        L.append("")
    return L
