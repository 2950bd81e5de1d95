"""Studies (comparisons.study, `capsule study`): schema, case expansion, parallel runs (local
processes and a Dask LocalCluster), resume / skip / extend, analysis metadata, reports.

The runs are tiny (level 1, r_p = 2, γ̇t ≤ 0.15) so that the file takes well under a minute.
"""
import json
import math
import os
import textwrap

import h5py
import numpy as np
import pytest

from comparisons import study as S
from comparisons.cli import main as capsule

STUDIES = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "studies")

TINY = """
[study]
name = "tiny"
title = "Tiny test study"
description = "Two level-1 capsules for a fraction of a time unit."
reproduces = "nothing (a test)"

[base.capsule]
shape = "prolate"
r_p = 2.0
level = 1

[base.membrane]
Ca = 0.1

[base.initial]
alpha_deg = 10.0
beta_deg = 90.0

[base.run]
scheme = "implicit"
t_end = 0.1
output_every = 0.005
snapshot_every = 0.05

[analysis]
window_start = 0.02
blocks = 2
{analysis_extra}

[report]
figures = ["sphere"]
map = ["membrane.Ca", "capsule.r_p"]
reference = "slow"

[[cases]]
name = "slow"
label = "Ca = 0.1"

[[cases]]
name = "soft"
label = "Ca = 0.2, tilted"
set = {{ "membrane.Ca" = 0.2, "initial.alpha" = 0.3, "membrane.C" = 2.0 }}
"""


def write_study(folder, text=None, name="tiny", analysis_extra=""):
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / f"{name}.toml"
    path.write_text(text if text is not None else TINY.format(analysis_extra=analysis_extra))
    return str(path)


def quiet(msg):
    pass


# ------------------------------------------------------------------ schema and expansion

def _raw(**changes):
    import tomllib
    raw = tomllib.loads(TINY.format(analysis_extra=""))
    for path, value in changes.items():
        *tables, key = path.split("/")
        d = raw
        for t in tables:
            d = d[int(t)] if isinstance(d, list) else d.setdefault(t, {})
        if value is KeyError:
            del d[key]
        else:
            d[key] = value
    return raw


@pytest.mark.parametrize("changes, message", [
    ({"extra": {}}, "unknown key extra"),
    ({"study/name": KeyError}, "[study].name is required"),
    ({"study/name": "other"}, "must equal the file's name 'tiny'"),
    ({"study/name": "list"}, "reserved"),
    ({"analysis/binz": 3}, "unknown key binz"),
    ({"analysis/bins": 2}, "[analysis].bins must be an integer in [4, 10000]"),
    ({"analysis/window": [0.0, 0.1]}, "at most one of window, window_start"),
    ({"analysis/extend_by": 1.0}, "extend_by needs t_max"),
    ({"report/figures": ["sphere", "nope"]}, "[report].figures: unknown ['nope']"),
    ({"report/reference": "nosuch"}, "[report].reference 'nosuch' is not a case"),
    ({"report/early": [10.0]}, "[report].early needs [report].ladder"),
    ({"report/ladder": "capsule.level", "report/early": [30.0, 10.0]}, "[report].early must be increasing"),
    ({"report/ladder": "capsule.level", "report/early": [0.0]}, "[report].early must be increasing times > 0"),
    ({"cases/1/set": {"membrane.Cx": 1.0}}, "unknown key membrane.Cx"),
    ({"cases/1/set": {"capsule.r_p": 0.5}}, "capsule.r_p must be in"),
    ({"cases/1/set": {"fluid.mu": 1.0}}, "unknown table 'fluid'"),
    ({"cases/1/name": "slow"}, "case name 'slow' repeats"),
    ({"cases/1/name": "bad name"}, "a name is letters"),
    ({"base/run/t_end": -1.0}, "run.t_end must be in"),
    ({"base/capsule/K": 0.3}, "capsule.K must be 0 for shape 'prolate'"),
])
def test_schema_errors_name_the_key(changes, message):
    with pytest.raises(S.StudyError) as e:
        S.parse_study(_raw(**changes), "tiny.toml", name_hint="tiny")
    assert message in str(e.value)


def test_bad_toml_and_unknown_study(tmp_path):
    path = write_study(tmp_path, text="[study\nname=")
    with pytest.raises(S.StudyError, match="not valid TOML"):
        S.load_study(path)
    with pytest.raises(S.StudyError, match="unknown study 'nosuch'.*known: tiny"):
        S.load_study("nosuch", str(tmp_path))


def test_grid_expansion_and_overrides():
    grid = {"name": "Ca{membrane.Ca}-K{capsule.K}", "axes": {"membrane.Ca": [0.03, 0.12],
                                                            "capsule.K": [0.12, 0.24, 0.36]}}
    cases = S.expand_grid(grid, "grids[0]")
    assert [c[0] for c in cases] == ["Ca0.03-K0.12", "Ca0.03-K0.24", "Ca0.03-K0.36",
                                     "Ca0.12-K0.12", "Ca0.12-K0.24", "Ca0.12-K0.36"]
    assert cases[4][2] == {"membrane.Ca": 0.12, "capsule.K": 0.24}
    with pytest.raises(S.StudyError, match=r"\{capsule.r_p\} is neither"):
        S.expand_grid({"name": "x{capsule.r_p}", "axes": {"membrane.Ca": [0.1]}}, "grids[0]")
    with pytest.raises(S.StudyError, match="repeats a value"):
        S.expand_grid({"name": "x{membrane.Ca}", "axes": {"membrane.Ca": [0.1, 0.1]}}, "grids[0]")
    # an angle set in degrees replaces the one in radians (and vice versa)
    raw = S.set_override({"initial": {"alpha": 0.5}}, "initial.alpha_deg", 30.0)
    assert raw == {"initial": {"alpha_deg": 30.0}}
    assert S.parse_sets(["run.t_end=5", "membrane.law=neo-hookean"]) == \
        {"run.t_end": 5, "membrane.law": "neo-hookean"}
    with pytest.raises(S.StudyError, match="table.key=value"):
        S.parse_sets(["t_end"])


def test_the_repository_studies_are_valid_and_complete():
    ids = S.list_study_ids(STUDIES)
    assert ids[:8] == list(S.STUDY_ORDER[:8]) and "curved-fit-sensitivity" in ids
    studies = {i: S.load_study(i, STUDIES) for i in ids}
    sw = studies["sweep"]
    assert len(sw.cases) == 6 * 4 + 6
    got = {(c.config["membrane"]["Ca"], c.config["capsule"]["K"]) for c in sw.cases}
    Ca = [0.03, 0.06, 0.09, 0.12, 0.15, 0.18]
    assert got == {(a, k) for a in Ca for k in [0.0, 0.12, 0.24, 0.36, 0.48]}
    assert all(c.config["capsule"]["shape"] == "prolate" for c in sw.cases if c.config["capsule"]["K"] == 0)
    early = studies["curved-early"]
    ab = [(S.validate_config(c.config, c.name).initial.alpha, S.validate_config(c.config, c.name).initial.beta)
          for c in early.cases]
    np.testing.assert_allclose(ab, [(0, 0), (0, math.pi / 6), (0, math.pi / 2), (math.pi / 6, math.pi / 3)])
    perturbed = S.validate_config(studies["straight-perturbed"].cases[0].config, "")
    assert perturbed.initial.alpha == pytest.approx(math.pi / 36)
    for st in studies.values():          # long runs use the stiff integrator
        assert all(S.validate_config(c.config, c.name).run.scheme == "implicit" for c in st.cases)
    sens = studies["curved-fit-sensitivity"]
    assert {c.name for c in sens.cases} >= {"baseline", "level3", "C10", "C50"}
    cost = S.estimate_cost(sw)
    assert cost["time_units"] == 30 * 2000 and cost["time_units_max"] == 30 * 3000


# ------------------------------------------------------------------ pure analysis pieces

def _jeffery_traj(C, l=3.0, t_end=200.0, dt=0.05):
    from comparisons.theory import jeffery as J
    t = np.arange(0.0, t_end + 1e-9, dt)
    p = J.exact_orbit(t, l, C, phi0=0.1)
    z = np.zeros((len(t), 3))
    return {"t": t, "p": p, "n": np.tile([0.0, 0.0, 1.0], (len(t), 1)), "com": z,
            "volume": np.ones(len(t)), "area": np.ones(len(t)), "attrs": {}}


def test_convergence_of_an_exact_jeffery_orbit_and_the_orbit_type():
    traj = _jeffery_traj(C=1.5)
    conv = S.convergence(traj, (50.0, 200.0), 3, 0.05, 72)
    assert conv["converged"] is True and len(conv["blocks"]) == 3
    for b in conv["blocks"]:
        assert b["C_eff"] == pytest.approx(1.5, rel=2e-2) and b["l_eff"] == pytest.approx(3.0, rel=2e-2)
    from comparisons.analysis import summary as orbits
    s = orbits.analyze(traj, window=(50.0, 200.0))["summary"]
    assert S.classify_orbit(s) == s["orbit_class"] == "kayaking"      # decided from the data
    s = {k: v for k, v in s.items() if k != "orbit_class"}           # an analysis made before classes:
    s["theta_mean"] = 1.0                                             # the old rule from the fit
    assert S.classify_orbit(s) == "kayaking"
    assert S.classify_orbit(dict(s, fit_tumbling=True)) == "tumbling"
    assert S.classify_orbit(dict(s, C_b_eff=0.01)) == "log-rolling"
    assert S.classify_orbit(dict(s, theta_mean=0.05)) == "log-rolling"
    assert S.classify_orbit(dict(s, n_half_turns=0, n_periods=0)) == "undetermined"
    # a drifting orbit: C changes half-way, the last two blocks disagree
    a, b = _jeffery_traj(C=0.5, t_end=100.0), _jeffery_traj(C=3.0, t_end=100.0)
    joined = {k: (np.concatenate([a[k], b[k][1:]]) if k != "attrs" else {}) for k in a}
    joined["t"] = np.concatenate([a["t"], a["t"][-1] + b["t"][1:]])
    conv = S.convergence(joined, None, 2, 0.05, 72)
    assert conv["converged"] is False and conv["rel_change_C"] > 0.5


def test_analysis_window_scaling_and_clipping():
    spec = S.AnalysisSpec(window=(800.0, 2000.0))
    assert spec.window_for(0.0, 2000.0, 2000.0, 2000.0) == ((800.0, 2000.0), "")
    w, note = spec.window_for(0.0, 0.2, 0.2, 2000.0)               # --quick
    assert w == pytest.approx((0.08, 0.2)) and "scaled" in note
    w, note = spec.window_for(0.0, 500.0, 2000.0, 2000.0)          # went unstable at 500
    assert w is None and "whole run" in note
    w, _ = S.AnalysisSpec(window_last=100.0).window_for(0.0, 1500.0, 1500.0, 1000.0)
    assert w == (1400.0, 1500.0)


# ------------------------------------------------------------------ real (tiny) runs

def _meta_ok(s, case):
    cfg = S.validate_config(case.config, case.name)
    want = {"r_p": cfg.capsule.r_p, "K": cfg.capsule.K, "Ca": cfg.Ca, "alpha": cfg.initial.alpha,
            "beta": cfg.initial.beta, "level": cfg.capsule.level, "C": cfg.membrane.C}
    for k, v in want.items():
        assert s[k] == pytest.approx(v), k


def test_two_local_workers_then_skip_extend_resume_and_report(tmp_path):
    study = S.load_study(write_study(tmp_path / "studies"))
    res_dir = str(tmp_path / "results")
    out = S.run_study(study, results_dir=res_dir, workers=2, figures=True, progress=False, log=quiet)
    assert out["exit"] == 0 and sorted(r["status"] for r in out["records"]) == ["completed"] * 2
    for case in study.cases:
        d = os.path.join(res_dir, "tiny", case.name)
        s = json.load(open(os.path.join(d, "analysis.json")))
        _meta_ok(s, case)
        assert s["study"] == "tiny" and s["case"] == case.name and s["orbit_type"]
        assert s["convergence"]["blocks"] and s["window"][0] == pytest.approx(0.02)
        assert s["t_span"][1] == pytest.approx(0.1) and os.path.isfile(os.path.join(d, s["figures"]["sphere"][0]))
    soft = json.load(open(os.path.join(res_dir, "tiny", "soft", "analysis.json")))
    assert (soft["Ca"], soft["alpha"], soft["C"]) == (0.2, 0.3, 2.0)
    report = open(out["report"]).read()
    for needle in ("# Tiny test study", "| slow |", "| soft |", "## Sensitivity", "capsule study tiny",
                   f"{soft['volume_change_max']:.2e}", "soft/figures/sphere.png", "figures/map_vs_Ca.png", "## Map",
                   "| r_p \\ Ca | 0.1 | 0.2 |"):
        assert needle in report, needle
    doc = json.load(open(os.path.join(res_dir, "tiny", "study.json")))
    assert [c["case"] for c in doc["cases"]] == ["slow", "soft"]

    # a second call skips both finished cases: nothing is recomputed
    h5 = os.path.join(res_dir, "tiny", "slow", "trajectory.h5")
    mtime = os.stat(h5).st_mtime_ns
    out = S.run_study(study, results_dir=res_dir, workers=1, figures=False, progress=False, log=quiet)
    assert {r["action"] for r in out["records"]} == {"skip"} and os.stat(h5).st_mtime_ns == mtime

    # a longer t_end extends the finished run from where it stopped
    out = S.run_study(study, results_dir=res_dir, workers=1, sets={"run.t_end": 0.15},
                      case_patterns=["slow"], figures=False, progress=False, log=quiet)
    assert out["records"][0]["action"] == "extend"
    hist = json.load(open(os.path.join(res_dir, "tiny", "slow", "case.json")))["history"]
    assert [h["action"] for h in hist] == ["new", "extend"] and hist[1]["t_from"] == pytest.approx(0.1)
    assert json.load(open(os.path.join(res_dir, "tiny", "slow", "analysis.json")))["t_end"] == 0.15

    # a killed run (status "running" with its checkpoint) resumes instead of restarting
    with h5py.File(os.path.join(res_dir, "tiny", "soft", "trajectory.h5"), "a") as f:
        f.attrs["status"] = "running"
    out = S.run_study(study, results_dir=res_dir, workers=1, case_patterns=["so*"], figures=False,
                      progress=False, log=quiet)
    assert out["records"][0]["action"] == "resume" and out["records"][0]["status"] == "completed"
    hist = json.load(open(os.path.join(res_dir, "tiny", "soft", "case.json")))["history"]
    assert [h["action"] for h in hist] == ["new", "resume"]

    # another configuration in the same folder is refused, naming the keys
    with pytest.raises(S.StudyError, match=r"differs in membrane\.kappa_b"):
        S.run_study(study, results_dir=res_dir, sets={"membrane.kappa_b": 0.05}, progress=False, log=quiet)


def test_unconverged_run_is_extended_up_to_t_max(tmp_path):
    # a window of a tenth of a time unit cannot give a converged fit: extend twice to t_max
    study = S.load_study(write_study(tmp_path, analysis_extra="extend_by = 0.025\nt_max = 0.15"))
    out = S.run_study(study, results_dir=str(tmp_path / "r"), workers=1, case_patterns=["slow"],
                      figures=False, progress=False, log=quiet)
    rec = out["records"][0]
    assert rec["status"] == "completed" and rec["t_end"] == pytest.approx(0.15)
    hist = json.load(open(tmp_path / "r" / "tiny" / "slow" / "case.json"))["history"]
    assert [h["action"] for h in hist] == ["new", "extend (not converged)", "extend (not converged)"]
    s = json.load(open(tmp_path / "r" / "tiny" / "slow" / "analysis.json"))
    assert s["t_span"][1] == pytest.approx(0.15) and s["convergence"]["converged"] is False


def test_reanalyze_simulates_nothing(tmp_path):
    # an unconverged case, re-analysed with --reanalyze: analysed again, never extended (issue 15)
    from comparisons.cli import main
    path = write_study(tmp_path, analysis_extra="extend_by = 0.025\nt_max = 0.15")
    args = ["study", path, "--cases", "slow", "--results", str(tmp_path / "r"), "--no-figures"]
    assert main(args + ["--no-extend"]) == 0
    case = tmp_path / "r" / "tiny" / "slow"
    before = (case / "trajectory.h5").read_bytes()
    assert main(args + ["--reanalyze"]) == 0
    hist = json.load(open(case / "case.json"))["history"]
    assert [h["action"] for h in hist] == ["new"] and (case / "trajectory.h5").read_bytes() == before
    assert json.load(open(case / "analysis.json"))["t_span"][1] == pytest.approx(0.1)


def test_stored_results_without_their_trajectory_are_kept_unless_rerun(tmp_path):
    # results committed on another machine (case.json, analysis.json, no trajectory.h5): a plain
    # call keeps them ("stored": nothing simulated, nothing rewritten); --rerun runs them again;
    # a study whose configuration has changed since replaces them, saying why
    from comparisons.cli import main
    path = write_study(tmp_path)
    args = ["study", path, "--cases", "slow", "--results", str(tmp_path / "r"), "--no-figures",
            "--no-extend"]
    study = S.load_study(path)
    S.run_study(study, results_dir=str(tmp_path / "r"), workers=1, sets={"run.t_end": 0.1},
                extend=False, figures=True, progress=False, log=quiet)
    case = tmp_path / "r" / "tiny" / "slow"
    overview = tmp_path / "r" / "tiny" / "figures" / "overview.png"
    drawn = overview.read_bytes()
    os.remove(case / "trajectory.h5")
    kept = (case / "analysis.json").read_bytes()
    out = S.run_study(study, results_dir=str(tmp_path / "r"), workers=1, case_patterns=["slow"],
                      figures=True, progress=False, log=quiet)
    rec = out["records"][0]
    assert (rec["action"], rec["status"]) == ("stored", "completed") and "--rerun" in rec["message"]
    assert not (case / "trajectory.h5").exists() and (case / "analysis.json").read_bytes() == kept
    # the overview of all cases is kept, not redrawn from the one trajectory left here
    assert overview.read_bytes() == drawn and "figures/overview.png" in open(out["report"]).read()
    assert len(json.load(open(case / "case.json"))["history"]) == 1
    specs = S.case_specs(study, S.select_cases(study, ["slow"]), str(tmp_path / "r"),
                         str(tmp_path / "r"), {"membrane.kappa_b": 0.05}, False, False, False, None)
    (_, action, detail), = S.plan_study(specs)
    assert action == "new" and "differs in membrane.kappa_b" in detail
    longer = S.case_specs(study, S.select_cases(study, ["slow"]), str(tmp_path / "r"),
                          str(tmp_path / "r"), {"run.t_end": 0.2}, False, False, False, None)
    assert S.plan_study(longer)[0][1:] == ("new", "replaces the stored results (a shorter run, to γ̇t = 0.1)")
    assert main(args + ["--rerun"]) == 0
    hist = json.load(open(case / "case.json"))["history"]
    assert [h["action"] for h in hist] == ["new", "new"] and (case / "trajectory.h5").is_file()


def test_stored_results_of_an_older_version_keep_the_defaults_they_ran_with(tmp_path):
    # a case.json written before run.near_plan_rebuild's default became 0.1 lists only what the
    # study set (no resolved_config): it ran with the old default 0, so a study that pins 0 keeps
    # it and one that takes the new default replaces it; a new case.json records the resolved
    # configuration, so later default changes cannot mistake it
    from bim_capsule.io.config import PREVIOUS_DEFAULTS, RunParams
    assert PREVIOUS_DEFAULTS["run.near_plan_rebuild"] != RunParams.near_plan_rebuild
    study = S.load_study(write_study(tmp_path))
    S.run_study(study, results_dir=str(tmp_path / "r"), workers=1, case_patterns=["slow"],
                sets={"run.t_end": 0.1, "run.near_plan_rebuild": 0.0}, extend=False,
                figures=False, progress=False, log=quiet)
    case = tmp_path / "r" / "tiny" / "slow"
    os.remove(case / "trajectory.h5")
    info = json.load(open(case / "case.json"))
    assert info["resolved_config"]["run"]["near_plan_rebuild"] == 0.0

    def plan(sets):
        specs = S.case_specs(study, S.select_cases(study, ["slow"]), str(tmp_path / "r"),
                             str(tmp_path / "r"), dict({"run.t_end": 0.1}, **sets), False, False,
                             False, None)
        return S.plan_study(specs)[0][1:]
    assert plan({"run.near_plan_rebuild": 0.0})[0] == "stored"      # resolved: it ran with 0
    assert "differs in run.near_plan_rebuild" in plan({})[1]         # the default is 0.1 now
    del info["resolved_config"]                   # as an older version wrote it for a study
    del info["config"]["run"]["near_plan_rebuild"]  # that left the key at its default (0 then)
    (case / "case.json").write_text(json.dumps(info))
    assert plan({"run.near_plan_rebuild": 0.0})[0] == "stored"      # the old default: 0
    assert "differs in run.near_plan_rebuild" in plan({})[1]


def test_unstable_case_is_reported_and_not_retried(tmp_path):
    study = S.load_study(write_study(tmp_path))
    sets = {"run.max_volume_change": 1e-9, "run.t_end": 0.05}     # stops at the first output check
    out = S.run_study(study, results_dir=str(tmp_path), case_patterns=["slow"], sets=sets,
                      workers=1, figures=False, progress=False, log=quiet)
    assert out["exit"] == 3 and out["records"][0]["status"] == "unstable"
    assert "| unstable |" in open(out["report"]).read()
    out = S.run_study(study, results_dir=str(tmp_path), case_patterns=["slow"], sets=sets,
                      workers=1, figures=False, progress=False, log=quiet)
    assert out["records"][0]["status"] == "unstable" and "kept from an earlier call" in out["records"][0]["message"]
    assert len(json.load(open(tmp_path / "tiny" / "slow" / "case.json"))["history"]) == 1


def test_an_unfinished_runs_restart_file_travels_to_the_results_folder(tmp_path):
    """With --runs, the small outputs are mirrored to the results folder (kept in git): an unfinished
    run's restart.h5 too (also when interrupted), and it goes when the run has completed."""
    from comparisons.study.runner import _mirror, _mirror_restart
    runs, results = tmp_path / "runs", tmp_path / "results"
    runs.mkdir()
    (runs / "restart.h5").write_bytes(b"light checkpoint")
    (runs / "case.json").write_text("{}")
    (runs / "trajectory.h5").write_bytes(b"heavy")
    _mirror(str(runs), str(results))
    assert (results / "restart.h5").read_bytes() == b"light checkpoint" and (results / "case.json").is_file()
    assert not (results / "trajectory.h5").exists() and not list(results.glob(".*tmp"))
    (runs / "restart.h5").unlink()                  # the run completed
    _mirror_restart(str(runs), str(results))
    assert not (results / "restart.h5").exists()


def test_dask_local_cluster(tmp_path):
    from dask.distributed import LocalCluster
    study = S.load_study(write_study(tmp_path / "studies"))
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                      dashboard_address=None) as cluster:
        out = S.run_study(study, results_dir=str(tmp_path / "results"), scheduler=cluster.scheduler_address,
                          runs_dir=str(tmp_path / "runs"), sets={"run.t_end": 0.05}, figures=False,
                          progress=False, log=quiet)
    assert out["exit"] == 0 and {r["status"] for r in out["records"]} == {"completed"}
    for case in study.cases:        # trajectories under --runs, the small outputs under results
        s = json.load(open(tmp_path / "results" / "tiny" / case.name / "analysis.json"))
        _meta_ok(s, case)
        assert (tmp_path / "runs" / "tiny" / case.name / "trajectory.h5").is_file()
        assert not (tmp_path / "results" / "tiny" / case.name / "trajectory.h5").exists()
        assert not (tmp_path / "runs" / "tiny" / case.name / "restart.h5").exists()     # completed
    with pytest.raises(S.StudyError, match="cannot connect"):
        S.run_study(study, results_dir=str(tmp_path / "x"), scheduler="tcp://127.0.0.1:9",
                    progress=False, log=quiet, scheduler_timeout=1.0)


def test_cli_quick_list_report_and_bad_input(tmp_path, capsys, monkeypatch):
    studies = tmp_path / "studies"
    path = write_study(studies)
    monkeypatch.chdir(tmp_path)
    assert capsule(["study", path, "--quick", "0.05", "--cases", "slow", "--no-figures"]) == 0
    s = json.load(open(tmp_path / "results-quick" / "tiny" / "slow" / "analysis.json"))
    assert s["level"] == 1 and s["t_end"] == 0.05 and "scaled" in s["window_note"]
    assert capsule(["study", "list", "--studies", str(studies), "--results", "results-quick"]) == 0
    listing = capsys.readouterr().out
    assert "tiny" in listing and "1/2" in listing and "s/γ̇t run" in listing
    (studies / "broken.toml").write_text("not = [toml")           # an invalid study is listed
    assert capsule(["study", "list", "--studies", str(studies), "--results", "results-quick"]) == 0
    assert "INVALID" in capsys.readouterr().out
    (studies / "broken.toml").unlink()
    assert capsule(["study", "report", "--studies", str(studies), "--results", "results-quick"]) == 0
    text = open(tmp_path / "results-quick" / "REPORT.md").read()
    assert "capsule study report" in text and "Command: `capsule study tiny --quick 0.05`" in text
    assert "--cases" not in text           # the command regenerates the whole study, not the selection
    assert "| tiny | slow | completed |" in text and "| tiny | soft | not run |" in text
    assert "| r_p \\ Ca | 0.1 | 0.2 |" in text                       # the map's matrices
    assert "In progress: 1 of 2 cases analysed. Command:" in text     # its report is partial
    # a study under way (no study.json yet, e.g. a sweep killed half-way): its finished cases show
    os.unlink(tmp_path / "results-quick" / "tiny" / "study.json")
    assert capsule(["study", "report", "--studies", str(studies), "--results", "results-quick"]) == 0
    text = open(tmp_path / "results-quick" / "REPORT.md").read()
    assert "In progress: 1 of 2 cases analysed" in text and "| tiny | slow | completed |" in text
    assert "Not run yet" not in text
    capsys.readouterr()
    for argv, msg in ((["study", "nosuch", "--studies", str(studies)], "unknown study 'nosuch'"),
                      (["study", path, "--set", "t_end"], "table.key=value"),
                      (["study", path, "--set", "run.t_end=-1", "--dry-run"], "run.t_end must be in"),
                      (["study", path, "--workers", "0"], "--workers must be >= 1"),
                      (["study", path, "--threads", "0"], "--threads must be >= 1"),
                      (["study", path, "--cases", "zz"], "matches no case"),
                      (["study", path, "--quick", "-1"], "--quick")):
        assert capsule(argv) == 2, argv
        assert msg in capsys.readouterr().err, argv
    assert capsule(["study", path, "--dry-run"]) == 0
    assert "slow" in capsys.readouterr().out


def test_threads_option_sets_the_numba_threads_of_each_case(tmp_path, monkeypatch):
    # two `--workers 1` commands sharing a machine's cores: each must be able to ask for 1 thread
    import numba
    from comparisons.study import runner
    seen = []
    real = runner.run_case

    def spy(spec):
        rec = real(spec)
        seen.append((spec["threads"], numba.get_num_threads()))
        return rec
    monkeypatch.setattr(runner, "run_case", spy)
    before = numba.get_num_threads()
    study = S.load_study(write_study(tmp_path / "studies"))
    try:
        res = S.run_study(study, results_dir=str(tmp_path / "r"), workers=1, threads=1,
                          sets=S.quick_sets(0.05), extend=False, figures=False, log=quiet)
    finally:
        numba.set_num_threads(before)
    assert res["exit"] == 0
    assert seen and all(s == (1, 1) for s in seen), seen
    with pytest.raises(S.StudyError, match="--threads must be >= 1"):
        S.run_study(study, results_dir=str(tmp_path / "r"), workers=1, threads=0, log=quiet)


def test_block_scatter_of_wandering_blocks():
    from comparisons.study.tables import block_scatter
    blocks = [{"t0": 0, "t1": 1, "C_eff": 3.0}, {"t0": 1, "t1": 2, "C_eff": 2.0},
              {"t0": 2, "t1": 3, "C_eff": 2.5}, {"t0": 3, "t1": 4, "C_eff": 2.5}]
    assert block_scatter(blocks) == pytest.approx(np.std([3.0, 2.0, 2.5, 2.5], ddof=1) / 2.5)
    assert block_scatter(blocks[:1]) is None
    assert block_scatter([{"fit_tumbling": True, "C_eff": None}] * 3) is None
    assert block_scatter(blocks[2:]) == 0.0        # the last two agree: the rule passes, scatter 0


def test_map_table_places_each_case_in_its_row_and_column():
    from types import SimpleNamespace
    from comparisons.study.tables import map_table

    def row(Ca, K, C, conv=True, tumbling=False):
        s = {"Ca": Ca, "K": K, "C_eff": C, "l_eff": 3.0 + K, "fit_success": not tumbling,
             "fit_tumbling": tumbling, "convergence": {"converged": conv}}
        return SimpleNamespace(name=f"{Ca}-{K}"), s, {}

    rows = [row(0.03, 0.12, 2.24), row(0.06, 0.12, 4.89, conv=False), row(0.03, 0.48, 0.974),
            row(0.06, 0.48, None, tumbling=True)]
    text = map_table(rows, "membrane.Ca", "capsule.K", "C_eff").splitlines()
    assert text[0] == "| K \\ Ca | 0.03 | 0.06 |"
    assert text[2] == "| 0.12 | 2.24 | 4.89* |"          # not converged: starred
    assert text[3] == "| 0.48 | 0.974 | ∞ |"             # rows sorted by K, tumbling as ∞
    ell = map_table(rows[:1], "membrane.Ca", "capsule.K", "l_eff").splitlines()
    assert ell[2] == "| 0.12 | 3.12 |"


def test_measured_rate_from_the_case_histories(tmp_path):
    study = S.load_study(write_study(tmp_path / "studies"))          # two level-1 cases, t_end 0.1
    res = tmp_path / "results"
    assert S.measured_rate(study, str(res))["per_unit"] is None       # nothing run yet
    d = res / "tiny" / "slow"
    d.mkdir(parents=True)
    (d / "case.json").write_text(json.dumps({"history": [
        {"action": "new", "t_from": 0.0, "t_to": 0.06, "wall_s": 3.0},
        {"action": "resume", "t_from": 0.06, "t_to": 0.1, "wall_s": 1.0}]}))
    f = (42 / 162) ** 2                                                 # level 1 against level 2
    m = S.measured_rate(study, str(res))
    assert m["wall_s"] == pytest.approx(4.0) and m["units"] == pytest.approx(0.1 * f)
    assert m["per_unit"] == pytest.approx(4.0 / (0.1 * f))
    assert m["units_left"] == pytest.approx(0.1 * f)                   # "soft" still to run
    # "soft" interrupted at γ̇t 0.04 before it wrote a history: 0.06 left, no wall time known
    soft = res / "tiny" / "soft"
    soft.mkdir()
    with h5py.File(soft / "trajectory.h5", "w") as h:
        h["t"] = np.arange(0.0, 0.0401, 0.01)
        h.attrs["config"], h.attrs["status"] = "[run]\nt_end = 0.1\n", "running"
    m = S.measured_rate(study, str(res))
    assert m["units_left"] == pytest.approx(0.06 * f) and m["wall_s"] == pytest.approx(4.0)


def test_block_trend_tells_a_drifting_orbit_from_a_steady_one():
    from comparisons.study.tables import block_trend, convergence_table
    drifting = [5.76, 6.55, 7.87, 8.48]                     # C_eff rising block by block
    blocks = [{"C_eff": v} for v in drifting]
    slope = np.polyfit(np.arange(4), drifting, 1)[0]
    assert block_trend(blocks) == pytest.approx(3 * slope / np.mean(drifting))
    assert block_trend(blocks) > 0.3
    assert block_trend([{"C_eff": 2.5}] * 4) == 0.0         # steady
    assert block_trend(blocks[:2]) is None                  # too few blocks for a trend
    assert block_trend([{"C_eff": 1.0}, {"fit_tumbling": True, "C_eff": None}, {"C_eff": 2.0}]) is None

    from types import SimpleNamespace
    conv = {"blocks": [dict(b, t0=i, t1=i + 1, l_eff=3.0) for i, b in enumerate(blocks)],
            "rel_change_C": 0.07, "rel_change_l": 0.0, "verdict": "v"}
    table = convergence_table([(SimpleNamespace(name="drift"), {"convergence": conv}, {})])
    assert "C_eff trend over the window" in table and f"| {block_trend(blocks):+.2g} |" in table


def _hold_lock(folder):
    """A process that holds folder's writer lock (bim_capsule.io.lock) until killed."""
    import subprocess
    import sys
    code = ("import sys, time; from bim_capsule.io.lock import folder_lock\n"
            "with folder_lock(sys.argv[1], command='test holder'):\n"
            "    print('held', flush=True); time.sleep(120)\n")
    p = subprocess.Popen([sys.executable, "-c", code, str(folder)], stdout=subprocess.PIPE, text=True)
    assert p.stdout.readline().strip() == "held"
    return p


def test_a_case_another_process_runs_is_left_to_it(tmp_path):
    # two `capsule study` commands on one study share its cases: one held by a live process is skipped
    study = S.load_study(write_study(tmp_path / "studies"))
    res_dir = str(tmp_path / "results")
    soft = tmp_path / "results" / "tiny" / "soft"
    other = _hold_lock(soft)
    try:
        out = S.run_study(study, results_dir=res_dir, workers=1, figures=False, progress=False, log=quiet)
        by = {r["case"]: r for r in out["records"]}
        assert by["slow"]["status"] == "completed" and by["soft"]["status"] == "locked"
        assert f"process {other.pid}" in by["soft"]["message"] and out["exit"] == 3
        assert not (soft / "trajectory.h5").exists()
        doc = {c["case"]: c for c in json.load(open(soft.parent / "study.json"))["cases"]}
        assert doc["soft"]["status"] == "locked"
    finally:
        other.kill()
        other.wait()
    # once that process has gone (killed: its lock file stays behind) the lock is stale: the case runs
    assert (soft / ".lock").exists()
    out = S.run_study(study, results_dir=res_dir, workers=1, figures=False, progress=False, log=quiet)
    assert {r["case"]: r["status"] for r in out["records"]} == {"slow": "completed", "soft": "completed"}
    assert not (soft / ".lock").exists()
    # a finished case held by another process (extending it, say) stays reported as finished
    other = _hold_lock(soft)
    try:
        out = S.run_study(study, results_dir=res_dir, workers=1, figures=False, progress=False, log=quiet)
        assert {r["case"]: r["status"] for r in out["records"]} == {"slow": "completed", "soft": "locked"}
    finally:
        other.kill()
        other.wait()
    doc = {c["case"]: c for c in json.load(open(soft.parent / "study.json"))["cases"]}
    assert doc["soft"]["status"] == "completed" and doc["soft"]["message"] == ""


def test_sensitivity_table_weighs_each_change_against_the_block_wander():
    from types import SimpleNamespace
    from comparisons.study.tables import block_change_z, sensitivity_table
    wander = [1.825, 3.599, 2.455]                           # the baseline's blocks: σ/mean 0.34
    steady = [0.969, 0.973, 0.963]                           # a converged orbit far below it
    near = [2.3, 2.9, 2.6]                                   # another wandering orbit close by
    B = lambda vals: [{"C_eff": v} for v in vals]
    se = np.sqrt((np.var(steady, ddof=1) + np.var(wander, ddof=1)) / 3)
    z = lambda vals, C=None: block_change_z(np.mean(vals) if C is None else C, B(vals), np.mean(wander), B(wander))
    assert z(steady, 0.9685) == pytest.approx((0.9685 - np.mean(wander)) / se)
    assert z(steady) < -2                                    # resolved
    assert abs(z(near)) < 1                                  # within the wander
    assert block_change_z(2.0, B([2.0] * 3), 2.0, B([2.0] * 3)) is None   # both exactly steady: no scale
    assert z(near[:1]) is None and block_change_z(None, B(near), 2.0, B(wander)) is None

    def row(name, vals):
        s = {"C_eff": float(np.mean(vals)), "l_eff": 3.0, "orbit_type": "kayaking",
             "convergence": {"blocks": B(vals)}}
        return SimpleNamespace(name=name, label=name, overrides={}), s, {}

    rows = [row("base", wander), row("stiff", steady), (SimpleNamespace(name="todo", label="x", overrides={}), None, {})]
    lines = sensitivity_table(rows, "base").splitlines()
    table = [l for l in lines if l.startswith("|")]
    assert "ΔC_eff/σ_Δ" in table[0] and len(table[0].split("|")) == len(table[2].split("|"))
    assert table[2].split("|")[5].strip() == "0.34" and table[2].split("|")[6].strip() == "–"   # itself
    assert table[3].split("|")[6].strip() == f"{z(steady):+.2g}"
    assert len(table[4].split("|")) == len(table[0].split("|"))                               # not run


def test_sensitivity_table_compares_plane_crossing_cases_by_their_folded_fits():
    # a plane-crossing reference has no Jeffery C_eff: the changes against it use the folded fits
    # and their sub-window errors, and say so (they were "–")
    from types import SimpleNamespace
    from comparisons.study.tables import sensitivity_table
    cross = {"C_eff": None, "C_eff_status": "folded", "C_eff_folded": 2.5, "C_eff_folded_se": 0.7,
             "l_eff": None, "l_eff_folded": 2.8, "l_eff_folded_se": 0.1, "orbit_type": "plane-crossing",
             "convergence": {"blocks": []}}
    steady = {"C_eff": 0.97, "C_eff_se": 0.005, "l_eff": 3.5, "l_eff_se": 0.01, "orbit_type": "kayaking",
              "convergence": {"blocks": []}}
    rows = [(SimpleNamespace(name=n, label=n, overrides={}), s, {}) for n, s in (("base", cross), ("stiff", steady))]
    row = [l for l in sensitivity_table(rows, "base").splitlines() if l.startswith("| stiff")][0].split("|")
    assert row[4].strip() == f"{(0.97 - 2.5) / 2.5:+.3g} (folded)"
    assert row[6].strip() == f"{(0.97 - 2.5) / np.hypot(0.7, 0.005):+.2g} (folded)"
    assert row[8].strip() == f"{(3.5 - 2.8) / 2.8:+.3g} (folded)"


def test_a_dead_worker_says_what_is_left_of_its_case(tmp_path):
    # a worker killed or interrupted mid-case (BrokenProcessPool in the parent): the record says
    # whether a checkpoint is there to resume from
    import h5py
    from bim_capsule.dynamics.simulation import simulate
    from bim_capsule.io.config import parse_config
    from comparisons.study.runner import _failed
    err = RuntimeError("pool broke")
    assert "no checkpoint was written" in _failed({"case": "a", "run_dir": str(tmp_path / "a")}, err)["message"]
    cfg = parse_config({"capsule": {"shape": "prolate", "r_p": 2.0, "level": 1},
                        "run": {"t_end": 0.04, "output_every": 0.02}})
    simulate(cfg, out_dir=tmp_path / "b")
    rec = _failed({"case": "b", "run_dir": str(tmp_path / "b")}, err)
    assert rec["status"] == "error" and "complete to γ̇t = 0.04" in rec["message"]
    with h5py.File(tmp_path / "b" / "trajectory.h5", "r+") as f:      # as a killed run leaves it
        f.attrs["status"] = "running"
    msg = _failed({"case": "b", "run_dir": str(tmp_path / "b")}, err)["message"]
    assert "checkpoint at γ̇t = 0.04 is kept" in msg and "resume" in msg


def _compile_after_threads_started():
    import numba
    from numba.np.ufunc import parallel
    parallel._launch_threads()              # the pool is up, as after a cached kernel has run

    @numba.njit
    def plus_one(v):                        # a first compilation: numba re-reads its config
        return v + 1
    return plus_one(1), numba.config.NUMBA_NUM_THREADS


def test_a_spawned_worker_compiles_after_its_threads_started():
    # every sweep-C50 case failed with "Cannot set NUMBA_NUM_THREADS ... once the threads have
    # been launched": the worker's numba had read its config before the initialiser limited it
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor
    from comparisons.study.runner import _limit_threads
    with ProcessPoolExecutor(1, mp_context=mp.get_context("spawn"), initializer=_limit_threads,
                             initargs=(1,)) as ex:
        assert ex.submit(_compile_after_threads_started).result() == (2, 1)


def test_a_rerun_case_counts_only_its_own_wall_time():
    # a case rerun from scratch ("new" after a completed run and its extension) replaced those
    # runs: the study's cost is the new run's, not the sum of every run the folder ever held
    from comparisons.study.state import case_wall_s
    hist = [{"action": "new", "wall_s": 600.0}, {"action": "extend (not converged)", "wall_s": 130.0},
            {"action": "new", "wall_s": 330.0}, {"action": "resume", "wall_s": 20.0}]
    assert case_wall_s({"history": hist, "wall_s_total": 1080.0}) == pytest.approx(350.0)
    assert case_wall_s({"history": hist[:2], "wall_s_total": 730.0}) == pytest.approx(730.0)
    assert case_wall_s({"wall_s_total": 5.0}) == 5.0 and case_wall_s(None) is None


def test_a_study_in_the_background_logs_a_line_per_checkpoint(tmp_path, capsys):
    """One local worker with stderr not a terminal (as under nohup, or pytest's capture): each case
    says what it does and then gives simulate's checkpoint lines (rate, time left); progress=False
    stays silent."""
    study = S.load_study(write_study(tmp_path))
    S.run_study(study, results_dir=str(tmp_path / "r"), workers=1, case_patterns=["slow"], figures=False,
                sets={"run.checkpoint_every": 1e-4}, log=quiet)
    out = capsys.readouterr().out
    assert "tiny/slow: new, γ̇t 0 → 0.1" in out
    lines = [ln for ln in out.splitlines() if ln.startswith("checkpoint: γ̇t ")]
    assert lines and "of 0.1 (" in lines[-1] and "left" in lines[-1]
    S.run_study(study, results_dir=str(tmp_path / "q"), workers=1, case_patterns=["slow"], figures=False,
                sets={"run.checkpoint_every": 1e-4}, progress=False, log=quiet)
    assert "checkpoint:" not in capsys.readouterr().out
