"""Subcommand `capsule study`: run a study, list the studies, write results/REPORT.md.

    capsule study NAME [--workers N | --scheduler ADDRESS] [--set TABLE.KEY=VALUE ...]
                       [--quick [T]] [--cases A,B,...] [--results DIR] [--runs DIR]
                       [--no-extend] [--no-figures] [--reanalyze] [--rerun] [--dry-run]
    capsule study list   [--studies DIR] [--results DIR] [--cost-per-unit S]
    capsule study report [--studies DIR] [--results DIR]   (also rewrites the report.md of studies
                         whose errors count other studies' cases: the ladder's run-to-run spreads)

NAME is a study id (studies/NAME.toml, see comparisons/study/spec.py) or the path of a study file.
Exit status: 0 done, 2 bad input (study file, --set, --cases, a folder holding another
configuration), 3 some case went unstable or failed (the others are done; see report.md),
130 interrupted (rerun the same command: every case resumes from its last checkpoint).
`register(subparsers)` adds the subcommand to the `capsule` parser (comparisons/cli.py).
"""
import os
import shlex
import sys

from .. import study as S


def _err(msg):
    print(f"capsule study: error: {msg}", file=sys.stderr)
    return 2


def _command_line(args, name):
    """The command that regenerates the whole study as this call ran it (without its --cases
    selection, which regenerates only part of it)."""
    parts = ["capsule", "study", name]
    if args.quick is not None:
        parts += ["--quick", f"{args.quick:g}"]
    for item in args.set:
        parts += ["--set", item]
    if args.results != (S.QUICK_RESULTS if args.quick is not None else "results"):
        parts += ["--results", args.results]
    if args.runs:
        parts += ["--runs", args.runs]
    if args.no_extend:
        parts.append("--no-extend")
    return " ".join(shlex.quote(p) for p in parts)


def _cmd_list(args):
    d = args.studies or S.default_studies_dir()
    if not d or not os.path.isdir(d):
        return _err("no studies/ folder found (give --studies DIR)")
    head = ("study", "title", "cases", "γ̇t (all cases)", "CPU-h est.", "analysed", "h run",
            "s/γ̇t run", "h left")
    rows = []
    for sid in S.list_study_ids(d):
        try:
            st = S.load_study(sid, d)
            m = S.measured_rate(st, args.results)
        except S.StudyError as e:               # an unreadable study file or case.json: its row says so
            rows.append((sid, f"INVALID: {e}") + ("",) * (len(head) - 2))
            continue
        c = S.estimate_cost(st, args.cost_per_unit)
        done = sum(1 for case in st.cases
                   if os.path.isfile(os.path.join(args.results, st.name, case.name, "analysis.json")))
        span = (f"{c['time_units']:g}" if c["time_units"] == c["time_units_max"]
                else f"{c['time_units']:g}–{c['time_units_max']:g}")
        hours = (f"{c['seconds'] / 3600:.1f}" if c["seconds"] == c["seconds_max"]
                 else f"{c['seconds'] / 3600:.1f}–{c['seconds_max'] / 3600:.1f}")
        rate = m["per_unit"] or args.cost_per_unit
        rows.append((sid, st.title, str(c["cases"]), span, hours, f"{done}/{c['cases']}",
                     f"{m['wall_s'] / 3600:.1f}", f"{m['per_unit']:.2g}" if m["per_unit"] else "–",
                     f"{m['units_left'] * rate / 3600:.1f}"))
    widths = [max(len(r[i]) for r in rows + [head]) for i in range(len(head))]
    for r in [head] + rows:
        print("  ".join(v.ljust(w) for v, w in zip(r, widths)).rstrip())
    print(f"(CPU-h est.: {args.cost_per_unit:g} s per γ̇t at level 2, × "
          + ", ".join(f"{v:g} at level {k}" for k, v in S.cost.LEVEL_FACTOR.items() if k != 2)
          + " (measured), × (nodes/162)² at other levels. "
          f"h run: the wall time of the runs recorded in results/, s/γ̇t run: per level-2 γ̇t; "
          f"h left: the γ̇t still to run to t_end (no extensions) at the measured rate, else at "
          f"{args.cost_per_unit:g} s. Divide by the workers for wall time.)")
    return 0


def _cmd_report(args):
    try:
        refreshed = S.refresh_reports(args.results, args.studies)
        path = S.write_index(args.results, args.studies)
    except S.StudyError as e:
        return _err(e)
    for p in refreshed:
        print(f"capsule study report: rewrote {p} (other studies' run-to-run spreads)")
    print(f"capsule study report: wrote {path}")
    return 0


def _cmd_run(args):
    if args.quick is not None and args.results is None:
        args.results = S.QUICK_RESULTS
    args.results = args.results or "results"
    if args.workers is not None and args.workers < 1:
        return _err(f"--workers must be >= 1, got {args.workers}")
    if args.workers is not None and args.scheduler:
        return _err("give --workers (local processes) or --scheduler (Dask), not both")
    if args.threads is not None and args.threads < 1:
        return _err(f"--threads must be >= 1, got {args.threads}")
    try:
        study = S.load_study(args.target, args.studies)
        sets = S.quick_sets(args.quick) if args.quick is not None else {}
        sets.update(S.parse_sets(args.set))
        patterns = [p.strip() for p in args.cases.split(",") if p.strip()] if args.cases else None
        if args.dry_run:
            cases = S.select_cases(study, patterns)
            specs = S.case_specs(study, cases, args.results, args.runs or args.results, sets,
                                 False, False, False, None, args.rerun)
            cost = S.estimate_cost(study)
            print(f"study {study.name}: {study.title}; {len(specs)} case(s), window "
                  f"{study.analysis.describe()}; {cost['time_units']:g} γ̇t over all cases")
            for (name, action, detail), spec in zip(S.plan_study(specs), specs):
                cfg = spec["run_config"]
                print(f"  {name:<24} {action:<9} t_end = {cfg.run.t_end:g}, level {cfg.capsule.level}, "
                      f"{cfg.run.scheme}  {detail}")
            return 0
        res = S.run_study(study, results_dir=args.results, runs_dir=args.runs, workers=args.workers,
                          scheduler=args.scheduler, sets=sets, case_patterns=patterns,
                          extend=not (args.no_extend or args.reanalyze) and args.quick is None,
                          figures=not args.no_figures, reanalyze=args.reanalyze,
                          progress=args.progress, command=_command_line(args, study.name),
                          rerun=args.rerun, threads=args.threads)
    except S.StudyError as e:
        return _err(e)
    except KeyboardInterrupt:
        print("capsule study: interrupted; run the same command again to resume", file=sys.stderr)
        return 130
    bad = [r for r in res["records"] if r["status"] != "completed"]
    print(f"capsule study {study.name}: {len(res['records']) - len(bad)} of {len(res['records'])} "
          f"case(s) completed in {res['wall_s']:.0f} s; report: {res['report']}")
    for r in bad:
        first = r["message"].splitlines()[0] if r["message"] else ""
        print(f"  {r['case']}: {r['status']}: {first}", file=sys.stderr)
    return res["exit"]


def _cmd_study(args):
    if args.target in ("list", "report"):
        args.results = args.results or "results"
        return _cmd_list(args) if args.target == "list" else _cmd_report(args)
    return _cmd_run(args)


def register(sub):
    """Add `study` to an argparse subparsers object."""
    p = sub.add_parser(
        "study", help="run a study of studies/ (resumable, parallel), or list / report them",
        description="Run the cases of studies/NAME.toml into results/NAME/CASE/ (resumable: a "
                    "finished case is kept, a killed one continues from its checkpoint), analyse "
                    "each (analysis.json, figures), and write results/NAME/report.md. "
                    "`capsule study list` lists the studies and their estimated cost; "
                    "`capsule study report` writes results/REPORT.md from every study's results.")
    p.add_argument("target", metavar="NAME|list|report",
                   help="a study id (studies/NAME.toml) or a study file; or list; or report")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="local worker processes (default: min(2, cases, CPUs))")
    p.add_argument("--threads", type=int, default=None, metavar="N",
                   help="numba/BLAS threads per case (default: the CPUs divided by --workers; all "
                        "of them for one worker)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run the cases on a Dask distributed cluster (e.g. tcp://host:8786); its "
                        "workers must see the same results folder and have this package installed")
    p.add_argument("--set", action="append", default=[], metavar="TABLE.KEY=VALUE",
                   help="override a run configuration value of every case (repeatable)")
    p.add_argument("--quick", nargs="?", type=float, const=S.QUICK_T_END, default=None, metavar="T",
                   help=f"smoke test: level 1, t_end = T (default {S.QUICK_T_END:g}), windows scaled, "
                        f"no extension, into {S.QUICK_RESULTS}/ unless --results is given")
    p.add_argument("--cases", default=None, metavar="A,B,...",
                   help="run only these cases (comma-separated names or shell patterns)")
    p.add_argument("--results", default=None, metavar="DIR",
                   help="results root (default results, or results-quick with --quick)")
    p.add_argument("--runs", default=None, metavar="DIR",
                   help="keep the trajectories (trajectory.h5) under DIR/NAME/CASE instead; the "
                        "small outputs (and an unfinished run's restart.h5) are copied to the results "
                        "root")
    p.add_argument("--studies", default=None, metavar="DIR",
                   help="folder of the study files (default ./studies, else the checkout's)")
    p.add_argument("--no-extend", action="store_true",
                   help="do not extend runs whose C_eff has not converged ([analysis].extend_by)")
    p.add_argument("--no-figures", action="store_true", help="skip all figures (analysis.json only)")
    p.add_argument("--reanalyze", action="store_true",
                   help="analyse every case again even when its analysis.json is up to date; "
                        "extends no run (implies --no-extend)")
    p.add_argument("--rerun", action="store_true",
                   help="run again the cases whose results are in the results folder without "
                        "their trajectory (e.g. committed from another machine); by default they "
                        "are kept (\"stored\") and neither rerun nor re-analysed")
    p.add_argument("--dry-run", action="store_true",
                   help="print the cases and what would be run (new/resume/extend/skip/stored); run nothing")
    p.add_argument("--progress", action="store_true", default=None,
                   help="always show the progress bar (default: only on a terminal)")
    p.add_argument("--cost-per-unit", type=float, default=S.COST_PER_UNIT, metavar="S",
                   help=f"list: seconds of wall time per γ̇t at level 2 (default {S.COST_PER_UNIT:g})")
    p.set_defaults(func=_cmd_study)
