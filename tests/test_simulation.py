"""The run loop: outputs, checkpoint/resume equality, instability stop, CLI."""
import math

import numpy as np
import pytest

from bim_capsule.dynamics.model import CapsuleModel
from bim_capsule.dynamics.simulation import RunUnstable, simulate
from bim_capsule.io.config import RunParams, parse_config
from bim_capsule.io.trajectory import SERIES, read_trajectory
from comparisons.cli import main as capsule


def small_config(**run):
    raw = {"capsule": {"shape": "prolate", "r_p": 2.0, "level": 1},
           "membrane": {"Ca": 0.1, "law": "skalak"},
           "initial": {"alpha": 0.2, "beta": 1.0},
           "run": {"t_end": 0.04, "output_every": 0.005, "snapshot_every": 0.02, "scheme": "ab2", **run}}
    return parse_config(raw)


class _Killed(Exception):
    pass


class KilledModel(CapsuleModel):
    """A model whose velocity raises after a number of calls: a run killed mid-way."""
    calls_left = 0

    def velocity(self, x):
        KilledModel.calls_left -= 1
        if KilledModel.calls_left < 0:
            raise _Killed()
        return super().velocity(x)


def _assert_same(a, b, rtol=0.0):
    for k in SERIES:
        np.testing.assert_allclose(a[k], b[k], rtol=rtol, atol=0, err_msg=k)
    np.testing.assert_allclose(a["snapshots_x"], b["snapshots_x"], rtol=rtol, atol=0)


def test_outputs_on_grid_and_initial_orientation(tmp_path):
    cfg = small_config()
    traj = simulate(cfg, out_dir=tmp_path)
    np.testing.assert_allclose(traj["t"], np.arange(9) * 0.005, atol=1e-12)
    np.testing.assert_allclose(traj["snapshots_t"], [0.0, 0.02, 0.04], atol=1e-12)
    a, b = 0.2, 1.0
    np.testing.assert_allclose(traj["p"][0], [math.cos(a), 0, math.sin(a)], atol=1e-12)
    n_prime = np.array([-math.sin(a), 0, math.cos(a)])
    np.testing.assert_allclose(traj["n"][0], math.cos(b) * n_prime + math.sin(b) * np.array([0, 1, 0]), atol=1e-12)
    disk = read_trajectory(tmp_path / "trajectory.h5")
    _assert_same(traj, disk)
    assert disk["attrs"]["status"] == "completed" and "version" in disk["attrs"]
    assert "git_revision" in disk["attrs"] and "[capsule]" in disk["attrs"]["config"]
    assert (tmp_path / "config.toml").read_text() == disk["attrs"]["config"]
    assert disk["snapshots_x"].shape == (3, 42, 3) and disk["faces"].shape == (80, 3)


@pytest.mark.parametrize("scheme,dense", [("ab2", "hermite"), ("implicit", "hermite"), ("implicit", "states")])
def test_killed_run_resumes_to_the_same_trajectory(tmp_path, scheme, dense):
    cfg = small_config(checkpoint_every=1e-9, scheme=scheme, dense_output=dense)   # checkpoint every step
    KilledModel.calls_left = 10 ** 9
    full = simulate(cfg, model=KilledModel.from_config(cfg))
    calls = 10 ** 9 - KilledModel.calls_left
    model = KilledModel.from_config(cfg)
    KilledModel.calls_left = calls // 2          # killed half-way
    with pytest.raises(_Killed):
        simulate(cfg, out_dir=tmp_path, model=model)
    partial = read_trajectory(tmp_path / "trajectory.h5")
    assert partial["attrs"]["status"] == "running" and 0 < len(partial["t"]) < len(full["t"])
    resumed = simulate(cfg, out_dir=tmp_path, resume=True)
    _assert_same(resumed, full)


@pytest.mark.parametrize("dense", ["hermite", "states"])
def test_longer_t_end_continues_exactly(tmp_path, dense):
    cfg = small_config(dense_output=dense)
    full = simulate(cfg)
    simulate(cfg.with_run(t_end=0.0225), out_dir=tmp_path)
    resumed = simulate(cfg, out_dir=tmp_path, resume=True)
    _assert_same(resumed, full)


def test_states_dense_output_samples_the_same_run_and_keeps_the_step_states():
    """run.dense_output = "states" changes only the samples between steps: the same steps, the
    states at the step ends, and samples within the interpolation error of the Hermite ones."""
    cfg = small_config(scheme="implicit", t_end=1.0, output_every=0.05, snapshot_every=0.5)
    herm = simulate(cfg.with_run(dense_output="hermite"))
    quad = simulate(cfg.with_run(dense_output="states"))
    assert quad["attrs"]["stats_steps"] == herm["attrs"]["stats_steps"] > 10
    for k in ("p", "n", "com"):
        d = np.abs(quad[k] - herm[k]).max()
        assert 0 < d < 2e-5, (k, d)            # 3rd- against 4th-order interpolation: p, n 2.1e-6
    # γ̇t 1 is the end of the last step: the state itself in both
    np.testing.assert_allclose(quad["snapshots_x"][-1], herm["snapshots_x"][-1], rtol=0, atol=0)


def test_the_dense_output_may_change_on_resume_and_only_the_later_samples_follow_it(tmp_path):
    """run.dense_output is an output setting (RESUMABLE_KEYS): a run sampled with hermite may be
    continued with states. Against the same two-part run sampled with one kind throughout: the
    same steps, the samples up to the first end the hermite ones, those after it the states ones."""
    assert RunParams().dense_output == "states"
    cfg = small_config(scheme="implicit", t_end=1.0, output_every=0.05, snapshot_every=0.5)

    def two_parts(first, then, folder):
        simulate(cfg.with_run(dense_output=first, t_end=0.5), out_dir=tmp_path / folder)
        return simulate(cfg.with_run(dense_output=then), out_dir=tmp_path / folder, resume=True)
    herm, quad = two_parts("hermite", "hermite", "h"), two_parts("states", "states", "s")
    both = two_parts("hermite", "states", "hs")
    assert both["attrs"]["stats_steps"] == quad["attrs"]["stats_steps"] == herm["attrs"]["stats_steps"]
    np.testing.assert_array_equal(both["snapshots_x"][-1], quad["snapshots_x"][-1])   # γ̇t 1: a step end
    early, late = both["t"] <= 0.5 + 1e-12, both["t"] > 0.5 + 1e-9
    for k in ("p", "n", "com"):
        np.testing.assert_array_equal(both[k][early], herm[k][early])
        np.testing.assert_array_equal(both[k][late], quad[k][late])
    for k in ("p", "n"):                        # (the centre of mass hardly moves: ~1e-11)
        assert np.abs(quad[k][late] - herm[k][late]).max() > 1e-9          # the two kinds do differ


def test_the_jacobian_interval_is_used_checked_and_may_change_on_resume(tmp_path):
    """run.jacobian_every: the implicit stepper rebuilds J that often (1: at every step), the same
    trajectory within the tolerance; a resumed run may change it; bad values name the key."""
    cfg = small_config(scheme="implicit", t_end=1.0, output_every=0.05, snapshot_every=0.5)
    every = simulate(cfg.with_run(jacobian_every=1))["attrs"]
    default = simulate(cfg)
    assert RunParams().jacobian_every == 25
    assert every["stats_jacobians"] == every["stats_steps"] + 1          # the start's and one per step
    assert default["attrs"]["stats_jacobians"] < default["attrs"]["stats_steps"] / 5
    simulate(cfg.with_run(t_end=0.5), out_dir=tmp_path)
    resumed = simulate(cfg.with_run(jacobian_every=1), out_dir=tmp_path, resume=True)
    assert np.abs(resumed["p"] - default["p"]).max() < 1e-4               # rtol 2.5e-5 over γ̇t 0 → 1
    for bad in (0, 2.5, 20000):
        with pytest.raises(ValueError, match="run.jacobian_every"):
            RunParams(jacobian_every=bad)


def test_mobility_reuse_after_rejections_keeps_the_run_and_resumes_exactly(tmp_path):
    """run.mobility_every: a rebuild after a rejected step re-assembles J from the last full build's
    mobility (rotated with the body) and new force Jacobians: partial builds are counted, only after
    rejections; the trajectory is the default's within the tolerance; a run killed after partial
    builds resumes to the same trajectory bitwise (the kept mobility is in the checkpoint); bad
    values name the key."""
    cfg = parse_config({"capsule": {"shape": "curved", "r_p": 4.8, "K": 0.36, "level": 2},
                        "membrane": {"Ca": 0.12, "kappa_b": 0.04},
                        "initial": {"alpha": 0.0, "beta": math.pi / 6},
                        "run": {"t_end": 5.0, "output_every": 0.05, "snapshot_every": 2.5}})
    default = simulate(cfg)
    reuse_cfg = cfg.with_run(mobility_every=25, checkpoint_every=1e-9)     # checkpoint every step
    KilledModel.calls_left = 10 ** 9
    reuse = simulate(reuse_cfg, model=KilledModel.from_config(reuse_cfg))
    calls = 10 ** 9 - KilledModel.calls_left
    a, d = reuse["attrs"], default["attrs"]
    print({k: (d[k], a[k]) for k in a if k.startswith("stats_")})
    assert d["stats_jacobians_partial"] == 0
    assert a["stats_rejected"] > 0 and 0 < a["stats_jacobians_partial"] <= a["stats_rejected"]
    assert a["stats_jacobians"] - a["stats_jacobians_partial"] < d["stats_jacobians"]
    assert np.abs(reuse["p"] - default["p"]).max() < 1e-3                 # rtol 2.5e-5 over γ̇t 0 → 5
    model = KilledModel.from_config(reuse_cfg)
    KilledModel.calls_left = (9 * calls) // 10                             # killed late in the run
    with pytest.raises(_Killed):
        simulate(reuse_cfg, out_dir=tmp_path, model=model)
    ck = read_trajectory(tmp_path / "trajectory.h5")["checkpoint"]
    assert ck["count_jacobians_partial"] > 0 and "D" in ck and ck["D"].shape == (486, 486)
    _assert_same(simulate(reuse_cfg, out_dir=tmp_path, resume=True), reuse)
    for bad in (-1, 2.5, 20000):
        with pytest.raises(ValueError, match="run.mobility_every"):
            RunParams(mobility_every=bad)


def test_resume_rejects_a_different_configuration(tmp_path):
    cfg = small_config()
    simulate(cfg.with_run(t_end=0.01), out_dir=tmp_path)
    with pytest.raises(ValueError, match="run.step_factor"):
        simulate(cfg.with_run(step_factor=0.01), out_dir=tmp_path, resume=True)


def test_unstable_run_stops_and_keeps_its_data(tmp_path, monkeypatch):
    from bim_capsule.dynamics import ab2
    monkeypatch.setattr(ab2, "AB2_STABILITY", np.inf)      # let the over-long AB2 step start
    cfg = small_config(step_factor=8.0, t_end=1.0, output_every=0.002)
    with pytest.raises(RunUnstable, match="unstable at") as info:
        simulate(cfg, out_dir=tmp_path)
    disk = read_trajectory(tmp_path / "trajectory.h5")
    assert disk["attrs"]["status"] == "unstable" and "unstable" in disk["attrs"]["message"]
    assert len(disk["t"]) >= 2 and np.isfinite(disk["p"]).all()
    assert len(info.value.trajectory["t"]) == len(disk["t"])


def test_an_ab2_step_beyond_its_stability_limit_is_refused_before_the_run_starts(tmp_path):
    cfg = small_config(step_factor=8.0, t_end=1.0, output_every=0.002)
    with pytest.raises(ValueError, match=r"run\.step_factor = 8 gives the AB2 step .* beyond its stability"):
        simulate(cfg, out_dir=tmp_path)
    assert not (tmp_path / "trajectory.h5").exists()


def test_cli_run_and_bad_config(tmp_path, capsys):
    cfgfile = tmp_path / "c.toml"
    cfgfile.write_text('[capsule]\nshape = "prolate"\nr_p = 2.0\nlevel = 1\n[membrane]\nCa = 0.1\n'
                       '[run]\nt_end = 0.01\noutput_every = 0.005\n')
    assert capsule(["run", str(cfgfile), "--out", str(tmp_path / "o"), "--set", "membrane.kappa_b=0.01"]) == 0
    traj = read_trajectory(tmp_path / "o" / "trajectory.h5")
    assert "kappa_b = 0.01" in traj["attrs"]["config"] and len(traj["t"]) == 3
    assert capsule(["run", str(cfgfile), "--out", str(tmp_path / "o2"), "--set", "membrane.Ca=50"]) == 2
    assert "membrane.Ca must be in" in capsys.readouterr().err


def test_volume_correction_holds_the_volume():
    from bim_capsule.dynamics.model import hold_volume, volume_gradient
    from bim_capsule.geometry import enclosed_volume
    cfg = small_config()
    model = CapsuleModel.from_config(cfg)
    x = model.rest.x * [1.01, 1.0, 0.99]
    # ∇V against a finite difference of the enclosed volume
    g = volume_gradient(x, model.faces)
    xp = x.copy()
    xp[7, 1] += 1e-7
    assert g[7, 1] == pytest.approx((enclosed_volume(xp, model.faces) - enclosed_volume(x, model.faces)) / 1e-7, rel=1e-5)
    rng = np.random.default_rng(0)
    u = rng.standard_normal(x.shape)
    v0 = enclosed_volume(model.rest.x, model.faces)
    uc = hold_volume(x, model.faces, u, v0, tau=0.5)
    dvdt = np.einsum("ij,ij->", g, uc)
    assert dvdt == pytest.approx(-(enclosed_volume(x, model.faces) - v0) / 0.5, rel=1e-10)
    # the correction is along ∇V only
    d = uc - u
    np.testing.assert_allclose(np.cross(d.ravel()[:3], g.ravel()[:3]), 0, atol=1e-12)


def test_near_plan_reuse_keeps_the_trajectory():
    """The implicit run reuses the single layer's near-field plan (rebuilt as the shape moves);
    switching reuse off (run.near_plan_rebuild = 0) changes p, n by far less than the tolerance."""
    cfg = small_config(scheme="implicit", t_end=1.0, output_every=0.05, snapshot_every=0.5)
    reuse = simulate(cfg.with_run(near_plan_rebuild=0.1))
    fresh = simulate(cfg.with_run(near_plan_rebuild=0.0))
    assert reuse["attrs"]["stats_plans"] >= 2 and fresh["attrs"]["stats_plans"] == 0
    for k in ("p", "n"):
        assert np.abs(reuse[k] - fresh[k]).max() < 1e-6          # measured 1.2e-8


def test_mixed_precision_lu_gives_the_double_precision_run():
    """run.lu_precision = "mixed" (single-precision LU, one double-precision refinement per solve)
    integrates the same W-method: the same steps and factorisations, p and n to round-off."""
    cfg = small_config(scheme="implicit", t_end=1.0, output_every=0.05, snapshot_every=0.5)
    double = simulate(cfg.with_run(lu_precision="double"))
    mixed = simulate(cfg.with_run(lu_precision="mixed"))
    for k in ("steps", "rejected", "factorizations"):
        assert mixed["attrs"][f"stats_{k}"] == double["attrs"][f"stats_{k}"]
    for k in ("p", "n"):
        assert np.abs(mixed[k] - double[k]).max() < 1e-9          # measured 1.8e-14
