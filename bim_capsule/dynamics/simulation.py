"""The run loop: integrate a capsule in shear, record observables, checkpoint, stop when unstable.

    simulate(cfg, out_dir)  →  dict of arrays (the layout of io/trajectory.py)

Observables are recorded every `run.output_every` (interpolated to the exact output times with a
cubic Hermite polynomial inside each step), node positions every `run.snapshot_every`. With an
out_dir the whole file DIR/trajectory.h5 is rewritten atomically every `run.checkpoint_every`
wall-clock seconds, with the integrator state, so `resume=True` continues a killed run exactly.
"""
import math
import os
import subprocess
import time

import numpy as np

from .. import __version__
from ..geometry.metrics import (edge_lengths, enclosed_volume, face_area_vectors, surface_area,
                                vertex_normals, volume_centroid)
from ..geometry.orientation import body_normal, end_to_end, place
from ..geometry.topology import edges
from ..io.config import RunConfig, config_to_dict, dumps_config, loads_config
from ..io.trajectory import SERIES, read_trajectory, write_trajectory
from .integrators import AB2, ab2_step_size, hermite
from .model import CapsuleModel

# what may differ between a run and its resumption
_RESUMABLE_CHANGES = ("t_end", "checkpoint_every")


class RunUnstable(RuntimeError):
    """The run went unstable (NaN, inverted triangle, volume change); `.trajectory` holds the data so far."""

    def __init__(self, message, trajectory=None):
        super().__init__(message)
        self.trajectory = trajectory


def git_revision():
    """The git revision of the package's checkout, or "unknown"."""
    try:
        return subprocess.run(["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                              cwd=os.path.dirname(__file__), timeout=5).stdout.strip() or "unknown"
    except (OSError, subprocess.SubprocessError):
        return "unknown"


def make_stepper(cfg: RunConfig, model: CapsuleModel, x0):
    """The integrator of cfg.run.scheme for the model's velocity."""
    if cfg.run.scheme == "ab2":
        return AB2(model.velocity, ab2_step_size(x0, cfg.Ca, cfg.run.step_factor))
    from .implicit import make_implicit_stepper
    return make_implicit_stepper(cfg, model)


def measure(x, model: CapsuleModel, edge_list):
    """Observables of one configuration: p, n, com, volume, area, energies, edge extremes."""
    r = model.rest
    e_in, e_b = model.membrane.energy(x)
    le = edge_lengths(x, edge_list)
    return {"p": end_to_end(x, r.tips), "n": body_normal(x, r.tips, r.marker),
            "com": volume_centroid(x, r.faces), "volume": enclosed_volume(x, r.faces),
            "area": surface_area(x, r.faces), "energy": e_in + e_b, "energy_inplane": e_in,
            "energy_bending": e_b, "edge_min": le.min(), "edge_max": le.max()}


def instability(x, faces, volume0, max_change):
    """A message if x is unusable (NaN, inverted or collapsed triangle, volume change), else None."""
    if not np.isfinite(x).all():
        return "node positions became NaN/inf"
    av = face_area_vectors(x, faces)
    vn = vertex_normals(x, faces)
    orient = np.einsum("ij,ij->i", av, vn[faces].sum(axis=1))
    if (orient <= 0).any():
        return f"triangle {int(np.argmin(orient))} inverted"
    dv = enclosed_volume(x, faces) / volume0 - 1.0
    if abs(dv) > max_change:
        return f"volume changed by {dv:+.2%} (limit ±{max_change:.0%}, run.max_volume_change)"
    return None


class _Recorder:
    """Output buffers on the fixed grids t_k = k·output_every and s_j = j·snapshot_every."""

    def __init__(self, cfg):
        self.cfg = cfg
        self.series = {k: [] for k in SERIES}
        self.snap_t, self.snap_x = [], []

    def next_times(self):
        r = self.cfg.run
        return len(self.series["t"]) * r.output_every, len(self.snap_t) * r.snapshot_every

    def record_interval(self, interval, model, edge_list, t_end):
        t0, x0, u0, t1, x1, u1 = interval
        eps = 1e-9 * max(1.0, abs(t1))
        for kind in ("out", "snap"):
            while True:
                t_out = self.next_times()[0 if kind == "out" else 1]
                if t_out > min(t1, t_end) + eps or t_out < t0 - eps:
                    break
                x = x1 if abs(t_out - t1) <= eps else hermite(t0, x0, u0, t1, x1, u1, t_out)
                if kind == "out":
                    self.series["t"].append(t_out)
                    for k, v in measure(x, model, edge_list).items():
                        self.series[k].append(v)
                else:
                    self.snap_t.append(t_out)
                    self.snap_x.append(x.copy())

    def arrays(self, n_nodes):
        s = {k: np.asarray(v, dtype=float) for k, v in self.series.items()}
        snaps = {"t": np.asarray(self.snap_t, dtype=float),
                 "x": np.asarray(self.snap_x, dtype=float).reshape(-1, n_nodes, 3)}
        return s, snaps

    def load(self, traj):
        self.series = {k: list(traj[k]) for k in SERIES}
        self.snap_t, self.snap_x = list(traj["snapshots_t"]), list(traj["snapshots_x"])


def _check_resumable(stored_cfg: RunConfig, cfg: RunConfig):
    a, b = config_to_dict(stored_cfg), config_to_dict(cfg)
    for k in _RESUMABLE_CHANGES:
        a["run"].pop(k), b["run"].pop(k)
    if a != b:
        diff = [f"{t}.{k}" for t in a for k in a[t] if a[t][k] != b[t].get(k)]
        raise ValueError(f"--resume: the configuration differs from the stored run in {diff}; "
                         "only run.t_end and run.checkpoint_every may change")


def _trajectory_dict(series, snaps, model, attrs, checkpoint):
    out = dict(series)
    out["snapshots_t"], out["snapshots_x"] = snaps["t"], snaps["x"]
    out.update(faces=model.rest.faces, x_rest=model.rest.x, tips=np.array(model.rest.tips),
               marker=model.rest.marker, attrs=attrs, checkpoint=checkpoint)
    return out


def simulate(cfg: RunConfig, out_dir=None, resume=False, progress=None, model=None):
    """Run one capsule simulation and return its trajectory (dictionary of arrays).

    cfg      : RunConfig (bim_capsule.io.config); times in 1/γ̇, lengths in c
    out_dir  : folder for trajectory.h5 and config.toml (None: keep in memory only)
    resume   : continue from out_dir/trajectory.h5's checkpoint (same configuration; t_end may grow)
    progress : show a tqdm bar (None: only when stderr is a terminal)
    Raises RunUnstable (with .trajectory, and the file written) when the run goes unstable.
    """
    model = model or CapsuleModel.from_config(cfg)
    faces, n_nodes = model.rest.faces, len(model.rest.x)
    edge_list = edges(faces)
    x_init = place(model.rest.x, model.rest.tips, model.rest.marker, cfg.initial.alpha, cfg.initial.beta)
    volume0 = enclosed_volume(x_init, faces)
    stepper = make_stepper(cfg, model, x_init)
    rec = _Recorder(cfg)
    path = os.path.join(out_dir, "trajectory.h5") if out_dir else None
    attrs = {"config": dumps_config(cfg), "version": __version__, "git_revision": git_revision(),
             "status": "running", "message": ""}
    if out_dir:
        os.makedirs(out_dir, exist_ok=True)
    if resume and path and os.path.exists(path):
        traj = read_trajectory(path)
        _check_resumable(loads_config(traj["attrs"]["config"]), cfg)
        if not traj["checkpoint"]:
            raise ValueError(f"--resume: {path} has no checkpoint to resume from")
        ck = traj["checkpoint"]
        stepper.restore({k: v for k, v in ck.items() if not k.startswith("last_")})
        rec.load(traj)
        # outputs of the last step that lay beyond the old t_end (when t_end grew)
        last = tuple(ck[f"last_{k}"] for k in ("t0", "x0", "u0", "t1", "x1", "u1"))
        rec.record_interval(last, model, edge_list, cfg.run.t_end)
        last_interval = last
    else:
        stepper.start(0.0, x_init)
        last_interval = (0.0, x_init, stepper.u, 0.0, x_init, stepper.u)
        rec.record_interval(last_interval, model, edge_list, cfg.run.t_end)
    if out_dir:
        tmp = os.path.join(out_dir, ".config.toml.tmp")
        with open(tmp, "w") as fh:
            fh.write(attrs["config"])
        os.replace(tmp, os.path.join(out_dir, "config.toml"))

    def save(status, message=""):
        series, snaps = rec.arrays(n_nodes)
        a = dict(attrs, status=status, message=message)
        a.update({f"stats_{k}": v for k, v in stepper.stats().items()})
        ckpt = stepper.state()
        ckpt.update({f"last_{k}": v for k, v in zip(("t0", "x0", "u0", "t1", "x1", "u1"), last_interval)})
        if path:
            write_trajectory(path, series, snaps,
                             {"faces": faces, "x_rest": model.rest.x, "tips": np.array(model.rest.tips),
                              "marker": model.rest.marker}, a, ckpt)
        return _trajectory_dict(series, snaps, model, a, ckpt)

    from threadpoolctl import threadpool_limits
    from tqdm.auto import tqdm
    t_end = cfg.run.t_end
    bar = tqdm(total=t_end, initial=min(stepper.t, t_end), unit="γ̇t", disable=None if progress is None else not progress,
               bar_format="{l_bar}{bar}| {n:.2f}/{total:.2f} [{elapsed}<{remaining}]")
    last_save = time.monotonic()
    # one BLAS thread during the run: its dense products and LU solves are small, and idle BLAS
    # threads spin (sched_yield) against numba's kernel threads on the same cores
    with threadpool_limits(limits=1, user_api="blas"):
        try:
            while stepper.t < t_end - 1e-12 * max(1.0, t_end):
                interval = last_interval = stepper.step()
                x1 = interval[4]
                problem = None if np.isfinite(x1).all() else "node positions became NaN/inf"
                if problem is None:
                    rec.record_interval(interval, model, edge_list, t_end)
                    if len(rec.series["t"]) and rec.series["t"][-1] > interval[0]:  # checked at outputs
                        problem = instability(x1, faces, volume0, cfg.run.max_volume_change)
                if problem:
                    msg = f"run unstable at γ̇t = {interval[3]:.6g}: {problem}"
                    traj = save("unstable", msg)
                    raise RunUnstable(msg, traj)
                bar.update(min(interval[3], t_end) - min(interval[0], t_end))
                if path and time.monotonic() - last_save > cfg.run.checkpoint_every:
                    save("running")
                    last_save = time.monotonic()
        finally:
            bar.close()
    return save("completed")
