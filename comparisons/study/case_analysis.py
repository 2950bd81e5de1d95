"""Analysis of one case: the orbit type, the class-aware convergence of the window (with C_eff and
ℓ_eff over blocks of it), the case's metadata, and analysis.json (analyze_case)."""
from dataclasses import asdict
import json
import math
import os

from bim_capsule.io.atomic import write_json_atomic

from .spec import AnalysisSpec

ORBIT_TUMBLING_CB = 0.95                # C_b = C/(1 + C) at or above: tumbling
ORBIT_LOGROLL_CB = 0.05                 # at or below: log-rolling


def classify_orbit(s):
    """The orbit type of an analysis summary: its data-decided orbit_class (analysis/orbit_class.py)
    when it has one; for an analysis made before orbit classes, the old rule from the fitted C_b:

    C_b,eff = C_eff/(1 + C_eff) ≥ 0.95: tumbling, ≤ 0.05: log-rolling, else kayaking; without a
    fit, from the window's mean folded θ (≥ 80°: tumbling, ≤ 10°: log-rolling). Undetermined
    when the window holds less than one half-turn of φ (and θ is not near the vorticity axis).
    """
    if s.get("orbit_class"):
        return s["orbit_class"]
    th = s.get("theta_mean")
    if th is not None and th <= math.radians(10):
        return "log-rolling"
    if (s.get("n_half_turns") or 0) < 1 and (s.get("n_periods") or 0) < 1:
        return "undetermined"
    if s.get("fit_tumbling"):
        return "tumbling"
    cb = s.get("C_b_eff")
    if cb is not None and s.get("fit_success"):
        return "tumbling" if cb >= ORBIT_TUMBLING_CB else ("log-rolling" if cb <= ORBIT_LOGROLL_CB else "kayaking")
    if th is None:
        return "undetermined"
    return "tumbling" if th >= math.radians(80) else "kayaking"


def _rel_change(a, b):
    if a is None or b is None:
        return None
    scale = max(abs(a), abs(b))
    return 0.0 if scale == 0 else abs(a - b) / scale


MIN_SUB_CONVERGED = 4                   # fewer sub-windows: the trend and scatter are not tested


def _last_two_blocks(rows, tol):
    """The old rule, kept as information: (agree, ΔC/C, Δℓ/ℓ) of the last two blocks' fits."""
    p, q = rows[-2], rows[-1]
    if p["fit_tumbling"] and q["fit_tumbling"]:
        return True, None, None
    if p.get("C_eff") is None or q.get("C_eff") is None:
        return False, None, None
    dC, dl = _rel_change(p["C_eff"], q["C_eff"]), _rel_change(p["l_eff"], q["l_eff"])
    need_l = min(p["C_b_eff"] or 0, q["C_b_eff"] or 0) >= ORBIT_LOGROLL_CB
    return bool(dC <= tol and (dl <= tol or not need_l)), dC, dl


def convergence_verdict(s, tol):
    """Class-aware convergence of a window's analysis summary s (analysis/summary.analyze).

    no orbit             → converged None ("not applicable"), or False when φ turns less than once
    transient            → False, "still transient" (the sub-window C_b trend is significant)
    < MIN_SUB_CONVERGED sub-windows → False (trend and scatter untested)
    tumbling             → True, "converged tumbling"
    kayaking/log-rolling → True when the relative standard error of C_eff from the sub-window
                           scatter is ≤ tol (and that of ℓ_eff, unless C_b,eff < 0.05)
    plane-crossing       → True when the relative standard error of C_b (mean) is ≤ tol
    Returns (converged, state, verdict text, numbers behind it).
    """
    from ..analysis.orbit_class import MIN_PHI_ADVANCE
    cls, geom = s.get("orbit_class"), s.get("orbit_geometry")
    rel = lambda v, e: (abs(e / v) if v not in (None, 0) and e is not None else None)
    nums = {"orbit_class": cls, "n_sub": (s.get("sub_windows") or {}).get("n", 0),
            "C_b_trend": s.get("C_b_trend"), "C_b_trend_z": s.get("C_b_trend_z"),
            "C_eff_rel_se": rel(s.get("C_eff"), s.get("C_eff_se")),
            "l_eff_rel_se": rel(s.get("l_eff"), s.get("l_eff_se")),
            "C_b_mean_rel_se": rel(s.get("C_b_mean"), s.get("C_b_mean_se"))}
    trend = (f"C_b trend {s['C_b_trend']:+.3g} across the window ({s['C_b_trend_z']:+.3g} s.e.)"
             if s.get("C_b_trend") is not None and s.get("C_b_trend_z") is not None else "C_b trend –")
    if geom == "no orbit":
        if (s.get("phi_advance") or 0.0) < MIN_PHI_ADVANCE:
            return False, "not converged", f"not converged: {s.get('orbit_class_reason')}", nums
        return None, "not applicable", f"not applicable: no orbit ({s.get('orbit_class_reason')})", nums
    if cls == "transient":
        return False, "still transient", f"still transient: {trend}", nums
    if nums["n_sub"] < MIN_SUB_CONVERGED or s.get("C_b_trend_z") is None:
        return False, "not converged", (f"not converged: {nums['n_sub']} sub-windows < "
                                        f"{MIN_SUB_CONVERGED}, trend and scatter untested"), nums
    if geom == "tumbling":
        return True, "converged tumbling", f"converged tumbling: {trend}", nums
    if geom in ("kayaking", "log-rolling"):
        rc, rl = nums["C_eff_rel_se"], nums["l_eff_rel_se"]
        if rc is None:
            return False, "not converged", "not converged: no C_eff standard error (fit failed)", nums
        need_l = (s.get("C_b_eff") or 0.0) >= ORBIT_LOGROLL_CB
        ok = rc <= tol and (not need_l or (rl is not None and rl <= tol))
        txt = f"{trend}; σ(C_eff)/C_eff = {rc:.3g}" + (f", σ(ℓ_eff)/ℓ_eff = {fmt_num(rl)}" if need_l else "") \
            + f" over {nums['n_sub']} sub-windows (tolerance {tol:g})"
        return (True, f"converged {geom}", f"converged {geom}: {txt}", nums) if ok else \
            (False, "not converged", f"not converged: {txt}", nums)
    rb = nums["C_b_mean_rel_se"]                                   # plane-crossing
    ok = rb is not None and rb <= tol
    txt = f"{trend}; σ(C_b)/C_b = {fmt_num(rb)} over {nums['n_sub']} sub-windows (tolerance {tol:g})"
    return (True, "converged plane-crossing", f"converged plane-crossing: {txt}", nums) if ok else \
        (False, "not converged", f"not converged: {txt}", nums)


def fmt_num(v):
    return "–" if v is None else f"{v:.3g}"


def convergence(traj, window, blocks, tol, n_bins, summary=None):
    """Class-aware convergence of the window (convergence_verdict), with C_eff and ℓ_eff fitted over
    `blocks` successive equal parts of the window (γ̇t) for the table.

    summary: the window's analysis summary if already computed (else analysed here). The last two
    blocks' agreement (the rule before orbit classes) is kept as last_two_blocks_agree.
    Returns a JSON-ready dict with the blocks, the verdict and the numbers behind it.
    """
    from ..analysis.summary import analyze
    import numpy as np
    t = np.asarray(traj["t"], float)
    t0, t1 = window if window is not None else (float(t[0]), float(t[-1]))
    edges = np.linspace(t0, t1, blocks + 1)
    rows = []
    for a, b in zip(edges[:-1], edges[1:]):
        row = {"t0": float(a), "t1": float(b)}
        try:
            s = analyze(traj, window=(a, b), n_bins=n_bins, sub_windows=False)["summary"]
            row.update({k: s[k] for k in ("C_eff", "C_eff_err", "l_eff", "l_eff_err", "C_b_eff",
                                          "fit_tumbling", "fit_success", "n_periods", "orbit_class",
                                          "C_eff_folded", "C_b_mean")})
        except ValueError as e:
            row.update(C_eff=None, l_eff=None, C_b_eff=None, fit_tumbling=False,
                       fit_success=False, n_periods=0, error=str(e))
        rows.append(row)
    if summary is None:
        summary = analyze(traj, window=window, n_bins=n_bins)["summary"]
    conv, state, verdict, nums = convergence_verdict(summary, tol)
    out = {"blocks": rows, "tol": tol, "criterion":
           "class-aware: tumbling converges when its C_b trend is insignificant; kayaking and "
           f"log-rolling when, in addition, the standard error of C_eff (and ℓ_eff) from the "
           f"sub-window scatter is ≤ {tol:.0%} of it; plane-crossing when that of C_b is; "
           f"'still transient' when the C_b trend over the sub-windows is significant; at least "
           f"{MIN_SUB_CONVERGED} sub-windows",
           "converged": conv, "state": state, "verdict": verdict, "numbers": nums,
           "rel_change_C": None, "rel_change_l": None, "last_two_blocks_agree": None}
    if blocks >= 2:
        agree, dC, dl = _last_two_blocks(rows, tol)
        out.update(rel_change_C=dC, rel_change_l=dl, last_two_blocks_agree=agree)
    return out


def _angles_stats(traj, window):
    from ..analysis.observables import fold_theta, jeffery_angles, window_mask
    import numpy as np
    t = np.asarray(traj["t"], float)
    m = window_mask(t, window)
    p = np.asarray(traj["p"], float)
    th = fold_theta(jeffery_angles(p)[0])[m]
    return {"theta_mean": float(th.mean()), "theta_min": float(th.min()), "theta_max": float(th.max()),
            "pz_abs_max": float(np.abs(p[m, 2]).max())}


def case_metadata(study_name, case_name, label, cfg):
    """The case's parameters recorded in analysis.json (angles in radians)."""
    c, m, r = cfg.capsule, cfg.membrane, cfg.run
    return {"study": study_name, "case": case_name, "label": label,
            "r_p": 1.0 if c.shape == "sphere" else float(c.r_p), "K": float(c.K), "Ca": float(cfg.Ca),
            "alpha": float(cfg.initial.alpha), "beta": float(cfg.initial.beta),
            "level": int(c.level), "C": float(m.C), "shape": c.shape, "law": m.law,
            "kappa_b": float(m.kappa_b), "bending_scheme": m.bending_scheme, "scheme": r.scheme, "rtol": float(r.rtol),
            "atol": float(r.atol), "t_end": float(r.t_end)}


def analyze_case(case_dir, meta, spec: AnalysisSpec, t_end_ref, figures=True, extra=None):
    """Analyse a case folder: analysis.json = analyze_run's summary + metadata + convergence.

    meta: case_metadata(...); t_end_ref: the study's t_end of this case (window scaling).
    Returns the summary written.
    """
    from bim_capsule.io.trajectory import read_trajectory
    from ..analysis.run import analyze_run
    traj = read_trajectory(os.path.join(case_dir, "trajectory.h5"))
    t = traj["t"]
    window, note = spec.window_for(float(t[0]), float(t[-1]), meta["t_end"], t_end_ref)
    s = analyze_run(case_dir, window=window, n_bins=spec.bins, figures=figures, write=False, traj=traj)
    conv = convergence(traj, window, spec.blocks, spec.tol, spec.bins, summary=s)
    s.update(meta)
    s.update(_angles_stats(traj, window))
    s["window_requested"] = spec.describe()
    s["window_note"] = note
    s["convergence"] = conv
    s["orbit_type"] = classify_orbit(s)
    s.update(extra or {})
    write_json_atomic(os.path.join(case_dir, "analysis.json"), s)
    return s


def analysis_key(case_dir, spec, meta, figures):
    """What an analysis.json was made from (the trajectory file's mtime and size, the analysis
    spec, figures, the metadata): equal keys mean the stored analysis is up to date."""
    st = os.stat(os.path.join(case_dir, "trajectory.h5"))
    key = {"trajectory_mtime_ns": st.st_mtime_ns, "trajectory_size": st.st_size,
           "analysis": asdict(spec), "figures": bool(figures), "meta": meta}
    return json.loads(json.dumps(key))              # as it reads back from analysis.json
