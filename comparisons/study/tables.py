"""Markdown text of analysed cases: number formatting, the centre-of-mass drift, observations of one
case, and the summary, sensitivity and convergence tables of a study."""
import math

from .case_analysis import case_metadata
from .state import case_wall_s

DRIFT_SIGNIFICANT = 0.01                # the old rule (before drift tests): |v| · window above this (c)
TREND_SIGNIFICANT = 0.02                # change of C_b per period over the window above this: drifting

SE_NOTE = ("± is the standard error from the scatter of independent sub-windows (batch means over "
           "whole tumbling periods), [n] their number — not the fit's own standard error, which "
           "analysis.json keeps as C_eff_fit_se. A value without ± has no sub-window error (too few "
           "periods, or an analysis made before sub-window errors: \"no s.e.\"). C_eff \"(… folded)\": "
           "the fit of folded θ of a plane-crossing orbit, not a Jeffery constant. v_y, v_z: "
           "centre-of-mass drift velocity ± its standard error from the period-to-period scatter, "
           "with |v|/σ; \"drift\" when above 3.")


def fmt(v, spec=".4g"):
    """A table cell: – for None, yes/no for a bool, a number in spec, else str(v)."""
    if v is None:
        return "–"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, (int, float)):
        return format(v, spec)
    return str(v)


def fmt_pm(v, err, spec=".4g"):
    """A table cell "v ± err" (err to 2 digits; – for None)."""
    if v is None:
        return "–"
    return f"{v:{spec}} ± {err:.2g}" if err is not None else f"{v:{spec}}"


def fmt_se(v, se, n=None, spec=".4g"):
    """A table cell "v ± se [n]" for a sub-window standard error (se to 2 digits; – for None)."""
    if v is None:
        return "–"
    if se is None:
        return f"{v:{spec}}"
    return f"{v:{spec}} ± {se:.2g}" + (f" [{n}]" if n else "")


def has_sub_windows(s):
    """True for an analysis with sub-window standard errors (made after issue 15)."""
    return "C_eff_status" in (s or {})


def c_eff_cell(s, key="C_eff"):
    """C_eff (key "C_eff") or ℓ_eff ("l_eff") as a cell, by what the value is: ± sub-window error;
    ∞ for in-plane tumbling; "(v folded)" for a plane-crossing orbit; "n/a" for no orbit; an old
    analysis: the value and "(no s.e.)"."""
    if not has_sub_windows(s):
        if key == "C_eff" and s.get("fit_tumbling"):
            return "∞"
        return "–" if s.get(key) is None else f"{s[key]:.4g} (no s.e.)"
    st = s.get("C_eff_status")
    if st == "not applicable":
        return "n/a"
    if st == "infinite":
        return "∞" if key == "C_eff" else "–"
    if st == "folded":
        v = s.get(f"{key}_folded")
        return "–" if v is None else f"({v:.4g} folded)"
    return fmt_se(s.get(key), s.get(f"{key}_se"), s.get(f"{key}_n_sub"))


def rel_dev_cell(s, key):
    """Δθ±/θ̄ (key dtheta_plus_rel / dtheta_minus_rel) ± the spread of its block extremes
    [n blocks] (uncertainty.extreme_spread); "(no s.e.)" for an analysis made before that, whose
    "_se" was a sub-window error of a different quantity (see dev_se)."""
    v = s.get(key)
    if v is None:
        return "–"
    se = dev_se(s, key)
    if se is None:
        return f"{v:.3g} (no s.e.)"
    return f"{v:.3g} ± {se:.2g} [{s.get('dtheta_rel_n_blocks')} blocks]"


def dev_se(s, key):
    """The uncertainty of Δθ±/θ̄ (key dtheta_plus_rel / dtheta_minus_rel), or None. Analyses made
    before dtheta_rel_se_method existed stored as "_se" the standard error of the mean of
    sub-window extremes (one or two φ = π passages each), which is not the window's extreme's: it
    is ignored."""
    if not (s or {}).get("dtheta_rel_se_method"):
        return None
    se = s.get(f"{key}_se")
    return se if isinstance(se, (int, float)) and math.isfinite(se) else None


UNTESTABLE_Z = 20.0


def drift_cell(s, ax):
    """v ± σ (|v|/σ) of the centre-of-mass drift along ax ("y" or "z"), c γ̇; "untested" without σ."""
    v, se = s.get(f"com_{ax}_drift"), s.get(f"com_{ax}_drift_se")
    if v is None:
        return "–"
    if se is None:
        return f"{v:.2g} (untested)"
    z = abs(v) / se if se > 0 else math.inf
    zc = s.get(f"com_{ax}_drift_z_critical")
    # Student's t threshold; above ~20σ (n_eff − 2 < 1.5 degrees of freedom: the period means are
    # so correlated that fewer than ~3.5 of them are independent) no drift can be shown
    test = ("" if zc is None or zc <= 3.05 else f"; test {zc:.1f}σ" if zc <= UNTESTABLE_Z
            else "; untestable: < 4 independent periods")
    return f"{v:.2g} ± {se:.2g} ({z:.1f}σ{test}{', drift' if s.get(f'com_{ax}_drift_significant') else ''})"


def converged_cell(s):
    """The convergence state (class-aware), or yes/no for an analysis made before it."""
    conv = (s or {}).get("convergence") or {}
    return conv.get("state") or fmt(conv.get("converged"))


def orbit_cell(s):
    """The orbit class (orbit_class, or the old orbit_type)."""
    return (s or {}).get("orbit_class") or (s or {}).get("orbit_type") or "–"


def result_cells(s):
    """The result cells of a case: orbit, C_eff, ℓ_eff, Δθ⁺/θ̄, Δθ⁻/θ̄, v_y, v_z, converged."""
    return [orbit_cell(s), c_eff_cell(s, "C_eff"), c_eff_cell(s, "l_eff"),
            rel_dev_cell(s, "dtheta_plus_rel"), rel_dev_cell(s, "dtheta_minus_rel"),
            drift_cell(s, "y"), drift_cell(s, "z"), converged_cell(s)]


RESULT_HEAD = "orbit | C_eff | ℓ_eff | Δθ⁺/θ̄ | Δθ⁻/θ̄ | v_y (c γ̇) | v_z (c γ̇) | converged"


def fmt_wall(sec):
    """Wall time as text: s, min or h."""
    if sec is None:
        return "–"
    return f"{sec:.0f} s" if sec < 120 else (f"{sec / 60:.0f} min" if sec < 7200 else f"{sec / 3600:.1f} h")


def total_wall_s(rows):
    """Simulation wall time (s) of a study's cases, extensions included (case.json's wall_s_total)."""
    return sum((case_wall_s(info) or 0.0) for _, _, info in rows)


def _deg(rad):
    return "–" if rad is None else f"{math.degrees(rad):.4g}°"


def _cb_trend(s):
    """(first, last, change) of C_b per tumbling period inside the window, or None."""
    w = s.get("window") or [None, None]
    per = [(a, b) for a, b in (s.get("C_b_periods") or []) if a is not None and b is not None
           and w[0] is not None and w[0] - 1e-9 <= a <= w[1]]
    if len(per) < 2:
        return None
    return per[0][1], per[-1][1], per[-1][1] - per[0][1], len(per)


def _drift_text(s):
    w = s.get("window")
    L = (w[1] - w[0]) if w else None
    parts = []
    for ax in ("y", "z"):
        v, se = s.get(f"com_{ax}_drift"), s.get(f"com_{ax}_drift_se")
        if v is None or L is None:
            continue
        if se is None:
            parts.append(f"v_{ax} = {v:.3g} c γ̇ (untested: no standard error; {v * L:+.3g} c over the window)")
            continue
        verdict = "drift" if s.get(f"com_{ax}_drift_significant") else "no drift resolved"
        zc = s.get(f"com_{ax}_drift_z_critical")
        parts.append(f"v_{ax} = {v:.3g} ± {se:.2g} c γ̇ ({verdict}, |v|/σ = "
                     f"{abs(v) / se if se > 0 else math.inf:.2g}"
                     + (f" against {zc:.2g}" if zc is not None else "")
                     + f"; {v * L:+.3g} ± {se * L:.2g} c over the window)")
    return "; ".join(parts) if parts else "–"


def drift_summary(s):
    """'none' or 'y', 'z', 'y, z': the axes along which the centre-of-mass drift exceeds 3 standard
    errors (com_*_drift_significant); '–' when untested (no standard error, or an old analysis)."""
    flags = {ax: s.get(f"com_{ax}_drift_significant") for ax in ("y", "z")}
    if all(f is None for f in flags.values()):
        return "–"
    axes = [ax for ax, f in flags.items() if f]
    return ", ".join(axes) if axes else "none"


def observations(s):
    """Sentences of what a case's analysis shows (every number from the summary s)."""
    out = []
    status = s.get("case_status") or s.get("run_status")
    out.append(f"Run: {status}, γ̇t = {fmt(s['t_span'][0], 'g')} … {fmt(s['t_span'][1], 'g')}, "
               f"largest volume change {fmt(s.get('volume_change_max'), '.2e')}, area change "
               f"{fmt(s.get('area_change_max'), '.2e')}." + (f" {s['window_note']}." if s.get("window_note") else ""))
    ot = orbit_cell(s)
    out.append(f"Orbit over γ̇t ∈ [{s['window'][0]:g}, {s['window'][1]:g}]: **{ot}**"
               + (f" ({s['orbit_class_reason']})" if s.get("orbit_class_reason") else "") + f"; {_fit_text(s)}; "
               f"folded θ from {_deg(s.get('theta_min'))} to {_deg(s.get('theta_max'))}, mean "
               f"{_deg(s.get('theta_mean'))}.")
    if s.get("hemisphere_fraction"):
        hf = s["hemisphere_fraction"]
        out.append(f"Hemispheres: p_z > 0 for {fmt(hf.get('upper'), '.3g')} of the time, p_z < 0 for "
                   f"{fmt(hf.get('lower'), '.3g')}; p_z crosses the shear plane {fmt(s.get('pz_crossings_tol'))} "
                   f"times ({fmt(s.get('pz_crossing_rate'), '.3g')} per 1/γ̇, "
                   f"{fmt(s.get('pz_crossings_per_period'), '.3g')} per period).")
    if s.get("n_pi_passages"):
        fold = ("θ unfolded (p crosses the plane)" if s.get("theta_folded_for_deviations") is False
                else "θ folded onto [0, π/2]")
        out.append(f"At φ = π ({s['n_pi_passages']} passages, {fold}): θ̄ = {_deg(s.get('theta_bar_pi'))}, "
                   f"Δθ⁺/θ̄ = {rel_dev_cell(s, 'dtheta_plus_rel')}, Δθ⁻/θ̄ = {rel_dev_cell(s, 'dtheta_minus_rel')}"
                   + (f" (folded θ would give Δθ⁺/θ̄ = {fmt(s.get('dtheta_plus_rel_folded'), '.3g')}, "
                      f"Δθ⁻/θ̄ = {fmt(s.get('dtheta_minus_rel_folded'), '.3g')})"
                      if s.get("theta_folded_for_deviations") is False else "")
                   + (f"; sub-window means {fmt(s.get('dtheta_plus_rel_sub_mean'), '.3g')}, "
                      f"{fmt(s.get('dtheta_minus_rel_sub_mean'), '.3g')} (an extreme grows with the window)"
                      if s.get("dtheta_plus_rel_sub_mean") is not None else "") + ".")
    if s.get("period_mean") is not None:
        jp = s.get("jeffery_period_ref")
        per = (fmt_se(s["period_mean"], s.get("period_mean_se"), s.get("period_mean_n_sub"))
               + f" (period-to-period σ {fmt(s.get('period_std'), '.2g')})" if has_sub_windows(s) else
               f"{fmt(s['period_mean'])} (period-to-period σ {fmt(s.get('period_std'), '.2g')}; no s.e.)")
        out.append(f"Tumbling period {per} over "
                   f"{s['n_periods']} periods (Jeffery ℓ from it: {fmt(s.get('l_period'))})"
                   + (f"; rigid Jeffery period for ℓ = r_p = {fmt(s.get('l_ref'))}: {fmt(jp)} "
                      f"(ratio {s['period_mean'] / jp:.4g})" if jp else "") + ".")
    tr = _cb_trend(s)
    if tr:
        a, b, d, n = tr
        trend = ("steady" if abs(d) <= TREND_SIGNIFICANT else
                 "moving towards tumbling (C_b → 1)" if d > 0 else "moving towards log-rolling (C_b → 0)")
        out.append(f"Stability: C_b per period goes from {a:.4g} to {b:.4g} over {n} periods in the window: {trend}."
                   + (f" Mean C_b {fmt_se(s.get('C_b_mean'), s.get('C_b_mean_se'), s.get('C_b_mean_n_sub'))};"
                      f" its linear trend across the sub-windows {fmt_se(s.get('C_b_trend'), s.get('C_b_trend_se'), s.get('C_b_trend_n_sub'), '+.3g')}"
                      f" ({'significant' if s.get('C_b_trend_significant') else 'not significant'})."
                      if has_sub_windows(s) else ""))
    if not s.get("hemisphere_fraction"):
        out.append(f"p_z changes sign {s.get('pz_crossings')} times in the window ({s.get('pz_crossings_total')} in "
                   f"the run); |p_z| ≤ {fmt(s.get('pz_abs_max'), '.3g')} in the window.")
    out.append(f"Centre of mass: {_drift_text(s)}; oscillation amplitude y {fmt(s.get('com_y_amplitude'), '.3g')}, "
               f"z {fmt(s.get('com_z_amplitude'), '.3g')} c.")
    conv = s.get("convergence") or {}
    if conv.get("blocks"):
        cs = ", ".join(fmt(b.get("C_eff")) if not b.get("fit_tumbling") else "∞" for b in conv["blocks"])
        out.append(f"Convergence: C_eff over {len(conv['blocks'])} successive blocks: {cs}; {conv.get('verdict')}.")
    return out


def _fit_text(s):
    """The orbit constants as a sentence, by what they are (C_eff_status)."""
    if not has_sub_windows(s):                  # an analysis made before sub-window errors
        if s.get("fit_success"):
            return (f"C_eff = {c_eff_cell(s)}, ℓ_eff = {c_eff_cell(s, 'l_eff')} (fit standard errors "
                    f"{fmt(s.get('C_eff_err'), '.2g')}, {fmt(s.get('l_eff_err'), '.2g')} only), C_b,eff = {fmt(s.get('C_b_eff'))}")
        return "C_eff = ∞ (in-plane tumbling, θ̄ ≈ π/2)" if s.get("fit_tumbling") else \
            f"no Jeffery fit ({s.get('fit_message')})"
    st = s["C_eff_status"]
    fit_se = f"fit's own standard errors {fmt(s.get('C_eff_folded_fit_se'), '.2g')}, {fmt(s.get('l_eff_folded_fit_se'), '.2g')}"
    if st == "not applicable":
        return "C_eff, ℓ_eff not applicable (no orbit)"
    if st == "infinite":
        return "C_eff = ∞ (in-plane tumbling, θ̄ ≈ π/2)"
    if st == "folded":
        return (f"C_eff not applicable (not a Jeffery orbit); the fit of folded θ gives "
                f"{fmt_se(s.get('C_eff_folded'), s.get('C_eff_folded_se'), s.get('C_eff_folded_n_sub'))}, "
                f"ℓ {fmt_se(s.get('l_eff_folded'), s.get('l_eff_folded_se'), s.get('l_eff_folded_n_sub'))} ({fit_se})")
    return (f"C_eff = {c_eff_cell(s)}, ℓ_eff = {c_eff_cell(s, 'l_eff')} (sub-window standard errors; {fit_se}), "
            f"C_b,eff = {fmt_se(s.get('C_b_eff'), s.get('C_b_eff_se'))}")


def _case_params(c, s):
    if s:
        return s
    return case_metadata("", c.name, c.label, c.run_config)


def pending_status(name, info, progress=None):
    """Status text of a case without an analysis: its case.json status, else how far an unfinished
    run got (progress: {case name: text}, study_progress), else "not run"."""
    return (info or {}).get("status") or (progress or {}).get(name) or "not run"


def summary_table(rows, progress=None):
    """Markdown table of a study's cases (parameters and results); progress: {case name: status
    text} for cases not run to the end (study_progress)."""
    head = (SE_NOTE + "\n\n| case | r_p | K | Ca | α | β | level | C | γ̇t | status | " + RESULT_HEAD
            + " | wall |\n" + "|---" * 19 + "|\n")
    lines = []
    for c, s, info in rows:
        p = _case_params(c, s)
        wall = case_wall_s(info)
        if s is None:
            lines.append(f"| {c.name} | {fmt(p['r_p'])} | {fmt(p['K'])} | {fmt(p['Ca'])} | "
                         f"{_deg(p['alpha'])} | {_deg(p['beta'])} | {p['level']} | {fmt(p['C'])} | "
                         f"{fmt(p['t_end'], 'g')} | {pending_status(c.name, info, progress)} |"
                         + " – |" * 8 + f" {fmt_wall(wall)} |")
            continue
        lines.append(f"| {c.name} | {fmt(s['r_p'])} | {fmt(s['K'])} | {fmt(s['Ca'])} | "
                     f"{_deg(s['alpha'])} | {_deg(s['beta'])} | {s['level']} | {fmt(s['C'])} | "
                     f"{fmt(s['t_span'][1], 'g')} | {s.get('case_status') or s.get('run_status')} | "
                     + " | ".join(result_cells(s)) + f" | {fmt_wall(wall)} |")
    return head + "\n".join(lines) + "\n"


def case_blocks(s):
    """The convergence blocks of a case's analysis (a dict or None); [] when there are none."""
    return ((s or {}).get("convergence") or {}).get("blocks") or []


def sensitivity_table(rows, reference):
    """Markdown table of each case's C_eff and ℓ_eff against the reference case's, with each
    case's block scatter of C_eff and the change in C_eff over its uncertainty (block_change_z).
    Where either orbit crosses the plane, the changes compare the folded fits, marked "(folded)"."""
    from .findings import value_or_folded          # findings imports this module
    ref = next((s for c, s, _ in rows if c.name == reference), None)
    ref_blocks = case_blocks(ref)
    head = (f"| case | what changes | C_eff | ΔC_eff/C_eff({reference}) | C_eff block σ/mean | "
            f"ΔC_eff/σ_Δ | ℓ_eff | Δℓ_eff/ℓ_eff({reference}) | orbit |\n"
            "|---|---|---|---|---|---|---|---|---|\n")
    lines = []
    for c, s, _ in rows:
        what = c.label or ", ".join(f"{k} = {v}" for k, v in c.overrides.items()) or "(reference)"
        if s is None:
            lines.append(f"| {c.name} | {what} | not run | – | – | – | – | – | – |")
            continue
        def rel(k):
            (v, _, fa), (v0, _, fb) = value_or_folded(s, k), value_or_folded(ref or {}, k)
            if v is None or v0 in (None, 0) or s is ref:
                return "–"
            return f"{(v - v0) / v0:+.3g}" + (" (folded)" if fa or fb else "")
        blocks = case_blocks(s)
        z = None if ref is None or s is ref else change_z(s, blocks, ref, ref_blocks)
        lines.append(f"| {c.name} | {what} | {c_eff_cell(s)} | {rel('C_eff')} | "
                     f"{fmt(block_scatter(blocks), '.2g')} | {z if isinstance(z, str) else fmt(z, '+.2g')} | "
                     f"{c_eff_cell(s, 'l_eff')} | {rel('l_eff')} | {orbit_cell(s)} |")
    note = ("C_eff ± its sub-window standard error [number of sub-windows]. σ/mean is the scatter of "
            "C_eff over the case's blocks (block_scatter). ΔC_eff/σ_Δ is the change of C_eff over its "
            "standard error: √(σ_C² + σ_C,ref²) from the two cases' sub-window errors, or, for an analysis "
            "without them, √((σ² + σ_ref²)/n) for n blocks of standard deviations σ, σ_ref "
            "(block_change_z): below about 2 the change is within the orbit's own wander over the window.")
    return note + "\n\n" + head + "\n".join(lines) + "\n"


def change_z(s, blocks, ref, ref_blocks):
    """(C − C_ref)/√(σ_C² + σ_ref²) from both cases' sub-window standard errors (C_eff_se) when
    both have them, else block_change_z from the blocks' wander. Where either has no Jeffery
    C_eff (a plane-crossing orbit), its folded fit and s.e. stand in and the result is the text
    "+z (folded)"."""
    from .findings import value_or_folded
    (C, a, fa), (C_ref, b, fb) = value_or_folded(s), value_or_folded(ref)
    if C is not None and C_ref is not None and a is not None and b is not None:
        se = math.sqrt(a * a + b * b)
        if se == 0:
            return None
        z = (C - C_ref) / se
        return f"{z:+.2g} (folded)" if fa or fb else z
    return block_change_z(s.get("C_eff"), blocks, ref.get("C_eff"), ref_blocks)


def block_change_z(C, blocks, C_ref, ref_blocks):
    """(C − C_ref) / √((σ² + σ_ref²)/n): the change of the window's C_eff against its reference,
    over the standard error that the wander of the finite block C_eff implies (σ: the blocks'
    sample standard deviations; n: the smaller block count). None when a value is missing, when
    either case has fewer than 2 finite blocks, or when both are exactly steady (σ = σ_ref = 0)."""
    a, b = finite_block_C(blocks), finite_block_C(ref_blocks)
    if C is None or C_ref is None or len(a) < 2 or len(b) < 2:
        return None
    se = math.sqrt((mean_var(a)[1] + mean_var(b)[1]) / min(len(a), len(b)))
    return None if se == 0 else (C - C_ref) / se


def convergence_table(rows):
    """Markdown table: C_eff and ℓ_eff over the successive blocks of each case's window."""
    out = []
    for c, s, _ in rows:
        conv = (s or {}).get("convergence") or {}
        if not conv.get("blocks"):
            continue
        cells = "; ".join(f"[{b['t0']:g}, {b['t1']:g}]: "
                          + ("∞" if b.get("fit_tumbling") else
                             f"({fmt(b['C_eff_folded'])} folded)" if b.get("C_eff") is None and b.get("C_eff_folded") is not None
                             else f"{fmt(b.get('C_eff'))} / {fmt(b.get('l_eff'))}")
                          for b in conv["blocks"])
        out.append(f"| {c.name} | {cells} | {fmt(conv.get('rel_change_C'), '.3g')} | "
                   f"{fmt(conv.get('rel_change_l'), '.3g')} | {fmt(block_scatter(conv['blocks']), '.2g')} | "
                   f"{fmt(block_trend(conv['blocks']), '+.2g')} | "
                   f"{conv.get('verdict')} |")
    if not out:
        return ""
    return ("| case | C_eff / ℓ_eff per block (γ̇t) | ΔC/C last two | Δℓ/ℓ last two | C_eff scatter σ/mean, all blocks "
            "| C_eff trend over the window, Δ/mean | verdict |\n"
            "|---|---|---|---|---|---|---|\n" + "\n".join(out) + "\n")


def finite_block_C(blocks):
    """The blocks' finite fitted C_eff (tumbling and failed blocks left out)."""
    return [b["C_eff"] for b in blocks
            if not b.get("fit_tumbling") and isinstance(b.get("C_eff"), (int, float)) and math.isfinite(b["C_eff"])]


def block_trend(blocks):
    """Linear trend of the finite block C_eff over the window: least-squares slope per block times
    (blocks − 1), divided by the mean (None if fewer than 3 blocks). A steady drift of the orbit
    (C_eff rising block after block) shows here; a wandering one mostly in block_scatter."""
    vals = finite_block_C(blocks)
    n = len(vals)
    if n < 3:
        return None
    xm, ym = (n - 1) / 2.0, sum(vals) / n
    slope = sum((i - xm) * (v - ym) for i, v in enumerate(vals)) / sum((i - xm) ** 2 for i in range(n))
    return slope * (n - 1) / ym


def block_scatter(blocks):
    """Sample standard deviation / mean of the finite C_eff of the blocks (None if fewer than 2):
    a check on the last-two-blocks rule when the block values wander."""
    vals = finite_block_C(blocks)
    if len(vals) < 2:
        return None
    mean, var = mean_var(vals)
    return math.sqrt(var) / mean


def mean_var(vals):
    """Mean and sample variance (ddof 1) of at least two values."""
    mean = sum(vals) / len(vals)
    return mean, sum((v - mean) ** 2 for v in vals) / (len(vals) - 1)


def map_table(rows, x_key, group_key, quantity):
    """Markdown matrix of one result over a two-axis study: one row per value of group_key, one
    column per value of x_key (e.g. K against Ca). quantity is "C_eff" or "l_eff". Cells: the
    fitted value, "∞" for in-plane tumbling, "–" when not run or not fitted, a trailing "*" when
    the case's convergence check failed."""
    cells, xs, gs = {}, set(), set()
    for c, s, _ in rows:
        p = _case_params(c, s)
        x, g = p.get(x_key.split(".")[1]), p.get(group_key.split(".")[1])
        xs.add(x)
        gs.add(g)
        if s is None:
            continue
        if s.get("fit_tumbling"):
            v = "∞"
        elif s.get("fit_success") and s.get(quantity) is not None:
            v = fmt(s[quantity], ".3g")
        elif s.get("C_eff_status") == "folded":
            v = "crossing"
        else:
            continue
        cells[(g, x)] = v + ("" if (s.get("convergence") or {}).get("converged") in (True, None) else "*")
    xs, gs = sorted(xs), sorted(gs)
    xn, gn = x_key.split(".")[1], group_key.split(".")[1]
    head = f"| {gn} \\ {xn} | " + " | ".join(fmt(x, "g") for x in xs) + " |\n" + "|---" * (len(xs) + 1) + "|\n"
    return head + "\n".join(f"| {fmt(g, 'g')} | " + " | ".join(cells.get((g, x), "–") for x in xs) + " |"
                            for g in gs) + "\n"
