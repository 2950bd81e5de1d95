"""What a sparse W would cost (issue 14): the implicit integrator's matrix W = I − γh J with J built
from the mobility's near field only, tapered, factorised by a sparse LU, against the dense LU of
the full J.

    .venv/bin/python benchmarks/bench_sparse_w.py                        # levels 2 3, radii 2 4
    .venv/bin/python benchmarks/bench_sparse_w.py --levels 4 --radii 2 4 --from results/ladder/C1-L4-meyer
    .venv/bin/python benchmarks/bench_sparse_w.py --from results/ladder/C1-L4-meyer --ilu 1e-3 1e-4 --no-direct

J_near = ∇u∞ + (D ∘ w)·(K_in + K_b), w_ij = φ(|x_i − x_j| / (R h̄)) per 3×3 block, φ(r) = (1 − r)⁴₊(4r + 1)
the Wendland C² function (positive definite in 3-D, so D ∘ w keeps D's positivity: the Schur product
theorem; a sharp cut at 4 edges made the level-3 runs of bench_step_limits.py unstable), h̄ the mean
edge length, R the radius in edge lengths; the bending balance's rank-6 term is left out (a W-method
keeps its order with any W). The capsule: the ladder's C = 1 case (bench_step_limits.ladder_config)
at rest, or the state of a run's checkpoint (--from: a run folder). h is the run's typical step
(--h, 1/γ̇). Printed per level and radius: the kept blocks, nnz(J_near) and nnz(L + U) of SuperLU
(scipy.sparse.linalg.splu, COLAMD order), its factorisation and one solve, against the dense LU of
the full J in double and single precision (scipy.linalg.lu_factor) and one of its solves; the
near-field J's largest relative deviation from the full J on the stiffest mode (the eigenvector of
the full J with the most negative real part, by a few power steps on W⁻¹: |(J_near − J) v| / |J v|).
The full J is built densely here (the dense mobility): the benchmark measures the linear algebra a
sparse W would need, not a near-field builder. One thread (BLAS and numba), one machine, side by side.

With --ilu DROP [DROP ...]: W_near solved iteratively instead, GMRES (restart 30) preconditioned by
an incomplete LU (scipy.sparse.linalg.spilu, drop tolerance DROP, fill factor --fill) to a relative
residual --gmres-tol on a random right-hand side (every mode excited): the ILU's time and nnz,
GMRES iterations and time per solve (a W-method needs its W solved accurately: the tolerance is
well below the integrator's; a solve of each stage and of the error estimate, five per step).
"""
import argparse
import os
import time

os.environ.setdefault("NUMBA_NUM_THREADS", "1")

import numpy as np  # noqa: E402
import scipy.linalg as sla  # noqa: E402
import scipy.sparse as sp  # noqa: E402
import scipy.sparse.linalg as spla  # noqa: E402

from bench_step_limits import ladder_config, wendland  # noqa: E402
from bim_capsule.dynamics.rosenbrock import GAMMA  # noqa: E402    ROS34PW2's γ


def state(level, run_dir):
    """(model, x): the ladder's C = 1 case at level and its start, or a run folder's checkpoint."""
    from bim_capsule.dynamics.model import CapsuleModel
    from bim_capsule.geometry.orientation import place
    if run_dir:
        from bim_capsule.io.config import loads_config
        from bim_capsule.io.trajectory import read_trajectory, run_file
        traj = read_trajectory(run_file(run_dir))
        cfg = loads_config(traj["attrs"]["config"])
        return CapsuleModel.from_config(cfg), np.array(traj["checkpoint"]["x"])
    cfg = ladder_config(level, "meyer", 1.0)
    model = CapsuleModel.from_config(cfg)
    return model, place(model.rest.x, model.rest.tips, model.rest.marker, cfg.initial.alpha, cfg.initial.beta)


def timed(f, *a, repeat=1):
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = f(*a)
        best = min(best, time.perf_counter() - t0)
    return out, best


def near_jacobian(model, x, D, K, radius):
    """Sparse J_near (CSR) and the kept fraction of the 3×3 blocks."""
    from bim_capsule.geometry.topology import edges
    from bim_capsule.stokes.shear_flow import GRADIENT
    n = len(x)
    e = edges(model.faces)
    h = float(np.linalg.norm(x[e[:, 0]] - x[e[:, 1]], axis=1).mean())
    r = np.linalg.norm(x[:, None, :] - x[None, :, :], axis=2) / (radius * h)
    w = wendland(r)
    i, j = np.nonzero(w)
    blocks = D.reshape(n, 3, n, 3)[i, :, j, :] * w[i, j][:, None, None]
    Dn = sp.bsr_matrix((blocks, j, np.searchsorted(i, np.arange(n + 1))), shape=(3 * n, 3 * n)).tocsr()
    J = (Dn @ K).tocsr() + sp.kron(sp.identity(n), sp.csr_matrix(GRADIENT), format="csr")
    return J, len(i) / n ** 2


def gmres_solve(W, ilu, b, tol):
    """W x = b by GMRES (restart 30) preconditioned with the incomplete LU ilu: (x, iterations,
    relative residual |b − W x| / |b|)."""
    its = [0]

    def count(_):
        its[0] += 1
    M = spla.LinearOperator(W.shape, matvec=ilu.solve)
    xs, _ = spla.gmres(W, b, tol=tol, atol=0.0, restart=30, maxiter=20, M=M, callback=count,
                       callback_type="pr_norm")
    return xs, its[0], float(np.linalg.norm(b - W @ xs) / np.linalg.norm(b))


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--levels", type=int, nargs="+", default=[2, 3])
    ap.add_argument("--radii", type=float, nargs="+", default=[2.0, 4.0], help="taper radii, mean edge lengths")
    ap.add_argument("--h", type=float, default=0.05, help="the step h in W = I − γhJ (1/γ̇, default 0.05)")
    ap.add_argument("--from", dest="run_dir", help="take the capsule's state from this run folder (one level)")
    ap.add_argument("--order", default="COLAMD", choices=["COLAMD", "MMD_AT_PLUS_A", "MMD_ATA", "NATURAL"],
                    help="SuperLU's column ordering (default COLAMD: at level 3 the MMD ones gave 1.3–7× longer LUs)")
    ap.add_argument("--repeat", type=int, default=2, help="timings: best of this many (default 2)")
    ap.add_argument("--ilu", type=float, nargs="+", default=[],
                    help="also solve W_near by ILU(drop)-preconditioned GMRES, per drop tolerance")
    ap.add_argument("--fill", type=float, default=10.0, help="spilu's fill factor (default 10)")
    ap.add_argument("--gmres-tol", type=float, default=1e-10, help="GMRES relative residual (default 1e-10)")
    ap.add_argument("--no-direct", action="store_true", help="skip SuperLU's full LU of W_near")
    a = ap.parse_args()
    if a.h <= 0 or a.repeat < 1 or any(r <= 0 for r in a.radii):
        ap.error("--h, --repeat and every --radii must be > 0")
    from threadpoolctl import threadpool_limits
    from bim_capsule.dynamics.jacobian import assemble_jacobian, distance_coloring, force_jacobian
    levels = [None] if a.run_dir else a.levels
    print(f"W = I − γhJ, h = {a.h:g}, one thread; times in s (best of {a.repeat})")
    print(f"{'level':>5} {'nodes':>6} {'J':>9} {'blocks':>7} {'nnz(J)':>10} {'nnz(L+U)':>10} "
          f"{'LU s':>7} {'solve s':>8} {'|ΔJv|/|Jv|':>10}")
    with threadpool_limits(limits=1, user_api="blas"):
        for level in levels:
            model, x = state(level, a.run_dir)
            n = len(x)
            lv = int(round(np.log((n - 2) / 10) / np.log(4)))      # icosphere: N = 10·4^L + 2
            colors, support = distance_coloring(model.faces, n)
            K_in, K_b = force_jacobian(model.membrane.local_force_parts, x, colors, support)
            D = model.disturbance_matrix(x)
            J = assemble_jacobian(model, x, D, K_in, K_b)
            gh = GAMMA * a.h
            b = np.random.default_rng(0).standard_normal(3 * n)
            # the stiffest modes: a few power steps on J (its largest |eigenvalues| are the stiff ones)
            v = b / np.linalg.norm(b)
            for _ in range(40):
                v = J @ v
                v /= np.linalg.norm(v)
            Jv = J @ v
            for prec, dt in (("double", np.float64), ("single", np.float32)):
                W = (np.eye(3 * n) - gh * J).astype(dt)
                lu, t_lu = timed(lambda: sla.lu_factor(W.copy(), check_finite=False), repeat=a.repeat)
                _, t_s = timed(lambda: sla.lu_solve(lu, b.astype(dt), check_finite=False), repeat=a.repeat)
                print(f"{lv:>5} {n:>6} {'dense ' + prec[0]:>9} {1.0:>7.3f} {9 * n * n:>10} {9 * n * n:>10} "
                      f"{t_lu:>7.3f} {t_s:>8.4f} {0.0:>10.2g}", flush=True)
                del W, lu
            K = (K_in + K_b).tocsr()
            for radius in a.radii:
                Jn, fill = near_jacobian(model, x, D, K, radius)
                Wn = (sp.identity(3 * n, format="csc") - gh * Jn).tocsc()
                dev = np.linalg.norm(Jn @ v - Jv) / np.linalg.norm(Jv)
                if not a.no_direct:
                    lu, t_lu = timed(lambda: spla.splu(Wn, permc_spec=a.order), repeat=a.repeat)
                    _, t_s = timed(lambda: lu.solve(b), repeat=a.repeat)
                    print(f"{lv:>5} {n:>6} {'R ' + format(radius, 'g'):>9} {fill:>7.3f} {Jn.nnz:>10} "
                          f"{lu.L.nnz + lu.U.nnz:>10} {t_lu:>7.3f} {t_s:>8.4f} {dev:>10.2g}", flush=True)
                    del lu
                Wr = Wn.tocsr()
                for drop in a.ilu:
                    ilu, t_ilu = timed(lambda: spla.spilu(Wn, drop_tol=drop, fill_factor=a.fill,
                                                          permc_spec=a.order), repeat=a.repeat)
                    (xs, its, res), t_g = timed(lambda: gmres_solve(Wr, ilu, b, a.gmres_tol), repeat=a.repeat)
                    print(f"{lv:>5} {n:>6} {'R ' + format(radius, 'g'):>9} {fill:>7.3f} {Jn.nnz:>10} "
                          f"{ilu.L.nnz + ilu.U.nnz:>10} {t_ilu:>7.3f} {t_g:>8.4f} {dev:>10.2g}   ILU {drop:g}: "
                          f"{its} GMRES iterations, residual {res:.1e}", flush=True)
            del D, J


if __name__ == "__main__":
    main()
