"""Issue 15: standard errors from the dynamics, orbit classes from the data, drift tests, sanity.

Synthetic trajectories with known answers (units: time 1/γ̇, lengths c, angles rad).
"""
import glob
import json
import os
import shutil

import numpy as np
import pytest

from comparisons import study as S
from comparisons.analysis.summary import analyze
from comparisons.theory import jeffery as J

DT = 0.1
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def make_traj(t, p, com=None, config=""):
    """A trajectory dictionary (read_trajectory layout, series only) from p(t)."""
    n = np.cross(p, [0.0, 0.3, 1.0])
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    return {"t": t, "p": p, "n": n, "com": np.zeros((len(t), 3)) if com is None else com,
            "volume": np.ones(len(t)), "area": np.ones(len(t)), "attrs": {"config": config}}


def period_index(phi):
    """Index of the tumbling period (φ between 2πk and 2π(k+1)) of each sample, from 0."""
    k = np.floor(np.asarray(phi) / (2 * np.pi)).astype(int)
    return k - k.min()


def wandering_jeffery(seed, l=4.8, C=0.8, sig_logC=0.15, sig_theta=0.005, t_end=1200.0):
    """Jeffery orbit whose constant is redrawn every period (log-normal, σ = sig_logC) plus white
    noise in θ: a kayaking orbit that wanders from period to period like the curved capsule's."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, t_end, DT)
    phi = J.phi_of_t(t, l, 0.1)
    k = period_index(phi)
    Ck = C * np.exp(sig_logC * rng.standard_normal(k.max() + 1))
    theta = J.theta_orbit(phi, Ck[k], l) + sig_theta * rng.standard_normal(len(t))
    return make_traj(t, J.direction(theta, phi))


def test_sub_window_standard_error_is_the_seed_to_seed_spread():
    runs = [analyze(wandering_jeffery(seed))["summary"] for seed in range(40)]
    assert {r["orbit_class"] for r in runs} == {"kayaking"}
    assert {r["C_eff_status"] for r in runs} == {"jeffery"}
    for key in ("C_eff", "l_eff", "C_b_mean"):
        true_sd = np.std([r[key] for r in runs], ddof=1)            # the real uncertainty
        se = np.sqrt(np.mean([r[key + "_se"] ** 2 for r in runs]))  # what the analysis reports
        assert 1 / 1.5 < se / true_sd < 1.5, (key, se, true_sd)
        assert all(r[key + "_n_sub"] >= 8 for r in runs)
    # the fit's own standard error is kept under its name, and is not the uncertainty here
    r = runs[0]
    assert r["C_eff_fit_se"] == r["C_eff_err"] and r["C_eff_folded"] == r["C_eff"]
    true_sd = np.std([r["C_eff"] for r in runs], ddof=1)
    assert np.mean([r["C_eff_fit_se"] for r in runs]) < true_sd / 5
    assert "batch means over whole tumbling periods" in r["sub_windows"]["method"]
    assert r["sub_windows"]["n"] == r["C_eff_n_sub"] and len(r["sub_windows"]["rows"]) == r["C_eff_n_sub"]


def test_autocorrelation_time_sets_the_batch_length():
    from comparisons.analysis import uncertainty as U
    rng = np.random.default_rng(3)
    rho, x = 0.8, np.zeros(20000)
    for i in range(1, len(x)):                                       # AR(1): τ = (1 + ρ)/(2(1 − ρ)) = 4.5
        x[i] = rho * x[i - 1] + rng.standard_normal()
    assert U.autocorr_time(x) == pytest.approx(4.5, rel=0.15)
    assert U.autocorr_time(rng.standard_normal(5000)) == pytest.approx(0.5, abs=0.1)
    edges, k, tau = U.period_batches(np.arange(41.0), x[:40])        # 40 periods of 1
    assert k >= 2 * tau and k >= 40 / U.MAX_BATCHES
    assert all(b - a == pytest.approx(k) for a, b in edges) and len(edges) == 40 // k


def crossing_orbit(l=4.8, C=0.8, wobble=157.0, t_end=1500.0):
    """θ swings across the shear plane: θ = π/2 − (π/2 − θ_J(φ)) cos(2π t/wobble + 0.3)."""
    t = np.arange(0.0, t_end, DT)
    phi = J.phi_of_t(t, l, 0.1)
    theta = np.pi / 2 - (np.pi / 2 - J.theta_orbit(phi, C, l)) * np.cos(2 * np.pi * t / wobble + 0.3)
    return t, theta, phi


def test_plane_crossing_orbit_is_not_a_jeffery_orbit():
    t, theta, phi = crossing_orbit()
    s = analyze(make_traj(t, J.direction(theta, phi)))["summary"]
    assert s["orbit_class"] == "plane-crossing" and s["orbit_geometry"] == "plane-crossing"
    assert s["C_eff"] is None and s["l_eff"] is None and s["C_b_eff"] is None
    assert s["C_eff_status"] == "folded" and s["C_eff_folded"] > 0       # the folded fit, named so
    assert s["hemisphere_fraction"]["upper"] == pytest.approx(0.5, abs=0.03)
    L = s["window"][1] - s["window"][0]
    assert abs(s["pz_crossing_rate"] - 2 / 157.0) * L <= 1.0              # two crossings per wobble
    # θ̄(π) and Δθ± from unfolded θ: the orbit is symmetric about the plane
    assert s["theta_folded_for_deviations"] is False
    assert s["theta_bar_pi"] == pytest.approx(np.pi / 2, abs=0.05)
    # folded, Δθ⁺ would be capped at π/2 − θ̄ (the π/(2θ̄) − 1); unfolded it is not
    cap = np.pi / (2 * s["theta_bar_pi_folded"]) - 1
    assert s["dtheta_plus_rel_folded"] == pytest.approx(cap, rel=0.02)
    assert abs(s["dtheta_plus_rel"] - cap) > 0.02
    # the same wobble kept in the upper hemisphere is kayaking, with a Jeffery C_eff
    theta_k = np.pi / 2 - (np.pi / 2 - J.theta_orbit(phi, 0.8, 4.8)) * (0.75 + 0.25 * np.cos(2 * np.pi * t / 157.0))
    k = analyze(make_traj(t, J.direction(theta_k, phi)))["summary"]
    assert k["orbit_geometry"] == "kayaking" and k["C_eff"] is not None
    assert k["hemisphere_fraction"]["upper"] == 1.0 and k["pz_crossing_rate"] == 0.0


def drifting_centre(v, seed, l=4.8, C=0.8, t_end=1500.0):
    """Centre of mass: oscillation locked to the tumbling (0.15 c), a slow one (0.1 c), a random
    offset per period (0.05 c, the period-to-period wander), plus a drift v t along y."""
    rng = np.random.default_rng(seed)
    t = np.arange(0.0, t_end, DT)
    phi = J.phi_of_t(t, l, 0.1)
    k = period_index(phi)
    off = 0.05 * rng.standard_normal(k.max() + 1)
    com = np.zeros((len(t), 3))
    com[:, 1] = 0.2 + v * t + 0.15 * np.sin(2 * phi) + 0.1 * np.sin(0.21 * t + seed) + off[k]
    com[:, 2] = 0.1 + 0.12 * np.sin(2 * phi + 1.0) + off[::-1][k]
    return make_traj(t, J.exact_orbit(t, l, C, 0.1), com)


def test_drift_is_reported_only_beyond_three_standard_errors():
    for seed in range(8):
        still = analyze(drifting_centre(0.0, seed))["summary"]
        moving = analyze(drifting_centre(2e-4, seed))["summary"]
        for s in (still, moving):
            assert s["com_z_drift_significant"] is False
        assert still["com_y_drift_significant"] is False
        assert abs(still["com_y_drift"]) < 3 * still["com_y_drift_se"]
        assert moving["com_y_drift_significant"] is True
        assert moving["com_y_drift"] == pytest.approx(2e-4, abs=3 * moving["com_y_drift_se"])
        # the standard error is that of the period means' scatter: 0.05 c per period
        m = still["com_drift_n_periods"]
        L = still["window"][1] - still["window"][0]
        assert 0.5 < still["com_y_drift_se"] / (0.05 * np.sqrt(12 / m) / L) < 2.5
        assert S.drift_summary(still) == "none" and S.drift_summary(moving) == "y"
    assert "±" in S.tables.drift_cell(moving, "y") and "drift" in S.tables.drift_cell(moving, "y")
    few = dict(moving, com_y_drift_z_critical=235.8, com_y_drift_significant=False)
    assert "untestable" in S.tables.drift_cell(few, "y") and "235" not in S.tables.drift_cell(few, "y")


def _ar1(rng, n, rho):
    """n period means of a stationary AR(1) wander with lag-1 correlation rho (unit variance)."""
    e = rng.standard_normal(n + 200)
    y = np.zeros(n + 200)
    for i in range(1, n + 200):
        y[i] = rho * y[i - 1] + np.sqrt(1 - rho ** 2) * e[i]
    return y[200:]


@pytest.mark.parametrize("n", [30, 48])
def test_a_slowly_wandering_centre_is_rarely_called_a_drift(n):
    # the period means of a wandering orbit are correlated over many periods (the curved C = 50
    # orbits: opposite-sign "drifts" at 5-7 sigma). With a true lag-1 correlation of 0.9 and no
    # drift, the old AR(1)-corrected 3-sigma test flagged 13-16 % of the series; the test must
    # keep its false-drift rate near its nominal level (measured: about 1 %)
    from comparisons.analysis.uncertainty import drift_test
    rng = np.random.default_rng(7)
    t = 30.0 * np.arange(n) + 15.0
    flagged = [drift_test(t, 0.1 * _ar1(rng, n, 0.9), 30.0 * n)["significant"] for _ in range(400)]
    assert np.mean(flagged) <= 0.04
    # ... while a drift through independent scatter is still found (0.2 sd per period)
    found = [drift_test(t, 0.1 * rng.standard_normal(n) + 0.02 * np.arange(n), 30.0 * n)["significant"]
             for _ in range(200)]
    assert np.mean(found) >= 0.9


def test_a_drift_below_the_integration_accuracy_is_no_drift():
    # a symmetric capsule's centre moves by round-off (1e-9 c per unit time, 1e-6 c over the window):
    # resolved many sigma above its tiny scatter, but no drift
    from comparisons.analysis.uncertainty import DRIFT_FLOOR, drift_test
    rng = np.random.default_rng(3)
    t = 30.0 * np.arange(40) + 15.0
    r = drift_test(t, 1e-9 * t + 1e-12 * rng.standard_normal(40), 1200.0)
    assert r["z"] > 100 and r["significant"] is False
    assert drift_test(t, (2 * DRIFT_FLOOR / 1200.0) * t + 1e-12 * rng.standard_normal(40), 1200.0)["significant"]


def test_a_sphere_and_a_non_rotating_run_have_no_orbit():
    t = np.arange(0.0, 300.0, DT)
    sphere = J.direction(np.full(len(t), 1.5), 0.5 * t)        # rigid rotation with the vorticity
    fixed = J.direction(np.full(len(t), 1.2), np.full(len(t), 0.7))
    cfg = '[capsule]\nshape = "sphere"\n[membrane]\nCa = 0.1\n'
    for p, config, why in ((sphere, "", "isotropic"), (sphere, cfg, "sphere"), (fixed, "", "φ advances")):
        s = analyze(make_traj(t, p, config=config))["summary"]
        assert s["orbit_class"] == "no orbit" and why in s["orbit_class_reason"]
        assert s["C_eff_status"] == "not applicable" and not s["fit_success"]
        for key in ("C_eff", "l_eff", "C_b_eff", "C_eff_err", "C_eff_folded", "l_eff_folded",
                    "C_eff_se", "C_eff_folded_se"):
            assert s[key] is None, key
    conv = S.convergence(make_traj(t, sphere), None, 2, 0.05, 72)
    assert conv["converged"] is None and conv["state"] == "not applicable"


def test_nan_or_inf_in_the_trajectory_names_the_first_bad_time():
    t = np.arange(0.0, 100.0, DT)
    traj = make_traj(t, J.exact_orbit(t, 2.0, 0.5))
    traj["p"][500:, 0] = np.nan                                 # from γ̇t = 50 on
    traj["com"][300, 2] = np.inf                                # earlier, at γ̇t = 30
    with pytest.raises(ValueError, match=r"com first at γ̇t = 30 \(output sample 300\)"):
        analyze(traj)
    traj["com"][300, 2] = 0.0
    with pytest.raises(ValueError, match=r"p first at γ̇t = 50 "):
        analyze(traj, window=(0.0, 40.0))


def test_convergence_knows_the_orbit_class():
    l, t = 3.0, np.arange(0.0, 600.0, 0.05)
    steady = make_traj(t, J.exact_orbit(t, l, 1.5, 0.1))
    conv = S.convergence(steady, (100.0, 600.0), 4, 0.05, 72)
    assert conv["converged"] is True and conv["state"] == "converged kayaking"
    assert conv["numbers"]["C_eff_rel_se"] < 1e-6 and conv["numbers"]["n_sub"] >= 4
    tumbling = make_traj(t, J.exact_orbit(t, l, np.inf, 0.1))
    conv = S.convergence(tumbling, (100.0, 600.0), 4, 0.05, 72)
    assert conv["converged"] is True and conv["state"] == "converged tumbling"
    # C rises steadily from 0.5 to 3 over the run: transient, whatever two blocks say
    phi = J.phi_of_t(t, l, 0.1)
    C = 0.5 * np.exp(np.log(6.0) * t / t[-1])
    s = analyze(make_traj(t, J.direction(J.theta_orbit(phi, C, l), phi)), window=(100.0, 600.0))["summary"]
    assert s["orbit_class"] == "transient" and s["orbit_geometry"] == "kayaking"
    assert s["C_b_trend_significant"] is True and s["C_b_trend"] > 0.1 and s["C_b_trend_z"] > 3
    ok, state, verdict, nums = S.case_analysis.convergence_verdict(s, 0.05)
    assert ok is False and state == "still transient" and "C_b trend" in verdict
    # wandering but steady: the scatter decides (σ/C ≈ 0.15/√38 per C_eff ≈ 3 %)
    w = analyze(wandering_jeffery(0))["summary"]
    assert S.case_analysis.convergence_verdict(w, 0.05)[:2] == (True, "converged kayaking")
    assert S.case_analysis.convergence_verdict(w, 0.01)[0] is False


def test_reports_render_new_and_old_analysis_files(tmp_path):
    # new format: a plane-crossing and a kayaking case
    t, theta, phi = crossing_orbit()
    cross = analyze(make_traj(t, J.direction(theta, phi)))["summary"]
    kay = analyze(wandering_jeffery(1))["summary"]
    for s in (cross, kay):
        s.update(r_p=4.8, K=0.36, Ca=0.12, alpha=0.0, beta=0.0, level=2, C=1.0, case_status="completed",
                 theta_mean=1.0, theta_min=0.5, theta_max=1.5, pz_abs_max=0.9)
        s["convergence"] = {"blocks": [], "converged": False, "state": "not converged", "verdict": "x"}
    text = " ".join(S.observations(cross))
    assert "C_eff not applicable" in text and "folded" in text and "θ unfolded" in text
    assert S.tables.c_eff_cell(cross) == f"({cross['C_eff_folded']:.4g} folded)"
    cell = S.tables.c_eff_cell(kay)
    assert f"± {kay['C_eff_se']:.2g} [{kay['C_eff_n_sub']}]" in cell and f"{kay['C_eff_fit_se']:.2g}" not in cell
    assert "sub-window standard errors" in " ".join(S.observations(kay))

    class Case:                      # what the tables need of a study case
        def __init__(self, name):
            self.name, self.label, self.overrides = name, name, {}
    rows = [(Case("cross"), cross, {}), (Case("kay"), kay, {})]
    table = S.summary_table(rows)
    assert "plane-crossing" in table and "± " in table and "sub-window" in table
    assert "v_y (c γ̇)" in table and S.sensitivity_table(rows, "kay")
    # the committed analysis files (old format, no sub-window keys) still render
    files = sorted(glob.glob(os.path.join(ROOT, "results", "*", "*", "analysis.json")))
    olds = [p for p in files if "C_eff_status" not in json.load(open(p))]
    assert files
    for path in olds:                # (until every study is re-analysed with --reanalyze)
        s = json.load(open(path))
        S.observations(s)
        cells = S.tables.result_cells(s)
        if s.get("fit_success"):
            assert cells[1].endswith("(no s.e.)")                      # never the fit s.e. as ±
        assert "±" not in cells[1] and S.drift_summary(s) == "–"
    res = tmp_path / "results"
    shutil.copytree(os.path.join(ROOT, "results"), res)
    from comparisons.cli import main as capsule
    assert capsule(["study", "report", "--results", str(res), "--studies", os.path.join(ROOT, "studies")]) == 0
    report = (res / "REPORT.md").read_text()
    assert "standard error from the scatter of independent sub-windows" in report
    assert "(no s.e.)" in report or not olds


def test_the_error_of_an_extreme_deviation_is_the_spread_of_block_extremes():
    # Δθ⁺ is the largest deviation over the window: over many seeds the given uncertainty (the s.d.
    # of 3 block extremes) matches the true scatter of the window's extreme within a factor 1.5,
    # erring large. The sub-window s.e. it replaces measured one or two passages per sub-window.
    from comparisons.analysis.uncertainty import extreme_spread
    rng = np.random.default_rng(7)
    for n in (15, 45):
        ext, sd = [], []
        for _ in range(1500):
            t = np.sort(rng.uniform(0.0, 1000.0, n))
            th = 0.8 + 0.1 * rng.standard_normal(n)
            ext.append((th - th.mean()).max())
            sd.append(extreme_spread(t, th, 0.0, 1000.0)[0][0])
        assert 1.0 < np.mean(sd) / np.std(ext) < 1.5
    (p, m), nb = extreme_spread([10.0, 600.0], [0.7, 0.9], 0.0, 1000.0)   # one block empty
    assert nb == 2 and p == pytest.approx(np.std([-0.1, 0.1], ddof=1)) and m == pytest.approx(p)
    assert extreme_spread([10.0], [0.7], 0.0, 1000.0) == ((None, None), 1)


def test_old_analyses_show_their_deviations_without_the_misleading_error():
    from comparisons.study.findings import value_se
    from comparisons.study.tables import rel_dev_cell
    old = {"dtheta_plus_rel": 0.697, "dtheta_plus_rel_se": 0.018, "dtheta_plus_rel_n_sub": 15}
    new = dict(old, dtheta_rel_se_method="blocks", dtheta_plus_rel_se=0.2, dtheta_rel_n_blocks=3)
    assert rel_dev_cell(old, "dtheta_plus_rel") == "0.697 (no s.e.)" and value_se(old, "dtheta_plus_rel")[1] is None
    assert rel_dev_cell(new, "dtheta_plus_rel") == "0.697 ± 0.2 [3 blocks]"
    assert value_se(new, "dtheta_plus_rel") == (0.697, 0.2, "blocks")
