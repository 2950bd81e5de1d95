"""The Findings section of results/REPORT.md: the study's questions answered per Skalak C from
the committed analysis files (never typed), each answer with its value, its uncertainty and the
cases it rests on, or "not decided" and why.

Uncertainties: a case's sub-window standard error (batch means over whole tumbling periods,
analysis.json's *_se) when its analysis has one; else, for C_eff and ℓ_eff, the standard error of
the mean of its convergence blocks' values, σ_blocks/√n ("block s.e."); else none, and an answer
that needs one is "not decided". Slopes are weighted least-squares fits with those errors; their
standard error is scaled up by √(χ²/dof) when the points scatter more than their errors allow.
A slope or a difference is called significant above 2 standard errors. Whether two starts reach
one orbit also counts the run-to-run spread of repeats of one start (run_to_run), where there are
repeats.
"""
import math
import statistics

from .state import run_signature
from .tables import case_blocks, dev_se, finite_block_C, mean_var

C_VALUES = (1.0, 10.0, 50.0)
Z_SIGNIFICANT = 2.0           # |value| / s.e. above this: significant (≈ 95 %)
LONG_WINDOW = 500.0           # a window starting at or after this γ̇t is a long-time one
N_FIXED_DEG = 10.0            # n "stays fixed" when it never turns further than this from its start
REPEAT_DEG = 2.0              # starts whose α and β differ by at most this are repeats of one start
MIN_REPEATS = 3               # distinct runs of one start needed for a run-to-run spread
#: long-window quantities whose run-to-run spread run_to_run gives (its "by_key")
SPREAD_KEYS = ("C_eff", "l_eff", "dtheta_plus_rel", "dtheta_minus_rel", "C_b_mean")
NEAR_TUMBLING_CB = 0.9        # a straight capsule whose window-mean C_b is at least this is near in-plane tumbling


# ------------------------------------------------------------------------------ case records

def case_records(entries):
    """One flat record per analysed case of every study: entries [(study, rows, doc)] as in
    index.render_index. Keys: study, case, C, shape, K, Ca, level, rtol, alpha, beta (rad),
    t0, t1 (window, γ̇t), cls (orbit class), s (the analysis dict), numerics (True when the case
    overrides a run.* setting other than the tolerance, e.g. an opt-in speed-up), signature
    (state.run_signature: equal for the same deterministic run), copied (a copy of another
    study's run), run_to_run (run_to_run's spread at the case's physical parameters from at least
    MIN_REPEATS runs, or None), run_pair (the same from two runs only, or None: see counted_spread)."""
    out = []
    for study, rows, _ in entries:
        for c, s, info in rows:
            if not s:
                continue
            win = s.get("window") or s.get("t_span") or [None, None]
            over = dict(getattr(c, "overrides", {}) or {}, **((info or {}).get("overrides") or {}))
            numerics = any(k.startswith("run.") and k not in ("run.rtol", "run.atol", "run.t_end")
                           for k in over)
            out.append({"study": study.name, "case": c.name, "C": s.get("C"), "shape": s.get("shape"),
                        "K": s.get("K"), "Ca": s.get("Ca"), "r_p": s.get("r_p"), "level": s.get("level"),
                        "rtol": s.get("rtol"), "alpha": s.get("alpha"), "beta": s.get("beta"),
                        "bending": s.get("bending_scheme", "meyer"),
                        "t0": win[0], "t1": win[1], "cls": s.get("orbit_type"), "s": s,
                        "numerics": numerics, "signature": run_signature(info),
                        "copied": bool((info or {}).get("copied_from"))})
    spread = run_to_run(out, min_runs=2)
    for r in out:
        e = spread.get(_physics_key(r))
        full = e is not None and e["n"] >= MIN_REPEATS
        r["run_to_run"], r["run_pair"] = (e if full else None), (None if full else e)
    return out


def _physics_key(r):
    return physics_key(r["s"])


def physics_key(s):
    """The physical parameters of an analysis dict s, mesh level and bending scheme included: the
    key of run_to_run's spreads."""
    return (s.get("C"), s.get("shape"), s.get("r_p"), s.get("K"), s.get("Ca"), s.get("level"),
            s.get("bending_scheme", "meyer"))


#: REPEAT_DEG in radians, inclusive: radians(32) − radians(30) rounds above radians(2)
REPEAT_TOL = math.radians(REPEAT_DEG) * (1 + 1e-9)


def _repeat_of(r, r0):
    """Does record r start within REPEAT_DEG of r0 in α and β (a repeat of r0's start)?"""
    return abs(r["alpha"] - r0["alpha"]) <= REPEAT_TOL and abs(r["beta"] - r0["beta"]) <= REPEAT_TOL


def one_start(g):
    """Do the records g all start within REPEAT_DEG in α and β of one of them (repeats of one start,
    as run_to_run counts them; not different orientations)?"""
    if any(r["alpha"] is None or r["beta"] is None for r in g):
        return False
    return any(all(_repeat_of(r, r0) for r in g) for r0 in g)


def run_to_run(recs, min_runs=MIN_REPEATS):
    """How far one start's long-time C_eff moves between runs that differ only in numerics (the
    tolerance, an opt-in speed-up, the Jacobian) or by a start at most REPEAT_DEG away: perturbations
    of the size of the discretisation, which an orbit sensitive to them turns into different
    long-time orbits (c50-robustness). Among the long-time cases with a C_eff at one set of physical
    parameters (numerics variants included; copies and runs with the same signature counted once),
    the largest set of starts within REPEAT_DEG of one case's start with at least min_runs
    distinct runs (default MIN_REPEATS; 2 also gives the pairs that counted_spread weighs) gives
    the sample standard deviation of their C_eff ("sd") and of their ℓ_eff ("sd_l", None unless
    every one has an ℓ_eff), "by_key": that of each of SPREAD_KEYS that every one of them has,
    "mean_by_key" their means, "values_by_key" the values and "se_by_key" each run's own standard
    error (value_se; None where a run has none), in the order of "cases". Returns {physics key:
    {"sd", "sd_l", "by_key", "mean_by_key", "values_by_key", "se_by_key", "n", "cases"}};
    parameters without such a set are absent."""
    groups = {}
    for r in recs:
        if r["copied"] or r["t0"] is None or r["t0"] < LONG_WINDOW or None in (r["alpha"], r["beta"]):
            continue
        if value_se(r["s"], "C_eff")[0] is not None:
            groups.setdefault(_physics_key(r), []).append(r)
    out = {}
    for key, g in groups.items():
        best = []
        for r0 in g:
            distinct = {}
            for r in g:
                if _repeat_of(r, r0):
                    distinct.setdefault(r["signature"] or (r["study"], r["case"]), r)
            if len(distinct) > len(best):
                best = list(distinct.values())
        if len(best) >= max(2, min_runs):
            by_key, mean_by_key, values, ses = {}, {}, {}, {}
            for k in SPREAD_KEYS:
                xs = [value_se(r["s"], k)[:2] for r in best]
                if None not in (x for x, _ in xs):
                    values[k], ses[k] = [x for x, _ in xs], [e for _, e in xs]
                    by_key[k], mean_by_key[k] = statistics.stdev(values[k]), statistics.fmean(values[k])
            out[key] = {"sd": by_key["C_eff"], "sd_l": by_key.get("l_eff"), "by_key": by_key,
                        "mean_by_key": mean_by_key, "values_by_key": values, "se_by_key": ses, "n": len(best),
                        "cases": [f"{r['study']}/{r['case']}" for r in best]}
    return out


def counted_spread(full, pair, other):
    """The run-to-run spread (a standard deviation, units of the quantity) to count at one mesh level,
    and where it comes from: full, its own from at least MIN_REPEATS runs ("own"); else the larger of
    pair, the standard deviation of its own two runs ("pair"), and other, the spread of the nearest
    level with MIN_REPEATS runs ("other"). A 2-run standard deviation is too uncertain (one degree of
    freedom) to make an error smaller than another level's, but one that is larger shows that this
    level scatters more than the borrowed spread says (the energy scheme's C = 50 at level 3: two
    starts 1° apart 0.41 apart in C_eff against level 2's spread 0.064). (None, None) without any."""
    if full is not None:
        return full, "own"
    if pair is not None and (other is None or pair > other):
        return pair, "pair"
    return (other, "other") if other is not None else (None, None)


def value_se(s, key):
    """(value, standard error, kind) of an analysis quantity: the sub-window s.e. (kind "sub"),
    else for C_eff / l_eff the block s.e. σ_blocks/√n (kind "block"), else (value, None, None)."""
    v = s.get(key)
    if v is None or not isinstance(v, (int, float)) or not math.isfinite(v):
        return None, None, None
    if key in ("dtheta_plus_rel", "dtheta_minus_rel"):           # an extreme: its own rule
        se = dev_se(s, key)
        return v, se, ("blocks" if se is not None else None)
    se = s.get(f"{key}_se")
    if isinstance(se, (int, float)) and math.isfinite(se):
        return v, se, "sub"
    if key in ("C_eff", "l_eff"):
        vals = ([b["l_eff"] for b in case_blocks(s) if isinstance(b.get("l_eff"), (int, float))]
                if key == "l_eff" else finite_block_C(case_blocks(s)))
        if len(vals) >= 2:
            return v, math.sqrt(mean_var(vals)[1] / len(vals)), "block"
    return v, None, None


def weighted_slope(points):
    """Weighted least-squares slope of y on x for points [(x, y, se)] (se > 0): (slope, se, n,
    birge), the slope's standard error scaled by birge = max(1, √(χ²/(n − 2))). None with fewer
    than 3 points or one x value."""
    pts = [(x, y, e) for x, y, e in points if e is not None and e > 0]
    if len(pts) < 3 or len({x for x, _, _ in pts}) < 2:
        return None
    w = [1.0 / (e * e) for _, _, e in pts]
    W = sum(w)
    xm = sum(wi * x for wi, (x, _, _) in zip(w, pts)) / W
    ym = sum(wi * y for wi, (_, y, _) in zip(w, pts)) / W
    sxx = sum(wi * (x - xm) ** 2 for wi, (x, _, _) in zip(w, pts))
    slope = sum(wi * (x - xm) * (y - ym) for wi, (x, y, _) in zip(w, pts)) / sxx
    chi2 = sum(wi * (y - ym - slope * (x - xm)) ** 2 for wi, (x, y, _) in zip(w, pts))
    birge = max(1.0, math.sqrt(chi2 / (len(pts) - 2))) if len(pts) > 2 else 1.0
    return slope, birge / math.sqrt(sxx), len(pts), birge


def cases_at_C(recs, C):
    """The cases at Skalak C with the default numerics (opt-in speed-ups are a numerics question,
    c50-robustness's, not the model's)."""
    return [r for r in recs if r["C"] is not None and abs(r["C"] - C) < 1e-9 * max(1.0, C)
            and not r["numerics"]]


def _names(recs, limit=8):
    names = [f"{r['study']}/{r['case']}" for r in recs]
    return ", ".join(names[:limit]) + (f" and {len(names) - limit} more" if len(names) > limit else "")


def _pm(v, se, spec=".3g"):
    return f"{v:{spec}}" if se is None else f"{v:{spec}} ± {se:.2g}"


def _z(v, se):
    return None if se in (None, 0) else v / se


# ------------------------------------------------------------------------------ the questions

def straight_tumbling(recs):
    """(answer, cases used, verdict) — each question function returns this, verdict a hashable
    summary to compare across C, None when not decided. Does the straight capsule (K = 0) end in in-plane tumbling from every start, how fast does
    C_b → 1 (per Ca), does p_z change sign (straight-perturbed)?"""
    st = [r for r in recs if r["K"] == 0 and r["t1"] is not None and r["t1"] >= 1000.0]
    if not st:
        return "not decided: no straight (K = 0) case run to γ̇t ≥ 1000", [], None
    tumbling = [r for r in st if r["cls"] == "tumbling"]
    parts = [f"in-plane tumbling at the end in {len(tumbling)} of {len(st)} cases"
             + ("" if len(tumbling) == len(st) else
                " (others: " + ", ".join(f"{r['case']} {r['cls']}" for r in st if r not in tumbling) + ")")]
    rates, cbs = [], []
    for r in sorted(st, key=lambda r: (r["Ca"] or 0.0)):
        s = r["s"]
        cb, se = s.get("C_b_mean"), s.get("C_b_mean_se")
        if cb is None:
            continue
        cbs.append(cb)
        txt = f"Ca {r['Ca']:g} ({r['study']}/{r['case']}): C_b {_pm(cb, se)}"
        tr, tse = s.get("C_b_trend"), s.get("C_b_trend_se")
        if tr is not None and r["t1"] > r["t0"]:
            rate = tr / (r["t1"] - r["t0"]) * 1000.0
            txt += f", dC_b/dt {_pm(rate, None if tse is None else tse / (r['t1'] - r['t0']) * 1000.0)} per 1000 γ̇t"
        rates.append(txt)
    near = sum(cb >= NEAR_TUMBLING_CB for cb in cbs)
    if cbs:
        parts.append(f"C_b ≥ {NEAR_TUMBLING_CB:g} (near in-plane tumbling) over the window in {near} of "
                     f"{len(cbs)} cases, C_b from {min(cbs):.3g} to {max(cbs):.3g}")
        parts.append("; ".join(rates))
    pert = [r for r in st if r["study"].startswith("straight-perturbed")]
    for r in pert:
        n = r["s"].get("pz_crossings_total", r["s"].get("pz_crossings"))
        parts.append(f"p_z sign changes in {r['study']}/{r['case']}: {n}")
    if not pert:
        parts.append("p_z sign: not decided (no straight-perturbed run)")
    # compared across C: every start tumbling?, how many near tumbling (all / some / none)
    near_class = None if not cbs else "all" if near == len(cbs) else "some" if near else "none"
    return ("; ".join(parts), st,
            ("all tumbling" if len(tumbling) == len(st) else "not all tumbling", near_class))


def early_orbits(recs):
    """Early time (γ̇t ≤ 500), curved, each curved-early orientation: its class, and whether n
    stays fixed (within N_FIXED_DEG of its start over the window)."""
    early = [r for r in recs if r["study"].startswith("curved-early")]
    if not early:
        return "not decided: no curved-early run", [], None
    cells, fixed = [], []
    for r in early:
        s = r["s"]
        cls = r["cls"] or "unclassified"
        if s.get("convergence", {}).get("state") == "still transient" or cls == "transient":
            cls += " (still changing at γ̇t 500)"
        a = s.get("n_angle_max_deg")
        if a is None:
            fixed.append(None)
            cells.append(f"{r['case']}: {cls}, n not measured (older analysis)")
        else:
            fixed.append(a <= N_FIXED_DEG)
            cells.append(f"{r['case']}: {cls}, n {'fixed' if a <= N_FIXED_DEG else 'turns'} "
                         f"(up to {a:.3g}° from its start)")
    txt = "; ".join(cells)
    return txt, early, tuple(sorted((r["case"], r["cls"], f) for r, f in zip(early, fixed)))


def _orbit_key(r):
    return (r["shape"], r["r_p"], r["K"], r["Ca"], r["level"], r["rtol"], r["bending"])


def _largest_difference(fin, sd):
    """(z, case a, case b): the largest |q_a − q_b| / √(e_a² + e_b² + 2 sd²) over the pairs of
    fin [(record, value q, se e)] from different starts; None with no such pair."""
    return max(((abs(a[1] - b[1]) / math.sqrt(a[2] ** 2 + b[2] ** 2 + 2 * sd * sd), a[0], b[0])
                for i, a in enumerate(fin) for b in fin[i + 1:]
                if (a[0]["alpha"], a[0]["beta"]) != (b[0]["alpha"], b[0]["beta"])),
               key=lambda t: t[0], default=None)


def _spread_text(rr):
    if not rr:
        return ("no start at these parameters was run more than twice with other numerics: the errors "
                "are the within-run ones only")
    both = f" (C_eff) and {rr['sd_l']:.2g} (ℓ_eff)" if rr.get("sd_l") is not None else ""
    return (f"with the run-to-run spread {rr['sd']:.2g}{both} in quadrature (s.d. over {rr['n']} "
            f"runs of one start with other numerics: {', '.join(rr['cases'][:6])}"
            + (" …" if len(rr["cases"]) > 6 else "") + ")")


def _same_orbit(g, rr):
    """Compare C_eff and ℓ_eff over the records g (one class): (same?, text) with same None when
    the C_eff's cannot be compared (fewer than two with an error, or all from one start). ℓ_eff
    enters the verdict when every record has it with an error."""
    out = []
    for key, name, sd in (("C_eff", "C_eff", (rr or {}).get("sd")), ("l_eff", "ℓ_eff", (rr or {}).get("sd_l"))):
        fin = [(r, *value_se(r["s"], key)[:2]) for r in g]
        if any(v is None or e is None for _, v, e in fin):
            out.append((name, None, None))
            continue
        out.append((name, _largest_difference(fin, sd or 0.0), fin))
    wc, wl = out[0][1], out[1][1]
    if wc is None:
        return None, None
    same = wc[0] <= Z_SIGNIFICANT and (wl is None or wl[0] <= Z_SIGNIFICANT)
    parts = [f"{name}: " + ", ".join(f"{r['case']} {_pm(v, e)}" for r, v, e in fin)
             + f"; largest difference {w[0]:.1f}σ, {w[1]['case']} vs {w[2]['case']}"
             for name, w, fin in out if w is not None]
    if wl is None:
        parts.append("ℓ_eff not compared (without an error in some cases)")
    return same, "; ".join(parts)


def long_time_orbits(recs):
    """Long time: do different initial orientations reach the same orbit (C_eff and ℓ_eff equal
    within their errors)? Each value's error is its sub-window (or block) standard error and, where
    the parameters have one, run_to_run's spread in quadrature: two starts differ only beyond what
    repeated runs of one start differ by. Orbits of different classes are not the same orbit; the
    cases of the most common class are then compared among themselves too. A group whose starts all
    lie within REPEAT_DEG of one of them (one_start) is one start's repeats: their own spread would
    make the comparison circular, so they are compared on their within-run errors alone, said to be
    one start, and given no verdict."""
    lng = [r for r in recs if (r["K"] or 0) > 0 and not r["numerics"] and r["t0"] is not None
           and r["t0"] >= LONG_WINDOW]
    groups = {}
    for r in lng:
        groups.setdefault(_orbit_key(r), []).append(r)
    groups = {k: g for k, g in groups.items() if len({(r["alpha"], r["beta"]) for r in g}) >= 2}
    if not groups:
        return "not decided: no capsule run from two or more orientations with a long-time window", [], None
    texts, used, verdicts = [], [], []
    for key, g in groups.items():
        used += g
        rr = next((r["run_to_run"] for r in g if r.get("run_to_run")), None)
        classes = sorted({r["cls"] or "?" for r in g})
        desc = f"K {key[2]:g}, Ca {key[3]:g}, level {key[4]}, rtol {key[5]:g}: "
        if one_start(g):
            # every start within REPEAT_DEG: these are one start's repeats, whose own scatter is the
            # run-to-run spread; compared on their within-run errors alone (classes first), they say
            # whether that start reaches one orbit or several, not whether different orientations do
            head = desc + (f"one start only ({len(g)} runs within {REPEAT_DEG:g}° of one of them: "
                           "repeats, not different orientations); ")
            if len(classes) > 1:
                texts.append(head + "they reach more than one orbit: the classes differ (" + ", ".join(
                    f"{r['case']} {r['cls']}" for r in g) + ")")
                continue
            same, detail = _same_orbit(g, None)
            texts.append(head + "on their within-run errors alone "
                         + ("not compared: C_eff without an error in some" if detail is None else
                            ("they reach one orbit" if same else "they reach more than one orbit")
                            + f" ({detail})"))
            continue
        if len(classes) > 1:
            text = desc + "no: the classes differ (" + ", ".join(
                f"{r['case']} {r['cls']}" + ("" if v is None else f" C_eff {_pm(v, e)}")
                for r in g for v, e, _ in [value_se(r["s"], "C_eff")]) + ")"
            # within the most common class: the same comparison as for one class
            top = max(classes, key=lambda c: sum(r["cls"] == c for r in g))
            same, detail = _same_orbit([r for r in g if r["cls"] == top
                                        and value_se(r["s"], "C_eff")[1] is not None], rr)
            if detail is not None:
                text += (f"; among the {top} ones {'they agree' if same else 'they differ'} ({detail}), "
                         f"{_spread_text(rr)}")
            texts.append(text)
            verdicts.append((key, "no"))
            continue
        same, detail = _same_orbit(g, rr)
        if detail is None:
            texts.append(desc + f"not decided: C_eff without an error in some of {len(g)} cases "
                                f"(all {classes[0]})")
            continue
        verdicts.append((key, "yes" if same else "no"))
        texts.append(desc + ("yes" if same else "no") + f" ({detail}; {_spread_text(rr)}; "
                     f"windows from γ̇t {min(r['t0'] for r in g):g})")
    return "; ".join(texts), used, (tuple(v for _, v in verdicts) or None)


def drift(recs):
    """Is there a drift of the centre of mass in y (gradient) or z (vorticity) at long times?"""
    tested = [r for r in recs if r["t0"] is not None and r["t0"] >= LONG_WINDOW
              and r["s"].get("com_y_drift_se") is not None]
    if not tested:
        old = [r for r in recs if r["t0"] is not None and r["t0"] >= LONG_WINDOW]
        return ("not decided: " + (f"the {len(old)} long-time {'analysis predates' if len(old) == 1 else 'analyses predate'} "
                                   "the drift test" if old else "no long-time run")), [], None
    parts, verdict = [], []
    for ax in ("y", "z"):
        sig = [r for r in tested if r["s"].get(f"com_{ax}_drift_significant")]
        verdict.append(f"{ax} {'drift' if sig else 'none'}")
        # the fastest of the significant drifts, else of all: |v|, not |v|/σ (a symmetric
        # capsule's round-off drift of 1e-9 c γ̇ can be hundreds of its tiny σ)
        big = max(sig or tested, key=lambda r: abs(r["s"][f"com_{ax}_drift"] or 0.0))
        v, se = big["s"][f"com_{ax}_drift"], big["s"][f"com_{ax}_drift_se"]
        parts.append(f"{ax}: significant drift in {len(sig)} of {len(tested)} cases"
                     + (f" ({_names(sig, 4)})" if sig else "")
                     + f"; {'fastest significant' if sig else 'largest'} |v_{ax}| = {v:.2g} ± {se:.2g} c γ̇ "
                       f"({big['study']}/{big['case']})")
    return "; ".join(parts), tested, tuple(verdict)


def map_cases(recs):
    return [r for r in recs if r["study"].startswith("sweep") and (r["K"] or 0) > 0]


JEFFERY_CLASSES = ("kayaking", "log-rolling", "tumbling")


def _line_slopes(m, value, axis, fixed):
    """[(fixed value, slope, se, n, z)] of value(r) -> (v, se) along axis at each fixed value
    (weighted_slope; lines with fewer than 3 points with an error are left out)."""
    out = []
    for f in sorted({r[fixed] for r in m}):
        pts = [(r[axis],) + vse for r in m if r[fixed] == f
               for vse in [value(r)] if vse[0] is not None and vse[1] is not None]
        fit = weighted_slope(pts)
        if fit is not None:
            sl, se, n, _ = fit
            out.append((f, sl, se, n, _z(sl, se)))
    return out


def _slope_text(fixed, lines):
    return "; ".join(f"{fixed} {f:g}: {sl:+.3g} ± {se:.2g} ({z:+.1f}σ, "
                     f"{'significant' if abs(z) > Z_SIGNIFICANT else 'not significant'}, {n} cases)"
                     for f, sl, se, n, z in lines)


def slopes(recs, quantity="C_eff", label="C_eff", classes=JEFFERY_CLASSES):
    """The sign and significance of d(quantity)/dCa at fixed K and d/dK at fixed Ca over the map,
    from the cases whose orbit class is in classes (the Jeffery-type orbits: only their C_eff and
    ℓ_eff are Jeffery constants). For C_eff / ℓ_eff the plane-crossing cases' folded fits get
    their own slopes, marked as such and left out of the verdict."""
    m = [r for r in map_cases(recs) if r["cls"] in classes]
    folded = [r for r in map_cases(recs) if r["cls"] not in classes
              and value_or_folded(r["s"], quantity)[2]] if quantity in ("C_eff", "l_eff") else []
    if not m and not folded:
        return "not decided: no Ca × K map case with a Jeffery-type orbit", [], None
    texts, verdict = [], []
    for axis, fixed in (("Ca", "K"), ("K", "Ca")):
        lines = _line_slopes(m, lambda r: value_se(r["s"], quantity)[:2], axis, fixed)
        verdict += [(axis, f, "+" if z > Z_SIGNIFICANT else "−" if z < -Z_SIGNIFICANT else "0")
                    for f, _, _, _, z in lines]
        text = f"d{label}/d{axis} at fixed {fixed}: " + (
            _slope_text(fixed, lines) if lines else
            f"not decided (no line at fixed {fixed} with 3 or more {'/'.join(classes)} cases with an error)")
        fl = _line_slopes(folded, lambda r: value_or_folded(r["s"], quantity)[:2], axis, fixed)
        if fl:
            text += (f" (folded fits of the plane-crossing and transient cases, not Jeffery "
                     f"constants: {_slope_text(fixed, fl)})")
        texts.append(text)
    return "; ".join(texts), m + folded, (tuple(verdict) or None)


def deviations(recs):
    """Δθ⁺/θ̄ and Δθ⁻/θ̄: their range over the map and whether they depend on Ca and K."""
    m = [r for r in map_cases(recs) if r["s"].get("dtheta_plus_rel") is not None]
    if not m:
        return "not decided: no Ca × K map case with Δθ±", [], None
    parts = []
    for key, name in (("dtheta_plus_rel", "Δθ⁺/θ̄"), ("dtheta_minus_rel", "Δθ⁻/θ̄")):
        vals = [r["s"][key] for r in m if r["s"].get(key) is not None]
        parts.append(f"{name} from {min(vals):.3g} to {max(vals):.3g} over {len(vals)} cases")
    # Δθ± come from θ̄(φ) unfolded, defined for a plane-crossing orbit too (physics.md)
    dep, _, verdict = slopes(recs, "dtheta_plus_rel", "(Δθ⁺/θ̄)",
                             classes=JEFFERY_CLASSES + ("plane-crossing", "transient"))
    parts.append(dep)
    return "; ".join(parts), m, verdict



def value_or_folded(s, key="C_eff"):
    """(value, s.e., folded?) of a quantity (value_se); for C_eff / l_eff of an orbit without a
    Jeffery constant (plane-crossing), the folded value, marked folded."""
    v, e, _ = value_se(s, key)
    if v is not None or key not in ("C_eff", "l_eff"):
        return v, e, False
    v, e, _ = value_se(s, f"{key}_folded")
    return v, e, v is not None


def _mesh_key(r):
    return (r["study"], r["shape"], r["r_p"], r["K"], r["Ca"], r["C"], r["alpha"], r["beta"],
            r["rtol"], r["t0"], r["t1"], r["bending"])


def mesh_pairs(recs):
    """The level comparisons of mesh_convergence: per group of cases alike in everything but the
    mesh level (same study, capsule, membrane, start, tolerance and window), (group key, the records
    by level, [comparison of each finer level with the coarsest]). A comparison is a dict: lo, hi
    (records), v_lo, e_lo, v_hi, e_hi (C_eff or its folded fit, and s.e.), folded_lo, folded_hi,
    pct (100 (v_hi − v_lo)/v_lo), and, when both have an error, se (the difference's error: both
    s.e. and each level's run-to-run spread in quadrature), z (the difference over se), sd_lo, sd_hi
    (the spreads used, counted_spread: a level without MIN_REPEATS runs taken to scatter as the
    other one does, or as its own two runs do where that is more), src_lo, src_hi (their sources:
    "own", "pair", "other" or None) and converged (|z| ≤ Z_SIGNIFICANT)."""
    groups = {}
    for r in recs:
        if r["level"] is not None:
            groups.setdefault(_mesh_key(r), []).append(r)
    out = []
    for k, g in groups.items():
        if len({r["level"] for r in g}) < 2:
            continue
        g = sorted(g, key=lambda r: r["level"])
        vals = [(r, *value_or_folded(r["s"])) for r in g]
        lo, v_lo, e_lo, f_lo = vals[0]
        comps = []
        for hi, v_hi, e_hi, f_hi in vals[1:]:
            if v_hi is None or v_lo is None:
                continue
            c = {"lo": lo, "hi": hi, "v_lo": v_lo, "e_lo": e_lo, "v_hi": v_hi, "e_hi": e_hi,
                 "folded_lo": f_lo, "folded_hi": f_hi, "pct": 100.0 * (v_hi - v_lo) / v_lo}
            if e_hi is not None and e_lo is not None:
                full = [(r.get("run_to_run") or {}).get("sd") for r in (lo, hi)]
                pair = [(r.get("run_pair") or {}).get("sd") for r in (lo, hi)]
                (sd_lo, src_lo), (sd_hi, src_hi) = (counted_spread(full[0], pair[0], full[1]),
                                                    counted_spread(full[1], pair[1], full[0]))
                c["se"] = math.sqrt(e_hi ** 2 + e_lo ** 2 + (sd_lo or 0.0) ** 2 + (sd_hi or 0.0) ** 2)
                c["z"] = (v_hi - v_lo) / c["se"] if c["se"] else math.copysign(math.inf, v_hi - v_lo)
                c.update(sd_lo=sd_lo, sd_hi=sd_hi, src_lo=src_lo, src_hi=src_hi,
                         converged=abs(c["z"]) <= Z_SIGNIFICANT)
            comps.append(c)
        out.append((k, g, vals, comps))
    return out


def mesh_convergence(recs):
    """Is the level-2 answer converged? Pairs of cases alike in everything but the mesh level
    (mesh_pairs): C_eff at each level, the difference in standard errors and in per cent of the
    level-2 value. The standard errors include the run-to-run spread (run_to_run) where the
    parameters have one: a level that moves a start's orbit by less than its repeats differ shows
    no mesh effect. Agreeing within the errors is not being converged: each comparison also says
    whether the change plus 2σ of it is within 5 % of the finer level's value (the ladder's verdict
    rule, comparisons/study/verdict.py)."""
    from .ladder import REL_TOL, Z_RESOLVED          # ladder imports this module
    pairs = mesh_pairs(recs)
    means, means_used = _ensemble_text(recs)
    if not pairs and not means:
        return "not decided: no case run at two mesh levels", [], None
    texts, used, verdicts = [], list(means_used), []
    for k, g, vals, comps in pairs:
        used += g
        parts = [f"level {r['level']} ({r['case']}, {r['cls']}): C_eff {_pm(v, e)}" + (" folded" if f else "")
                 for r, v, e, f in vals if v is not None]
        for c in comps:
            lo, hi = c["lo"]["level"], c["hi"]["level"]
            if "z" not in c:
                parts.append(f"level {hi} − {lo}: {c['pct']:+.0f} % (no error)")
                continue
            verdicts.append((k[0], k[3], hi, "converged" if c["converged"] else "not converged"))
            spread = _spread_pair_text(c, lo, hi)
            # within its errors is not within 5 %: the change plus 2σ of it must be (verdict.py)
            band = abs(c["v_hi"] - c["v_lo"]) + Z_RESOLVED * c["se"]
            five = (f"within {REL_TOL:.0%}: shown" if band <= REL_TOL * abs(c["v_hi"]) else
                    f"within {REL_TOL:.0%}: not shown (change + {Z_RESOLVED:g}σ = "
                    f"{100 * band / abs(c['v_hi']):.0f} % of level {hi}'s)")
            parts.append(f"level {hi} − {lo}: {c['pct']:+.0f} % ({c['z']:+.1f}σ{spread}: level {lo} "
                         f"{'agrees within its errors' if c['converged'] else 'is not converged'}; {five})")
        texts.append(f"{k[0]}, K {k[3]:g}, Ca {k[4]:g}, {k[11]} bending, window {k[9]:g}–{k[10]:g}: "
                     + "; ".join(parts))
    if means:
        texts.append(means)
    used = list({id(r): r for r in used}.values())       # each case once
    return "; ".join(texts), used, (tuple(verdicts) or None)


def _run_spreads(recs):
    """{physics_key: run_to_run entry} of the records' repeats (pairs included)."""
    out = {}
    for r in recs:
        e = r.get("run_to_run") or r.get("run_pair")
        if e:
            out[_physics_key(r)] = e
    return out


def _mean_change(c):
    """One level change of a repeats' mean (ensemble.level_changes) as text."""
    (ma, sa, na), (mb, sb, nb) = c["a"], c["b"]
    return (f"level {c['hi']} {_pm(mb, sb / math.sqrt(nb))} [{nb} runs] against {_pm(ma, sa / math.sqrt(na))} "
            f"[{na} runs] at level {c['lo']}, {100 * c['d'] / ma:+.0f} %, t {c['t']:+.1f} (ν {c['nu']:.1f}), "
            f"p {c['p']:.2g}")


def _ensemble_text(recs):
    """The mesh row's comparison of the means over repeats of one start (comparisons/study/ensemble.py:
    Welch's test) for C_eff, and the records it rests on; ("", []) without repeats at two levels."""
    from .ensemble import P_SHOWN, level_changes, orbit_changes     # ensemble imports this module
    spreads = _run_spreads(recs)
    changes = level_changes(spreads)
    if not changes:
        return "", []
    names = {f"{r['study']}/{r['case']}": r for r in recs}
    used, parts = [], []
    for c in changes:
        used += [names[n] for n in c["cases_lo"] + c["cases_hi"] if n in names]
        C, shape, r_p, K, Ca, bending = c["model"]
        parts.append(f"K {K:g}, Ca {Ca:g}, {bending} bending: {_mean_change(c)}: "
                     + ("the mesh moves the mean long-time orbit (change shown)" if c["p"] < P_SHOWN else
                        "no change of the mean shown"))
    orbits = [f"K {c['model'][3]:g}, Ca {c['model'][4]:g}, {c['model'][5]} bending, orbit {c['orbit']}: "
              + _orbit_change(c) for c in orbit_changes(spreads)]
    return ("means over repeats of one start (Welch's test, ladder report): " + "; ".join(parts)
            + ("; where a level's repeats reached different orbits (the ladder report's gap rule), per "
               "orbit: " + "; ".join(orbits) if orbits else "")), used


def _orbit_change(c):
    """One entry of ensemble.orbit_changes as text: the orbit's level change, or where it was found
    at one level only."""
    from .ensemble import P_SHOWN                    # ensemble imports this module
    if "only" in c:
        m, sd, n = c["a"]
        return (f"found at level {c['only']} only (no other level's repeats of that start reached it), "
                f"C_eff {m:.3g}" + (f" ± {sd / math.sqrt(n):.2g}" if sd else "") + f" [{n} run{'s' if n > 1 else ''}]")
    return _mean_change(c) + (": change shown" if c["p"] < P_SHOWN else ": no change shown")


def _spread_pair_text(c, lo, hi):
    """", with the run-to-run spread …" of one mesh comparison c (mesh_pairs), naming the source
    of each level's spread (counted_spread); "" without one."""
    if c["src_lo"] == "own" and c["src_hi"] == "other":
        return f", with the run-to-run spread {c['sd_lo']:.2g} (level {lo}), taken alike at level {hi}"
    if c["src_hi"] == "own" and c["src_lo"] == "other":
        return f", with the run-to-run spread {c['sd_hi']:.2g} (level {hi}), taken alike at level {lo}"
    source = {"own": "", "pair": ", its two runs", "other": ", the other level's"}
    parts = [f"{sd:.2g} (level {lv}{source[src]})"
             for sd, src, lv in ((c["sd_lo"], c["src_lo"], lo), (c["sd_hi"], c["src_hi"], hi)) if sd is not None]
    return ", with the run-to-run spread " + " and ".join(parts) if parts else ""


def _model_key(r):
    """The model a case computes, apart from the mesh and the start: capsule, membrane, bending."""
    return (r["shape"], r["r_p"], r["K"], r["Ca"], r["C"], r["bending"])


def level2_caveats(recs):
    """Where the mesh comparison says level 2 is not converged: {model key (_model_key): the text
    to put beside every level-2 answer of that model — the finer level's C_eff beside level 2's,
    and the cases compared}; also where the mean C_eff over repeats of one start changes from level
    2 to 3 (Welch's p < ensemble.P_SHOWN). Models whose level 2 agrees with the finer level, or that
    were not compared, are absent."""
    out = {}
    for _, _, _, comps in mesh_pairs(recs):
        for c in comps:
            if c.get("converged", True) or c["lo"]["level"] != 2:
                continue
            lo, hi = c["lo"], c["hi"]
            fold = lambda f: " folded" if f else ""            # noqa: E731
            out.setdefault(_model_key(lo), []).append(
                f"level {hi['level']} gives C_eff {_pm(c['v_hi'], c['e_hi'])}{fold(c['folded_hi'])} "
                f"({hi['study']}/{hi['case']}) against {_pm(c['v_lo'], c['e_lo'])}{fold(c['folded_lo'])} "
                f"at level 2 ({lo['study']}/{lo['case']}), {c['pct']:+.0f} %, {c['z']:+.1f}σ")
    from .ensemble import P_SHOWN, level_changes, orbit_changes     # ensemble imports this module
    spreads = _run_spreads(recs)
    for c in level_changes(spreads):
        if c["lo"] == 2 and c["p"] < P_SHOWN:
            C, shape, r_p, K, Ca, bending = c["model"]
            out.setdefault((shape, r_p, K, Ca, C, bending), []).append(
                f"the mean C_eff over repeats of one start moves: {_mean_change(c)}")
    for c in orbit_changes(spreads):
        # per orbit: one that moves from level 2, or a level-2 orbit no finer level reached
        if c.get("lo") == 2 and c["p"] < P_SHOWN or c.get("only") == 2:
            C, shape, r_p, K, Ca, bending = c["model"]
            out.setdefault((shape, r_p, K, Ca, C, bending), []).append(
                f"per orbit (gap rule), orbit {c['orbit']} {_orbit_change(c)}")
    return {k: "; ".join(v) for k, v in out.items()}


def caveat_text(used, caveats):
    """The sentence added to an answer resting on level-2 cases of a model whose level 2 is not
    converged (level2_caveats), or "" when none of `used` is one."""
    hit = {}
    for r in used:
        k = _model_key(r)
        if r["level"] == 2 and k in caveats:
            hit.setdefault(k, []).append(r)
    return "".join(
        f" — level 2 is not converged for K {k[2]:g}, Ca {k[3]:g}, {k[5]} bending (mesh row): "
        f"{caveats[k]}; this answer's level-2 cases there: {_names(rs, 4)}"
        for k, rs in hit.items())


QUESTIONS = (
    ("Straight capsule (K = 0): in-plane tumbling from every start? How fast C_b → 1? p_z sign "
     "changes?", straight_tumbling),
    ("Early time (γ̇t ≤ 500), curved: the orbit class of each curved-early orientation", early_orbits),
    ("Long time: do different initial orientations reach the same orbit?", long_time_orbits),
    ("Centre-of-mass drift in y (gradient) or z (vorticity) at long times", drift),
    ("C_eff against Ca at fixed K and against K at fixed Ca: sign and significance of each slope",
     slopes),
    ("ℓ_eff against Ca and K", lambda recs: slopes(recs, "l_eff", "ℓ_eff")),
    ("Δθ⁺/θ̄ and Δθ⁻/θ̄ over the map: range, dependence on Ca and K", deviations),
    ("Mesh: is the level-2 answer converged (the same case at levels 2 and 3)?", mesh_convergence),
)


def findings_lines(entries, C_values=C_VALUES):
    """Markdown lines of the Findings section from entries [(study, rows, doc)]."""
    recs = case_records(entries)
    L = ["## Findings", "",
         "Generated from the analysis files below (comparisons/study/findings.py); regenerate with "
         "`capsule study report`. ± is a standard error: the sub-window one where the case's analysis "
         "has it, else σ_blocks/√n over its convergence blocks (\"block s.e.\"); slopes are weighted "
         "fits, their error scaled by √(χ²/dof) when the points scatter beyond their errors; "
         f"\"significant\" means beyond {Z_SIGNIFICANT:g} standard errors. Discretisation error is not "
         "in these ±: the last row compares mesh levels where a case was run at two (and says whether the "
         "change plus 2σ of it is within 5 %: agreeing within wide errors is not being converged; the "
         "ladder's report gives this verdict for every quantity), and where it finds "
         "level 2 not converged, every answer resting on level-2 cases of that model says so and "
         "gives the finer level's C_eff beside level 2's. The long-time and "
         "mesh rows add, where one start was run at least 3 times with other numerics, the s.d. of "
         "those runs' C_eff (the run-to-run spread) to each C_eff's error.", "",
         "| question | " + " | ".join(f"C = {C:g}" for C in C_values) + " |",
         "|---" * (len(C_values) + 1) + "|"]
    verdicts = []
    caveats = [level2_caveats(cases_at_C(recs, C)) for C in C_values]
    for q, fn in QUESTIONS:
        cells, row = [], []
        for C, cav in zip(C_values, caveats):
            ans, used, verdict = fn(cases_at_C(recs, C))
            note = "" if fn is mesh_convergence else caveat_text(used, cav)
            cells.append((ans + note).replace("|", "/") + (f" — cases: {_names(used)}" if used else ""))
            row.append(verdict)
        L.append(f"| {q} | " + " | ".join(cells) + " |")
        verdicts.append((q, row))
    changes, same = [], []
    for q, row in verdicts:
        decided = [(C, v) for C, v in zip(C_values, row) if v is not None]
        if len(decided) >= 2:
            (changes if len({v for _, v in decided}) > 1 else same).append(
                f"{q.split(':')[0].split('?')[0]} (C = {', '.join(f'{C:g}' for C, _ in decided)})")
    L += ["", "![C_eff and ℓ_eff against Ca, lines by K, per C](figures/findings_vs_Ca.png)", "",
          "![C_eff and ℓ_eff against K, lines by Ca, per C](figures/findings_vs_K.png)", "",
          "Which answers change with C, among the rows decided for two or more C: "
          + ("; ".join(changes) if changes else "none") + ". Alike: " + ("; ".join(same) if same else "none")
          + ". The other rows are decided for at most one C.", ""]
    return L
