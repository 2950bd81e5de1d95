"""Mesh convergence of study answers (comparisons/study/ladder.py, issue 19) on sequences with
known limits and orders."""
import os
from types import SimpleNamespace

import h5py
import numpy as np
import pytest

from comparisons.study.early import (EARLY_FILE, early_lines, early_table, extract_early, read_early,
                                     refresh_early)
from comparisons.study.ladder import ladder_groups, ladder_lines, sequence, value


def _q(q_inf, a, p, levels=(2, 3, 4)):
    """q_L = q_∞ + a 2^(−p L): a sequence converging at order p (edge length ∝ 2^−L)."""
    return [q_inf + a * 2.0 ** (-p * L) for L in levels]


@pytest.mark.parametrize("p", [1.0, 2.0])
def test_order_and_richardson_estimate_of_a_converging_sequence(p):
    vals = _q(3.0, 2.0, p)
    q = sequence(vals, [1e-4] * 3)
    assert q["order"] == pytest.approx(p, rel=1e-9)
    assert q["q_inf"][0] == pytest.approx(3.0, rel=1e-12) and q["q_inf"][1] < 1e-2
    assert q["ref"][1] == "Richardson"
    # level 2 is off by 2·2^(−2p) (17 % at p = 1, 4 % at p = 2)
    assert q["within"][0] is (abs(vals[0] - 3.0) <= 0.05 * 3.0)
    assert q["first_within"] == {1.0: 2, 2.0: 0}[p]


def test_unresolved_differences_give_no_order_and_the_finest_level_as_reference():
    # differences within the statistical errors (the orbit's wander): no order, no Richardson
    q = sequence([2.46, 2.95, 2.80], [0.5, 0.3, 0.3])
    assert q["order"] is None and q["q_inf"] is None and q["ref"] == (2.80, "finest")
    assert [d[2] for d in q["diffs"]] == [False, False]
    # a change that is not shrinking is no convergence either
    q = sequence([1.0, 1.2, 1.6], [1e-3] * 3)
    assert q["order"] is None and q["ref"] == (1.6, "finest")
    assert q["within"] == [False, False, None] and q["first_within"] is None
    # two levels: the difference only
    q = sequence([2.0, 2.04], [0.01, 0.01])
    assert q["order"] is None and q["within"] == [True, True] and q["first_within"] == 0


def test_groups_and_folded_values():
    mk = lambda name, lv, C, **s: (SimpleNamespace(name=name, overrides={"membrane.C": C, "capsule.level": lv}),
                                   dict(s, orbit_class="kayaking"), {})
    rows = [mk("C1-L2", 2, 1.0, C_eff=2.0, C_eff_se=0.1), mk("C1-L3", 3, 1.0, C_eff_folded=2.5, C_eff_folded_se=0.2),
            mk("C50-L2", 2, 50.0, C_eff=1.0, C_eff_se=0.01)]
    g = ladder_groups(rows)
    assert list(g) == ["C = 1.0"] and [lv for lv, _, _ in g["C = 1.0"]] == [2, 3]
    assert value(rows[1][1], "C_eff") == (2.5, 0.2, True) and value({}, "l_eff") == (None, None, False)
    text = "\n".join(ladder_lines(rows))
    assert "| C_eff | 2 ± 0.1 | 2.5 ± 0.2 (folded) | +2.2 |" in text
    assert "L2 off by" in text and "-5.0σ" in text            # (2.0 − 2.5)/0.1 against the finest
    assert ladder_lines(rows[2:]) == ["No group of cases analysed at two or more levels yet.", ""]


# ---- short-time convergence of the trajectories (comparisons/study/early.py) ----


def _series(level, p_order, t_end=40.0, dt=0.25, a=0.3):
    """Samples of q_L(t) = q_∞(t) + a 2^(−p L) w(t): every quantity converging at order p."""
    t = np.arange(0.0, t_end + 1e-9, dt)
    q_inf = np.stack([np.cos(t), np.sin(t), 0.1 * t], axis=1)
    w = np.stack([np.sin(0.3 * t), np.ones_like(t), t / 40.0], axis=1)
    q = q_inf + a * 2.0 ** (-p_order * level) * w
    return {"t": t, "p": q, "n": 2 * q, "com": q, "t_last": t_end}


@pytest.mark.parametrize("p", [1.0, 2.0])
def test_early_table_recovers_the_order_and_the_distance_to_the_limit(p):
    series = [(lv, _series(lv, p)) for lv in (2, 3, 4)]
    rows = early_table(series, [10.0, 40.0])
    assert [(r["key"], r["T"]) for r in rows][:2] == [("p", 10.0), ("p", 40.0)] and len(rows) == 6
    t = series[0][1]["t"]
    for r in rows:
        wmax = np.linalg.norm(np.stack([np.sin(0.3 * t), np.ones_like(t), t / 40.0], 1)[t <= r["T"] + 1e-9],
                              axis=1).max() * (2 if r["key"] == "n" else 1)
        e = [0.3 * wmax * (2.0 ** (-p * L) - 2.0 ** (-p * (L + 1))) for L in (2, 3)]
        assert r["diffs"] == pytest.approx(e, rel=1e-12)
        assert r["order"] == pytest.approx(p, rel=1e-12)
        assert r["err_finest"] == pytest.approx(0.3 * wmax * 2.0 ** (-4 * p), rel=1e-12)
        assert r["err_coarsest"] == pytest.approx(0.3 * wmax * 2.0 ** (-2 * p), rel=1e-12)


def test_early_table_without_a_shrinking_difference_or_a_long_enough_run_gives_no_order():
    # diverging levels (the difference grows): no order, no estimate
    rows = early_table([(lv, _series(lv, -1.0)) for lv in (2, 3, 4)], [10.0])
    assert all(r["order"] is None and r["err_finest"] is None for r in rows)
    # a slow apparent order (0.25 < P_MIN): the order, but no error estimate that would blow up
    rows = early_table([(lv, _series(lv, 0.25)) for lv in (2, 3, 4)], [10.0])
    assert rows[0]["order"] == pytest.approx(0.25) and rows[0]["err_finest"] is None
    # the finest run stopped at γ̇t 20: T = 30 has no L3→L4 difference, T = 10 does
    short = _series(4, 1.0, t_end=20.0)
    rows = early_table([(2, _series(2, 1.0)), (3, _series(3, 1.0)), (4, short)], [10.0, 30.0])
    by_T = {r["T"]: r for r in rows if r["key"] == "p"}
    assert by_T[10.0]["order"] == pytest.approx(1.0) and by_T[30.0]["diffs"][1] is None
    assert by_T[30.0]["diffs"][0] is not None and by_T[30.0]["order"] is None
    # samples at other times than the coarser run's are not compared (no interpolation)
    off = dict(_series(3, 1.0), t=_series(3, 1.0)["t"] + 0.1)
    assert early_table([(2, _series(2, 1.0)), (3, off)], [10.0])[0]["diffs"] == [None]


def _trajectory(path, t_end, dt=0.05, status="running", phase=0.0):
    t = np.round(np.arange(0.0, t_end + 1e-9, dt), 10)
    q = np.stack([np.cos(t + phase), np.sin(t + phase), 0 * t], axis=1)
    with h5py.File(path, "w") as f:
        f["t"], f["p"], f["n"], f["com"] = t, q, -q, 0.01 * q
        f.attrs["git_revision"], f.attrs["config"], f.attrs["status"] = "abc", "[run]", status
    return t


def test_early_samples_are_taken_thinned_and_refreshed_only_when_the_run_has_gone_further(tmp_path):
    run, out = tmp_path / "run", tmp_path / "out"
    run.mkdir()
    t = _trajectory(run / "trajectory.h5", 8.0)
    d = extract_early(str(run / "trajectory.h5"), 5.0)
    assert d["t"] == pytest.approx(np.arange(0.0, 5.0 + 1e-9, 0.25)) and d["t_last"] == pytest.approx(8.0)
    assert d["p"][4] == pytest.approx([np.cos(1.0), np.sin(1.0), 0.0]) and "git abc" in d["source"]
    with pytest.raises(ValueError, match="t_max must be > 0"):
        extract_early(str(run / "trajectory.h5"), 0.0)
    # written once; not again while the run has not gone further (up to t_max)
    assert refresh_early(str(run), str(out), 20.0) is True
    first = read_early(str(out))
    assert first["t"][-1] == pytest.approx(8.0) and first["n"] == pytest.approx(-first["p"])
    mtime = os.stat(out / EARLY_FILE).st_mtime_ns
    assert refresh_early(str(run), str(out), 20.0) is False and os.stat(out / EARLY_FILE).st_mtime_ns == mtime
    # the run went on: taken again; a run past t_max changes nothing more
    _trajectory(run / "trajectory.h5", 30.0)
    assert refresh_early(str(run), str(out), 20.0) is True and read_early(str(out))["t"][-1] == pytest.approx(20.0)
    _trajectory(run / "trajectory.h5", 40.0)
    assert refresh_early(str(run), str(out), 20.0) is False
    # the trajectory gone (results committed from another machine): the early samples stay
    os.remove(run / "trajectory.h5")
    assert refresh_early(str(run), str(out), 20.0) is False and read_early(str(out)) is not None
    assert read_early(str(tmp_path / "nothing")) is None
    assert not [f for f in os.listdir(out) if f != EARLY_FILE]          # no temporary left


def test_early_lines_give_one_table_per_group_with_order_and_missing_levels():
    mk = lambda lv, C, s: (SimpleNamespace(name=f"C{C}-L{lv}", overrides={"membrane.C": C, "capsule.level": lv}), s, None)
    rows = [mk(lv, 1.0, _series(lv, 1.0)) for lv in (2, 3, 4)] + [mk(2, 50.0, _series(2, 1.0)),
                                                                  mk(3, 50.0, None)]
    # level 2 run again at a tighter tolerance: the floor, its distance from the level-2 run
    tight = dict(_series(2, 1.0), p=_series(2, 1.0)["p"] + [0.0, 3e-4, 0.0])
    rows[0] = rows[0][:2] + (tight,)
    text = "\n".join(early_lines(rows, [10.0]))
    assert "**C = 1.0** (L2 C1.0-L2 to γ̇t 40, L3 C1.0-L3 to γ̇t 40, L4 C1.0-L4 to γ̇t 40)" in text
    assert "| quantity | T | e L2→L3 | e L3→L4 | p | E finest | E coarsest | floor |" in text
    assert "| p (end-to-end) | 10 |" in text and "| 1.00 |" in text and "| 0.0003 (L2) |" in text
    assert "| n (body normal) | 10 |" in text and text.count("| 0 (L2) |") == 2     # n, com: same run
    assert "C = 50.0" not in text                    # one level with samples: no group
    assert early_lines(rows[3:], [10.0]) == ["No group of cases with early trajectories at two or more levels yet.", ""]


LADDER = """
[study]
name = "tinyladder"
title = "Tiny ladder"
description = "Two levels."
reproduces = "nothing (a test)"
[base.capsule]
shape = "prolate"
r_p = 2.0
level = 1
[base.run]
t_end = 5.0
[report]
ladder = "capsule.level"
early = [1.0, 3.0]
[[grids]]
name = "L{capsule.level}"
axes = { "capsule.level" = [1, 2] }
"""


def test_a_ladder_report_takes_the_early_samples_of_a_run_in_progress(tmp_path):
    from comparisons.study.report import write_study_outputs
    from comparisons.study.spec import load_study
    (tmp_path / "tinyladder.toml").write_text(LADDER)
    study = load_study(str(tmp_path / "tinyladder.toml"))
    runs, res = tmp_path / "runs", tmp_path / "results"
    for name, t_end, phase in (("L1", 5.0, 0.0), ("L2", 2.0, 1e-3)):      # L2 still running at γ̇t 2
        (runs / "tinyladder" / name).mkdir(parents=True)
        _trajectory(runs / "tinyladder" / name / "trajectory.h5", t_end, phase=phase)
    report = open(write_study_outputs(study, str(res), runs_dir=str(runs))).read()
    assert read_early(str(res / "tinyladder" / "L2"))["t"][-1] == pytest.approx(2.0)
    section = report.split("## Short-time mesh convergence")[1].split("##")[0]
    assert "(L1 L1 to γ̇t 3, L2 L2 to γ̇t 2)" in section          # samples kept up to max(T) = 3
    assert "| p (end-to-end) | 1 | 0.001 | – | – | – | – |" in section    # |Δp| = phase for unit circles
    assert "| p (end-to-end) | 3 | – | – | – | – | – |" in section       # L2 has not reached γ̇t 3
    assert (res / "tinyladder" / "figures" / "early.png").is_file() and "figures/early.png" in report
    # the unfinished level is "partial" with how far it got, in the summary and in study.json
    assert "| partial: γ̇t 2 of " in report.split("## Summary")[1].split("##")[0]
    import json
    doc = json.load(open(res / "tinyladder" / "study.json"))
    assert [c["status"] for c in doc["cases"]] == ["partial", "partial"]     # neither has a case.json
    # a new run of L2 (its trajectory lost) behind the early samples an earlier one took: both said
    from comparisons.study.state import case_progress
    _trajectory(runs / "tinyladder" / "L2" / "trajectory.h5", 1.0, phase=1e-3)
    here = res / "tinyladder" / "L2"
    os.replace(runs / "tinyladder" / "L2" / "trajectory.h5", here / "trajectory.h5")
    assert case_progress(str(here)).startswith("partial: γ̇t 1 of ")
    assert case_progress(str(here)).endswith("; early samples to γ̇t ≥ 2, from an earlier run")
    # the verdict section: one change (L1 → L2) at T = 1, none at T = 3
    verdict = report.split("## Verdict: converged to 5%")[1].split("\n## ")[0]
    assert "| group (short time) | levels | p at 1 | p at 3 | n at 1 | n at 3 |" in verdict
    assert "| all | 1, 2 | undecided: one change (L1→L2) 0.001, no order | – |" in verdict


def test_study_report_rewrites_a_ladder_report_from_what_is_on_disk_keeping_command_and_figures(tmp_path):
    """refresh_reports (`capsule study report`): a ladder's report.md is rewritten from the results
    now on disk (here: a run that went further), with the command and the figures of the last
    study run (not redrawn); a study never run is skipped."""
    from comparisons.study.report import refresh_reports, write_study_outputs
    from comparisons.study.spec import load_study
    studies, res = tmp_path / "studies", tmp_path / "results"
    studies.mkdir()
    (studies / "tinyladder.toml").write_text(LADDER)
    (studies / "otherladder.toml").write_text(LADDER.replace('"tinyladder"', '"otherladder"'))
    study = load_study("tinyladder", str(studies))
    for name, t_end in (("L1", 5.0), ("L2", 2.0)):
        (res / "tinyladder" / name).mkdir(parents=True)
        _trajectory(res / "tinyladder" / name / "trajectory.h5", t_end, phase=1e-3 * (name == "L2"))
    path = write_study_outputs(study, str(res), command="capsule study tinyladder --threads 1")
    assert "(L1 L1 to γ̇t 3, L2 L2 to γ̇t 2)" in open(path).read()
    png = res / "tinyladder" / "figures" / "early.png"
    mtime = os.stat(png).st_mtime_ns
    _trajectory(res / "tinyladder" / "L2" / "trajectory.h5", 5.0, phase=1e-3)    # the run went on
    assert refresh_reports(str(res), str(studies)) == [path]      # otherladder: no study.json
    report = open(path).read()
    assert "(L1 L1 to γ̇t 3, L2 L2 to γ̇t 3)" in report
    assert "| p (end-to-end) | 3 | 0.001 |" in report.split("## Short-time mesh convergence")[1]
    assert "figures/early.png" in report and os.stat(png).st_mtime_ns == mtime      # kept, not redrawn
    assert "capsule study tinyladder --threads 1" in report
    import json
    assert json.load(open(res / "tinyladder" / "study.json"))["figures"]["early"] == ["figures/early.png",
                                                                                     "figures/early.pdf"]
    assert not (res / "otherladder").exists()
    # a checkout without the PDFs (not in git): the figure is kept while its picture is there
    os.remove(res / "tinyladder" / "figures" / "early.pdf")
    assert refresh_reports(str(res), str(studies)) == [] and "figures/early.png" in open(path).read()
    # nothing new on disk: neither file is rewritten (the time of generation alone would change)
    stamps = [os.stat(res / "tinyladder" / f).st_mtime_ns for f in ("report.md", "study.json")]
    assert refresh_reports(str(res), str(studies)) == []
    assert [os.stat(res / "tinyladder" / f).st_mtime_ns for f in ("report.md", "study.json")] == stamps


# ---- the verdict: from which level each answer is within 5 % (comparisons/study/verdict.py) ----


def test_window_verdict_counts_the_errors_of_each_change():
    from comparisons.study.verdict import window_verdict
    # level 2 → 3 changes 2 %, level 3 → 4 0.5 %, errors small: level 2, and the band printed is
    # the largest from level 2 on (2 % + 2σ of the Richardson value 1.9867), not the last (0.79 %)
    assert window_verdict([2.04, 2.0, 1.99], [0.002, 0.002, 0.002], [2, 3, 4]) == \
        "level 2 (so level 4 too): changes ≤ 2.3 % incl. 2σ"
    # the first change 10 % (resolved), the second within: from level 3
    assert window_verdict([2.2, 2.0, 1.99], [0.002] * 3, [2, 3, 4]).startswith("level 3 (so level 4 too)")
    # the same 1 % change with errors of 5 % each is not a convergence: undecided, band given
    v = window_verdict([2.02, 2.0], [0.1, 0.1], [2, 3])
    assert v.startswith("undecided: last change 1 % ± 7.1 %")
    # a resolved 10 % change: not converged at the finest level
    assert window_verdict([2.2, 2.0], [0.01, 0.01], [2, 3]) == "not by level 3: last change 10 % (14.1σ)"
    # one level, or no errors
    assert window_verdict([2.0, None], [0.1, None], [2, 3]) == "–"
    assert window_verdict([2.0, 2.01], [None, None], [2, 3]) == "undecided: last change 0.5 %, no error"


def test_the_ladder_counts_the_run_to_run_spread_where_repeats_give_one():
    """A level-2 → 3 change of 0.48 in C_eff is 7σ of the runs' own errors but 1.6σ once the
    run-to-run spread of level 2's repeats (0.21, taken alike at level 3) is in the errors: the
    verdict is then "undecided", as in the Findings' mesh row; a folded value and a quantity
    without a spread keep their own errors."""
    from comparisons.study.findings import physics_key
    from comparisons.study.ladder import with_spread
    from comparisons.study.verdict import verdict_lines
    par = dict(C=50.0, shape="curved", r_p=4.8, K=0.36, Ca=0.12, orbit_class="kayaking")
    mk = lambda lv, **s: (SimpleNamespace(name=f"L{lv}", overrides={"capsule.level": lv}),   # noqa: E731
                          dict(par, level=lv, **s), {})
    rows = [mk(2, C_eff=0.969, C_eff_se=0.0045, l_eff=3.51, l_eff_se=0.0064),
            mk(3, C_eff=1.448, C_eff_se=0.069, l_eff=3.18, l_eff_se=0.071)]
    spreads = {physics_key(rows[0][1]): {"sd": 0.21, "by_key": {"C_eff": 0.21}}}
    g = [(lv, c, s) for lv, (c, s, _) in zip((2, 3), rows)]
    vals, ses, sds, folded = with_spread(g, "C_eff", spreads)
    assert sds == [0.21, 0.21] and ses[0] == pytest.approx(np.hypot(0.0045, 0.21), rel=1e-12)
    assert ses[1] == pytest.approx(np.hypot(0.069, 0.21), rel=1e-12) and folded == [False, False]
    assert with_spread(g, "l_eff", spreads)[1:3] == ([0.0064, 0.071], [None, None])
    assert with_spread(g, "C_eff", None)[1] == [0.0045, 0.069]
    text = "\n".join(ladder_lines(rows, spreads=spreads))
    assert "| C_eff | 0.969 ± 0.0045 (± 0.21 runs) | 1.448 ± 0.069 (± 0.21 runs*) | +1.6 |" in text
    assert "| ℓ_eff | 3.51 ± 0.0064 | 3.18 ± 0.071 | -4.6 |" in text          # no spread for ℓ_eff
    row = lambda sp: next(l for l in verdict_lines(rows, None, (), spreads=sp) if l.startswith("| all"))  # noqa: E731
    assert "| not by level 3: last change 33 % (6.9σ) |" in row(None)
    assert "| undecided: last change 33 % ± 21 % |" in row(spreads)
    # a folded (plane-crossing) value takes no spread of the unfolded C_eff
    rows[1][1].pop("C_eff")
    rows[1][1].update(C_eff_folded=1.4, C_eff_folded_se=0.1)
    assert with_spread(g, "C_eff", spreads)[1:4] == ([np.hypot(0.0045, 0.21), 0.1], [0.21, None], [False, True])


def test_a_level_whose_own_two_runs_scatter_more_takes_their_spread_not_the_borrowed_one():
    """The ladder's energy-scheme C = 50 numbers (session 23): level 2 has three runs of the start
    (s.d. of C_eff 0.064), level 3 two (1.192 and 1.604: s.d. 0.29). Borrowing level 2's spread, the
    change −0.42 was "not by level 3" (2.5σ); with level 3's own pair it is undecided (1.3σ). A pair
    closer together than the borrowed spread keeps the borrowed one ("*")."""
    from comparisons.study.findings import physics_key
    from comparisons.study.ladder import level_spreads, with_spread
    from comparisons.study.verdict import verdict_lines
    par = dict(C=50.0, shape="curved", r_p=4.8, K=0.36, Ca=0.12, orbit_class="kayaking",
               bending_scheme="energy")
    mk = lambda lv, **s: (SimpleNamespace(name=f"L{lv}", overrides={"capsule.level": lv}),   # noqa: E731
                          dict(par, level=lv, **s), {})
    rows = [mk(2, C_eff=1.615, C_eff_se=0.14), mk(3, C_eff=1.192, C_eff_se=0.018)]
    g = [(lv, c, s) for lv, (c, s, _) in zip((2, 3), rows)]
    pair = float(np.std([1.192, 1.604], ddof=1))
    spreads = lambda sd3: {physics_key(rows[0][1]): {"n": 3, "by_key": {"C_eff": 0.064}},   # noqa: E731
                           physics_key(rows[1][1]): {"n": 2, "by_key": {"C_eff": sd3}}}
    assert level_spreads(g, "C_eff", spreads(pair)) == ([0.064, pair], ["own", "pair"])
    vals, ses, sds, _ = with_spread(g, "C_eff", spreads(pair))
    assert ses == pytest.approx([np.hypot(0.14, 0.064), np.hypot(0.018, pair)], rel=1e-12)
    text = "\n".join(ladder_lines(rows, spreads=spreads(pair)))
    assert "| C_eff | 1.615 ± 0.14 (± 0.064 runs) | 1.192 ± 0.018 (± 0.29 runs†) | -1.3 |" in text
    row = lambda sp: next(l for l in verdict_lines(rows, None, (), spreads=sp) if l.startswith("| all"))  # noqa: E731
    assert "| undecided: last change 35 % ± 28 % |" in row(spreads(pair))
    borrowed = {physics_key(rows[0][1]): {"n": 3, "by_key": {"C_eff": 0.064}}}
    assert "| not by level 3: last change 35 % (2.5σ) |" in row(borrowed)
    # a pair 0.02 apart scatters less than level 2's repeats: the borrowed 0.064 at level 3 ("*")
    assert level_spreads(g, "C_eff", spreads(0.014)) == ([0.064, 0.064], ["own", "other"])
    assert "(± 0.064 runs*) | -2.5 |" in "\n".join(ladder_lines(rows, spreads=spreads(0.014)))


def test_class_verdict():
    from comparisons.study.verdict import class_verdict
    assert class_verdict([(2, "kayaking"), (3, "kayaking")]) == "kayaking from level 2"
    assert class_verdict([(2, "kayaking"), (3, "tumbling"), (4, "tumbling")]) == "tumbling from level 3"
    assert class_verdict([(2, "kayaking"), (3, "tumbling")]) == "changes: L2 kayaking, L3 tumbling"
    assert class_verdict([(2, "kayaking")]) == "–"


@pytest.mark.parametrize("p", [1.0, 2.0])
def test_early_verdict_from_the_distance_to_the_limit(p):
    from comparisons.study.verdict import early_verdict
    # the geometric sequence of test_early_table_…: E_L = 0.3 wmax 2^(−pL) (wmax = max |w| up to T ≈ 1.44)
    rows = early_table([(lv, _series(lv, p)) for lv in (2, 3, 4)], [10.0])
    wmax = max(np.linalg.norm([np.sin(0.3 * t), 1.0, t / 40.0]) for t in np.arange(0, 10.01, 0.25))
    E = {L: 0.3 * wmax * 2.0 ** (-p * L) for L in (2, 3, 4)}
    first = min(L for L in (2, 3, 4) if all(E[k] <= 0.05 for k in range(L, 5)))
    assert first == {1.0: 4, 2.0: 2}[p]        # p = 1: E_3 = 0.054 just misses 5 %
    v = early_verdict(rows[0], [2, 3, 4])
    assert v.startswith(f"level {first}: E ≤ {E[first]:.2g} (order {p:.2f})") and "floor" not in v
    # the same changes within 3× a time-integration floor of level 3: flagged
    assert "within 3× the rtol floor" in early_verdict(rows[0], [2, 3, 4], {3: rows[0]["diffs"][1] / 2})
    # a slow order: not shown; growing changes: not shown; a level that has not reached T: one change
    slow = early_table([(lv, _series(lv, 0.25)) for lv in (2, 3, 4)], [10.0])[0]
    assert early_verdict(slow, [2, 3, 4]).startswith("not shown: order 0.25 < 0.5")
    grow = early_table([(lv, _series(lv, -1.0)) for lv in (2, 3, 4)], [10.0])[0]
    assert "do not shrink" in early_verdict(grow, [2, 3, 4])
    short = early_table([(2, _series(2, p)), (3, _series(3, p)), (4, _series(4, p, t_end=5.0))], [10.0])[0]
    assert early_verdict(short, [2, 3, 4]) == f"undecided: one change (L2→L3) {short['diffs'][0]:.2g}, no order"
    # a change below 3× the floor and no order: undecided at the floor
    assert early_verdict(short, [2, 3, 4], {2: short["diffs"][0]}).startswith("undecided: last change")


def test_early_from_run_checks_the_configuration_and_replaces_on_request(tmp_path):
    """tools/early_from_run.py: the run must be the case but for resumable keys (run.dense_output
    among them); samples reaching no further are kept unless --replace."""
    import importlib.util
    import tomli_w
    from bim_capsule.io.config import config_to_dict, parse_config
    spec = importlib.util.spec_from_file_location("early_from_run", os.path.join(
        os.path.dirname(__file__), "..", "tools", "early_from_run.py"))
    tool = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(tool)
    case, run = tmp_path / "case", tmp_path / "run"
    for d, raw in ((case, {"run": {"t_end": 1500.0, "dense_output": "hermite"}}),
                   (run, {"run": {"t_end": 101.0, "dense_output": "states"}})):
        d.mkdir()
        (d / "config.toml").write_text(tomli_w.dumps(config_to_dict(parse_config(dict(raw, capsule={"level": 1})))))
    _trajectory(run / "trajectory.h5", 8.0)
    tool.main([str(run), str(case)])                                   # none there: written
    first = read_early(str(case))
    _trajectory(run / "trajectory.h5", 8.0, phase=1e-3)               # the same reach, other samples
    tool.main([str(run), str(case)])
    assert read_early(str(case))["p"] == pytest.approx(first["p"], abs=0)      # kept
    tool.main([str(run), str(case), "--replace"])
    assert np.abs(read_early(str(case))["p"] - first["p"]).max() > 5e-4       # replaced
    (run / "config.toml").write_text((run / "config.toml").read_text().replace("rtol = ", "rtol = 1e-3 #"))
    with pytest.raises(SystemExit, match="differs in run.rtol"):
        tool.main([str(run), str(case), "--replace"])


def test_cb_ladder_finds_the_order_and_limit_of_a_second_order_sequence():
    """tools/cb_ladder.py: C_b = 1 + 0.64 h² over h = 1/2, 1/4, 1/8 gives order 2 and the limit 1;
    changes that grow or change sign give none."""
    import importlib.util
    spec = importlib.util.spec_from_file_location("cb_ladder", os.path.join(
        os.path.dirname(__file__), "..", "tools", "cb_ladder.py"))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    v = 1.0 + 0.64 * np.array([0.5, 0.25, 0.125]) ** 2
    d, p, lim = mod.order_and_limit(v)
    assert d == pytest.approx([-0.12, -0.03]) and p == pytest.approx(2.0) and lim == pytest.approx(1.0)
    for bad in ([1.0, 1.1, 1.05], [1.0, 1.01, 1.05]):
        assert mod.order_and_limit(np.array(bad))[1:] == (None, None)


def test_cb_ladder_with_one_l_reads_c_b_of_an_exact_jeffery_orbit():
    """tools/cb_ladder.cb_periods with a given ℓ: on the exact Jeffery orbit (C 0.5, ℓ 3) C_b per
    period is C/(1 + C) = 1/3 at the orbit's own ℓ, and another ℓ moves it (so ℓ is what it uses);
    the level comes from the configuration."""
    import importlib.util
    from bim_capsule.io.config import RunConfig, dumps_config
    from comparisons.theory.jeffery import exact_orbit
    spec = importlib.util.spec_from_file_location("cb_ladder", os.path.join(
        os.path.dirname(__file__), "..", "tools", "cb_ladder.py"))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    t = np.linspace(0.0, 120.0, 12001)
    traj = {"t": t, "p": exact_orbit(t, 3.0, 0.5, phi0=0.3), "attrs": {"config": dumps_config(RunConfig())}}
    t0, cb, level, l = mod.cb_periods("run", traj, 120.0, l=3.0)
    assert len(cb) >= 3 and l == 3.0 and level == RunConfig().capsule.level
    np.testing.assert_allclose(cb, 1.0 / 3.0, atol=2e-4)
    assert np.all(np.diff(t0) > 0)
    assert abs(mod.cb_periods("run", traj, 120.0, l=4.0)[1].mean() - 1.0 / 3.0) > 0.01
    with pytest.raises(ValueError, match="below --t-max"):
        mod.cb_periods("run", traj, 200.0, l=3.0)
