"""Validation tables of the finite-element reference (issue 5), printed as markdown.

    .venv/bin/python benchmarks/bench_fem.py                 # all tables (≈ 20–30 min on 2 cores)
    .venv/bin/python benchmarks/bench_fem.py --tables spheroids,box
    .venv/bin/python benchmarks/bench_fem.py --quick          # coarse meshes, a few minutes

Tables: (1) rigid spheroids r = 2 and 4.8, XA … YH and B against references.md, before (walls
u = u∞) and after the far-field box correction, with DOFs, time and peak memory; (2) the box
study (r = 2 at L = 6, 10, 16); (3) the curved capsule's refinement table; (4) problem (a) on
the sphere (single-layer cases) and on the r = 4.8 spheroid (translating-ellipsoid traction).
Every case runs in its own process, so times and peak memory (getrusage) are per case.
Nondimensional units: lengths c, μ = 1, γ̇ = 1.
"""
import argparse
import json
import os
import subprocess
import sys
import time

import numpy as np

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
FUNCTIONS = ("XA", "YA", "XC", "YC", "YH", "B")


# -- cases (run in a subprocess) ----------------------------------------------------------------
def case_rigid(shape, mesh, alpha=0.0, beta=np.pi / 2):
    from bim_capsule.geometry import CapsuleShape
    from fem_capsule.mesh import MeshParams, build_box_mesh
    from fem_capsule.rigid import rigid_resistance
    from fem_capsule.surface import AnalyticSurface
    t0 = time.perf_counter()
    surf = AnalyticSurface(CapsuleShape(**shape), alpha, beta)
    box = build_box_mesh(surf, MeshParams(**mesh), variant="hole", log=None)
    res = rigid_resistance(box, log=None)
    R = res.resistance
    return {"functions": res.functions, "raw": res.raw["functions"], "n_dofs": res.n_dofs,
            "seconds": time.perf_counter() - t0, "factor_seconds": res.stats["factor_seconds"],
            "solve_seconds": res.stats["solve_seconds"], "mesh_seconds": box.stats["mesh_seconds"],
            "peak_memory_gb": res.stats["peak_memory_gb"], "h_s": box.params.h_s,
            "diag": np.concatenate([np.diag(R[:3, :3]) / (6 * np.pi), np.diag(R[3:, 3:]) / (8 * np.pi)]).tolist(),
            "free_velocity": res.free_velocity.tolist(), "free_spin": res.free_spin.tolist(),
            "tetrahedra": box.stats["tetrahedra"]}


def _ellipsoid_traction(r, U):
    from fem_capsule.exact import prolate_resistance_functions
    ex = prolate_resistance_functions(r)
    b = 1.0 / r
    F = 6 * np.pi * np.array([ex["XA"], ex["YA"], ex["YA"]]) * U
    return lambda x: np.outer((x[:, 0] ** 2 + (x[:, 1] ** 2 + x[:, 2] ** 2) / b ** 4) ** -0.5, F / (4 * np.pi * b * b))


def case_membrane(shape, mesh):
    from bim_capsule.geometry import CapsuleShape, build_rest_mesh
    from fem_capsule.interface import MembraneProblem
    from fem_capsule.mesh import MeshParams, build_box_mesh
    from fem_capsule.surface import AnalyticSurface
    t0 = time.perf_counter()
    cs = CapsuleShape(**shape)
    box = build_box_mesh(AnalyticSurface(cs), MeshParams(**mesh), variant="interface", log=None)
    prob = MembraneProblem(box, log=None)
    pts = build_rest_mesh(cs).x
    U, Om = np.array([1.0, 0.3, -0.2]), np.array([0.2, -0.5, 1.0])
    if cs.shape == "sphere":
        cases = {"translate Δf = 3U/2": (lambda x: np.broadcast_to(1.5 * U, x.shape).copy(), lambda x: np.broadcast_to(U, x.shape), np.linalg.norm(U)),
                 "rotate Δf = 3Ω×x": (lambda x: 3 * np.cross(Om, x), lambda x: np.cross(Om, x), np.linalg.norm(Om)),
                 "normal Δf = n": (lambda x: x / np.linalg.norm(x, axis=1, keepdims=True), lambda x: 0 * x, 1.0)}
    else:
        ex, ez = np.array([1.0, 0, 0]), np.array([0, 0, 1.0])
        cases = {"axial translation": (_ellipsoid_traction(cs.r_p, ex), lambda x: np.broadcast_to(ex, x.shape), 1.0),
                 "transverse translation": (_ellipsoid_traction(cs.r_p, ez), lambda x: np.broadcast_to(ez, x.shape), 1.0)}
    rows = {}
    for name, (f, exact, scale) in cases.items():
        res = prob.velocity(f, pts)
        e = np.linalg.norm(res.velocity - exact(pts), axis=1).max() / scale
        eb = np.linalg.norm(res.velocity_box - exact(pts), axis=1).max() / scale
        rows[name] = {"error": float(e), "error_box": float(eb)}
    return {"rows": rows, "n_dofs": prob.stokes.n_dofs, "seconds": time.perf_counter() - t0,
            "factor_seconds": prob.stokes.factor_seconds, "peak_memory_gb": res.stats["peak_memory_gb"],
            "n_points": len(pts), "h_s": box.params.h_s}


def run_in_subprocess(kind, **kw):
    """Run one case in a fresh interpreter; returns its result dictionary."""
    cmd = [sys.executable, os.path.abspath(__file__), "--case", json.dumps({"kind": kind, **kw})]
    env = dict(os.environ, PYTHONPATH=ROOT + os.pathsep + os.environ.get("PYTHONPATH", ""))
    out = subprocess.run(cmd, capture_output=True, text=True, env=env, cwd=ROOT)
    if out.returncode != 0:
        raise RuntimeError(f"case {kind} {kw} failed:\n{out.stderr[-3000:]}")
    line = [ln for ln in out.stdout.splitlines() if ln.startswith("RESULT ")][-1]
    return json.loads(line[len("RESULT "):])


# -- tables -------------------------------------------------------------------------------------
def pct(x):
    return f"{100 * x:+.3f} %"


def table_spheroids(quick):
    from fem_capsule.exact import prolate_resistance_functions
    meshes = {2.0: {"L": 10.0}, 4.8: {"L": 10.0}}          # defaults: h_s = a/4, N = 30
    if quick:
        meshes = {2.0: {"L": 10.0, "h_s": 0.15, "curvature": 15}, 4.8: {"L": 10.0, "h_s": 0.08, "curvature": 15}}
    print("\n## Rigid prolate spheroids (problem (b)) against references.md\n")
    for r, mesh in meshes.items():
        res = run_in_subprocess("rigid", shape={"shape": "prolate", "r_p": r}, mesh=mesh)
        ex = prolate_resistance_functions(r)
        print(f"r = {r}: mesh {json.dumps(mesh)} (h_s = {res['h_s']:.4f}), {res['tetrahedra']} tets, "
              f"{res['n_dofs']} DOFs, total {res['seconds']:.1f} s (mesh {res['mesh_seconds']:.1f} s, "
              f"factorisation {res['factor_seconds']:.1f} s, 23 solves {res['solve_seconds']:.1f} s), "
              f"peak memory {res['peak_memory_gb']:.2f} GB\n")
        print("| function | exact | FEM, walls u = u∞ | error | FEM, box-corrected | error |")
        print("|---|---|---|---|---|---|")
        for k in FUNCTIONS:
            raw, cor = res["raw"][k], res["functions"][k]
            print(f"| {k} | {ex[k]:.5f} | {raw:.5f} | {pct(raw / ex[k] - 1)} | {cor:.5f} | {pct(cor / ex[k] - 1)} |")
        print(f"| ell | {ex['ell']:.4f} | {res['raw']['ell']:.4f} | | {res['functions']['ell']:.4f} | {pct(res['functions']['ell'] / ex['ell'] - 1)} |\n")


def table_box(quick):
    from fem_capsule.exact import prolate_resistance_functions
    ex = prolate_resistance_functions(2.0)
    print("\n## Box study: r = 2, same near mesh, growing box\n")
    print("| L | DOFs | XA raw | XA corrected | YA raw | YA corrected | YC raw | YC corrected | time |")
    print("|---|---|---|---|---|---|---|---|---|")
    for L in ((6.0, 12.0) if quick else (6.0, 10.0, 16.0)):
        mesh = {"L": L, "h_s": 0.15 if quick else 0.125, "curvature": 15 if quick else 30}
        res = run_in_subprocess("rigid", shape={"shape": "prolate", "r_p": 2.0}, mesh=mesh)
        cells = []
        for k in ("XA", "YA", "YC"):
            cells += [pct(res["raw"][k] / ex[k] - 1), pct(res["functions"][k] / ex[k] - 1)]
        print(f"| {L:g} | {res['n_dofs']} | " + " | ".join(cells) + f" | {res['seconds']:.0f} s |")


def table_curved(quick):
    print("\n## Curved capsule r = 4.8, K = 0.36, rest orientation: refinement\n")
    print("Normalised diagonal resistances A_ii/6π, C_ii/8π (torques about the tip midpoint), free-particle "
          "spin Ω_z and drift U_y in u∞ = (y, 0, 0).\n")
    levels = [(0.4, 12), (0.3, 18), (0.22, 25)] if quick else [(0.4, 15), (0.3, 22), (0.22, 30), (0.17, 40)]
    a = 1 / 4.8
    print("| h_s | N | DOFs | A_xx | A_yy | A_zz | C_xx | C_yy | C_zz | Ω_z | U_y | max change | time | memory |")
    print("|---|---|---|---|---|---|---|---|---|---|---|---|---|---|")
    prev = None
    for f, N in levels:
        mesh = {"L": 10.0, "h_s": round(f * a, 4), "curvature": N}
        res = run_in_subprocess("rigid", shape={"shape": "curved", "r_p": 4.8, "K": 0.36}, mesh=mesh)
        vals = np.array(res["diag"] + [res["free_spin"][2], res["free_velocity"][1]])
        change = "" if prev is None else f"{100 * np.max(np.abs(vals[:7] - prev[:7]) / np.abs(vals[:7])):.2f} %"
        prev = vals
        print(f"| {mesh['h_s']:.4f} | {N} | {res['n_dofs']} | " + " | ".join(f"{v:.5f}" for v in vals)
              + f" | {change} | {res['seconds']:.0f} s | {res['peak_memory_gb']:.1f} GB |")


def table_membrane(quick):
    print("\n## Problem (a): membrane velocity for exact single layers\n")
    runs = [({"shape": "sphere", "r_p": 1.0, "level": 3}, {"L": 8.0, "h_s": 0.2 if quick else 0.1, "h_far": 2.0, "curvature": 0}),
            ({"shape": "prolate", "r_p": 4.8, "level": 3}, {"L": 8.0, "h_s": 0.08 if quick else 0.05, "h_far": 2.5,
                                                           "curvature": 15 if quick else 30})]
    print("| body | mesh | DOFs | case | max error, exact far field on walls | max error, u = u∞ on walls | time | memory |")
    print("|---|---|---|---|---|---|---|---|")
    for shape, mesh in runs:
        res = run_in_subprocess("membrane", shape=shape, mesh=mesh)
        for name, row in res["rows"].items():
            print(f"| {shape['shape']} r={shape['r_p']:g} | h_s={mesh['h_s']}, N={mesh['curvature']}, L={mesh['L']:g} | "
                  f"{res['n_dofs']} | {name} | {100 * row['error']:.3f} % | {100 * row['error_box']:.3f} % | "
                  f"{res['seconds']:.0f} s | {res['peak_memory_gb']:.1f} GB |")
    print("\nErrors: max over the 642 BIM nodes of |u − u_exact| / |U| (|Ω| a; |Δf| a/μ for the normal load).")


TABLES = {"spheroids": table_spheroids, "box": table_box, "curved": table_curved, "membrane": table_membrane}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--tables", default=",".join(TABLES), help=f"comma-separated subset of {list(TABLES)}")
    ap.add_argument("--quick", action="store_true", help="coarse meshes")
    ap.add_argument("--case", help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.case:
        spec = json.loads(args.case)
        kind = spec.pop("kind")
        res = case_rigid(**spec) if kind == "rigid" else case_membrane(**spec)
        print("RESULT " + json.dumps(res), flush=True)
        return
    import platform
    print(f"# bench_fem ({'quick' if args.quick else 'full'}), {platform.node()}, {os.cpu_count()} cores, "
          f"{time.strftime('%Y-%m-%d %H:%M')}")
    for name in args.tables.split(","):
        TABLES[name.strip()](args.quick)


if __name__ == "__main__":
    main()
