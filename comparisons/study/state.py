"""A case folder on disk: its JSON files, the run it holds (trajectory.h5), what running it to a
t_end would do (plan_case), and its running lock (.running)."""
import datetime as _dt
import json
import os
import socket

from bim_capsule.io.atomic import write_json_atomic


def _now():
    return _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")


def read_json(path):
    """JSON of path, or None when missing or unreadable."""
    try:
        with open(path) as fh:
            return json.load(fh)
    except (OSError, ValueError):
        return None


def stored_run(case_dir):
    """What a case folder holds: None, or {status, message, config (RunConfig), t_last, t_end}."""
    path = os.path.join(case_dir, "trajectory.h5")
    if not os.path.isfile(path):
        return None
    import h5py
    from bim_capsule.io.config import loads_config
    with h5py.File(path, "r") as f:
        attrs = {k: (v.decode() if isinstance(v, bytes) else v) for k, v in f.attrs.items()}
        t = f["t"]
        t_last = float(t[-1]) if len(t) else 0.0
    cfg = loads_config(attrs.get("config", ""))
    return {"status": attrs.get("status"), "message": attrs.get("message", ""), "config": cfg,
            "t_last": t_last, "t_end": cfg.run.t_end}


def config_difference(stored_cfg, cfg):
    """Keys "table.key" in which two RunConfigs differ, other than run.t_end/checkpoint_every."""
    from bim_capsule.io.config import config_to_dict
    a, b = config_to_dict(stored_cfg), config_to_dict(cfg)
    out = []
    for t in a:
        for k in sorted(set(a[t]) | set(b.get(t, {}))):
            if t == "run" and k in ("t_end", "checkpoint_every"):
                continue
            if a[t].get(k) != b.get(t, {}).get(k):
                out.append(f"{t}.{k}")
    return out


def plan_case(case_dir, cfg):
    """What running a case to cfg.run.t_end would do: (action, detail).

    action: "new" (nothing there), "resume" (a killed run: continue from its checkpoint),
    "extend" (a finished run with a smaller t_end: continue), "skip" (finished, long enough),
    "unstable" (it went unstable: kept, not retried), "conflict" (a run of another
    configuration: detail lists the keys).
    """
    st = stored_run(case_dir)
    if st is None:
        return "new", ""
    diff = config_difference(st["config"], cfg)
    if diff:
        return "conflict", (f"{case_dir} holds a run with another configuration (differs in "
                            f"{', '.join(diff)}); remove the folder or use --results/--runs elsewhere")
    if st["status"] == "unstable":
        return "unstable", st["message"]
    if st["status"] == "completed" and st["t_end"] >= cfg.run.t_end - 1e-9:
        return "skip", f"finished to γ̇t = {st['t_end']:g}"
    if st["status"] == "completed":
        return "extend", f"γ̇t {st['t_end']:g} → {cfg.run.t_end:g}"
    return "resume", f"from γ̇t ≈ {st['t_last']:g}"


def _pid_alive(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def acquire_lock(case_dir):
    """Mark a case as running (case_dir/.running); None on success, else who holds it.

    A lock of a process that no longer runs on this host is taken over; a lock written on
    another host is taken over too (with no way to check it, it is most likely stale).
    """
    os.makedirs(case_dir, exist_ok=True)
    path = os.path.join(case_dir, ".running")
    me = {"host": socket.gethostname(), "pid": os.getpid(), "since": _now()}
    held = read_json(path)
    if held and held.get("host") == me["host"] and held.get("pid") != me["pid"] \
            and _pid_alive(int(held.get("pid", -1))):
        return f"running in process {held['pid']} since {held.get('since')}"
    write_json_atomic(path, me)
    return None


def release_lock(case_dir):
    """Remove the case's running mark (when it is this process's)."""
    path = os.path.join(case_dir, ".running")
    held = read_json(path)
    if held and held.get("pid") == os.getpid() and held.get("host") == socket.gethostname():
        try:
            os.unlink(path)
        except OSError:
            pass
