"""Orbit analysis of a capsule trajectory (physics.md, "Observables").

Turns the time series of trajectory.h5 (bim_capsule.io.trajectory) into Jeffery angles, the
orbit constant C(t) and C_b per tumbling period, tumbling periods, the mean orbit θ̄(φ) over a
window, the least-squares effective orbit (C_eff, ℓ_eff), the deviations Δθ± at φ = π, the
centre-of-mass drift and oscillation in y and z, and the sign changes of p_z.

Nondimensional units throughout: time 1/γ̇, lengths c, velocities c γ̇, angles radians.
All functions are pure functions of numpy arrays; `analyze` combines them.
"""
import numpy as np

from . import jeffery as J

N_BINS = 72                      # default number of φ bins over [0, 2π) (5° each)
C_TUMBLING = 1e5                 # a fitted C above this is reported as in-plane tumbling (C = ∞)
_trapezoid = getattr(np, "trapezoid", None) or np.trapz        # numpy 2 renamed trapz


# ------------------------------------------------------------------ windows and angles

def check_window(t, window):
    """Validated window (t0, t1) within the time span of t; None → the whole span.

    Ends beyond the span by at most one output interval are clipped to it (so that a window
    ending at the run's t_end is accepted when the last output fell just short of it).
    """
    t = np.asarray(t, dtype=float)
    lo, hi = float(t[0]), float(t[-1])
    if window is None:
        return lo, hi
    try:
        t0, t1 = (float(w) for w in window)
    except (TypeError, ValueError):
        raise ValueError(f"window must be two times (t0, t1), got {window!r}")
    tol = float(np.median(np.diff(t))) if len(t) > 1 else 0.0
    tol += 1e-9 * max(1.0, abs(hi))
    if not (np.isfinite(t0) and np.isfinite(t1) and t0 < t1):
        raise ValueError(f"window must satisfy t0 < t1, got ({t0}, {t1})")
    if t0 < lo - tol or t1 > hi + tol:
        raise ValueError(f"window ({t0}, {t1}) must lie within the trajectory's time span "
                         f"[{lo}, {hi}] (units 1/γ̇)")
    return max(t0, lo), min(t1, hi)


def window_mask(t, window):
    """Boolean mask of the samples with t0 ≤ t ≤ t1 (window validated by `check_window`)."""
    t0, t1 = check_window(t, window)
    t = np.asarray(t, dtype=float)
    return (t >= t0) & (t <= t1)


def jeffery_angles(p):
    """Jeffery angles of a time series p (T, 3): θ ∈ [0, π] and φ unwrapped along time (radians)."""
    theta, phi = J.angles(p)
    return theta, np.unwrap(phi)


def fold_theta(theta):
    """θ folded onto [0, π/2]: min(θ, π − θ) (p and −p lie on the same Jeffery orbit)."""
    theta = np.asarray(theta, dtype=float)
    return np.minimum(theta, np.pi - theta)


# ------------------------------------------------------------------ crossings and periods

def level_crossings(t, phi, phi_ref=0.0, step=2.0 * np.pi):
    """Times at which the unwrapped φ(t) first rises through each level φ_ref + k·step.

    Linear interpolation between samples. Returns (times, levels); a level crossed several
    times (φ going back and forth) counts once, at its first upward crossing.
    """
    t = np.asarray(t, dtype=float)
    phi = np.asarray(phi, dtype=float)
    if step <= 0:
        raise ValueError(f"step must be > 0, got {step}")
    k = np.floor((phi - phi_ref) / step)
    times, levels = [], []
    seen = set()
    for i in np.nonzero(k[1:] > k[:-1])[0]:
        for kk in range(int(k[i]) + 1, int(k[i + 1]) + 1):
            if kk in seen:
                continue
            seen.add(kk)
            lev = phi_ref + kk * step
            s = (lev - phi[i]) / (phi[i + 1] - phi[i])
            times.append(t[i] + s * (t[i + 1] - t[i]))
            levels.append(lev)
    return np.array(times), np.array(levels)


def tumbling_periods(t, phi, phi_ref=0.0):
    """Tumbling periods from the unwrapped φ(t): successive times of φ = φ_ref + 2πk (1/γ̇).

    Returns (crossing times (K,), periods (K−1,)). The default φ_ref = 0 (p along ±y) is where
    φ moves fastest, so the crossing times are sharpest.
    """
    tc, _ = level_crossings(t, phi, phi_ref, 2.0 * np.pi)
    return tc, np.diff(tc)


def values_at_crossings(t, values, phi, phi_ref=np.pi):
    """Values (e.g. θ) linearly interpolated at the times where φ = φ_ref + 2πk. Returns (times, values)."""
    tc, _ = level_crossings(t, phi, phi_ref, 2.0 * np.pi)
    return tc, np.interp(tc, np.asarray(t, float), np.asarray(values, float))


def sign_changes(x, tol=1e-9):
    """Number of sign changes of a series: e.g. p_z crossing the x–y plane.

    Values with |x| ≤ tol count as zero and are skipped, so that round-off about an exact zero
    (a capsule that stays in the x–y plane has p_z ≈ 1e-16) is not counted as crossings.
    """
    x = np.asarray(x, dtype=float)
    s = np.sign(x)
    s = s[np.abs(x) > tol]
    return int(np.count_nonzero(s[1:] != s[:-1]))


# ------------------------------------------------------------------ orbit constants

def orbit_constant_series(theta, phi, l):
    """C(t) = |tan θ| (ℓ² cos² φ + sin² φ)^{1/2}/ℓ (Jeffery orbit constant, folded θ), C ≥ 0."""
    return J.orbit_constant(theta, phi, l)


def C_b_per_period(t, C, crossings):
    """Time average of C_b = C/(1 + C) over each interval between successive crossing times.

    Returns (start times (K−1,), mean C_b (K−1,)); trapezoidal rule on the samples in each period.
    """
    t = np.asarray(t, dtype=float)
    cb = J.C_b(np.asarray(C, dtype=float))
    starts, means = [], []
    for a, b in zip(crossings[:-1], crossings[1:]):
        m = (t > a) & (t < b)
        ts = np.concatenate([[a], t[m], [b]])
        ys = np.concatenate([[np.interp(a, t, cb)], cb[m], [np.interp(b, t, cb)]])
        starts.append(a)
        means.append(_trapezoid(ys, ts) / (b - a))
    return np.array(starts), np.array(means)


# ------------------------------------------------------------------ mean orbit and its fit

def mean_orbit(theta, phi, n_bins=N_BINS, min_count=1):
    """Mean trajectory θ̄(φ): average of θ in n_bins equal bins of φ mod 2π over [0, 2π).

    θ should already be folded (fold_theta). Returns a dict of arrays over the non-empty bins:
    "phi" (mean φ mod 2π of the samples in each bin, the abscissa), "theta_bar", "theta_std",
    "count"; "edges" (n_bins + 1) of all bins; "sample_bin" (per sample: index into the
    non-empty bins, −1 when its bin was dropped) and "sample_phi" (φ mod 2π per sample).
    """
    if not (isinstance(n_bins, (int, np.integer)) and 4 <= n_bins <= 10000):
        raise ValueError(f"n_bins must be an integer in [4, 10000], got {n_bins!r}")
    theta = np.asarray(theta, dtype=float)
    ph = np.mod(np.asarray(phi, dtype=float), 2.0 * np.pi)
    edges = np.linspace(0.0, 2.0 * np.pi, n_bins + 1)
    idx = np.clip(np.searchsorted(edges, ph, side="right") - 1, 0, n_bins - 1)
    count = np.bincount(idx, minlength=n_bins)
    s_phi = np.bincount(idx, ph, minlength=n_bins)
    s_th = np.bincount(idx, theta, minlength=n_bins)
    s_th2 = np.bincount(idx, theta * theta, minlength=n_bins)
    ok = count >= min_count
    c = count[ok].astype(float)
    mean = s_th[ok] / c
    var = np.maximum(s_th2[ok] / c - mean * mean, 0.0)
    new_index = np.full(n_bins, -1)
    new_index[ok] = np.arange(ok.sum())
    return {"phi": s_phi[ok] / c, "theta_bar": mean, "theta_std": np.sqrt(var),
            "count": count[ok], "edges": edges, "sample_bin": new_index[idx], "sample_phi": ph}


def _initial_guess(phi, theta_bar, l_guess=None):
    """(C0, ℓ0) from tan θ̄ near φ ≡ 0 (tan θ = C) and near φ ≡ π/2 (tan θ = Cℓ) modulo π."""
    tan = np.tan(np.minimum(theta_bar, 1.5))
    d = np.mod(phi, np.pi)
    near0 = np.minimum(d, np.pi - d) < np.pi / 8
    near90 = np.abs(d - np.pi / 2) < np.pi / 8
    C0 = float(np.median(tan[near0])) if near0.any() else float(np.median(tan))
    if l_guess is None:
        l_guess = float(np.median(tan[near90])) / C0 if near90.any() and C0 > 0 else 2.0
    if not np.isfinite(l_guess) or l_guess <= 0.05:
        l_guess = 2.0
    return max(C0, 1e-3), float(np.clip(l_guess, 0.1, 50.0))


def fit_effective_orbit(phi, theta_bar, l_guess=None, sample_phi=None, sample_bin=None):
    """Least-squares fit of tan θ̄ = C_eff ℓ_eff / (ℓ_eff² cos² φ + sin² φ)^{1/2} (Jeffery orbit).

    phi, theta_bar : the mean orbit θ̄(φ) per bin (mean_orbit), radians.
    Residuals are taken in θ (arctan of both sides, radians), bounded near θ = π/2. When the
    samples behind the bins are given (sample_phi, sample_bin from mean_orbit), the model is
    averaged over each bin's samples exactly as θ̄ was, which removes the O(bin width²) bias of
    evaluating it at the bin's mean φ; otherwise it is evaluated at phi.
    Uncertainties: standard errors σ² (JᵀJ)⁻¹ with σ² = SSR/(m − 2), m bins.
    Returns a dict with C_eff, l_eff, C_eff_err, l_eff_err, rms (rad), n (bins), success, message.
    """
    from scipy.optimize import least_squares
    phi = np.asarray(phi, dtype=float)
    theta_bar = np.asarray(theta_bar, dtype=float)
    m = len(phi)
    if m < 3:
        return {"C_eff": None, "l_eff": None, "C_eff_err": None, "l_eff_err": None, "rms": None,
                "n": m, "success": False, "tumbling": False,
                "message": f"too few φ bins with data ({m} < 3)"}
    C0, l0 = _initial_guess(phi, theta_bar, l_guess)
    if sample_phi is not None:
        keep = np.asarray(sample_bin) >= 0
        sp, sb = np.asarray(sample_phi, float)[keep], np.asarray(sample_bin)[keep]
        cnt = np.bincount(sb, minlength=m).astype(float)

        def model(q):                         # bin average of the Jeffery orbit θ(φ; C, ℓ)
            return np.bincount(sb, J.theta_orbit(sp, q[0], q[1]), minlength=m) / cnt
    else:
        def model(q):
            return J.theta_orbit(phi, q[0], q[1])

    sol = least_squares(lambda q: model(q) - theta_bar, [C0, l0],
                        bounds=([0.0, 1e-3], [1e6, 1e3]), x_scale="jac",
                        xtol=1e-14, ftol=1e-14, gtol=1e-14, max_nfev=2000)
    C, l = (float(v) for v in sol.x)
    ssr = float(np.sum(sol.fun ** 2))
    err = [None, None]
    try:
        cov = np.linalg.inv(sol.jac.T @ sol.jac) * ssr / (m - 2)
        err = [float(np.sqrt(max(cov[0, 0], 0.0))), float(np.sqrt(max(cov[1, 1], 0.0)))]
    except np.linalg.LinAlgError:
        pass
    out = {"C_eff": C, "l_eff": l, "C_eff_err": err[0], "l_eff_err": err[1],
           "rms": float(np.sqrt(ssr / m)), "n": m, "success": bool(sol.success),
           "message": str(sol.message)}
    out["tumbling"] = C >= C_TUMBLING
    if out["tumbling"]:           # θ̄ ≈ π/2 everywhere: C → ∞ and ℓ does not enter θ(φ)
        out.update(C_eff=None, l_eff=None, C_eff_err=None, l_eff_err=None, success=False,
                   message=f"in-plane tumbling (fitted C ≥ {C_TUMBLING:g}): C_eff = ∞ (C_b = 1), "
                           "ℓ_eff not identifiable from θ(φ); use the period instead")
    return out


def deviations_at_pi(t, theta, phi):
    """Δθ⁺, Δθ⁻ at φ = π (mod 2π): largest positive / negative deviation of θ from θ̄(π).

    θ (folded) is interpolated at every passage of the unwrapped φ through π + 2πk; θ̄(π) is the
    mean of those values. Returns dict: theta_bar_pi, dtheta_plus, dtheta_minus (rad; Δθ⁻ ≤ 0),
    their ratios to θ̄(π), the passage times and θ values. None where no passage exists.
    """
    tc, th = values_at_crossings(t, theta, phi, np.pi)
    if len(th) == 0:
        return {"theta_bar_pi": None, "dtheta_plus": None, "dtheta_minus": None,
                "dtheta_plus_rel": None, "dtheta_minus_rel": None, "t_pi": tc, "theta_pi": th}
    mean = float(th.mean())
    dp, dm = float((th - mean).max()), float((th - mean).min())
    rel = (lambda d: d / mean) if mean > 0 else (lambda d: None)
    return {"theta_bar_pi": mean, "dtheta_plus": dp, "dtheta_minus": dm,
            "dtheta_plus_rel": rel(dp), "dtheta_minus_rel": rel(dm), "t_pi": tc, "theta_pi": th}


# ------------------------------------------------------------------ centre of mass

def com_motion(t, y, crossings=None):
    """Drift and oscillation of one centre-of-mass coordinate y(t) over the given samples.

    drift: slope of a straight line (velocity, units c γ̇). With at least two full tumbling
    periods (crossings: their boundary times) the line is fitted through the period averages of
    y, which removes an oscillation locked to the tumbling; otherwise through all samples.
    amplitude: half the peak-to-peak of y minus that line (c); displacement: y(end) − y(start)
    (c); mean (c).
    """
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    if len(t) < 2:
        return {"drift": None, "displacement": None, "amplitude": None, "mean": None}
    c = np.asarray([] if crossings is None else crossings, dtype=float)
    if len(c) >= 3:
        tm = 0.5 * (c[:-1] + c[1:])
        ym = []
        for a, b in zip(c[:-1], c[1:]):                 # time average over each period
            m = (t > a) & (t < b)
            ts = np.concatenate([[a], t[m], [b]])
            ys = np.concatenate([[np.interp(a, t, y)], y[m], [np.interp(b, t, y)]])
            ym.append(_trapezoid(ys, ts) / (b - a))
        slope, icpt = np.polyfit(tm, ym, 1)
    else:
        slope, icpt = np.polyfit(t, y, 1)
    r = y - (slope * t + icpt)
    return {"drift": float(slope), "displacement": float(y[-1] - y[0]),
            "amplitude": float(0.5 * (r.max() - r.min())), "mean": float(y.mean())}


# ------------------------------------------------------------------ run metadata

def run_metadata(attrs):
    """Shape, r_p, K, Ca, C and law from the trajectory's resolved TOML config (attrs["config"]).

    Missing or unreadable entries are left out (no error: the analysis does not need them).
    """
    import tomllib
    out = {}
    try:
        cfg = tomllib.loads(attrs.get("config", "") or "")
    except (tomllib.TOMLDecodeError, TypeError, AttributeError):
        return out
    cap, mem = cfg.get("capsule", {}), cfg.get("membrane", {})
    for key, src in (("shape", cap), ("r_p", cap), ("K", cap), ("level", cap),
                     ("Ca", mem), ("C", mem), ("law", mem), ("kappa_b", mem)):
        if key in src:
            out[key] = src[key]
    if out.get("shape") == "sphere":
        out["r_p"] = 1.0
    return out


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


def analyze(traj, window=None, n_bins=N_BINS, l_ref=None):
    """Orbit analysis of a trajectory dictionary (bim_capsule.io.trajectory.read_trajectory).

    window : (t0, t1) in 1/γ̇ for the quantities averaged over a window (θ̄(φ), the fit, Δθ±,
             periods, C_b, centre of mass, p_z crossings); None → the whole span.
    n_bins : φ bins of θ̄(φ) over [0, 2π).
    l_ref  : Jeffery ℓ to compare φ(t) with (default: r_p of a straight spheroid, from the config).

    Returns {"summary": JSON-ready dict (analysis.json), "series": arrays for the figures}.
    C(t) uses ℓ_eff when the fit succeeded, else ℓ from the mean period, else l_ref, else 1.
    """
    t = np.asarray(traj["t"], dtype=float)
    if t.ndim != 1 or len(t) < 2 or np.any(np.diff(t) <= 0):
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
    tw, thw, phw = t[w], theta_f[w], phi[w]

    orbit = mean_orbit(thw, phw, n_bins)
    fit = fit_effective_orbit(orbit["phi"], orbit["theta_bar"], l_guess=l_ref,
                              sample_phi=orbit["sample_phi"], sample_bin=orbit["sample_bin"])
    dev = deviations_at_pi(tw, thw, phw)
    tc, periods = tumbling_periods(tw, phw)
    period_mean = float(periods.mean()) if len(periods) else None
    half = np.diff(level_crossings(tw, phw, 0.0, np.pi)[0])        # φ advancing by π
    period_half = float(2.0 * half.mean()) if len(half) else None
    T_l = period_mean or period_half
    l_period = float(J.l_from_period(T_l)) if T_l and T_l >= 4 * np.pi else None
    # ℓ used for C(t): the fit, else the one of the mean period, else the rigid one, else 1
    l_C = next(v for v in (fit["l_eff"] if fit["success"] else None, l_period, l_ref, 1.0) if v)
    C_t = orbit_constant_series(theta_f, phi, l_C)
    tc_all = tumbling_periods(t, phi)[0]
    cb_t0, cb = C_b_per_period(t, C_t, tc_all)
    in_w = (cb_t0 >= t0) & (tc_all[1:] <= t1) if len(cb) else np.zeros(0, bool)
    cy, cz = com_motion(tw, com[w, 1], tc), com_motion(tw, com[w, 2], tc)

    vol, area = np.asarray(traj["volume"], float), np.asarray(traj["area"], float)
    s = {
        "window": [float(t0), float(t1)],
        "t_span": [float(t[0]), float(t[-1])],
        "n_samples": int(w.sum()),
        "C_eff": fit["C_eff"], "C_eff_err": fit["C_eff_err"],
        "l_eff": fit["l_eff"], "l_eff_err": fit["l_eff_err"],
        "C_b_eff": (fit["C_eff"] / (1 + fit["C_eff"])) if fit["C_eff"] is not None
        else (1.0 if fit["tumbling"] else None),
        "fit_rms": fit["rms"], "fit_bins": fit["n"], "fit_success": fit["success"],
        "fit_tumbling": fit["tumbling"],
        "fit_message": fit["message"], "n_bins": int(n_bins),
        "theta_bar_pi": dev["theta_bar_pi"],
        "dtheta_plus": dev["dtheta_plus"], "dtheta_minus": dev["dtheta_minus"],
        "dtheta_plus_rel": dev["dtheta_plus_rel"], "dtheta_minus_rel": dev["dtheta_minus_rel"],
        "n_pi_passages": int(len(dev["theta_pi"])),
        "period_mean": period_mean,
        "period_std": float(periods.std(ddof=1)) if len(periods) > 1 else None,
        "periods": [float(v) for v in periods],
        "n_periods": int(len(periods)),
        "period_half_turns": period_half, "n_half_turns": int(len(half)),
        "l_period": l_period,
        "l_for_C": float(l_C),
        "C_b_mean": float(cb[in_w].mean()) if in_w.any() else None,     # periods inside window
        "C_b_periods": [[float(a), float(b)] for a, b in zip(cb_t0, cb)],
        "com_y_drift": cy["drift"], "com_z_drift": cz["drift"],
        "com_y_displacement": cy["displacement"], "com_z_displacement": cz["displacement"],
        "com_y_amplitude": cy["amplitude"], "com_z_amplitude": cz["amplitude"],
        "com_y_mean": cy["mean"], "com_z_mean": cz["mean"],
        "pz_crossings": sign_changes(p[w, 2]),
        "pz_crossings_total": sign_changes(p[:, 2]),
        "volume_change_max": float(np.max(np.abs(vol / vol[0] - 1.0))),
        "area_change_max": float(np.max(np.abs(area / area[0] - 1.0))),
        "l_ref": l_ref,
        "jeffery_period_ref": float(J.period(l_ref)) if l_ref else None,
        "run": meta,
    }
    s = {k: ([_finite(x) if not isinstance(x, list) else [_finite(y) for y in x] for x in v]
             if isinstance(v, list) else (v if isinstance(v, (dict, str)) else _finite(v)))
         for k, v in s.items()}
    series = {"t": t, "p": p, "n": n, "com": com, "theta": theta, "theta_folded": theta_f,
              "phi": phi, "C": C_t, "window_mask": w, "orbit": orbit, "fit": fit, "dev": dev,
              "crossings": tc, "C_b_t0": cb_t0, "C_b": cb, "l_ref": l_ref}
    return {"summary": s, "series": series}


__all__ = ["check_window", "window_mask", "jeffery_angles", "fold_theta", "level_crossings",
           "tumbling_periods", "values_at_crossings", "sign_changes", "orbit_constant_series",
           "C_b_per_period", "mean_orbit", "fit_effective_orbit", "deviations_at_pi",
           "com_motion", "run_metadata", "reference_l", "analyze", "N_BINS", "C_TUMBLING"]
