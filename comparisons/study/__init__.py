"""Studies: a named set of runs (cases), run resumably in parallel, analysed, and reported.

A study file studies/NAME.toml (README, "Studies") holds

    [study]     name (= the file's stem, an id of physics.md's study table), title,
                description, reproduces (what the study's figure shows)
    [base.*]    a run configuration in the tables of `capsule run`:
                [base.capsule] [base.membrane] [base.initial] [base.run]
    [analysis]  the analysis window (window = [t0, t1] | window_start = t0 | window_last = L,
                γ̇t), bins, blocks and tol (the convergence check of C_eff, ℓ_eff), extend_by and
                t_max (extend an unconverged run, γ̇t)
    [report]    figures (per-case figures shown), map (two "table.key" axes of the C_eff/ℓ_eff
                map), reference (the case a sensitivity table compares with), overview
    [[cases]]   name, label, set = { "table.key" = value, ... }   (overrides of [base])
    [[grids]]   name (template, e.g. "Ca{membrane.Ca}-K{capsule.K}"), label,
                axes = { "table.key" = [values], ... } (their product), set = { ... }

Each case runs with bim_capsule.dynamics.simulation.simulate(cfg, results/NAME/CASE,
resume=...): a finished case is skipped, a killed or shortened one continued, never recomputed.
Then comparisons.analysis.run.analyze_run writes CASE/analysis.json (plus the case's r_p, K, Ca,
alpha, beta, level, C, the orbit type and the convergence of C_eff over successive blocks of the
window) and CASE/figures/; the study writes NAME/figures/ (C_eff and ℓ_eff maps, convergence,
overview), NAME/study.json and NAME/report.md, whose numbers all come from the analysis files.

Where each piece lives (the entry points of spec, state, case_analysis, tables, plots, report,
cost, index and runner are re-exported here: `from comparisons import study as S;
S.load_study(...)`; the analysis modules ladder, ensemble, orbits, early, verdict and findings are
imported by name, `from comparisons.study import verdict`):

    spec.py      the study file: StudyError, AnalysisSpec (window, convergence, extension),
                 ReportSpec, Case, Study; parse_study, expand_grid, set_override, resolve_config,
                 validate_config, parse_sets, load_study, study_path, list_study_ids,
                 select_cases, quick_sets; RUN_TABLES, CASE_FIGURES, STUDY_ORDER, QUICK_*
    state.py     a case folder on disk: read_json, stored_run, config_difference, plan_case
                 (new / resume / extend / skip / unstable / conflict); the case's writer lock
                 is bim_capsule.io.lock.folder_lock
    case_analysis.py  one case's analysis: classify_orbit (orbit_class, or ORBIT_*_CB for old files),
                 convergence and convergence_verdict (class-aware), case_metadata, analyze_case
    runner.py    running: run_case (the worker's task), case_specs, plan_study, the local and Dask
                 executors, default_workers, run_study
    tables.py    markdown of the results (± = sub-window standard error, SE_NOTE): result_cells,
                 c_eff_cell, drift_cell, drift_summary, observations, summary_table,
                 sensitivity_table, convergence_table, block_scatter, block_trend, block_change_z,
                 map_table
                 (DRIFT_SIGNIFICANT, TREND_SIGNIFICANT)
    ladder.py    mesh convergence of the analysed answers: ladder_groups, sequence (order,
                 Richardson), with_spread (the run-to-run spread in the errors), ladder_lines
    ensemble.py  mesh convergence of the means over repeats of one start: ensemble_groups, welch
                 (Welch's comparison of two levels' means), ensemble_lines; per orbit:
                 orbit_groups, orbit_lines, orbit_changes, scheme_orbit_lines
    orbits.py    which long-time orbit each repeat reached: split_orbits (the gap rule, Z_SPLIT),
                 orbit_samples, orbit_chains (orbits of successive levels matched)
    verdict.py   where each ladder answer is converged to 5 %: window_verdict, class_verdict,
                 early_verdict, mean_verdict (and mean_rows, per orbit), verdict_lines
    findings.py  results/REPORT.md's Findings (the study's questions answered from the analysis
                 files): run_to_run, straight_tumbling, long_time_orbits, drift, slopes,
                 deviations, mesh_convergence, level2_caveats, findings_lines
    early.py     short-time mesh convergence of the trajectories: extract_early, refresh_early,
                 read_early (CASE/early.h5), early_table, early_lines
    plots.py     study figures: plot_map, plot_convergence, plot_overview, plot_early, study_figures
    report.py    a study's outputs: study_rows, load_entries (every study's), run_spreads,
                 study_command, map_lines, render_study_report, write_study_outputs
                 (NAME/study.json, NAME/figures/, NAME/report.md), refresh_reports (the ladder's,
                 when other studies' results change: `capsule study report`)
    cost.py      estimate_cost (COST_PER_UNIT), measured_rate: γ̇t and wall time of a study
    index.py     results/REPORT.md: render_index, write_index

Imports: spec, state ← case_analysis ← tables ← report (with plots) ← runner, index; cost stands alone.

Units: time 1/γ̇, lengths c, angles radians (the files also accept alpha_deg/beta_deg).

This package imports only the standard library at load time (numpy, numba and the solver are
imported inside the functions), so that a worker process can limit its threads before numpy
and numba start theirs.
"""
from .spec import (CASE_FIGURES, QUICK_OUTPUT, QUICK_RESULTS, QUICK_T_END, RESERVED_NAMES, RUN_TABLES,
                   STUDY_ORDER, AnalysisSpec, Case, ReportSpec, Study, StudyError, default_studies_dir,
                   expand_grid, list_study_ids, load_study, parse_sets, parse_study, quick_sets,
                   resolve_config, select_cases, set_override, study_path, validate_config)
from .state import config_difference, plan_case, read_json, stored_run
from .case_analysis import (ORBIT_LOGROLL_CB, ORBIT_TUMBLING_CB, analyze_case, case_metadata,
                       classify_orbit, convergence)
from .tables import (DRIFT_SIGNIFICANT, TREND_SIGNIFICANT, convergence_table, drift_summary,
                     map_table, observations, sensitivity_table, summary_table)
from .plots import plot_convergence, plot_map, plot_overview, study_figures
from .report import refresh_reports, render_study_report, study_command, study_rows, write_study_outputs
from .cost import COST_PER_UNIT, estimate_cost, measured_rate
from .index import render_index, write_index
from .runner import case_specs, default_workers, plan_study, run_case, run_study

__all__ = ["StudyError", "AnalysisSpec", "ReportSpec", "Case", "Study", "parse_study", "load_study",
           "expand_grid", "set_override", "resolve_config", "parse_sets", "select_cases", "quick_sets",
           "plan_case", "run_case", "run_study", "classify_orbit", "convergence", "observations",
           "write_study_outputs", "refresh_reports", "write_index", "estimate_cost", "measured_rate", "list_study_ids", "study_path",
           "default_studies_dir", "STUDY_ORDER"]
