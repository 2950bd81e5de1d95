"""The orbit analysis of one trajectory: everything analysis.json holds (README, "Analysis").

    analyze(traj, window, n_bins, l_ref) → {"summary": analysis.json dict, "series": arrays for figures}

It combines observables.py (angles, periods, C_b, Δθ±, centre of mass), jeffery_fit.py
(θ̄(φ) and C_eff, ℓ_eff), orbit_class.py (the class of the orbit, which decides whether C_eff is a
Jeffery constant) and uncertainty.py (standard errors from batch means over whole periods, the
C_b trend, the drift test). Units: time 1/γ̇, lengths c, velocities c γ̇, angles radians.
"""
import numpy as np

from ..theory import jeffery as J
from . import orbit_class as OC
from . import uncertainty as U
from .jeffery_fit import N_BINS, fit_effective_orbit, mean_orbit
from .observables import (C_b_per_period, check_window, com_motion, deviations_at_pi, n_excursion,
                          first_nonfinite, fold_theta, hemisphere_fraction, jeffery_angles,
                          level_crossings, orbit_constant_series, sign_changes, tumbling_periods)


# ------------------------------------------------------------------ run metadata

def run_metadata(attrs):
    """Shape, r_p, K, level, Ca, C, law and κ̂_B of the run, from the trajectory's resolved
    configuration (attrs["config"], read by bim_capsule.io.config.loads_config).

    A missing or unreadable configuration gives {} (no error: the analysis does not need it).
    """
    from bim_capsule.io.config import loads_config
    text = attrs.get("config") if isinstance(attrs, dict) else None
    if not text:
        return {}
    try:
        cfg = loads_config(text)
    except (ValueError, TypeError, AttributeError):
        return {}
    c, m = cfg.capsule, cfg.membrane
    return {"shape": c.shape, "r_p": 1.0 if c.shape == "sphere" else c.r_p, "K": c.K, "level": c.level,
            "Ca": cfg.Ca, "C": m.C, "law": m.law, "kappa_b": m.kappa_b}


def reference_l(meta):
    """Jeffery's ℓ of the rigid rest shape when it is a spheroid (ℓ = r_p, K = 0), else None."""
    if meta.get("shape") in ("prolate", "sphere") and float(meta.get("K", 0.0)) == 0.0 \
            and "r_p" in meta:
        return float(meta["r_p"])
    return None


# ------------------------------------------------------------------ the whole analysis

def _finite(v):
    """JSON-safe scalar: numpy → python, non-finite → None."""
    if v is None:
        return None
    if isinstance(v, (bool, np.bool_)):
        return bool(v)
    if isinstance(v, (int, np.integer)):
        return int(v)
    v = float(v)
    return v if np.isfinite(v) else None


def _json(v):
    """JSON-safe value: dicts and lists recursively, arrays to lists, scalars by _finite."""
    if isinstance(v, dict):
        return {k: _json(x) for k, x in v.items()}
    if isinstance(v, (list, tuple, np.ndarray)):
        return [_json(x) for x in v]
    if isinstance(v, str):
        return v
    return _finite(v)


def check_finite(traj):
    """ValueError naming the first output time where t, p, n, com, volume or area is NaN or inf."""
    names = [k for k in ("p", "n", "com", "volume", "area") if k in traj]
    bad = first_nonfinite(traj["t"], {k: traj[k] for k in names})
    if bad is not None:
        name, i, ti = bad
        raise ValueError(f"the trajectory holds NaN or inf: {name} first at γ̇t = {ti:.6g} (output "
                         f"sample {i}); the run went bad there — analyse a window that ends before "
                         "it (--window) or rerun with a smaller step")


SUB_WINDOW_METHOD = ("batch means over whole tumbling periods (φ advancing 2π, cut at φ ≡ 0): "
                     "each batch covers every φ bin equally, so its θ̄(φ) fit is unbiased, and holds "
                     "at least 2τ periods (τ: integrated autocorrelation time of the per-period C_b) "
                     "so that successive batches are nearly independent; standard error = sample "
                     "standard deviation of the batch values / √(number of batches)")


def _sub_windows(t, theta_fit, theta_dev, phi, C_t, edges, k, l_guess, n_bins, do_fit):
    """Per batch [a, b] (whole periods): C_eff, ℓ_eff (fit of folded θ), Δθ±/θ̄ (θ_dev), the mean
    period (b − a)/k, the time-average of C_b, its mid-time. Returns a list of dicts."""
    rows = []
    for a, b in edges:
        m = (t >= a) & (t <= b)
        row = {"t0": a, "t1": b, "t_mid": 0.5 * (a + b), "period": (b - a) / k,
               "C_b": float(C_b_per_period(t, C_t, [a, b])[1][0]),
               "C_eff": None, "l_eff": None}
        if do_fit:
            o = mean_orbit(theta_fit[m], phi[m], n_bins)
            f = fit_effective_orbit(o["phi"], o["theta_bar"], l_guess=l_guess,
                                    sample_phi=o["sample_phi"], sample_bin=o["sample_bin"])
            if f["success"]:
                row.update(C_eff=f["C_eff"], l_eff=f["l_eff"])
        d = deviations_at_pi(t[m], theta_dev[m], phi[m])
        row.update(dtheta_plus_rel=d["dtheta_plus_rel"], dtheta_minus_rel=d["dtheta_minus_rel"])
        rows.append(row)
    return rows


def analyze(traj, window=None, n_bins=N_BINS, l_ref=None, sub_windows=True):
    """Orbit analysis of a trajectory dictionary (bim_capsule.io.trajectory.read_trajectory).

    window : (t0, t1) in 1/γ̇ for the quantities averaged over a window (θ̄(φ), the fit, Δθ±,
             periods, C_b, centre of mass, p_z crossings); None → the whole span.
    n_bins : φ bins of θ̄(φ) over [0, 2π).
    l_ref  : Jeffery ℓ to compare φ(t) with (default: r_p of a straight spheroid, from the config).
    sub_windows : compute the batch-means standard errors (False: skip them, e.g. for blocks).

    Returns {"summary": JSON-ready dict (analysis.json), "series": arrays for the figures}.
    C(t) uses ℓ_eff when the fit succeeded, else ℓ from the mean period, else l_ref, else 1.
    NaN or inf anywhere in the trajectory: ValueError naming the first bad time.
    """
    t = np.asarray(traj["t"], dtype=float)
    if t.ndim != 1 or len(t) < 2:
        raise ValueError("trajectory t must be an increasing series of at least 2 times")
    check_finite(traj)
    if np.any(np.diff(t) <= 0):
        raise ValueError("trajectory t must be an increasing series of at least 2 times")
    t0, t1 = check_window(t, window)
    w = (t >= t0) & (t <= t1)
    if w.sum() < 2:
        raise ValueError(f"window ({t0}, {t1}) holds fewer than 2 output samples")
    p = np.asarray(traj["p"], dtype=float)
    n = np.asarray(traj["n"], dtype=float)
    com = np.asarray(traj["com"], dtype=float)
    meta = run_metadata(traj.get("attrs", {}))
    if l_ref is None:
        l_ref = reference_l(meta)

    theta, phi = jeffery_angles(p)
    theta_f = fold_theta(theta)
    tw, thw, phw, pzw = t[w], theta_f[w], phi[w], p[w, 2]

    tc, periods = tumbling_periods(tw, phw)
    period_mean = float(periods.mean()) if len(periods) else None
    half = np.diff(level_crossings(tw, phw, 0.0, np.pi)[0])        # φ advancing by π
    period_half = float(2.0 * half.mean()) if len(half) else None
    T_l = period_mean or period_half
    l_period = float(J.l_from_period(T_l)) if T_l and T_l >= 4 * np.pi else None

    # the orbit class from p(t) (orbit_class.py): decides what C_eff, Δθ± mean here
    phi_adv = float(phw.max() - phw.min())
    n_cross = sign_changes(pzw, OC.PZ_TOL)
    geometry, reason = OC.classify_geometry(float(thw.max()), float(np.abs(pzw).max()), n_cross,
                                            phi_adv, l_period, meta.get("shape"))
    has_orbit = geometry != "no orbit" and phi_adv >= OC.MIN_PHI_ADVANCE
    one_hemisphere = geometry in OC.ONE_HEMISPHERE
    theta_dev = theta_f if one_hemisphere or not has_orbit else theta    # physics.md: never fold a crossing orbit

    orbit = mean_orbit(thw, phw, n_bins)
    orbit_unfolded = mean_orbit(theta[w], phw, n_bins)
    if has_orbit:
        fit = fit_effective_orbit(orbit["phi"], orbit["theta_bar"], l_guess=l_ref,
                                  sample_phi=orbit["sample_phi"], sample_bin=orbit["sample_bin"])
    else:
        fit = {"C_eff": None, "l_eff": None, "C_eff_err": None, "l_eff_err": None, "rms": None,
               "n": int(len(orbit["phi"])), "success": False, "tumbling": False,
               "message": f"no fit: no orbit ({reason})"}
    status = OC.c_eff_status(geometry if has_orbit else "no orbit", fit["tumbling"])
    dev = deviations_at_pi(tw, theta_dev[w], phw)
    dev_f = deviations_at_pi(tw, thw, phw)
    # ℓ used for C(t): the fit, else the one of the mean period, else the rigid one, else 1
    l_C = next(v for v in (fit["l_eff"] if fit["success"] else None, l_period, l_ref, 1.0) if v)
    C_t = orbit_constant_series(theta_f, phi, l_C)
    tc_all = tumbling_periods(t, phi)[0]
    cb_t0, cb = C_b_per_period(t, C_t, tc_all)
    in_w = (cb_t0 >= t0) & (tc_all[1:] <= t1) if len(cb) else np.zeros(0, bool)
    cy, cz = com_motion(tw, com[w, 1], tc), com_motion(tw, com[w, 2], tc)
    L = float(t1 - t0)
    dy, dz = (U.drift_test(c["period_t"], c["period_y"], L) for c in (cy, cz))

    # sub-windows: batch means over whole periods (uncertainty.py)
    edges, k, tau = U.period_batches(tc, cb[in_w] if len(cb) else None)
    rows = (_sub_windows(tw, thw, theta_dev[w], phw, C_t[w], edges, k, fit["l_eff"] or l_ref,
                         n_bins, has_orbit and fit["success"]) if sub_windows and edges else [])
    col = lambda key: [r[key] for r in rows]
    se = {key: U.mean_se(col(key)) for key in ("C_eff", "l_eff", "period", "C_b",
                                               "dtheta_plus_rel", "dtheta_minus_rel")}
    slope, slope_se, n_tr = U.linear_trend(col("t_mid"), col("C_b")) if rows else (None, None, 0)
    trend = {"change": None if slope is None else slope * L, "n": n_tr,
             "se": None if slope_se is None else slope_se * L,
             "z": None if slope_se is None else (slope / slope_se if slope_se > 0 else
                                                 (0.0 if slope == 0 else np.inf))}
    trend["significant"] = OC.trend_significant(trend) if slope_se is not None else None
    cls, cls_reason = OC.apply_trend(geometry, reason, trend)

    (sd_p, sd_m), dev_nb = U.extreme_spread(dev["t_pi"], dev["theta_pi"], t0, t1)
    tb = dev["theta_bar_pi"]
    dev_se = tuple(None if (sd is None or not tb) else sd / tb for sd in (sd_p, sd_m))

    jeffery = status in ("jeffery", "infinite")
    C_j = fit["C_eff"] if jeffery else None
    C_se, C_n = (se["C_eff"][1], se["C_eff"][2]) if fit["C_eff"] is not None else (None, 0)
    l_se, l_n = (se["l_eff"][1], se["l_eff"][2]) if fit["l_eff"] is not None else (None, 0)
    C_b_fit = (fit["C_eff"] / (1 + fit["C_eff"])) if fit["C_eff"] is not None \
        else (1.0 if fit["tumbling"] else None)
    C_b_se = C_se / (1 + fit["C_eff"]) ** 2 if C_se is not None else None       # dC_b/dC = 1/(1 + C)²
    vol, area = np.asarray(traj["volume"], float), np.asarray(traj["area"], float)
    up, _ = hemisphere_fraction(tw, pzw)
    s = {
        "window": [float(t0), float(t1)],
        "t_span": [float(t[0]), float(t[-1])],
        "n_samples": int(w.sum()),
        "orbit_class": cls, "orbit_class_reason": cls_reason, "orbit_geometry": geometry,
        "orbit_class_thresholds": OC.thresholds(), "C_eff_status": status,
        "C_eff": C_j, "C_eff_err": fit["C_eff_err"] if jeffery else None,
        "l_eff": fit["l_eff"] if jeffery else None, "l_eff_err": fit["l_eff_err"] if jeffery else None,
        "C_eff_fit_se": fit["C_eff_err"] if jeffery else None,
        "l_eff_fit_se": fit["l_eff_err"] if jeffery else None,
        "C_eff_se": C_se if jeffery else None, "C_eff_n_sub": C_n if jeffery else 0,
        "l_eff_se": l_se if jeffery else None, "l_eff_n_sub": l_n if jeffery else 0,
        "C_b_eff": C_b_fit if jeffery else None, "C_b_eff_se": C_b_se if jeffery else None,
        "C_eff_folded": fit["C_eff"], "l_eff_folded": fit["l_eff"],
        "C_eff_folded_fit_se": fit["C_eff_err"], "l_eff_folded_fit_se": fit["l_eff_err"],
        "C_eff_folded_se": C_se, "C_eff_folded_n_sub": C_n,
        "l_eff_folded_se": l_se, "l_eff_folded_n_sub": l_n, "C_b_eff_folded": C_b_fit,
        "fit_rms": fit["rms"], "fit_bins": fit["n"], "fit_success": fit["success"],
        "fit_tumbling": fit["tumbling"],
        "fit_message": fit["message"], "n_bins": int(n_bins),
        "theta_folded_for_deviations": bool(theta_dev is theta_f),
        "theta_bar_pi": dev["theta_bar_pi"],
        "dtheta_plus": dev["dtheta_plus"], "dtheta_minus": dev["dtheta_minus"],
        "dtheta_plus_rel": dev["dtheta_plus_rel"], "dtheta_minus_rel": dev["dtheta_minus_rel"],
        # Δθ± are window extremes: their ± is the spread of block extremes (extreme_spread), not a
        # sub-window standard error; the sub-window mean is kept, labelled, as a different quantity
        "dtheta_plus_rel_se": dev_se[0], "dtheta_minus_rel_se": dev_se[1],
        "dtheta_rel_n_blocks": dev_nb, "dtheta_rel_se_method": U.DEV_SE_METHOD,
        "dtheta_plus_rel_sub_mean": se["dtheta_plus_rel"][0],
        "dtheta_minus_rel_sub_mean": se["dtheta_minus_rel"][0],
        "theta_bar_pi_folded": dev_f["theta_bar_pi"],
        "dtheta_plus_rel_folded": dev_f["dtheta_plus_rel"], "dtheta_minus_rel_folded": dev_f["dtheta_minus_rel"],
        "n_pi_passages": int(len(dev["theta_pi"])),
        "mean_orbit_unfolded": {"phi": orbit_unfolded["phi"], "theta_bar": orbit_unfolded["theta_bar"]},
        "hemisphere_fraction": {"upper": up, "lower": 1.0 - up},
        "pz_crossings_tol": n_cross, "pz_crossing_rate": n_cross / L,
        "pz_crossings_per_period": (n_cross / (L / T_l)) if T_l else None,
        "phi_advance": phi_adv,
        "period_mean": period_mean,
        "period_mean_se": se["period"][1] if period_mean is not None else None,
        "period_mean_n_sub": se["period"][2],
        "period_std": float(periods.std(ddof=1)) if len(periods) > 1 else None,
        "periods": [float(v) for v in periods],
        "n_periods": int(len(periods)),
        "period_half_turns": period_half, "n_half_turns": int(len(half)),
        "l_period": l_period,
        "l_for_C": float(l_C),
        "C_b_mean": float(cb[in_w].mean()) if in_w.any() else None,     # periods inside window
        "C_b_mean_se": se["C_b"][1] if in_w.any() else None, "C_b_mean_n_sub": se["C_b"][2],
        "C_b_periods": [[float(a), float(b)] for a, b in zip(cb_t0, cb)],
        "C_b_trend": trend["change"], "C_b_trend_se": trend["se"], "C_b_trend_z": trend["z"],
        "C_b_trend_z_critical": OC.trend_critical(trend["n"]),
        "C_b_trend_n_sub": trend["n"], "C_b_trend_significant": trend["significant"],
        "sub_windows": {"method": SUB_WINDOW_METHOD, "n": len(rows), "periods_per_batch": k,
                        "tau_periods": tau, "rows": rows},
        "com_y_drift": cy["drift"], "com_z_drift": cz["drift"],
        "com_y_drift_se": dy["se"], "com_z_drift_se": dz["se"],
        "com_y_drift_z": dy["z"], "com_z_drift_z": dz["z"],
        "com_y_drift_significant": dy["significant"], "com_z_drift_significant": dz["significant"],
        "com_drift_n_periods": dy["n"],
        "com_y_drift_z_critical": dy["z_critical"], "com_z_drift_z_critical": dz["z_critical"],
        "com_y_drift_rho_upper": dy["rho_upper"], "com_z_drift_rho_upper": dz["rho_upper"],
        "com_drift_test": (f"slope through the period means; standard error from their scatter about "
                           f"the line, inflated by the AR(1) factor at the 90 % upper bound of the "
                           f"lag-1 autocorrelation; drift when |v|/s.e. exceeds Student's t at "
                           f"p = {U.DRIFT_P:g} (two-sided) with the effective number of periods less 2 "
                           f"(at least {U.DRIFT_N_SIGMA:g}) and |v|·window > {U.DRIFT_FLOOR:g} c; "
                           f"untested with < 4 periods"),
        "com_y_displacement": cy["displacement"], "com_z_displacement": cz["displacement"],
        "com_y_amplitude": cy["amplitude"], "com_z_amplitude": cz["amplitude"],
        "com_y_mean": cy["mean"], "com_z_mean": cz["mean"],
        **n_excursion(n[w]),
        "pz_crossings": sign_changes(p[w, 2]),
        "pz_crossings_total": sign_changes(p[:, 2]),
        "volume_change_max": float(np.max(np.abs(vol / vol[0] - 1.0))),
        "area_change_max": float(np.max(np.abs(area / area[0] - 1.0))),
        "l_ref": l_ref,
        "jeffery_period_ref": float(J.period(l_ref)) if l_ref else None,
        "run": meta,
    }
    s = _json(s)
    series = {"t": t, "p": p, "n": n, "com": com, "theta": theta, "theta_folded": theta_f,
              "phi": phi, "C": C_t, "window_mask": w, "orbit": orbit, "fit": fit, "dev": dev,
              "orbit_unfolded": orbit_unfolded, "crossings": tc, "C_b_t0": cb_t0, "C_b": cb,
              "l_ref": l_ref}
    return {"summary": s, "series": series}
