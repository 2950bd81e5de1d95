"""A case folder on disk: its JSON files, the run it holds (trajectory.h5 or restart.h5) and what running it to
a t_end would do (plan_case). Its writer lock is bim_capsule.io.lock's, the same as `capsule run`'s."""
import datetime as _dt
import json
import os

from bim_capsule.io.atomic import write_json_atomic
from bim_capsule.io.config import config_difference


def now_utc():
    """The current UTC time as ISO 8601 text, to the second."""
    return _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")


def read_json(path):
    """JSON of path, or None when it is missing; StudyError naming the file when it is unreadable
    (truncated, not JSON, not UTF-8)."""
    from .spec import StudyError
    try:
        with open(path, encoding="utf-8") as fh:
            return json.load(fh)
    except FileNotFoundError:
        return None
    except UnicodeDecodeError as e:
        raise StudyError(f"{path}: not UTF-8 ({e}); remove it to have it rewritten") from None
    except ValueError as e:
        raise StudyError(f"{path}: not valid JSON ({e}); remove it to have it rewritten") from None
    except OSError as e:
        raise StudyError(f"{path}: cannot be read ({e.strerror})") from None


def stored_run(case_dir):
    """What a case folder holds: None, or {status, message, config (RunConfig), t_last, t_end} of
    its trajectory.h5, or of its restart.h5 where that is the only one (bim_capsule.io.trajectory)."""
    from bim_capsule.io.config import loads_config
    from bim_capsule.io.trajectory import TrajectoryFileError, read_header, run_file
    path = run_file(case_dir)
    if path is None:
        return None
    from .spec import StudyError
    try:
        head = read_header(path)
    except TrajectoryFileError as e:
        raise StudyError(f"{e}; move it away to rerun the case") from None
    attrs, t_last = head["attrs"], head["t_last"]
    cfg = loads_config(attrs.get("config", ""))
    return {"status": attrs.get("status"), "message": attrs.get("message", ""), "config": cfg,
            "t_last": t_last, "t_end": cfg.run.t_end}


def case_progress(case_dir):
    """How far an unfinished case has run (text), for a case folder without case.json: the stored
    run's last time (trajectory.h5 or restart.h5: in progress or interrupted, resumable), with the
    reach of its early samples where an earlier run took them further, else the last of its early
    samples (comparisons/study/early.py, kept in git where the trajectory is not); None without
    either."""
    from .early import read_early
    run, early = stored_run(case_dir), read_early(case_dir)
    reach = float(early["t"][-1]) if early is not None and early["t"].size else None
    if run is not None:
        further = (f"; early samples to γ̇t ≥ {reach:.4g}, from an earlier run"
                   if reach is not None and reach > run["t_last"] + 1e-9 else "")
        return f"partial: γ̇t {run['t_last']:.4g} of {run['t_end']:g}{further}"
    if reach is not None:
        return f"partial: γ̇t ≥ {reach:.4g} (early samples)"
    return None


OUTPUT_KEYS = ("run.output_every", "run.snapshot_every")


def ran_config(info):
    """The raw configuration a stored case ran (its case.json as a dict): "resolved_config" (written
    since the default of run.near_plan_rebuild changed), else the raw "config" with the defaults of
    the version that wrote it; None when it records neither."""
    from bim_capsule.io.config import with_previous_defaults
    if info.get("resolved_config"):
        return info["resolved_config"]
    return with_previous_defaults(info["config"]) if info.get("config") else None


def run_signature(info):
    """The resolved configuration of a stored case (its case.json as a dict: "resolved_config",
    else the raw "config" with the defaults of the version that wrote it), without the keys that
    do not change the trajectory (RESUMABLE_KEYS and the output intervals, whose samples are
    interpolated inside the steps), as a hashable tuple of ("table.key", value):
    two cases with the same signature are the same deterministic run. None when the case records
    no configuration or one this version cannot read."""
    from bim_capsule.io.config import RESUMABLE_KEYS, config_to_dict, parse_config
    raw = ran_config(info or {})
    if not raw:
        return None
    try:
        d = config_to_dict(parse_config(raw))
    except (ValueError, TypeError):
        return None
    return tuple(sorted((f"{t}.{k}", repr(v)) for t, tab in d.items() if isinstance(tab, dict)
                        for k, v in tab.items() if f"{t}.{k}" not in RESUMABLE_KEYS + OUTPUT_KEYS))


def stored_result(case_dirs, cfg):
    """A finished case whose trajectory is not here (e.g. results committed on another machine):
    the first of case_dirs whose case.json says "completed" and that holds its analysis.json.
    Returns None (none there) or {"case_dir", "t_end", "same"}, where same says whether it was
    run in cfg's configuration to γ̇t >= cfg.run.t_end, and "why" what differs when not."""
    from bim_capsule.io.config import parse_config
    for d in case_dirs:
        info = read_json(os.path.join(d, "case.json"))
        if not info or info.get("status") != "completed" or not info.get("config"):
            continue
        if not os.path.isfile(os.path.join(d, "analysis.json")):
            continue
        t_end = float(info.get("t_end") or 0.0)
        try:
            diff = config_difference(parse_config(ran_config(info)), cfg)
        except (ValueError, TypeError) as e:        # a configuration this version cannot read
            diff = [f"an unreadable configuration ({e})"]
        why = (f"another configuration (differs in {', '.join(diff)})" if diff else
               f"a shorter run, to γ̇t = {t_end:g}" if t_end < cfg.run.t_end - 1e-9 else "")
        return {"case_dir": d, "t_end": t_end, "same": not why, "why": why}
    return None


def plan_case(case_dir, cfg, out_dir=None, rerun=False):
    """What running a case to cfg.run.t_end would do: (action, detail).

    action: "new" (nothing there), "resume" (a killed run: continue from its checkpoint),
    "extend" (a finished run with a smaller t_end: continue), "skip" (finished, long enough),
    "stored" (no trajectory here, but the case's results are: finished to t_end in this
    configuration and analysed, e.g. committed from another machine; kept, not rerun unless
    rerun), "unstable" (it went unstable: kept, not retried), "conflict" (a run of another
    configuration: detail lists the keys). out_dir: where the case's small outputs live when
    they are not beside the trajectory (--runs).
    """
    st = stored_run(case_dir)
    if st is None:
        got = stored_result([case_dir] + ([out_dir] if out_dir else []), cfg)
        if got and got["same"] and not rerun:
            return "stored", (f"analysed to γ̇t = {got['t_end']:g}; its trajectory is not on this "
                              f"machine (--rerun runs it again)")
        if got:
            return "new", ("replaces the stored results (" + (got["why"] or "--rerun") + ")")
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


def case_wall_s(info):
    """Simulation wall time (s) of the run a case folder holds now: the history's entries from its
    last "new" run on (a rerun replaces the earlier runs, whose time no longer counts), else the
    stored wall_s_total; None without a case.json."""
    if not info:
        return None
    hist = info.get("history") or []
    starts = [i for i, h in enumerate(hist) if h.get("action") == "new"]
    if not hist:
        return info.get("wall_s_total")
    return float(sum(h.get("wall_s") or 0.0 for h in hist[(starts[-1] if starts else 0):]))
