"""Integrators on small ODEs: AB2 order 2, ROS34PW2 order 3 with exact and inexact Jacobians."""
import numpy as np
import pytest
from scipy.integrate import solve_ivp

from bim_capsule.dynamics.rosenbrock import (GAMMA, REFINE_PREDICT, RosenbrockW, factor_transposed,
                                             refined_solve, solve_factored)
from bim_capsule.dynamics.ab2 import AB2, hermite


def f(x):
    x1, x2 = x.ravel()
    return np.array([[-x1 + x2 ** 2, -5 * x2 + np.sin(x1) + x1 * x2]])


def jac(x):
    x1, x2 = x.ravel()
    return np.array([[-1, 2 * x2], [np.cos(x1) + x2, -5 + x1]])


X0, T = np.array([[1.0, 0.5]]), 1.0
REF = solve_ivp(lambda t, y: f(y[None])[0], (0, T), X0[0], rtol=1e-13, atol=1e-14, method="DOP853").y[:, -1]


def _order(errs):
    return np.log2(np.array(errs[:-1]) / np.array(errs[1:]))


def test_ab2_is_second_order():
    errs = []
    for n in (40, 80, 160, 320):
        s = AB2(f, T / n)
        s.start(0.0, X0)
        while s.n < n:
            s.step()
        assert s.t == pytest.approx(T, abs=1e-14)
        errs.append(np.abs(s.x[0] - REF).max())
    print("AB2 errors", errs, "orders", _order(errs))
    assert np.all(np.abs(_order(errs)[1:] - 2.0) < 0.15)


@pytest.mark.parametrize("name,J", [("exact", jac), ("zero", lambda x: np.zeros((2, 2))),
                                    ("perturbed", lambda x: 1.3 * jac(x) + 0.2)])
def test_ros34pw2_is_third_order_with_any_jacobian(name, J):
    """The W-method property: order 3 whatever the Jacobian approximation."""
    errs = []
    for n in (10, 20, 40, 80):
        s = RosenbrockW(f, J, jac_every=1)
        s.start(0.0, X0)
        for _ in range(n):
            s.J, s._lu_h = J(s.x), None
            x1, _ = s._attempt(T / n)
            s.x, s.u = x1, f(x1)
        errs.append(np.abs(s.x[0] - REF).max())
    print(f"ROS34PW2 ({name} J) errors", errs, "orders", _order(errs))
    assert np.all(np.abs(_order(errs) - 3.0) < 0.25)


def test_adaptive_rosenbrock_meets_tolerance_on_stiff_problem():
    # stiff linear system: eigenvalues −1 and −1e4; explicit AB2 would need h < 1e-4
    L = np.array([[-1.0, 0.0], [0.0, -1e4]])
    g = lambda x: (L @ x.ravel() + np.array([0.0, 1e4]))[None]   # noqa: E731  (x2 → 1 quickly)
    s = RosenbrockW(g, lambda x: L, rtol=1e-6, atol=1e-9, dt0=1e-4, dt_max=1.0, t_stop=5.0)
    s.start(0.0, np.array([[1.0, 0.0]]))
    while s.t < 5.0:
        s.step()
    np.testing.assert_allclose(s.x[0], [np.exp(-5.0), 1.0], rtol=1e-4)
    assert s.counters["steps"] < 1000 and s.t == 5.0   # explicit stability needs > 25 000


def test_hermite_is_exact_for_cubics():
    p = lambda t: 1 + 2 * t - t ** 2 + 0.5 * t ** 3   # noqa: E731
    dp = lambda t: 2 - 2 * t + 1.5 * t ** 2           # noqa: E731
    assert hermite(0.3, p(0.3), dp(0.3), 1.1, p(1.1), dp(1.1), 0.77) == pytest.approx(p(0.77), rel=1e-14)


def test_velocity_jacobian_matches_finite_differences_of_the_velocity():
    """J = ∇u∞ + D(x)·∂F/∂x: compare its action with a directional difference of the full velocity
    (which also contains the neglected ∂D/∂x·F term, small for a gentle deformation)."""
    from jacobian_check import jacobian_errors
    from bim_capsule.dynamics.model import CapsuleModel
    from bim_capsule.io.config import parse_config
    cfg = parse_config({"capsule": {"shape": "curved", "r_p": 4.8, "K": 0.36, "level": 1},
                        "membrane": {"Ca": 0.12}})
    model = CapsuleModel.from_config(cfg)
    rng = np.random.default_rng(3)
    x = model.rest.x * [1.02, 0.99, 0.99] + 1e-3 * rng.standard_normal(model.rest.x.shape)
    dk, rel = jacobian_errors(model, x, rng)
    # the coloured Jacobian of the local force parts equals the dense one
    assert dk <= 1e-9
    print("relative error of J·v against the velocity's directional derivative:", rel)
    assert rel < 0.05


def test_jacobian_from_a_rotated_mobility_is_the_jacobian_of_the_rotated_capsule():
    """The co-rotation the integrator relies on: D(Rx) = P D(x) Pᵀ (P = blockdiag(R)), so J assembled
    from the rotated mobility and the force Jacobians at Rx is velocity_jacobian at Rx, apart from
    ∇u∞ (not rotated: the flow is fixed in the lab); a mobility left unrotated is far off."""
    from scipy.spatial.transform import Rotation
    from bim_capsule.dynamics.jacobian import (assemble_jacobian, distance_coloring, force_jacobian,
                                               velocity_jacobian)
    from bim_capsule.dynamics.model import CapsuleModel
    from bim_capsule.io.config import parse_config
    cfg = parse_config({"capsule": {"shape": "curved", "r_p": 4.8, "K": 0.36, "level": 1},
                        "membrane": {"Ca": 0.12}})
    model = CapsuleModel.from_config(cfg)
    rng = np.random.default_rng(5)
    x = model.rest.x * [1.02, 0.99, 0.99] + 1e-3 * rng.standard_normal(model.rest.x.shape)
    R = Rotation.from_rotvec([0.3, -0.5, 0.8]).as_matrix()
    xr = x @ R.T
    n = len(x)
    colors, support = distance_coloring(model.faces, n)
    K = force_jacobian(model.membrane.local_force_parts, xr, colors, support)
    D = model.disturbance_matrix(x)
    D_rot = np.einsum("ac,icjd,bd->iajb", R, D.reshape(n, 3, n, 3), R).reshape(3 * n, 3 * n)
    J = velocity_jacobian(model, xr, colors, support)
    scale = np.abs(J).max()
    print("rotated", np.abs(assemble_jacobian(model, xr, D_rot, *K) - J).max() / scale, "unrotated", np.abs(assemble_jacobian(model, xr, D, *K) - J).max() / scale)
    assert np.abs(assemble_jacobian(model, xr, D_rot, *K) - J).max() < 1e-10 * scale
    assert np.abs(assemble_jacobian(model, xr, D, *K) - J).max() > 1e-2 * scale
    # the integrator's form: rotate_blocks is that rotation, CapsuleJacobian.partial uses it
    from bim_capsule.dynamics.jacobian import CapsuleJacobian, rotate_blocks
    assert np.abs(rotate_blocks(D, R) - D_rot).max() < 1e-14 * np.abs(D).max()
    jac = CapsuleJacobian(model, colors, support, keep_mobility=True)
    assert not jac.has_mobility()
    J_x = jac(x)
    assert np.array_equal(J_x, velocity_jacobian(model, x, colors, support))   # a full build: the same J
    assert jac.has_mobility() and np.array_equal(jac.xD, x)
    assert np.abs(jac.partial(xr) - J).max() < 1e-10 * scale
    assert not CapsuleJacobian(model, colors, support).state()              # keeps nothing unless asked


def test_dense_times_sparse_is_the_product():
    import scipy.sparse as sp
    from bim_capsule.dynamics.jacobian import dense_times_sparse
    rng = np.random.default_rng(3)
    from bim_capsule.dynamics.jacobian import ROW_BLOCK
    for rows in (30, 2 * ROW_BLOCK + 22):                   # one block; three, the last one short
        D = rng.normal(size=(rows, 40))
        K = sp.random(40, 25, density=0.2, random_state=4, format="csr")
        P = dense_times_sparse(D, K)
        assert P.flags.c_contiguous
        np.testing.assert_allclose(P, D @ K.toarray(), rtol=1e-14, atol=1e-14)


def _stiff_linear(n=240, seed=3):
    """du/dt = L u + c, L = (symmetric, eigenvalues −0.5 … −2e4) + skew part: non-normal and stable
    (Re λ(L) < 0, since the skew part adds nothing to uᵀLu); a stiff membrane-like system."""
    rng = np.random.default_rng(seed)
    Q, _ = np.linalg.qr(rng.normal(size=(n, n)))
    M = rng.normal(size=(n, n))
    L = Q @ np.diag(-np.geomspace(0.5, 2e4, n)) @ Q.T + 0.5 * (M - M.T)
    c = rng.normal(size=n)
    return L, (lambda x: (L @ x.ravel() + c)[None]), rng.normal(size=(1, n))


def test_mixed_precision_lu_solves_to_double_precision_by_refinement():
    """The single-precision LU alone solves (I − γhJ) k = b to ~3e-5 relative here; refined with
    double-precision residuals the solve converges linearly, by that factor per refinement: one
    refinement (its predicted next correction is ≤ REFINE_PREDICT) leaves ≈ (3e-5)² (measured 1.1e-9)."""
    L, g, x0 = _stiff_linear()
    steppers = {p: RosenbrockW(g, lambda x: L, lu_precision=p) for p in ("double", "mixed")}
    b = np.random.default_rng(0).normal(size=len(L))
    sol = {}
    for p, s in steppers.items():
        s.start(0.0, x0)
        lu = s._lu(0.2)
        sol[p] = s._solve(lu, b)
    ref = sol["double"]
    unrefined = solve_factored(steppers["mixed"]._lu(0.2), b.astype(np.float32)).astype(np.float64)
    err = lambda v: np.abs(v - ref).max() / np.abs(ref).max()    # noqa: E731
    print(f"single-precision LU: unrefined {err(unrefined):.1e}, refined {err(sol['mixed']):.1e}")
    assert steppers["mixed"]._lu_factors[0].dtype == np.float32
    assert err(unrefined) > 1e-8 and err(sol["mixed"]) < min(10 * err(unrefined) ** 2, REFINE_PREDICT)
    s = steppers["mixed"]
    _, k = refined_solve(lambda v: solve_factored(s._lu(0.2), v), lambda v: v - 0.2 * GAMMA * (L @ v), b)
    assert k == 1


@pytest.mark.parametrize("dtype", [np.float64, np.float32])
def test_the_lu_is_taken_in_place_as_the_transposes_and_solves_w(dtype):
    """factor_transposed factorises a C-ordered W in its own memory (no transposing copy) and
    solve_factored solves W x = b (not Wᵀ x = b) to the precision's round-off; other layouts are refused."""
    rng = np.random.default_rng(3)
    A = rng.normal(size=(60, 60)) + 8 * np.eye(60) + np.triu(rng.normal(size=(60, 60)), 1) * 3
    b = rng.normal(size=60)
    W = A.astype(dtype)
    lu = factor_transposed(W)
    assert np.shares_memory(lu[0], W)
    x = solve_factored(lu, b.astype(dtype))
    tol = 1e-12 if dtype == np.float64 else 1e-4
    assert np.abs(A @ x - b).max() <= tol * np.abs(b).max()
    assert np.abs(A.T @ x - b).max() > 1e-2                 # the transpose's solution is another
    with pytest.raises(ValueError, match="C-contiguous"):
        factor_transposed(np.asfortranarray(A))


def test_mixed_precision_solve_of_a_right_hand_side_beyond_single_precision_is_nan_and_quiet():
    """A stage right-hand side beyond float32 (a trial stage far outside the domain, seen at level
    4) would overflow in the cast: the mixed solve returns NaN, without warnings, so that the step
    is rejected as one that left the domain; the double solve of the same b stays finite."""
    import warnings
    L, g, x0 = _stiff_linear()
    b = np.random.default_rng(1).normal(size=len(L))
    b[3] = 1e35
    sol = {}
    for p in ("double", "mixed"):
        s = RosenbrockW(g, lambda x: L, lu_precision=p)
        s.start(0.0, x0)
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            sol[p] = s._solve(s._lu(0.2), b)
    assert np.all(np.isfinite(sol["double"])) and np.all(np.isnan(sol["mixed"]))
    b[3] = 1e20                                  # large but within single precision: solved
    for p in ("double", "mixed"):
        s = RosenbrockW(g, lambda x: L, lu_precision=p)
        s.start(0.0, x0)
        sol[p] = s._solve(s._lu(0.2), b)
    assert np.abs(sol["mixed"] - sol["double"]).max() <= 1e-8 * np.abs(sol["double"]).max()  # refined


def test_threaded_lu_solves_the_same_systems_and_bad_thread_counts_are_refused(monkeypatch):
    """lu_threads = 2 factorises with two BLAS threads (threadpoolctl) and solves the same systems
    to round-off as one thread, double and mixed; the LU threads come back to the caller's after
    the factorisation; thread counts that are not whole numbers ≥ 1 are refused by name."""
    from threadpoolctl import threadpool_info, threadpool_limits
    L, g, x0 = _stiff_linear()
    b = np.random.default_rng(2).normal(size=len(L))
    for p in ("double", "mixed"):
        sol = []
        for n in (1, 2):
            s = RosenbrockW(g, lambda x: L, lu_precision=p, lu_threads=n)
            s.start(0.0, x0)
            with threadpool_limits(limits=1, user_api="blas"):
                sol.append(s._solve(s._lu(0.2), b))
                assert all(i["num_threads"] == 1 for i in threadpool_info() if i["user_api"] == "blas")
        # double: round-off; mixed: each within its refinement's error (≈ 1e-9 here) of the solution
        assert np.abs(sol[1] - sol[0]).max() <= (1e-12 if p == "double" else 1e-8) * np.abs(sol[0]).max()
    import bim_capsule.dynamics.rosenbrock as rb
    seen, lu_factor = [], rb.sla.lu_factor

    def recording(*a, **k):                       # the BLAS threads while the LU runs
        seen.append(max(i["num_threads"] for i in threadpool_info() if i["user_api"] == "blas"))
        return lu_factor(*a, **k)
    monkeypatch.setattr(rb.sla, "lu_factor", recording)
    for n in (1, 2):
        s = RosenbrockW(g, lambda x: L, lu_threads=n)
        s.start(0.0, x0)
        with threadpool_limits(limits=1, user_api="blas"):
            s._lu(0.3)
    assert seen[-1] == 2 and seen[-2] == 1
    for bad in (0, 1.5, -2, "two", None):
        with pytest.raises(ValueError, match="lu_threads"):
            RosenbrockW(g, lambda x: L, lu_threads=bad)


def test_mixed_precision_lu_integrates_the_same_steps_to_round_off():
    """Fixed steps of ROS34PW2 (stages, J terms, filtered error estimate) with the mixed-precision
    solves give the double-precision states and error estimates to within the refinement's error:
    ≤ 1e-9 relative (the refined solves' errors ≈ 1e-9 of the stage increments, h times smaller in the
    states; without the refinement 1e-5)."""
    L, g, x0 = _stiff_linear()
    out = {}
    for p in ("double", "mixed"):
        s = RosenbrockW(g, lambda x: L, lu_precision=p)
        s.start(0.0, x0)
        errs = []
        for h in (1e-3, 1e-3, 5e-3, 0.02, 0.02, 0.1):
            x1, e = s._attempt(h)
            s.x, s.u = x1, g(x1)
            errs.append(e)
        out[p] = (s.x, np.array(errs))
    (xd, ed), (xm, em) = out["double"], out["mixed"]
    assert np.abs(xm - xd).max() < 1e-9 * np.abs(xd).max()
    np.testing.assert_allclose(em, ed, rtol=1e-7)


def test_lu_precision_auto_is_mixed_from_level_4_and_bad_values_are_refused():
    from bim_capsule.dynamics.rosenbrock import MIXED_LU_NODES, resolve_lu_precision
    from bim_capsule.io.config import RunParams
    assert resolve_lu_precision("auto", 2562) == "mixed" and resolve_lu_precision("auto", 642) == "double"
    assert 642 < MIXED_LU_NODES <= 2562
    assert resolve_lu_precision("double", 2562) == "double"
    with pytest.raises(ValueError, match="run.lu_precision"):
        RunParams(lu_precision="single")
    with pytest.raises(ValueError, match="lu_precision"):
        RosenbrockW(lambda x: x, lambda x: np.eye(1), lu_precision="half")


def test_states_dense_output_does_not_overshoot_a_damped_stiff_mode():
    """x' = −λ(x − g(t)) with λh ≫ 1: accepted states near the slow solution g, but velocities
    −λ(x − g) of size λ·δ. The Hermite cubic through them overshoots by ~ h·λ·δ; the quadratic
    through the last three states stays within the states' own offset δ (dense_output.py)."""
    from bim_capsule.dynamics.dense_output import interpolate, quadratic, resolve_dense_output
    lam, h, delta = 1e4, 0.05, 1e-4
    g = lambda t: np.array([np.sin(t), np.cos(2 * t)])
    ts = [0.0, h, 2 * h]
    xs = [g(t) + delta * np.array([1.0, -1.0]) * (-1) ** i for i, t in enumerate(ts)]
    us = [-lam * (x - g(t)) for x, t in zip(xs, ts)]
    interval = (ts[1], xs[1], us[1], ts[2], xs[2], us[2])
    for t in np.linspace(ts[1], ts[2], 7)[1:-1]:
        herm = interpolate("hermite", (ts[0], xs[0]), interval, t)
        quad = interpolate("states", (ts[0], xs[0]), interval, t)
        assert np.abs(herm - g(t)).max() > 20 * delta                # measured 62 … 148 δ
        assert np.abs(quad - g(t)).max() < 2.5 * delta               # measured 0.19 … 0.98 δ
        # without an earlier state (a run's first step) it is the Hermite cubic
        assert np.array_equal(interpolate("states", None, interval, t), herm)
    # exact for a quadratic, at the three nodes and between them
    q = lambda t: 1.0 - 2.0 * t + 3.0 * t * t
    for t in (0.1, 0.25, 0.3, 0.4):
        assert quadratic(0.1, q(0.1), 0.3, q(0.3), 0.4, q(0.4), t) == pytest.approx(q(t), rel=1e-12)
    assert resolve_dense_output("auto", 2562) == "states" and resolve_dense_output("auto", 642) == "hermite"
    assert resolve_dense_output("hermite", 2562) == "hermite"
    from bim_capsule.io.config import parse_config
    with pytest.raises(ValueError, match=r"run.dense_output must be one of \('auto', 'hermite', 'states'\)"):
        parse_config({"capsule": {"level": 1}, "run": {"dense_output": "linear"}})


def test_step_growth_is_capped_by_max_growth():
    """h grows by at most max_growth per accepted step (the default 4 lets this problem grow faster)."""
    L = np.array([[-1.0, 0.0], [0.0, -1e4]])
    g = lambda x: (L @ x.ravel() + np.array([0.0, 1e4]))[None]   # noqa: E731
    ratios = {}
    for growth in (4.0, 1.5):
        s = RosenbrockW(g, lambda x: L, rtol=1e-6, atol=1e-9, dt0=1e-5, dt_max=1.0, t_stop=5.0,
                        max_growth=growth)
        s.start(0.0, np.array([[1.0, 0.0]]))
        hs = []
        while s.t < 5.0:
            t0, *_ = s.step()
            hs.append(s.t - t0)
        ratios[growth] = max(b / a for a, b in zip(hs[:-2], hs[1:-1]))   # the last step meets t_stop
        np.testing.assert_allclose(s.x[0], [np.exp(-5.0), 1.0], rtol=1e-4)
    assert ratios[1.5] <= 1.5 + 1e-12 < ratios[4.0]
    with pytest.raises(ValueError, match="max_growth"):
        RosenbrockW(g, lambda x: L, max_growth=1.0)


@pytest.mark.parametrize("cut", [0.2, 0.5])
def test_a_trial_stage_outside_the_domain_cuts_the_step_by_domain_cut(cut):
    """A velocity that raises one of reject_on at a trial stage: the step is rejected, counted as
    leaving the domain, and retried with domain_cut × h."""
    class Outside(Exception):
        pass

    calls = {"n": 0}

    def v(x):
        calls["n"] += 1
        if calls["n"] == 3:                 # the second stage of the first step
            raise Outside
        return -x

    s = RosenbrockW(v, lambda x: -np.eye(2), dt0=0.1, reject_on=(Outside,), domain_cut=cut,
                    jac_every=1)
    s.start(0.0, np.array([[1.0, 2.0]]))
    t0, *_ = s.step()
    assert s.counters["rejected"] == s.counters["rejected_domain"] == 1
    assert s.t - t0 == pytest.approx(cut * 0.1, rel=1e-12)
    # a first try, with the J built at the start (age 0); no second rejected try of the step
    assert s.counters["rejected_new_j"] == 1 and s.counters["rejected_repeat"] == 0

    def twice(x):                                   # the first two tries of the first step fail
        calls["n"] += 1
        if calls["n"] in (3, 6):
            raise Outside
        return -x

    calls["n"] = 0
    s2 = RosenbrockW(twice, lambda x: -np.eye(2), dt0=0.1, reject_on=(Outside,), domain_cut=cut,
                     jac_every=1)
    s2.start(0.0, np.array([[1.0, 2.0]]))
    s2.step()
    assert s2.counters["rejected"] == 2 and s2.counters["rejected_repeat"] == 1
    with pytest.raises(ValueError, match="domain_cut"):
        RosenbrockW(v, lambda x: -np.eye(2), domain_cut=1.0)


def _curved_at_start(level=2, **run):
    from bim_capsule.dynamics.model import CapsuleModel
    from bim_capsule.geometry.orientation import place
    from bim_capsule.io.config import parse_config
    cfg = parse_config({"capsule": {"shape": "curved", "r_p": 4.8, "K": 0.36, "level": level},
                        "membrane": {"Ca": 0.12, "kappa_b": 0.04},
                        "initial": {"alpha_deg": 30.0, "beta_deg": 60.0},
                        "run": {"scheme": "ab2", **run}})
    model = CapsuleModel.from_config(cfg)
    return cfg, model, place(model.rest.x, model.rest.tips, model.rest.marker, cfg.initial.alpha,
                             cfg.initial.beta)


def test_the_power_iteration_finds_the_stiffest_rate_of_the_velocity_jacobian():
    """spectral_radius against the eigenvalues of the dense J of finite differences (level 2; at level
    1 the curved capsule's rest state has growing modes, λ = +5.4 and +3.2, and no AB2 step is stable)."""
    from bim_capsule.dynamics.ab2 import spectral_radius
    _, model, x = _curved_at_start()
    u0, eps, n = model.velocity(x), 1e-6, x.size
    J = np.empty((n, n))
    for k in range(n):
        dx = np.zeros(n)
        dx[k] = eps
        J[:, k] = ((model.velocity(x + dx.reshape(x.shape)) - u0) / eps).ravel()
    lam = np.linalg.eigvals(J)
    top = lam[np.argmax(np.abs(lam))]
    assert top.real < 0 and abs(top.imag) < 1e-3 * abs(top)       # stiff, real, decaying
    rate = spectral_radius(model.velocity, x)
    assert 0.9 * abs(top) <= rate <= 1.01 * abs(top), (rate, abs(top))


def test_ab2_beyond_its_stability_limit_is_refused_and_the_limit_is_sharp():
    """make_stepper refuses an AB2 step with Δt·|λ|max > 1, naming run.step_factor and the largest
    allowed value; 0.9× that value runs, 1.3× of it (the guard bypassed) blows up (level 2: max |u|
    stays 0.52 γ̇c at 0.8× and 0.95×, grows to 7 at 1.05×, 84 at 1.3× within 300 steps)."""
    from bim_capsule.dynamics import ab2
    from bim_capsule.dynamics.ab2 import ab2_step_size, spectral_radius
    from bim_capsule.dynamics.simulation import make_stepper
    cfg, model, x = _curved_at_start()
    rate = spectral_radius(model.velocity, x, iterations=60)
    limit = cfg.run.step_factor / (ab2_step_size(x, cfg.Ca, cfg.run.step_factor) * rate)
    with pytest.raises(ValueError, match=r"run\.step_factor = .* use run\.step_factor < "):
        make_stepper(cfg.with_run(step_factor=1.3 * limit), model, x)

    def largest_speed(factor, steps=300):
        """max |u| (γ̇c) over the steps; inf once the state is not finite."""
        st = AB2(model.velocity, ab2_step_size(x, cfg.Ca, factor))
        st.start(0.0, x)
        top = 0.0
        for _ in range(steps):
            st.step()
            top = max(top, float(np.abs(st.u).max()))
            if not np.isfinite(top):
                return np.inf
        return top

    assert isinstance(make_stepper(cfg.with_run(step_factor=0.9 * limit), model, x), AB2)
    assert largest_speed(0.9 * limit) < 1.0        # stable: the shear's speeds, 0.52 at the tips
    assert largest_speed(1.3 * limit) > 20.0       # unstable: the stiffest modes grow
    assert ab2.AB2_STABILITY == 1.0
