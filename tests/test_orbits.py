"""comparisons.analysis on synthetic trajectories with known C, ℓ, periods, Δθ±, drift."""
import numpy as np
import pytest

from comparisons.analysis import jeffery_fit, observables
from comparisons.analysis.summary import analyze
from comparisons.theory import jeffery as J

DT = 0.05


def make_traj(t, p, com=None, config=""):
    """A trajectory dictionary (read_trajectory layout, series only) from p(t)."""
    T = len(t)
    n = np.cross(p, [0.0, 0.3, 1.0])                  # any unit vector perpendicular to p
    n /= np.linalg.norm(n, axis=1, keepdims=True)
    return {"t": t, "p": p, "n": n, "com": np.zeros((T, 3)) if com is None else com,
            "volume": np.ones(T), "area": np.ones(T), "attrs": {"config": config}}


@pytest.mark.parametrize("l, C, phi0", [(2.0, 0.8, 0.3), (4.8, 0.2, -1.0), (4.8, 2.5, 2.0),
                                        (1.3, 0.05, 0.0)])
def test_exact_jeffery_orbit_is_recovered(l, C, phi0):
    t = np.arange(0.0, 8.2 * J.period(l), DT)
    s = analyze(make_traj(t, J.exact_orbit(t, l, C, phi0)))["summary"]
    assert s["C_eff"] == pytest.approx(C, rel=1e-7)
    assert s["l_eff"] == pytest.approx(l, rel=1e-7)
    assert s["C_b_eff"] == pytest.approx(C / (1 + C), rel=1e-7)
    assert s["fit_rms"] < 1e-8
    assert s["n_periods"] in (7, 8)
    assert s["period_mean"] == pytest.approx(J.period(l), rel=1e-6)
    assert s["period_std"] < 1e-4
    assert s["l_period"] == pytest.approx(l, rel=1e-5)
    assert s["C_b_mean"] == pytest.approx(C / (1 + C), rel=1e-5)
    assert abs(s["dtheta_plus_rel"]) < 5e-4 and abs(s["dtheta_minus_rel"]) < 5e-4
    assert s["theta_bar_pi"] == pytest.approx(np.arctan(C), abs=1e-4)    # tan θ(π) = C
    assert s["pz_crossings"] == 0


def test_deviations_at_pi_of_a_modulated_orbit():
    l, C, eps = 4.8, 0.8, 0.02
    t = np.arange(0.0, 400.0, DT)
    phi = J.phi_of_t(t, l, 0.1)
    theta = J.theta_orbit(phi, C, l) + eps * np.sin(0.37 * phi)      # θ = θ_J + δ(φ)
    s = analyze(make_traj(t, J.direction(theta, phi)))["summary"]
    phi_pi = np.pi + 2 * np.pi * np.arange(100)
    phi_pi = phi_pi[(phi_pi > phi[0]) & (phi_pi < phi[-1])]
    th_pi = np.arctan(C) + eps * np.sin(0.37 * phi_pi)               # exact θ at each φ = π
    m = th_pi.mean()
    assert s["n_pi_passages"] == len(phi_pi)
    assert s["theta_bar_pi"] == pytest.approx(m, abs=2e-4)
    assert s["dtheta_plus"] == pytest.approx(th_pi.max() - m, abs=2e-4)
    assert s["dtheta_minus"] == pytest.approx(th_pi.min() - m, abs=2e-4)
    assert s["dtheta_plus_rel"] == pytest.approx((th_pi.max() - m) / m, rel=2e-2)
    assert s["dtheta_minus_rel"] == pytest.approx((th_pi.min() - m) / m, rel=2e-2)
    assert s["dtheta_plus_rel"] > 0 > s["dtheta_minus_rel"]


def test_noisy_orbit_fit_is_within_its_uncertainty():
    l, C, sigma = 4.8, 0.8, 0.01
    t = np.arange(0.0, 400.0, DT)
    phi = J.phi_of_t(t, l, 0.1)
    rng = np.random.default_rng(1)
    theta = J.theta_orbit(phi, C, l) + sigma * rng.standard_normal(len(t))
    s = analyze(make_traj(t, J.direction(theta, phi)))["summary"]
    assert 0 < s["C_eff_err"] < 0.01 and 0 < s["l_eff_err"] < 0.1
    assert abs(s["C_eff"] - C) < 4 * s["C_eff_err"] and abs(s["C_eff"] / C - 1) < 0.01
    assert abs(s["l_eff"] - l) < 4 * s["l_eff_err"] and abs(s["l_eff"] / l - 1) < 0.02
    assert s["fit_rms"] < 0.01


def test_window_restricts_the_analysis_and_is_validated():
    l, C = 2.0, 0.5
    t = np.arange(0.0, 100.0, DT)
    traj = make_traj(t, J.exact_orbit(t, l, C))
    s = analyze(traj, window=(10.0, 60.0))["summary"]      # φ = 0 at 15.7, 31.4, 47.1
    assert s["window"] == [10.0, 60.0]
    assert s["n_samples"] == np.count_nonzero((t >= 10) & (t <= 60))
    assert s["period_mean"] == pytest.approx(J.period(l), rel=1e-6)
    assert s["n_periods"] == 2
    for bad in [(-1.0, 50.0), (10.0, 200.0), (50.0, 20.0), (5.0,)]:
        with pytest.raises(ValueError, match="window"):
            analyze(traj, window=bad)


def test_centre_of_mass_drift_and_amplitude():
    l, C = 2.0, 0.5
    T = J.period(l)
    t = np.arange(0.0, 7.3 * T, DT)
    phi = J.phi_of_t(t, l)
    com = np.zeros((len(t), 3))
    com[:, 1] = 0.3 + 0.002 * t + 0.05 * np.sin(2 * phi)      # oscillation locked to tumbling
    com[:, 2] = -0.001 * t
    s = analyze(make_traj(t, J.exact_orbit(t, l, C), com))["summary"]
    assert s["com_y_drift"] == pytest.approx(0.002, rel=1e-3)
    assert s["com_y_amplitude"] == pytest.approx(0.05, rel=1e-3)
    assert s["com_z_drift"] == pytest.approx(-0.001, rel=1e-9)
    assert s["com_z_amplitude"] == pytest.approx(0.0, abs=1e-12)
    assert s["com_z_displacement"] == pytest.approx(-0.001 * (t[-1] - t[0]), rel=1e-9)
    # without two full tumbling periods: a plain straight-line fit
    m = observables.com_motion(t[:100], com[:100, 2])
    assert m["drift"] == pytest.approx(-0.001, rel=1e-9) and m["amplitude"] < 1e-12


def test_pz_crossings_counts_sign_changes():
    t = np.arange(0.0, 100.0, DT)
    phi = J.phi_of_t(t, 2.0)
    theta = np.pi / 2 + 0.3 * np.sin(0.5 * t + 0.1)          # p_z changes sign at each zero
    s = analyze(make_traj(t, J.direction(theta, phi)), window=(0.0, 50.0))["summary"]
    zeros = lambda a, b: int(np.floor((0.5 * b + 0.1) / np.pi) - np.floor((0.5 * a + 0.1) / np.pi))
    assert s["pz_crossings"] == zeros(0.0, 50.0)
    assert s["pz_crossings_total"] == zeros(0.0, t[-1])
    assert observables.sign_changes([1, 0, -1, -2, 0, 0, 3, 1]) == 2


def test_level_crossings_count_each_level_once():
    t = np.arange(8.0)
    phi = np.array([0.0, 1.0, 0.5, 1.5, 2.5, 2.0, 3.5, 4.5])     # goes back through 1 once
    tc, lev = observables.level_crossings(t, phi, 0.0, 1.0)
    np.testing.assert_allclose(lev, [1.0, 2.0, 3.0, 4.0])
    np.testing.assert_allclose(tc, [1.0, 3.5, 5 + 2 / 3, 6.5])


def test_mean_orbit_bins_and_fit_need_data():
    th = np.array([0.1, 0.2, 0.3, 0.5])
    ph = np.array([0.01, 0.02, np.pi + 0.01, -0.01])             # −0.01 wraps to the last bin
    o = jeffery_fit.mean_orbit(th, ph, n_bins=8)
    np.testing.assert_allclose(o["theta_bar"], [0.15, 0.3, 0.5])
    np.testing.assert_array_equal(o["count"], [2, 1, 1])
    fit = jeffery_fit.fit_effective_orbit(o["phi"][:2], o["theta_bar"][:2])
    assert not fit["success"] and fit["C_eff"] is None
    with pytest.raises(ValueError, match="n_bins"):
        jeffery_fit.mean_orbit(th, ph, n_bins=2)


def test_rigid_spheroid_trajectory_file_roundtrip(tmp_path):
    """A rigid r_p = 2 spheroid written with write_trajectory: ℓ = r_p and C from the start."""
    from bim_capsule.geometry import CapsuleShape, build_rest_mesh
    from bim_capsule.io.trajectory import read_trajectory, write_trajectory
    rest = build_rest_mesh(CapsuleShape("prolate", r_p=2.0, level=1))
    t = np.arange(0.0, 70.0, DT)
    series, snaps, mesh = J.rigid_trajectory(rest, t, l=2.0, alpha=0.4, beta=1.0,
                                             snapshot_stride=50)
    cfg = '[capsule]\nshape = "prolate"\nr_p = 2.0\n[membrane]\nCa = 0.06\n'
    write_trajectory(tmp_path / "trajectory.h5", series, snaps, mesh, {"config": cfg})
    traj = read_trajectory(tmp_path / "trajectory.h5")
    s = analyze(traj)["summary"]
    th0, ph0 = J.angles(series["p"][0])
    C0 = float(J.orbit_constant(th0, ph0, 2.0))
    assert s["C_eff"] == pytest.approx(C0, rel=1e-6)
    assert s["l_eff"] == pytest.approx(2.0, rel=1e-6)
    assert s["period_mean"] == pytest.approx(J.period(2.0), rel=1e-6)
    assert s["l_ref"] == 2.0 and s["run"]["Ca"] == 0.06
    assert s["jeffery_period_ref"] == pytest.approx(J.period(2.0))


def test_degenerate_orbits_tumbling_and_log_rolling():
    l = 4.8
    t = np.arange(0.0, 100.0, DT)
    s = analyze(make_traj(t, J.exact_orbit(t, l, np.inf)))["summary"]    # p in the x–y plane
    assert s["fit_tumbling"] and s["C_eff"] is None and s["l_eff"] is None
    assert s["C_b_eff"] == 1.0 and s["C_b_mean"] == pytest.approx(1.0)
    assert s["period_mean"] == pytest.approx(J.period(l), rel=1e-6)
    assert s["l_for_C"] == pytest.approx(l, rel=1e-5)                      # ℓ from the period
    s = analyze(make_traj(t, np.tile([0.0, 0.0, 1.0], (len(t), 1))))["summary"]   # p = ẑ
    assert s["C_eff"] is None and not s["fit_success"] and s["period_mean"] is None
    assert s["pz_crossings"] == 0


def test_half_turn_period_for_short_runs():
    l = 2.0
    t = np.arange(0.0, 20.0, DT)                     # φ from π/2: one passage of 2π only
    s = analyze(make_traj(t, J.exact_orbit(t, l, 1.0, np.pi / 2)))["summary"]
    assert s["n_periods"] == 0 and s["period_mean"] is None
    assert s["n_half_turns"] == 2                      # φ = π, 2π, 3π at γ̇t ≈ 3.9, 11.8, 19.6
    assert s["period_half_turns"] == pytest.approx(J.period(l), rel=1e-6)
    assert s["l_period"] == pytest.approx(l, rel=1e-5)


def test_sign_changes_ignore_round_off_about_zero():
    from comparisons.analysis.observables import sign_changes
    noise = 1e-16 * np.sin(np.arange(200) * 1.7)
    assert sign_changes(noise) == 0
    assert sign_changes(np.sin(np.linspace(0.1, 4 * np.pi - 0.1, 200)) + noise) == 3
