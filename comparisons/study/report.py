"""A study's outputs from its cases' analysis files: results/NAME/study.json, its figures and
report.md."""
import json
import os

from bim_capsule.io.atomic import write_json_atomic, write_text_atomic

from .early import FLOOR_FILE, early_lines, read_early, refresh_early
from .ensemble import ensemble_lines, scheme_lines, scheme_orbit_lines
from .findings import case_records, run_to_run
from .ladder import REL_TOL, ladder_lines
from .plots import study_figures
from .spec import default_studies_dir, list_study_ids, load_study
from .state import case_progress, case_wall_s, now_utc, read_json
from .tables import (convergence_table, map_table, observations, pending_status, sensitivity_table,
                     summary_table, total_wall_s)
from .verdict import verdict_lines


def study_rows(study, results_dir):
    """Per case of the study: (Case, analysis summary or None, case.json or None), in order."""
    base = os.path.join(results_dir, study.name)
    return [(c, read_json(os.path.join(base, c.name, "analysis.json")),
             read_json(os.path.join(base, c.name, "case.json"))) for c in study.cases]


def load_entries(results_dir, studies_dir=None):
    """[(study, study_rows, study.json or None)] for every study of studies_dir (default: the
    project's studies/), as results/REPORT.md reads them; [] without a studies folder."""
    studies_dir = studies_dir or default_studies_dir()
    entries = []
    for sid in (list_study_ids(studies_dir) if studies_dir else []):
        study = load_study(sid, studies_dir)
        entries.append((study, study_rows(study, results_dir),
                        read_json(os.path.join(results_dir, study.name, "study.json"))))
    return entries


def run_spreads(study, results_dir, studies_dir=None):
    """The run-to-run spreads (findings.run_to_run) over every study's cases, with this study's own
    rows in place of any study of the same name: {findings.physics_key: entry}, pairs of runs
    included (entry "n" 2; ladder.level_spreads weighs them)."""
    entries = [e for e in load_entries(results_dir, studies_dir) if e[0].name != study.name]
    return run_to_run(case_records(entries + [(study, study_rows(study, results_dir), None)]), min_runs=2)


def refresh_reports(results_dir="results", studies_dir=None):
    """Rewrite the report.md (and study.json) of every study whose report counts other studies'
    cases — a ladder's run-to-run spreads (run_spreads) — from the analysis files now in
    results_dir, keeping the study's recorded command, settings and figures (none redrawn); one
    where nothing but the time of generation would change is left as it is. Studies not run yet
    (no study.json) are skipped. Returns the paths of the reports rewritten."""
    studies_dir = studies_dir or default_studies_dir()
    paths = []
    for sid in (list_study_ids(studies_dir) if studies_dir else []):
        study = load_study(sid, studies_dir)
        doc = read_json(os.path.join(results_dir, study.name, "study.json")) if study.report.ladder else None
        if doc:
            path = write_study_outputs(study, results_dir, wall_s=doc.get("last_call_wall_s"), figures=False,
                                       sets=doc.get("sets") or None, command=doc.get("command"),
                                       keep_unchanged=True, studies_dir=studies_dir)
            if path is not None:
                paths.append(path)
    return paths


def study_progress(study, results_dir, runs_dir=None):
    """{case name: "partial: γ̇t … of …"} for the cases without case.json whose folder (under runs_dir,
    else results_dir) holds a trajectory or early samples: runs in progress or interrupted."""
    out = {}
    for c in study.cases:
        if os.path.isfile(os.path.join(results_dir, study.name, c.name, "case.json")):
            continue
        for base in dict.fromkeys((runs_dir or results_dir, results_dir)):
            text = case_progress(os.path.join(base, study.name, c.name))
            if text:
                out[c.name] = text
                break
    return out


def study_command(study, sets=None):
    """The command that (re)generates a study's results."""
    cmd = f"capsule study {study.name}"
    for k, v in (sets or {}).items():
        cmd += f" --set {k}={json.dumps(v) if isinstance(v, str) else v}"
    return cmd


def map_lines(study, rows):
    """Markdown lines of a two-axis study's C_eff and ℓ_eff matrices ([report] map), or []."""
    if not study.report.map:
        return []
    x, g = study.report.map
    L = [f"Rows {g.split('.')[1]}, columns {x.split('.')[1]}; * marks a case that has not converged "
         "(class-aware rule; for an older analysis: its last two blocks still differ by more than the "
         "tolerance), \"crossing\" a plane-crossing orbit (no Jeffery constant), – one not run or not "
         "fitted.", ""]
    for q, qn in (("C_eff", "C_eff"), ("l_eff", "ℓ_eff")):
        L += [f"{qn}:", "", map_table(rows, x, g, q), ""]
    return L


def early_rows(study, results_dir):
    """Per case of the study: (Case, early samples or None, the same at a tighter rtol or None) from
    results_dir/NAME/CASE/early.h5 and early-tight.h5 (comparisons/study/early.py)."""
    base = os.path.join(results_dir, study.name)
    return [(c, read_early(os.path.join(base, c.name)), read_early(os.path.join(base, c.name), FLOOR_FILE))
            for c in study.cases]


def render_study_report(study, rows, figures, command, wall_s=None, generated=None, early=None,
                        progress=None, spreads=None):
    """report.md of a study (markdown text); numbers from the analysis files (and, for the
    short-time convergence, the rows `early` of early_rows; the status of unfinished cases from
    `progress`, study_progress; a ladder's run-to-run spreads from `spreads`, run_spreads), paths
    relative."""
    L = [f"# {study.title}", "", f"Study `{study.name}` ({os.path.basename(study.path)}). {study.description}", ""]
    if study.reproduces:
        L += [f"Reproduces: {study.reproduces}.", ""]
    if study.notes:
        L += [study.notes, ""]
    L += [f"Regenerate: `{command}` (resumes; finished cases are kept), then `capsule study report`.", "",
          f"Analysis window: {study.analysis.describe()} (γ̇t); {study.analysis.bins} φ bins; convergence "
          f"over {study.analysis.blocks} blocks, tolerance {study.analysis.tol:.0%}"
          + (f"; unconverged runs extended by {study.analysis.extend_by:g} up to γ̇t = {study.analysis.t_max:g}"
             if study.analysis.extend_by else "") + ".", "",
          f"Generated {generated or now_utc()}; simulation wall time of all cases "
          f"{total_wall_s(rows):.0f} s"
          + (f" (this call {wall_s:.0f} s)" if wall_s else "")
          + ". Every number is read from the cases' analysis.json.", "",
          "## Summary", "", summary_table(rows, progress), ""]
    if study.report.map:
        L += ["## Map", ""] + map_lines(study, rows)
    if study.report.reference:
        L += ["## Sensitivity", "", f"Each case against `{study.report.reference}`:", "",
              sensitivity_table(rows, study.report.reference), ""]
    if study.report.ladder:
        L += ["## Mesh convergence", ""] + ladder_lines(rows, study.report.ladder, spreads)
    if study.report.ladder and spreads:
        L += ["## Mesh convergence of the repeats' means", ""] + (ensemble_lines(spreads) + scheme_lines(spreads)
                                                                   + scheme_orbit_lines(spreads))
    if study.report.ladder and study.report.early:
        L += ["## Short-time mesh convergence", ""] + early_lines(
            early or [(c, None, None) for c, _, _ in rows], study.report.early, study.report.ladder)
    if study.report.ladder:
        L += [f"## Verdict: converged to {REL_TOL:.0%}", ""] + verdict_lines(
            rows, early, study.report.early, study.report.ladder, spreads)
    ct = convergence_table(rows)
    if ct:
        L += ["## Convergence of C_eff", "",
              "The verdict is class-aware: an orbit is \"still transient\" when the linear trend of C_b over "
              "the sub-windows (whole tumbling periods) exceeds 3 standard errors and 0.02 across the window; "
              "otherwise a tumbling orbit has converged, a kayaking (or log-rolling) one when the standard "
              "error of C_eff (and ℓ_eff) from the sub-window scatter is within the tolerance of it, a "
              "plane-crossing one when that of C_b is. For display, the window is also split into successive "
              "equal blocks and the Jeffery orbit fitted in each; ΔC/C, Δℓ/ℓ of the last two (the rule of "
              "older analyses), the blocks' scatter (σ/mean) and trend (the least-squares line's change "
              "across the window, over the mean).", "", ct, ""]
    if figures:
        L += ["## Study figures", ""]
        for name, paths in figures.items():
            L += [f"![{name}]({paths[0]})", ""]
    L += ["## Cases", ""]
    for c, s, info in rows:
        L += [f"### {c.name}" + (f" — {c.label}" if c.label else ""), ""]
        if c.overrides:
            L += ["Overrides: " + ", ".join(f"`{k} = {v}`" for k, v in c.overrides.items()), ""]
        if s is None:
            L += [f"Not analysed ({pending_status(c.name, info, progress)}).", ""]
            continue
        L += [f"- {o}" for o in observations(s)] + [""]
        for f in study.report.figures:
            p = (s.get("figures") or {}).get(f)
            if p:
                L += [f"![{c.name} {f}]({c.name}/{p[0]})", ""]
    return "\n".join(L) + "\n"


def write_study_outputs(study, results_dir, records=(), wall_s=None, figures=True, runs_dir=None, sets=None,
                        command=None, keep_unchanged=False, studies_dir=None):
    """study.json, study figures and report.md of a study from its cases' analysis files; returns
    the report's path. keep_unchanged: write neither file (and return None) when nothing but the
    time of generation would change. studies_dir: where the other studies are (a ladder's
    run-to-run spreads, run_spreads; default the project's studies/)."""
    runs_dir = runs_dir or results_dir
    base = os.path.join(results_dir, study.name)
    os.makedirs(base, exist_ok=True)
    rows = study_rows(study, results_dir)
    early = None
    if study.report.ladder and study.report.early:
        for c in study.cases:               # a run in progress counts too: its last checkpoint
            refresh_early(os.path.join(runs_dir, study.name, c.name), os.path.join(base, c.name),
                          study.report.early[-1])
        early = early_rows(study, results_dir)
    old = read_json(os.path.join(base, "study.json")) or {}
    spreads = run_spreads(study, results_dir, studies_dir) if study.report.ladder else None
    if figures:
        figs = study_figures(study, rows, results_dir, runs_dir, early, spreads)
    else:                                   # not redrawn: the ones drawn before whose picture (the
        figs = {k: [os.path.join(base, p) for p in v]     # first file; a PDF beside it is not in git)
                for k, v in (old.get("figures") or {}).items()     # is still on disk
                if v and os.path.isfile(os.path.join(base, v[0]))}
    command = command or study_command(study, sets)
    by_case = {r["case"]: r for r in records}
    progress = study_progress(study, results_dir, runs_dir)
    doc = {"study": study.name, "title": study.title, "file": os.path.relpath(study.path) if study.path != "<study>" else None,
           "command": command, "generated": now_utc(), "last_call_wall_s": wall_s,
           "sets": sets or {}, "figures": {k: [os.path.relpath(p, base) for p in v] for k, v in figs.items()},
           "cases": []}
    for c, s, info in rows:
        r = by_case.get(c.name) or next((x for x in old.get("cases", []) if x.get("case") == c.name), {})
        status = ((s or {}).get("case_status") or r.get("status") or (info or {}).get("status")
                  or ("partial" if c.name in progress else "not run"))
        # a case another process held ("locked") keeps no stale message once its analysis exists
        stale = r.get("status") == "locked" and status == "completed"
        doc["cases"].append({"case": c.name, "label": c.label, "status": status,
                             "last_action": r.get("action") or r.get("last_action"),
                             "message": "" if stale else (r.get("message") or "")[:2000],
                             "wall_s_total": case_wall_s(info),
                             "orbit_type": (s or {}).get("orbit_type"), "C_eff": (s or {}).get("C_eff"),
                             "l_eff": (s or {}).get("l_eff"),
                             "converged": ((s or {}).get("convergence") or {}).get("converged")})
    render = lambda generated: render_study_report(study, rows, doc["figures"], command, wall_s,  # noqa: E731
                                                   generated=generated, early=early, progress=progress,
                                                   spreads=spreads)
    path = os.path.join(base, "report.md")
    if keep_unchanged and old and os.path.isfile(path):
        # nothing new but the time of generation: leave both files as they are
        same_doc = json.loads(json.dumps(dict(doc, generated=old.get("generated")))) == old
        if same_doc and render(old.get("generated")) == open(path, encoding="utf-8").read():
            return None
    write_json_atomic(os.path.join(base, "study.json"), doc)
    write_text_atomic(path, render(doc["generated"]))
    return path
