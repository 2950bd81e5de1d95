"""Trajectory file (HDF5) of a run: observables, snapshots, mesh, checkpoint.

Layout of DIR/trajectory.h5 (all nondimensional: lengths c, time 1/γ̇, energy G c²):

    t (T,)                  output times
    p, n, com (T, 3)        end-to-end vector, body normal, volume centroid
    volume, area (T,)       enclosed volume, membrane area
    energy (T,)             membrane energy = energy_inplane + energy_bending
    energy_inplane, energy_bending (T,)
    edge_min, edge_max (T,) shortest / longest mesh edge
    snapshots/t (S,), snapshots/x (S, N, 3)   node positions at the snapshot times
    mesh/faces (M, 3), mesh/x_rest (N, 3), mesh/tips (2,) [left, right], mesh/marker ()
    checkpoint/...          integrator state to resume from (see dynamics.simulation)
    attrs: config (resolved TOML), version, git_revision, status, message

The file is always written whole to a temporary file and renamed over the old one, so a run
killed at any moment leaves the last complete file (and its checkpoint) intact; the temporary
files such a kill leaves behind are removed by `remove_temporaries` when the next run starts.
A missing, truncated or corrupt file is reported as a TrajectoryFileError naming the file.

DIR/restart.h5, beside it while a run is unfinished (running, interrupted, unstable), has the same
layout without the checkpoint's dense Jacobian (HEAVY_CHECKPOINT; 470 MB at level 4), its series
compressed: a few MB at most, small enough to keep in git, so a run whose trajectory.h5 is lost
with its machine resumes from it (`run_file`); the Jacobian is then rebuilt, and the continuation
agrees with an uninterrupted run to the integration tolerance instead of to round-off. A completed
run removes it.
"""
import glob
import os

import numpy as np

from .atomic import atomic_path

TRAJECTORY, RESTART = "trajectory.h5", "restart.h5"
HEAVY_CHECKPOINT = ("J", "D")       # checkpoint keys left out of RESTART (rebuilt on resume)

SERIES = ("t", "p", "n", "com", "volume", "area", "energy", "energy_inplane", "energy_bending",
          "edge_min", "edge_max")


def write_trajectory(path, series: dict, snapshots: dict, mesh: dict, attrs: dict, checkpoint=None,
                     compress=False):
    """Write the whole trajectory file atomically (temporary file in the same folder, then rename).

    series: name → array (T, …) for the names in SERIES; snapshots: {"t": (S,), "x": (S, N, 3)};
    mesh: {"faces", "x_rest", "tips", "marker"}; attrs: strings/numbers; checkpoint: name → array;
    compress: gzip the series too (the snapshots always are).
    """
    import h5py
    packed = {"compression": "gzip", "shuffle": True} if compress else {}
    with atomic_path(path, suffix=".h5.tmp") as tmp:
        with h5py.File(tmp, "w") as f:
            for k in SERIES:
                f.create_dataset(k, data=np.asarray(series[k], dtype=float), **packed)
            g = f.create_group("snapshots")
            g.create_dataset("t", data=np.asarray(snapshots["t"], dtype=float))
            g.create_dataset("x", data=np.asarray(snapshots["x"], dtype=float), compression="gzip")
            g = f.create_group("mesh")
            for k, v in mesh.items():
                g.create_dataset(k, data=np.asarray(v))
            for k, v in attrs.items():
                f.attrs[k] = v
            if checkpoint is not None:
                g = f.create_group("checkpoint")
                for k, v in checkpoint.items():
                    g.create_dataset(k, data=np.asarray(v))


def write_restart(path, series: dict, snapshots: dict, mesh: dict, attrs: dict, checkpoint: dict):
    """Write DIR/restart.h5 (atomically): write_trajectory's file without HEAVY_CHECKPOINT, compressed."""
    light = {k: v for k, v in checkpoint.items() if k not in HEAVY_CHECKPOINT}
    write_trajectory(path, series, snapshots, mesh, attrs, light, compress=True)


def run_file(folder):
    """The file a run folder's run is read from: DIR/trajectory.h5, or DIR/restart.h5 when that is
    the only one or reaches further (e.g. committed from another machine); None when it has neither."""
    paths = [os.path.join(folder, f) for f in (TRAJECTORY, RESTART)]
    have = [p for p in paths if os.path.isfile(p)]
    if len(have) < 2:
        return have[0] if have else None
    try:
        reach = [read_header(p)["t_last"] for p in have]
    except TrajectoryFileError:
        return have[0]          # reading it again reports what is wrong with it
    return have[1] if reach[1] > reach[0] else have[0]


TEMPORARY_PATTERNS = ("*.h5.tmp", ".*.tmp")     # io/atomic.py's temporaries (and those of older versions)


class TrajectoryFileError(ValueError):
    """A trajectory file that is missing, truncated, corrupt or not of this layout."""


def _attrs(f):
    return {k: (v.decode() if isinstance(v, bytes) else v) for k, v in f.attrs.items()}


def _open_error(path, e):
    if isinstance(e, FileNotFoundError):
        return TrajectoryFileError(f"{path}: no such file")
    what = "a dataset is missing" if isinstance(e, KeyError) else "truncated or corrupt"
    return TrajectoryFileError(f"{path}: not a readable trajectory file ({what}: {e})")


def read_trajectory(path) -> dict:
    """Read a trajectory file into a dictionary of numpy arrays (and attrs under "attrs").

    Keys: the SERIES names, "snapshots_t", "snapshots_x", "faces", "x_rest", "tips", "marker",
    "checkpoint" (dict, empty if none) and "attrs" (dict). Raises TrajectoryFileError.
    """
    import h5py
    try:
        with h5py.File(path, "r") as f:
            out = {k: f[k][()] for k in SERIES}
            out["snapshots_t"] = f["snapshots/t"][()]
            out["snapshots_x"] = f["snapshots/x"][()]
            for k in f["mesh"]:
                out[k] = f["mesh"][k][()]
            out["checkpoint"] = {k: f["checkpoint"][k][()] for k in f["checkpoint"]} if "checkpoint" in f else {}
            out["attrs"] = _attrs(f)
    except (OSError, KeyError, ValueError) as e:
        raise _open_error(path, e) from None
    return out


def read_header(path) -> dict:
    """The attrs of a trajectory file and its last output time: {"attrs", "t_last"} (γ̇t).

    Cheaper than read_trajectory (no arrays). Raises TrajectoryFileError.
    """
    import h5py
    try:
        with h5py.File(path, "r") as f:
            t = f["t"]
            return {"attrs": _attrs(f), "t_last": float(t[-1]) if len(t) else 0.0}
    except (OSError, KeyError, ValueError) as e:
        raise _open_error(path, e) from None


def remove_temporaries(folder):
    """Delete the temporary files a killed writer left in folder; returns their paths.

    Call it only while holding the folder's writer lock (io/lock.py): then no live writer owns them.
    """
    gone = []
    for pattern in TEMPORARY_PATTERNS:
        for p in glob.glob(os.path.join(glob.escape(folder), pattern), include_hidden=True):
            try:
                os.unlink(p)
                gone.append(p)
            except OSError:
                pass
    return sorted(set(gone))
