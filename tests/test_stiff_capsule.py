"""The stiff integrator on the capsule problem itself (issue 4): agreement with the study's AB2,
observed order, and a rigid-like capsule that tumbles with Jeffery's period at huge steps."""
import numpy as np
import pytest

from bim_capsule.dynamics.rosenbrock import ORDER_EMBEDDED, make_implicit_stepper
from bim_capsule.dynamics.ab2 import ab2_step_size
from bim_capsule.dynamics.model import CapsuleModel
from bim_capsule.dynamics.simulation import simulate
from bim_capsule.geometry import build_rest_mesh, place
from bim_capsule.io.config import parse_config
from comparisons.validation.bim_jeffery import jeffery_check
from comparisons.validation.bim_rigid import rigid_jeffery_constants

SHAPES = {"straight": {"shape": "prolate", "r_p": 2.0, "level": 2},
          "curved": {"shape": "curved", "r_p": 4.8, "K": 0.36, "level": 2}}


def config(shape, **run):
    return parse_config({"capsule": SHAPES[shape],
                         "membrane": {"law": "skalak", "Ca": 0.1, "C": 1.0, "kappa_b": 0.04},
                         "initial": {"alpha": 0.3, "beta": 1.0},
                         "run": {"output_every": 0.01, "snapshot_every": 1e6, **run}})


@pytest.mark.parametrize("shape", ["straight", "curved"])
def test_stiff_integrator_matches_ab2_on_a_short_window(shape):
    """Level 2, γ̇t 0 → 0.4 from rest: AB2 at the study's step and ROS34PW2 at rtol 1e-6 agree in p, n and
    the centre of mass to 5e-6 (measured ≤ 1.1e-7), while the implicit scheme takes far fewer steps. AB2's own error at this
    step is O(Δt²) ≈ 1e-6; a wrong implicit stage or Jacobian sign would leave O(h) errors."""
    ab2 = simulate(config(shape, t_end=0.4, scheme="ab2"))
    imp = simulate(config(shape, t_end=0.4, scheme="implicit", rtol=1e-6, atol=1e-9))
    dp = np.abs(ab2["p"] - imp["p"]).max()
    dn = np.abs(ab2["n"] - imp["n"]).max()
    print(f"{shape}: max |Δp| {dp:.2e}, max |Δn| {dn:.2e}, steps AB2 {ab2['attrs']['stats_steps']}, "
          f"implicit {imp['attrs']['stats_steps']}")
    assert dp < 5e-6 and dn < 5e-6
    assert np.abs(ab2["com"] - imp["com"]).max() < 5e-6
    assert imp["attrs"]["stats_steps"] * 5 < ab2["attrs"]["stats_steps"]
    # a looser tolerance moves the answer by about the tolerance, not more
    loose = simulate(config(shape, t_end=0.4, scheme="implicit", rtol=1e-4, atol=1e-6))
    assert np.abs(loose["p"] - imp["p"]).max() < 5e-3


def test_observed_order_on_the_capsule_is_three():
    """Fixed steps h = 0.1, 0.05, 0.025 over 0.8 time units on the straight level-2 capsule,
    starting from a deformed state on its slow manifold (γ̇t = 2 of an accurate run): the error
    of the nodes against a run at h/4 falls as h³ (ROS34PW2 is order 3; its embedded solution,
    order ORDER_EMBEDDED = 2). Measured 2.95, 3.25. (At h ≥ 0.1 on the curved capsule, whose
    membrane modes are much stiffer than 1/h, the observed order drops towards 2: the usual
    order reduction of Rosenbrock methods on stiff problems.)"""
    cfg = config("straight", t_end=4.0, scheme="implicit")
    model = CapsuleModel.from_config(cfg)
    x0 = place(model.rest.x, model.rest.tips, model.rest.marker, cfg.initial.alpha, cfg.initial.beta)

    def run(x, t_end, h=None):
        s = make_implicit_stepper(cfg, model)
        s.t_stop = t_end
        if h is None:
            s.rtol, s.atol = 1e-9, 1e-11
        else:
            s.rtol = s.atol = 1e6                   # every step accepted: fixed h
            s.h = s.dt_max = h
        s.start(0.0, x)
        while s.t < t_end - 1e-12:
            s.step()
        return s.x

    x2 = run(x0, 2.0)
    ref = run(x2, 0.8, 0.00625)
    errs = [np.abs(run(x2, 0.8, h) - ref).max() for h in (0.1, 0.05, 0.025)]
    orders = np.log2(np.array(errs[:-1]) / np.array(errs[1:]))
    print("fixed-step errors", errs, "orders", orders)
    assert np.all(orders > 2.5) and np.all(orders < 3.6)
    assert ORDER_EMBEDDED == 2


def test_rigid_like_capsule_tumbles_with_jeffery_period_at_large_steps():
    """Ca = 0.005 (a nearly rigid membrane, the stiffest case): the straight r_p = 2 capsule's
    period is Jeffery's within the single layer's rigid-body error at level 2 (+0.39 %, plus
    0.15 % for the residual deformation), with steps ≥ 100 × the study's AB2 step."""
    r = jeffery_check(2.0, 0.005, level=2, periods=1.1)
    rigid = rigid_jeffery_constants(2.0, 2)
    shape = parse_config({"capsule": {"shape": "prolate", "r_p": 2.0, "level": 2}}).capsule
    dt_ab2 = ab2_step_size(build_rest_mesh(shape).x, 0.005)
    mean_step = 1.1 * r["period_jeffery"] / r["steps"]
    print(f"Ca 0.005: period {r['period']:.4f} (Jeffery {r['period_jeffery']:.4f}, error "
          f"{r['period_error']:+.3%}, rigid BIM {rigid['period_error']:+.3%}); {r['steps']} steps, "
          f"mean step {mean_step:.3g} = {mean_step / dt_ab2:.0f} × AB2's {dt_ab2:.2e}")
    assert abs(r["period_error"] - rigid["period_error"]) < 1.5e-3
    assert mean_step >= 100 * dt_ab2


def test_a_trial_stage_outside_the_models_domain_rejects_the_step_instead_of_ending_the_run():
    """velocity raising one of reject_on (membrane.DegenerateGeometry) at a trial stage or at the
    new state: the step is rejected and retried smaller, and the run reaches the same solution."""
    from bim_capsule.dynamics.rosenbrock import RosenbrockW
    from bim_capsule.membrane import DegenerateGeometry
    lam = np.array([-1.0, -40.0, -0.3])                       # dx/dt = λ x, one stiff component

    def run(fail_calls, reject_on):
        calls = [0]

        def velocity(x):
            calls[0] += 1
            if calls[0] in fail_calls:
                raise DegenerateGeometry("node 0: area ≤ 0")
            return x * lam
        s = RosenbrockW(velocity, lambda x: np.diag(np.tile(lam, len(x))), rtol=1e-6, atol=1e-9,
                        t_stop=2.0, reject_on=reject_on)
        s.start(0.0, np.ones((2, 3)))
        while s.t < 2.0:
            s.step()
        return s.x, s.counters
    x_ok, c_ok = run((), ())
    x, c = run((5, 20, 21), (DegenerateGeometry,))            # stage and new-state failures
    exact = np.exp(2.0 * lam) * np.ones((2, 3))
    assert np.abs(x_ok - exact).max() < 1e-5 and np.abs(x - exact).max() < 1e-5
    assert c["rejected"] >= c_ok["rejected"] + 2
    # each failing call ends its attempt: three rejections counted as leaving the domain
    assert c_ok["rejected_domain"] == 0 and c["rejected_domain"] == 3
    with pytest.raises(DegenerateGeometry):                   # without reject_on it still ends the run
        run((5,), ())


def test_an_output_sample_outside_the_energy_schemes_domain_records_nan_energies():
    from bim_capsule.dynamics.simulation import measure
    from bim_capsule.geometry.topology import edges
    cfg = parse_config({"capsule": {"shape": "curved", "r_p": 4.8, "K": 0.36, "level": 1},
                        "membrane": {"Ca": 0.12, "bending_scheme": "energy"}})
    model = CapsuleModel.from_config(cfg)
    x = model.rest.x.copy()
    e = edges(model.faces)
    ok = measure(x, model, e)
    assert np.isfinite(ok["energy"]) and ok["energy_bending"] == pytest.approx(0.0, abs=1e-12)
    i = model.faces[0, 0]                                     # pull one node far through the surface
    x[i] = x[i] - 3.0 * (x[i] - x.mean(axis=0))
    bad = measure(x, model, e)
    assert np.isnan(bad["energy"]) and np.isnan(bad["energy_bending"])
    assert np.isfinite(bad["p"]).all() and np.isfinite(bad["volume"])
