"""The analysis of a run folder: DIR/trajectory.h5 → DIR/analysis.json (and DIR/figures/).

    analyze_run(DIR, window, n_bins, l_ref, figures, write=True, traj=None) → the summary dict

summary.analyze does the numbers; plots/orbit_figures.py draws them. Times in 1/γ̇.
"""
import os

from bim_capsule.io.atomic import write_json_atomic
from bim_capsule.io.trajectory import TRAJECTORY


def load_run(run_dir):
    """(path, trajectory dict) of DIR/trajectory.h5; FileNotFoundError or TrajectoryFileError."""
    from bim_capsule.io.trajectory import read_trajectory
    path = os.path.join(run_dir, TRAJECTORY)
    if not os.path.isfile(path):
        raise FileNotFoundError(f"no {TRAJECTORY} in {run_dir!r} (give the run's output folder)")
    return path, read_trajectory(path)


def analyze_run(run_dir, window=None, n_bins=None, l_ref=None, figures=True, write=True, traj=None):
    """Analyse DIR/trajectory.h5: the summary of summary.analyze plus its provenance.

    window : (t0, t1) in 1/γ̇ (None: the whole run); n_bins: φ bins of θ̄(φ) (None: N_BINS)
    l_ref  : Jeffery ℓ to compare φ(t) with; figures: draw DIR/figures/
    write  : write DIR/analysis.json; traj: the trajectory if already read (not read again)
    """
    from bim_capsule import __version__
    from ..analysis.jeffery_fit import N_BINS
    from ..analysis.summary import analyze
    path = os.path.join(run_dir, TRAJECTORY)
    if traj is None:
        path, traj = load_run(run_dir)
    res = analyze(traj, window=window, n_bins=n_bins or N_BINS, l_ref=l_ref)
    s = res["summary"]
    s["source"] = os.path.abspath(path)
    s["version"] = __version__
    s["run_status"] = traj["attrs"].get("status")
    if figures:
        from ..plots.orbit_figures import make_figures
        figs = make_figures(res, os.path.join(run_dir, "figures"))
        s["figures"] = {k: [os.path.relpath(p, run_dir) for p in v] for k, v in figs.items()}
    if write:
        write_json_atomic(os.path.join(run_dir, "analysis.json"), s)
    return s
