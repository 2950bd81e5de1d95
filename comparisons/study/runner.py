"""Running cases: one case in a worker (run, resume, extend, analyse), the workers' specs, the
executors (local processes, Dask) and run_study."""
from dataclasses import asdict
import os
import shutil
import socket
import sys
import threading
import time
import traceback

from bim_capsule.io.atomic import write_json_atomic
from bim_capsule.io.config import config_to_dict

from .case_analysis import analysis_key, analyze_case, case_metadata
from .report import write_study_outputs
from .spec import AnalysisSpec, StudyError, resolve_config, select_cases, validate_config
from .state import case_wall_s, now_utc, plan_case, read_json, stored_run

_STATE_FILES = ("analysis.json", "case.json", "config.toml")
# one case at a time per process: numba's workqueue layer (bim_capsule/__init__.py) runs one
# parallel kernel at a time, and a Dask worker may hand a process several tasks in threads
_ONE_CASE_AT_A_TIME = threading.Lock()


def _limit_threads(n):
    """Worker initialiser: n threads for BLAS, OpenMP and numba (before they are imported).

    A spawned worker has imported numba already (unpickling this initialiser imports this module),
    with NUMBA_NUM_THREADS at its default: its config is re-read here, before any thread starts.
    Otherwise the first kernel compiled after a cached one has run re-reads it and refuses the
    change ("Cannot set NUMBA_NUM_THREADS ... once the threads have been launched": every case of
    sweep-C50 failed so, the plan kernels not being in numba's cache yet)."""
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
        os.environ[var] = str(n)
    numba = sys.modules.get("numba")
    if numba is not None:
        try:
            numba.config.reload_config()
        except RuntimeError:            # threads already running (a later case in this worker)
            pass


def _mirror_restart(src, dst):
    """Copy src's restart.h5 (an unfinished run's light checkpoint, kept in git) to dst, or remove
    dst's when src has none (the run has completed)."""
    from bim_capsule.io.atomic import atomic_path
    from bim_capsule.io.trajectory import RESTART
    if os.path.abspath(src) == os.path.abspath(dst):
        return
    there, here = os.path.join(src, RESTART), os.path.join(dst, RESTART)
    if os.path.isfile(there):
        os.makedirs(dst, exist_ok=True)
        with atomic_path(here, suffix=".h5.tmp") as tmp:
            shutil.copy2(there, tmp)
    elif os.path.isfile(here):
        os.unlink(here)


def _mirror(src, dst):
    """Copy a case's small outputs (JSON, TOML, figures, an unfinished run's restart.h5; not the
    trajectory) from src to dst."""
    if os.path.abspath(src) == os.path.abspath(dst):
        return
    os.makedirs(dst, exist_ok=True)
    for f in _STATE_FILES:
        if os.path.isfile(os.path.join(src, f)):
            shutil.copy2(os.path.join(src, f), os.path.join(dst, f))
    _mirror_restart(src, dst)
    fig = os.path.join(src, "figures")
    if os.path.isdir(fig):
        shutil.copytree(fig, os.path.join(dst, "figures"), dirs_exist_ok=True)


def run_case(spec):
    """Run, resume or extend one case, then analyse it (the worker's task; plain data in and out).

    spec: {"study", "case", "label", "config" (raw run configuration, recorded in case.json),
           "run_config" (the same, validated: a RunConfig), "t_end_ref" (γ̇t),
           "run_dir" (trajectory.h5 lives here), "out_dir" (small outputs, may equal run_dir),
           "analysis" (AnalysisSpec fields), "extend" (bool), "figures" (bool),
           "reanalyze" (bool), "progress" (bool, None or "lines": simulate's), "threads" (int or None)}
    Returns {"case", "status" (completed | unstable | error | conflict | locked), "action",
             "t_end", "wall_s" (simulation, this call), "message", "orbit_type", "converged"}.
    Never raises: an unexpected error comes back as status "error" with its traceback.
    """
    name, run_dir, out_dir = spec["case"], spec["run_dir"], spec["out_dir"]
    rec = {"case": name, "status": "error", "action": None, "t_end": None, "wall_s": 0.0,
           "message": "", "orbit_type": None, "converged": None}
    if spec.get("threads"):
        _limit_threads(spec["threads"])
        try:
            import numba
            numba.set_num_threads(min(spec["threads"], numba.config.NUMBA_NUM_THREADS))
        except Exception:
            pass
    from bim_capsule.io.lock import FolderLocked, folder_lock
    try:
        with _ONE_CASE_AT_A_TIME, folder_lock(run_dir, command=f"capsule study {spec['study']} (case {name})"):
            _run_case(spec, rec)
    except FolderLocked as e:
        rec.update(status="locked", message=str(e))
    except StudyError as e:                     # an unreadable file of the case: one line
        rec.update(status="error", message=str(e))
    except Exception as e:                      # report, don't kill the other cases
        rec.update(status="error", message=f"{type(e).__name__}: {e}\n{traceback.format_exc(limit=6)}")
    return rec


def _run_case(spec, rec):
    from bim_capsule.dynamics.interrupt import RunInterrupted
    from bim_capsule.dynamics.simulation import RunUnstable, simulate
    an = AnalysisSpec(**{k: (tuple(v) if k == "window" and v is not None else v)
                         for k, v in spec["analysis"].items()})
    run_dir, out_dir = spec["run_dir"], spec["out_dir"]
    cfg = spec["run_config"]
    stored = stored_run(run_dir)
    if stored and stored["status"] in ("running", "completed") and stored["t_end"] > cfg.run.t_end:
        cfg = cfg.with_run(t_end=stored["t_end"])          # it was extended earlier: keep that
    case_json = os.path.join(run_dir, "case.json")
    info = read_json(case_json) or {"study": spec["study"], "case": spec["case"], "history": [],
                                    "wall_s_total": 0.0}
    status, actions = "completed", []

    def simulate_to(cfg, action):
        nonlocal status
        t_from = stored_run(run_dir)
        t_from = t_from["t_last"] if t_from else 0.0
        t0 = time.perf_counter()
        if spec.get("progress") == "lines":
            print(f"{spec['study']}/{spec['case']}: {action}, γ̇t {t_from:g} → {cfg.run.t_end:g}", flush=True)
        try:
            simulate(cfg, out_dir=run_dir, resume=action != "new", force=action == "new",
                     progress=spec.get("progress"), command=f"capsule study {spec['study']}")
        except RunInterrupted:                  # the checkpoint is written: let its light copy travel
            _mirror_restart(run_dir, out_dir)
            raise
        except RunUnstable as e:
            status = "unstable"
            rec["message"] = str(e)
        wall = time.perf_counter() - t0
        rec["wall_s"] += wall
        info["history"].append({"action": action, "t_from": t_from, "t_to": cfg.run.t_end,
                                "wall_s": wall, "finished": now_utc(), "host": socket.gethostname(),
                                "status": status})
        info["wall_s_total"] = case_wall_s(info)              # this run's, a rerun's from its start
        info.update(status=status, t_end=cfg.run.t_end, label=spec.get("label", ""),
                    overrides=spec.get("overrides", {}), config=spec["config"],
                    resolved_config=config_to_dict(cfg))
        write_json_atomic(case_json, info)
        actions.append(action)

    action, detail = plan_case(run_dir, cfg, out_dir, rerun=spec.get("rerun", False))
    if action == "conflict":
        rec.update(status="conflict", action=action, message=detail)
        return
    if action == "stored":                      # nothing to run or re-analyse here: keep it
        kept = read_json(os.path.join(out_dir, "analysis.json")) or read_json(
            os.path.join(run_dir, "analysis.json")) or {}
        info_t = (read_json(os.path.join(out_dir, "case.json")) or info).get("t_end")
        rec.update(status="completed", action=action, t_end=info_t,
                   orbit_type=kept.get("orbit_type"),
                   converged=kept.get("convergence", {}).get("converged"),
                   message=detail + ("; not re-analysed" if spec.get("reanalyze") else ""))
        return
    if action in ("new", "resume", "extend"):
        simulate_to(cfg, action)
    elif action == "unstable":
        status = "unstable"
        rec["message"] = f"kept from an earlier call: {detail} (remove the folder to rerun)"
    figures = spec.get("figures", True)

    def meta_of(cfg):
        return case_metadata(spec["study"], spec["case"], spec.get("label", ""), cfg)

    old = read_json(os.path.join(run_dir, "analysis.json"))
    fresh = (old is not None and not spec.get("reanalyze")
             and old.get("study_analysis_key") == analysis_key(run_dir, an, meta_of(cfg), figures))
    s = old if fresh else None
    # extend an unconverged run (resume continues it exactly) up to t_max
    if spec.get("extend") and an.extend_by and status == "completed":
        conv = (s or analyze_case(run_dir, meta_of(cfg), an, spec["t_end_ref"], figures=False))["convergence"]
        while conv.get("converged") is False and cfg.run.t_end < an.t_max - 1e-9 and status == "completed":
            cfg = cfg.with_run(t_end=min(cfg.run.t_end + an.extend_by, an.t_max))
            simulate_to(cfg, "extend (not converged)")
            s = None
            conv = analyze_case(run_dir, meta_of(cfg), an, spec["t_end_ref"], figures=False)["convergence"]
    if s is None:
        extra = {"wall_s_total": case_wall_s(info) or 0.0, "case_status": status,
                 "study_analysis_key": analysis_key(run_dir, an, meta_of(cfg), figures)}
        try:
            s = analyze_case(run_dir, meta_of(cfg), an, spec["t_end_ref"], figures=figures, extra=extra)
        except ValueError as e:
            if status != "unstable":
                raise
            s = {}                                  # too little data before it went unstable
            rec["message"] += f"; not analysed: {e}"
    _mirror(run_dir, out_dir)
    rec.update(status=status, action="+".join(actions) or action, t_end=cfg.run.t_end,
               orbit_type=s.get("orbit_type"), converged=s.get("convergence", {}).get("converged"),
               message=rec["message"] or detail)


def case_specs(study, cases, results_dir, runs_dir, sets, extend, figures, reanalyze, threads,
               rerun=False):
    """The worker specs (plain dicts) of the selected cases, with validated configurations.
    rerun: run again the cases whose results are stored without a trajectory (plan "stored")."""
    out = []
    for c in cases:
        raw = resolve_config(c.config, None, sets)
        cfg = validate_config(raw, f"case {c.name!r} with --set/--quick") if sets else c.run_config
        out.append({"study": study.name, "case": c.name, "label": c.label, "overrides": c.overrides,
                    "config": raw, "run_config": cfg, "t_end_ref": float(c.run_config.run.t_end),
                    "run_dir": os.path.abspath(os.path.join(runs_dir, study.name, c.name)),
                    "out_dir": os.path.abspath(os.path.join(results_dir, study.name, c.name)),
                    "analysis": asdict(study.analysis), "extend": extend, "figures": figures,
                    "reanalyze": reanalyze, "rerun": rerun, "progress": None, "threads": threads})
    return out


def plan_study(specs):
    """[(case, action, detail)] of what running the specs would do (nothing is run)."""
    return [(s["case"],) + plan_case(s["run_dir"], s["run_config"], s["out_dir"], s.get("rerun", False))
            for s in specs]


def _failed(spec, e):
    """The record of a case whose worker died (the process was killed or interrupted, the pool
    broke): what is left of the case is said — a checkpoint to resume from, or nothing."""
    try:
        st = stored_run(spec["run_dir"])
    except StudyError:
        st = None
    if st is not None and st["status"] == "running":
        left = (f"its checkpoint at γ̇t = {st['t_last']:g} is kept: run the same command to resume")
    elif st is not None and st["status"] == "completed":
        left = f"its run is complete to γ̇t = {st['t_last']:g}: run the same command to analyse it"
    else:
        left = "no checkpoint was written"
    return {"case": spec["case"], "status": "error", "action": None, "t_end": None, "wall_s": 0.0,
            "message": f"worker stopped ({type(e).__name__}); {left}", "orbit_type": None,
            "converged": None}


def _executor_local(specs, workers, on_done, progress=None):
    if workers <= 1:
        # in this process: a bar per case on a terminal; in the background (stderr not a terminal)
        # a line per checkpoint with the rate and the time left, as `capsule run` gives there
        case_progress = progress if progress is not None else (None if sys.stderr.isatty() else "lines")
        for s in specs:
            on_done(run_case(dict(s, progress=case_progress)))
        return
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor, as_completed
    threads = specs[0]["threads"] if specs else 1
    ex = ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn"),
                             initializer=_limit_threads, initargs=(threads,))
    try:
        futs = {ex.submit(run_case, dict(s, progress=False)): s for s in specs}
        for f in as_completed(futs):
            try:
                rec = f.result()
            except Exception as e:                  # e.g. BrokenProcessPool: a worker was killed
                rec = _failed(futs[f], e)
            on_done(rec)
    except KeyboardInterrupt:
        ex.shutdown(wait=False, cancel_futures=True)
        raise
    ex.shutdown(wait=True)


def _executor_dask(specs, address, on_done, timeout=20.0):
    try:
        from dask.distributed import Client, as_completed
    except ImportError:
        raise StudyError("--scheduler needs dask.distributed (pip install \"dask[distributed]\")") from None
    try:
        client = Client(address, timeout=f"{timeout:g}s")
    except (OSError, TimeoutError, ValueError) as e:
        raise StudyError(f"--scheduler: cannot connect to {address!r}: {e}") from None
    try:
        futs = {client.submit(run_case, dict(s, progress=False), pure=False,
                              key=f"capsule-study-{s['study']}-{s['case']}-{os.getpid()}-{time.time_ns()}"): s
                for s in specs}
        try:
            for f in as_completed(list(futs)):
                try:
                    rec = f.result()
                except Exception as e:              # e.g. KilledWorker
                    rec = _failed(futs[f], e)
                on_done(rec)
        except KeyboardInterrupt:
            client.cancel(list(futs))
            raise
    finally:
        client.close()


def default_workers(n_cases):
    """Local worker processes when --workers is not given: min(2, cases, CPUs)."""
    return max(1, min(2, n_cases, os.cpu_count() or 1))


def run_study(study, results_dir="results", runs_dir=None, workers=None, scheduler=None,
              sets=None, case_patterns=None, extend=True, figures=True, reanalyze=False,
              progress=None, log=None, command=None, scheduler_timeout=20.0, rerun=False,
              threads=None):
    """Run (resume, extend, skip) the selected cases of a study, analyse them, write the report.

    results_dir : results root; the study writes results_dir/NAME/{CASE/, figures/, study.json,
                  report.md}
    runs_dir    : where trajectory.h5 files live (default: results_dir); small outputs are
                  copied to results_dir
    workers     : local processes (default min(2, cases, CPUs)); ignored with scheduler
    scheduler   : address of a Dask distributed scheduler: cases become its tasks
                  (scheduler_timeout: seconds to wait for it)
    sets        : {"table.key": value} applied to every case (after the study's overrides)
    rerun       : run again the cases whose results are stored without their trajectory (e.g.
                  committed from another machine); by default those are kept as they are
    threads     : numba/BLAS threads per case (default: CPUs // workers, or all CPUs for one
                  local worker or a Dask cluster, whose workers set their own)
    Returns {"records": [per-case records], "report": path, "exit": 0 | 3}.
    Raises StudyError for bad input and for cases whose folder holds another configuration.
    """
    from tqdm.auto import tqdm
    log = log or (lambda msg: print(msg, file=sys.stderr))
    runs_dir = runs_dir or results_dir
    cases = select_cases(study, case_patterns)
    workers = workers or default_workers(len(cases))
    if workers < 1:
        raise StudyError(f"--workers must be >= 1, got {workers}")
    if threads is not None and threads < 1:
        raise StudyError(f"--threads must be >= 1, got {threads}")
    if threads is None:
        threads = None if scheduler or workers <= 1 else max(1, (os.cpu_count() or 1) // workers)
    specs = case_specs(study, cases, results_dir, runs_dir, sets or {}, extend, figures,
                       reanalyze, threads, rerun)
    plan = plan_study(specs)
    conflicts = [d for _, a, d in plan if a == "conflict"]
    if conflicts:
        raise StudyError("\n".join(conflicts))
    counts = {}
    for _, a, _ in plan:
        counts[a] = counts.get(a, 0) + 1
    log(f"study {study.name}: {len(specs)} case(s): "
        + ", ".join(f"{n} {a}" for a, n in counts.items())
        + (f"; Dask scheduler {scheduler}" if scheduler else f"; {workers} local worker(s)"))
    records = []
    bar = tqdm(total=len(specs), unit="case", desc=study.name, disable=None if progress is None else not progress)

    def on_done(rec):
        records.append(rec)
        bar.set_postfix_str(f"{rec['case']}: {rec['status']}", refresh=False)
        bar.update(1)
        if rec["status"] not in ("completed",):
            bar.write(f"  {rec['case']}: {rec['status']}: {rec['message'].splitlines()[0] if rec['message'] else ''}")

    t0 = time.perf_counter()
    try:
        if scheduler:
            _executor_dask(specs, scheduler, on_done, scheduler_timeout)
        else:
            _executor_local(specs, workers, on_done, progress)
    finally:
        bar.close()
    wall = time.perf_counter() - t0
    report = write_study_outputs(study, results_dir, records, wall, figures=figures,
                                 runs_dir=runs_dir, sets=sets, command=command)
    bad = [r for r in records if r["status"] != "completed"]
    return {"records": records, "report": report, "exit": 3 if bad else 0, "wall_s": wall}
