"""Run a benchmark script's worker in another source tree (an old commit's worktree, say).

    run_in_tree(tree, script, args, threads=None) → the JSON object the worker printed last
    ensure_old_tree(path, commit) → the worktree of an old commit, made if missing

The worker runs `python SCRIPT --worker ARGS` in a subprocess whose PYTHONPATH is the tree, so
that it imports that tree's bim_capsule; it must print a JSON line with a "bim_capsule" key (the
module's path), which is checked to lie in the tree. Used by bench_speed.py and compare_kernels.py.
"""
import json
import os
import subprocess
import sys


def run_in_tree(tree, script, args, threads=None):
    """The worker's JSON result; RuntimeError when it fails or imported another tree's code."""
    env = dict(os.environ, PYTHONPATH=tree)
    env.setdefault("NUMBA_THREADING_LAYER", "workqueue")
    if threads:
        env["NUMBA_NUM_THREADS"] = str(threads)
    cmd = [sys.executable, os.path.abspath(script), "--worker"] + list(args)
    p = subprocess.run(cmd, env=env, capture_output=True, text=True, cwd=tree)
    if p.returncode:
        raise RuntimeError(f"worker in {tree} failed:\n{p.stderr[-3000:]}")
    res = json.loads(p.stdout.strip().splitlines()[-1])
    if not res["bim_capsule"].startswith(os.path.realpath(tree)):
        raise RuntimeError(f"worker in {tree} imported {res['bim_capsule']}")
    return res


_ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


def ensure_old_tree(path, commit):
    """The git worktree of ``commit`` at ``path`` (made with `git worktree add --detach` if missing;
    RuntimeError if it is at another commit); returns its real path."""
    if not os.path.isdir(path):
        subprocess.run(["git", "-C", _ROOT, "worktree", "add", "--detach", path, commit], check=True)
    head = subprocess.run(["git", "-C", path, "rev-parse", "HEAD"], capture_output=True,
                          text=True, check=True).stdout.strip()
    if not head.startswith(commit):
        raise RuntimeError(f"{path} is at {head[:10]}, not {commit}")
    return os.path.realpath(path)
