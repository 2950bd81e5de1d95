"""The run loop: integrate a capsule in shear, record observables, checkpoint, stop when unstable.

    simulate(cfg, out_dir)  →  dict of arrays (the layout of io/trajectory.py)

Observables are recorded every `run.output_every` (interpolated to the exact output times inside
each step by run.dense_output: by default the quadratic through the last three states, or the
cubic Hermite polynomial; dynamics/dense_output.py), node positions every
`run.snapshot_every`. With an
out_dir the whole file DIR/trajectory.h5 is rewritten atomically every `run.checkpoint_every`
wall-clock seconds, with the integrator state, so `resume=True` continues a killed run exactly;
while the run is unfinished DIR/restart.h5 (io/trajectory.py: the same without the dense Jacobian,
small enough for git) is written with it, and resumes the run where trajectory.h5 is gone.
The folder is held with its writer lock (io/lock.py) for the whole run; SIGINT and SIGTERM end
the run after the current step with a checkpoint (dynamics/interrupt.py).
"""
import math
import os
import subprocess
import sys
import time

import numpy as np

from .. import __version__
from ..geometry.metrics import (edge_lengths, enclosed_volume, face_area_vectors, surface_area,
                                vertex_normals, volume_centroid)
from ..geometry.orientation import body_normal, end_to_end, place
from ..geometry.topology import edges
from ..io.atomic import write_text_atomic
from ..io.config import RunConfig, config_difference, dumps_config, loads_config
from ..io.lock import folder_lock
from ..io.trajectory import (RESTART, SERIES, TRAJECTORY, read_trajectory, remove_temporaries, run_file,
                             write_restart, write_trajectory)
from ..membrane import DegenerateGeometry
from .ab2 import AB2, ab2_step_size, check_ab2_step
from .dense_output import interpolate, resolve_dense_output
from .interrupt import RunInterrupted, deferred_signals
from .model import CapsuleModel

class RunExists(ValueError):
    """The output folder already holds a run, and neither resume nor force was asked for."""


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
        dt = ab2_step_size(x0, cfg.Ca, cfg.run.step_factor)
        check_ab2_step(model.velocity, x0, dt, cfg.run.step_factor, cfg.capsule.level)
        return AB2(model.velocity, dt)
    from .rosenbrock import make_implicit_stepper
    return make_implicit_stepper(cfg, model)


def measure(x, model: CapsuleModel, edge_list):
    """Observables of one configuration: p, n, com, volume, area, energies, edge extremes."""
    r = model.rest
    try:
        e_in, e_b = model.membrane.energy(x)
    except DegenerateGeometry:      # an interpolated sample outside the energy scheme's domain
        e_in, e_b = np.nan, np.nan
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

    def __init__(self, cfg, n_nodes):
        self.cfg = cfg
        self.dense = resolve_dense_output(cfg.run.dense_output, n_nodes)
        self.series = {k: [] for k in SERIES}
        self.snap_t, self.snap_x = [], []

    def next_times(self):
        r = self.cfg.run
        return len(self.series["t"]) * r.output_every, len(self.snap_t) * r.snapshot_every

    def record_interval(self, interval, model, edge_list, t_end, prev=None):
        """Record the samples inside interval (t0, x0, u0, t1, x1, u1); prev = (t, x) of the
        accepted state before x0 (for the "states" dense output), or None."""
        t0, x0, u0, t1, x1, u1 = interval
        eps = 1e-9 * max(1.0, abs(t1))
        for kind in ("out", "snap"):
            while True:
                t_out = self.next_times()[0 if kind == "out" else 1]
                if t_out > min(t1, t_end) + eps or t_out < t0 - eps:
                    break
                x = x1 if abs(t_out - t1) <= eps else interpolate(self.dense, prev, interval, t_out)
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
    diff = config_difference(stored_cfg, cfg)
    if diff:
        raise ValueError(f"--resume: the configuration differs from the stored run in {diff}; "
                         "only run.t_end, run.checkpoint_every and run.dense_output may change")


def _trajectory_dict(series, snaps, model, attrs, checkpoint):
    out = dict(series)
    out["snapshots_t"], out["snapshots_x"] = snaps["t"], snaps["x"]
    out.update(faces=model.rest.faces, x_rest=model.rest.x, tips=np.array(model.rest.tips),
               marker=model.rest.marker, attrs=attrs, checkpoint=checkpoint)
    return out


def _check_folder(out_dir, cfg: RunConfig, resume, force):
    """Apply the rules for an output folder before anything is built; the stored run on resume.

    A new run refuses a folder that holds one (trajectory.h5, restart.h5 or config.toml) unless
    force; resume needs a run with a checkpoint (io/trajectory.run_file: trajectory.h5, else
    restart.h5), of the same configuration, not unstable (unless force), and a run.t_end no
    shorter than the time its data reach.
    """
    if not resume:
        held = [f for f in (TRAJECTORY, RESTART, "config.toml") if os.path.exists(os.path.join(out_dir, f))]
        if held and not force:
            raise RunExists(f"{out_dir} already holds a run ({', '.join(held)}): resume it (--resume), "
                            "replace it (--force), or choose another output folder")
        return None
    path = run_file(out_dir)
    if path is None:
        raise ValueError(f"--resume: {out_dir} holds no run to resume (no {TRAJECTORY} or {RESTART})")
    traj = read_trajectory(path)
    traj["path"] = path
    _check_resumable(loads_config(traj["attrs"]["config"]), cfg)
    ck = traj["checkpoint"]
    if not ck:
        raise ValueError(f"--resume: {path} has no checkpoint to resume from")
    if traj["attrs"].get("status") == "unstable" and not force:
        raise ValueError(f"--resume: {path} went unstable ({traj['attrs'].get('message')}); "
                         "--resume --force continues it from its last state anyway")
    reached = float(ck["last_t1"])
    if cfg.run.t_end < reached - 1e-9 * max(1.0, reached):
        raise ValueError(f"--resume: run.t_end = {cfg.run.t_end:g} would shorten the run, whose data reach "
                         f"γ̇t = {reached:g}; give run.t_end ≥ {reached:g}, or --force without --resume "
                         "to replace it")
    return traj


def simulate(cfg: RunConfig, out_dir=None, resume=False, progress=None, model=None, force=False,
             command="", log=None):
    """Run one capsule simulation and return its trajectory (dictionary of arrays).

    cfg      : RunConfig (bim_capsule.io.config); times in 1/γ̇, lengths in c
    out_dir  : folder for trajectory.h5 and config.toml (None: keep in memory only); held with
               its writer lock (io/lock.py) for the whole run
    resume   : continue out_dir's run from its checkpoint (same configuration; run.t_end may grow,
               never shrink below the data); a folder with nothing to resume is a ValueError
    force    : without resume, replace the run out_dir holds (the old file stays until the new
               run's first checkpoint); with resume, continue a run that went unstable
    progress : True: a tqdm bar; None: a bar only when stderr is a terminal; "lines": no bar, and
               with out_dir a line per checkpoint on stdout (progress_line: for a run in the
               background, `capsule run`'s default when stderr is not a terminal); False: neither
    command  : what to name in the folder's lock (shown to a refused second writer)
    log      : callable(str) for notices (default: print to stderr)
    The returned dict has, besides the file's keys, "interval": (γ̇t at the start of this call, at its end).
    Raises RunExists, ValueError (resume rules, unreadable file), FolderLocked (another live
    writer), RunUnstable (with .trajectory; the file is written) and RunInterrupted (SIGINT or
    SIGTERM: the checkpoint is written first).
    """
    log = log or (lambda msg: print(msg, file=sys.stderr))
    if not out_dir:
        if resume:
            raise ValueError("resume needs an out_dir")
        return _simulate(cfg, None, None, progress, model, log)
    out_dir = os.fspath(out_dir)
    if os.path.exists(out_dir) and not os.path.isdir(out_dir):
        raise ValueError(f"output folder {out_dir} is a file, not a folder")
    with folder_lock(out_dir, command=command or "simulate", log=log):
        for p in remove_temporaries(out_dir):
            log(f"removed {p}, left by a writer that was killed")
        stored = _check_folder(out_dir, cfg, resume, force)
        if stored is not None and stored["attrs"].get("status") == "unstable":
            log(f"continuing a run that went unstable: {stored['attrs'].get('message')}")
        if stored is not None and os.path.basename(stored["path"]) == RESTART:
            log(f"resuming from {stored['path']} (no {TRAJECTORY} here, or it reaches less far): the "
                "Jacobian is rebuilt, so the continuation agrees with an uninterrupted run to the "
                "integration tolerance, not to round-off")
        return _simulate(cfg, out_dir, stored, progress, model, log, replace=not resume)


# outputs of `capsule analyze` that describe the run a forced replacement overwrites
_DERIVED = ("analysis.json",)


def progress_line(t, t_end, t_start, elapsed_s):
    """The line a run without a progress bar logs at each checkpoint: how far (γ̇t), the rate since
    this call started (γ̇t per hour of wall time, elapsed_s seconds for t_start → t) and the time
    left to t_end at that rate."""
    done = f"γ̇t {t:.2f} of {t_end:g} ({100.0 * min(t, t_end) / t_end:.1f} %)"
    if elapsed_s <= 0 or t <= t_start:
        return f"checkpoint: {done}"
    rate = (t - t_start) / elapsed_s * 3600.0
    left = max(t_end - t, 0.0) / rate
    eta = f"{left * 60:.0f} min" if left < 1.0 else f"{left:.1f} h"
    return f"checkpoint: {done}, {rate:.3g} γ̇t/h since γ̇t {t_start:.2f}, about {eta} left"


def _simulate(cfg, out_dir, stored, progress, model, log, replace=False):
    # SIGINT/SIGTERM are deferred from here on, the model's build (numba compiling, whose
    # callbacks would swallow a KeyboardInterrupt) included: they act at the next safe point
    with deferred_signals() as signalled:
        return _integrate(cfg, out_dir, stored, progress, model, log, replace, signalled)


def _integrate(cfg, out_dir, stored, progress, model, log, replace, signalled):
    model = model or CapsuleModel.from_config(cfg)
    faces, n_nodes = model.rest.faces, len(model.rest.x)
    edge_list = edges(faces)
    x_init = place(model.rest.x, model.rest.tips, model.rest.marker, cfg.initial.alpha, cfg.initial.beta)
    volume0 = enclosed_volume(x_init, faces)
    stepper = make_stepper(cfg, model, x_init)
    rec = _Recorder(cfg, n_nodes)
    path = os.path.join(out_dir, TRAJECTORY) if out_dir else None
    attrs = {"config": dumps_config(cfg), "version": __version__, "git_revision": git_revision(),
             "status": "running", "message": ""}
    if stored is not None:
        ck = stored["checkpoint"]
        stepper.restore({k: v for k, v in ck.items() if not k.startswith("last_")})
        rec.load(stored)
        # outputs of the last step that lay beyond the old t_end (when t_end grew)
        last = tuple(ck[f"last_{k}"] for k in ("t0", "x0", "u0", "t1", "x1", "u1"))
        # the state before it (a checkpoint of an older version has none: hermite for this step)
        prev = (ck["last_tm"], ck["last_xm"]) if "last_tm" in ck else None
        rec.record_interval(last, model, edge_list, cfg.run.t_end, prev)
        last_interval = last
    else:
        stepper.start(0.0, x_init)
        last_interval = (0.0, x_init, stepper.u, 0.0, x_init, stepper.u)
        prev = None
        rec.record_interval(last_interval, model, edge_list, cfg.run.t_end)
    t_start = stepper.t
    if signalled.signum is not None:        # before the first step: there is nothing new to save
        raise RunInterrupted(signalled.signum, t_start, None)
    saved = []

    def save(status, message=""):
        series, snaps = rec.arrays(n_nodes)
        a = dict(attrs, status=status, message=message)
        a.update({f"stats_{k}": v for k, v in stepper.stats().items()})
        ckpt = stepper.state()
        ckpt.update({f"last_{k}": v for k, v in zip(("t0", "x0", "u0", "t1", "x1", "u1"), last_interval)})
        if prev is not None:
            ckpt.update(last_tm=prev[0], last_xm=prev[1])
        if path:
            mesh = {"faces": faces, "x_rest": model.rest.x, "tips": np.array(model.rest.tips),
                    "marker": model.rest.marker}
            write_trajectory(path, series, snaps, mesh, a, ckpt)
            restart = os.path.join(out_dir, RESTART)
            if status != "completed":           # the copy that travels (git) while unfinished
                write_restart(restart, series, snaps, mesh, a, ckpt)
            elif os.path.exists(restart):
                os.unlink(restart)
            write_text_atomic(os.path.join(out_dir, "config.toml"), attrs["config"])
            if replace and not saved:           # the replaced run's analysis no longer applies
                for f in _DERIVED:
                    if os.path.exists(os.path.join(out_dir, f)):
                        os.unlink(os.path.join(out_dir, f))
                        log(f"removed {os.path.join(out_dir, f)} of the replaced run")
        saved.append(status)
        out = _trajectory_dict(series, snaps, model, a, ckpt)
        out["interval"] = (t_start, stepper.t)
        return out

    from threadpoolctl import threadpool_limits
    from tqdm.auto import tqdm
    t_end = cfg.run.t_end
    bar = tqdm(total=t_end, initial=min(stepper.t, t_end), unit="γ̇t",
               disable=None if progress is None else progress is not True,
               bar_format="{l_bar}{bar}| {n:.2f}/{total:.2f} [{elapsed}<{remaining}]")
    last_save = wall0 = time.monotonic()
    lines = path is not None and progress == "lines"
    # one BLAS thread during the run: its dense products and LU solves are small, and idle BLAS
    # threads spin (sched_yield) against numba's kernel threads on the same cores
    with threadpool_limits(limits=1, user_api="blas"):
        try:
            while stepper.t < t_end - 1e-12 * max(1.0, t_end):
                # the accepted state before this step: the start of the last one (none at t = 0)
                prev = last_interval[:2] if last_interval[0] < last_interval[3] else None
                interval = last_interval = stepper.step()
                x1 = interval[4]
                problem = None if np.isfinite(x1).all() else "node positions became NaN/inf"
                if problem is None:
                    rec.record_interval(interval, model, edge_list, t_end, prev)
                    if len(rec.series["t"]) and rec.series["t"][-1] > interval[0]:  # checked at outputs
                        problem = instability(x1, faces, volume0, cfg.run.max_volume_change)
                if problem:
                    msg = f"run unstable at γ̇t = {interval[3]:.6g}: {problem}"
                    traj = save("unstable", msg)
                    raise RunUnstable(msg, traj)
                bar.update(min(interval[3], t_end) - min(interval[0], t_end))
                if signalled.signum is not None:
                    traj = save("running", f"interrupted at γ̇t = {stepper.t:.6g}")
                    raise RunInterrupted(signalled.signum, stepper.t, traj)
                if path and time.monotonic() - last_save > cfg.run.checkpoint_every:
                    save("running")
                    last_save = time.monotonic()
                    if lines:
                        print(progress_line(stepper.t, t_end, t_start, last_save - wall0), flush=True)
        finally:
            bar.close()
    return save("completed")
