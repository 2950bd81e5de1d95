"""Standard errors from the dynamics: batch means over whole tumbling periods, trends, drift tests.

A window's C_eff, ℓ_eff, Δθ±/θ̄, period and C_b are time averages over a finite piece of a
quasi-periodic orbit. Their uncertainty is the spread of the same quantity over independent
sub-windows, not the least-squares standard error of one fit (physics.md, "Observables").

    autocorr_time(x)                 integrated autocorrelation time of a series (in samples)
    period_batches(crossings, x)     sub-windows made of whole tumbling periods
    mean_se(values)                  mean, standard error and count of the finite values
    linear_trend(x, y)               least-squares slope and its standard error
    drift_test(tm, ym)               drift velocity, a conservative standard error from the
                                     period-to-period scatter, and the test

Pure functions of numpy arrays; units those of the inputs (times 1/γ̇, lengths c).
"""
import math

import numpy as np

MAX_BATCHES = 16            # more whole-period batches than this: merge periods (cost of the fits)
MIN_BATCHES_SE = 2          # fewer finite sub-window values: no standard error
DRIFT_N_SIGMA = 3.0         # a drift needs |v| > z_critical standard errors, z_critical ≥ this (drift_test)
DRIFT_P = 0.0027            # two-sided level of the drift test: that of 3σ for a normal variable
RHO_UPPER_K = 1.28          # the drift error uses the one-sided 90 % upper bound of ρ₁ ...
RHO_MAX = 0.99              # ... capped here
DRIFT_FLOOR = 1e-4          # c: |v| · window below this is no drift (below the integration accuracy
                            # at the studies' rtol 1e-4; a symmetric capsule's round-off drift is ~1e-6 c)


def autocorr_time(x):
    """Integrated autocorrelation time τ = ½ + Σ_{k≥1} ρ_k of a series, in samples.

    The sum stops at the first lag whose autocorrelation ρ_k is not positive (initial positive
    sequence). An uncorrelated series has τ ≈ ½; a constant one (no variance) returns ½.
    """
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    n = len(x)
    if n < 3:
        return 0.5
    d = x - x.mean()
    v = float(d @ d)
    if v <= 1e-24 * max(1.0, float(np.abs(x).max()) ** 2) * n:
        return 0.5
    tau = 0.5
    for k in range(1, n // 2):
        rho = float(d[:-k] @ d[k:]) / v
        if rho <= 0:
            break
        tau += rho
    return tau


def detrend(x):
    """x less its least-squares straight line over the index (finite values only); None → None."""
    if x is None:
        return None
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    if len(x) < 3:
        return x
    i = np.arange(len(x), dtype=float)
    b, a = np.polyfit(i, x, 1)
    return x - (a + b * i)


def period_batches(crossings, per_period=None, max_batches=MAX_BATCHES):
    """Sub-windows of whole tumbling periods for batch means.

    crossings  : times of φ = 2πk in the window (K,), so K − 1 whole periods.
    per_period : one value per period (e.g. C_b) whose correlation sets the batch length: each
                 batch holds at least 2τ periods (τ = autocorr_time of the series less its linear
                 trend, so that a trend is left for the trend test to see rather than lengthening
                 the batches), so that successive batch means are nearly independent; and at least
                 K−1 over max_batches periods.
    Returns (edges [(a, b), ...], periods per batch, τ in periods). Trailing periods that do not
    fill a batch are left out of the batches (they stay in the window's own values).
    """
    c = np.asarray(crossings, dtype=float)
    n_per = len(c) - 1
    if n_per < 1:
        return [], 0, None
    tau = autocorr_time(detrend(per_period)) if per_period is not None else 0.5
    k = max(1, int(math.ceil(2.0 * tau - 1e-9)), int(math.ceil(n_per / max_batches)))
    nb = n_per // k
    return [(float(c[i * k]), float(c[(i + 1) * k])) for i in range(nb)], k, float(tau)


def mean_se(values):
    """(mean, standard error s/√n, n) of the finite values; se None when n < MIN_BATCHES_SE."""
    v = np.asarray([x for x in values if x is not None], dtype=float)
    v = v[np.isfinite(v)]
    n = len(v)
    if n == 0:
        return None, None, 0
    if n < MIN_BATCHES_SE:
        return float(v.mean()), None, n
    return float(v.mean()), float(v.std(ddof=1) / math.sqrt(n)), n


def linear_trend(x, y):
    """Least-squares line y = a + b x: (b, standard error of b, n). se None when n < 3.

    se² = [Σ r² / (n − 2)] / Σ (x − x̄)² (independent residuals r).
    """
    x, y = np.asarray(x, dtype=float), np.asarray(y, dtype=float)
    ok = np.isfinite(x) & np.isfinite(y)
    x, y = x[ok], y[ok]
    n = len(x)
    if n < 2:
        return None, None, n
    b, a = np.polyfit(x, y, 1)
    if n < 3:
        return float(b), None, n
    r = y - (a + b * x)
    sxx = float(np.sum((x - x.mean()) ** 2))
    return float(b), float(math.sqrt(float(r @ r) / (n - 2) / sxx)), n


def drift_test(tm, ym, length, p_value=DRIFT_P, min_points=4):
    """Drift velocity of a centre-of-mass coordinate through its period means, with its error.

    tm, ym : mid-times and time averages of y over each whole tumbling period (1/γ̇, c).
    length : the window's duration (1/γ̇), for the displacement floor.
    v is the least-squares slope (c γ̇). The period means of a wandering orbit are correlated
    over many periods, and the lag-1 autocorrelation of a short series underestimates that (at
    30–50 periods and a true ρ₁ of 0.8–0.95 a 3σ test on the AR(1)-corrected error flags a drift
    in 7–25 % of drift-free series). So the error is made conservative on purpose:

        ρ_c = ρ̂₁ + (1 + 4ρ̂₁)/n            (the small-sample bias of ρ̂₁ of detrended residuals)
        ρ_u = ρ_c + 1.28 √((1 − ρ_c²)/n)   (its one-sided 90 % upper bound, at most 0.99)
        se  = se_OLS √((1 + ρ_u)/(1 − ρ_u)),   n_eff = n (1 − ρ_u)/(1 + ρ_u)

    (ρ_u = 0 when ρ_c ≤ 0), and a drift is significant when |v|/se exceeds the two-sided
    ``p_value`` quantile of Student's t with n_eff − 2 degrees of freedom (at least 3, the
    normal 3σ level) and |v| · length > DRIFT_FLOOR. Measured on AR(1) period means
    (tests/test_orbit_classes.py): a false-drift rate for ρ₁ up to 0.95 of ≤ 2.6 % at n = 20, ≤ 1.6 %
    from n = 30 (0.3 % nominal).
    Fewer than min_points period means: se and the verdict are None (untested).
    Returns {"v", "se", "z", "z_critical", "significant", "n", "rho1", "rho_upper", "n_eff"}.
    """
    from scipy import stats
    tm, ym = np.asarray(tm, dtype=float), np.asarray(ym, dtype=float)
    out = {"v": None, "se": None, "z": None, "z_critical": None, "significant": None, "n": int(len(tm)),
           "rho1": None, "rho_upper": None, "n_eff": None}
    if len(tm) < min_points:
        return out
    v, se, n = linear_trend(tm, ym)
    a = float(np.mean(ym) - v * np.mean(tm))
    r = ym - (a + v * tm)
    rr = float(r @ r)
    rho1 = float(r[:-1] @ r[1:]) / rr if rr > 0 else 0.0
    rho_c = rho1 + (1.0 + 4.0 * max(rho1, 0.0)) / n
    rho_u = 0.0 if rho_c <= 0 else min(RHO_MAX, rho_c + RHO_UPPER_K * math.sqrt(max(0.0, 1.0 - min(rho_c, 1.0) ** 2) / n))
    se *= math.sqrt((1 + rho_u) / (1 - rho_u))
    n_eff = n * (1 - rho_u) / (1 + rho_u)
    z_critical = max(DRIFT_N_SIGMA, float(stats.t.ppf(1.0 - p_value / 2.0, max(1.0, n_eff - 2.0))))
    z = (abs(v) / se) if se > 0 else (math.inf if v != 0 else 0.0)
    sig = bool(z > z_critical and abs(v) * length > DRIFT_FLOOR)
    out.update(v=float(v), se=float(se), z=float(z) if math.isfinite(z) else None, z_critical=z_critical,
               significant=sig, rho1=rho1, rho_upper=rho_u, n_eff=float(n_eff))
    return out


DEV_BLOCKS = 3              # equal-time blocks of the φ = π passages for the spread of Δθ±
DEV_SE_METHOD = (f"sample s.d. of the extremes of {DEV_BLOCKS} equal-time blocks of the window's φ = π passages "
                 f"about the window's θ̄(π) (not divided by √{DEV_BLOCKS}: the window's value is an extreme, "
                 "not a mean)")


def extreme_spread(t_pass, theta_pass, t0, t1, blocks=DEV_BLOCKS):
    """Spread of the extreme deviations Δθ⁺ = max(θ − θ̄), Δθ⁻ = min(θ − θ̄) of θ at the φ = π
    passages (t_pass, theta_pass; rad) over the window [t0, t1] (1/γ̇).

    Δθ± are extremes: the standard error of a mean over sub-windows does not describe them (a
    sub-window of one or two periods has one or two passages, whose extremes are a different,
    smaller quantity). Instead the window is cut into ``blocks`` equal-time blocks; each block's
    extremes about the window's θ̄(π) are taken, and the sample standard deviation of those is the
    uncertainty given for the window's extremes. The window's extreme is the largest of the block
    extremes, so for independent passages the spread of the block extremes is about that of the
    window's (each block has fewer passages: a slightly larger spread; conservative).
    Returns ((sd of Δθ⁺, sd of Δθ⁻) in rad, number of blocks with a passage); sds None with fewer
    than 2 such blocks.
    """
    tp, th = np.asarray(t_pass, float), np.asarray(theta_pass, float)
    if len(th) == 0:
        return (None, None), 0
    mean = float(th.mean())
    edges = np.linspace(t0, t1, blocks + 1)
    hi, lo = [], []
    for a, b in zip(edges[:-1], edges[1:]):
        m = (tp >= a) & (tp < b) if b < edges[-1] else (tp >= a) & (tp <= b)
        if m.any():
            hi.append(float((th[m] - mean).max()))
            lo.append(float((th[m] - mean).min()))
    if len(hi) < 2:
        return (None, None), len(hi)
    return (float(np.std(hi, ddof=1)), float(np.std(lo, ddof=1))), len(hi)
