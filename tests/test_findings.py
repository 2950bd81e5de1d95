"""The Findings section of results/REPORT.md (comparisons/study/findings.py): answers from synthetic
analysis files with known answers."""
import math
import statistics
import os
from types import SimpleNamespace

import numpy as np
import pytest

from comparisons.study.findings import (findings_lines, long_time_orbits, case_records, drift,
                                        slopes, value_se, weighted_slope)


def analysis(C=1.0, K=0.36, Ca=0.12, alpha=0.0, beta=0.5, window=(800.0, 2000.0), cls="kayaking",
             **kw):
    s = {"C": C, "K": K, "Ca": Ca, "shape": "curved" if K else "prolate", "r_p": 4.8, "level": 2,
         "rtol": 1e-4, "alpha": alpha, "beta": beta, "window": list(window), "orbit_type": cls,
         "C_eff_status": "fitted"}
    s.update(kw)
    return s


def entries(*cases):
    """[(study, rows, doc)] from (study name, case name, analysis, overrides) tuples."""
    by = {}
    for study, name, s, over in cases:
        by.setdefault(study, []).append((SimpleNamespace(name=name, overrides=over or {}), s, {}))
    return [(SimpleNamespace(name=k), rows, None) for k, rows in by.items()]


def test_weighted_slope_recovers_a_line_and_its_error():
    x = np.array([0.03, 0.06, 0.09, 0.12])
    se = np.array([0.1, 0.2, 0.1, 0.3])
    sl, err, n, birge = weighted_slope(list(zip(x, 2.0 - 5.0 * x, se)))
    w = 1 / se ** 2
    xm = (w * x).sum() / w.sum()
    assert sl == pytest.approx(-5.0, rel=1e-12) and n == 4 and birge == 1.0
    assert err == pytest.approx(1 / math.sqrt((w * (x - xm) ** 2).sum()), rel=1e-12)
    # points scattered 10× beyond their errors: the slope's error grows by √(χ²/dof)
    rng = np.random.default_rng(3)
    y = 2.0 - 5.0 * x + rng.normal(0, 1.0, 4)
    sl2, err2, _, birge2 = weighted_slope(list(zip(x, y, np.full(4, 0.1))))
    assert birge2 > 3 and err2 == pytest.approx(birge2 / math.sqrt((100 * (x - x.mean()) ** 2).sum()))
    assert weighted_slope([(0.1, 1, 0.1), (0.2, 2, 0.1)]) is None            # too few points


def test_value_se_prefers_sub_windows_then_blocks():
    blocks = [{"C_eff": v, "l_eff": 3.0} for v in (1.0, 2.0, 3.0)]
    s = analysis(C_eff=2.0, C_eff_se=0.05, convergence={"blocks": blocks})
    assert value_se(s, "C_eff") == (2.0, 0.05, "sub")
    s.pop("C_eff_se")
    v, se, kind = value_se(s, "C_eff")
    assert kind == "block" and se == pytest.approx(1.0 / math.sqrt(3))           # σ = 1, n = 3
    assert value_se(analysis(), "C_eff") == (None, None, None)


@pytest.mark.parametrize("c2, se, verdict", [(1.5, 0.01, "no"), (1.05, 0.1, "yes")])
def test_two_starts_reach_the_same_orbit_only_within_their_errors(c2, se, verdict):
    recs = case_records(entries(("curved-long", "a", analysis(C_eff=1.0, C_eff_se=se), None),
                                ("curved-long", "b", analysis(beta=1.0, C_eff=c2, C_eff_se=se), None)))
    text, used, v = long_time_orbits(recs)
    assert v == (verdict,) and text.split(": ")[1].startswith(verdict) and len(used) == 2


def test_different_classes_are_not_the_same_orbit_and_one_start_decides_nothing():
    recs = case_records(entries(("curved-long", "a", analysis(C_eff=1.0, C_eff_se=0.1), None),
                                ("curved-long", "b", analysis(beta=1.0, cls="plane-crossing"), None)))
    assert "classes differ" in long_time_orbits(recs)[0]
    one = case_records(entries(("curved-long", "a", analysis(C_eff=1.0, C_eff_se=0.1), None)))
    assert long_time_orbits(one)[0].startswith("not decided")


def _repeat_entries(second, copies=(), duplicate=False):
    """One study holding three runs of the start β = 0.5 with other numerics (C_eff 1.0, 1.2, 0.8:
    s.d. 0.2), each with a tiny within-run error, and a second start β = 1.0 with C_eff `second`."""
    def cfg(**run):
        return {"config": {"capsule": {"shape": "curved", "r_p": 4.8, "K": 0.36, "level": 2},
                           "membrane": {"law": "skalak", "Ca": 0.12, "C": 50.0, "kappa_b": 0.04},
                           "initial": {"alpha_deg": 0.0, "beta_deg": 28.65},
                           "run": dict({"t_end": 1500.0, "rtol": 1e-4}, **run)}}
    rows = [(SimpleNamespace(name="base", overrides={}), analysis(C=50.0, C_eff=1.0, C_eff_se=0.01), cfg()),
            (SimpleNamespace(name="rtol", overrides={}), analysis(C=50.0, C_eff=1.2, C_eff_se=0.01, rtol=2.5e-5),
             cfg(rtol=2.5e-5)),
            (SimpleNamespace(name="cheap", overrides={"run.jacobian": "cheap"}),
             analysis(C=50.0, C_eff=0.8, C_eff_se=0.01), cfg(near_plan_rebuild=0.1)),
            (SimpleNamespace(name="other", overrides={}), analysis(C=50.0, beta=1.0, C_eff=second, C_eff_se=0.01),
             {})]
    for name, v in copies:          # copies of another study's run: not one more repeat
        rows.append((SimpleNamespace(name=name, overrides={}), analysis(C=50.0, C_eff=v, C_eff_se=0.01),
                     dict(cfg(), copied_from="elsewhere")))
    if duplicate:                   # the same configuration run twice (longer): the same run
        rows.append((SimpleNamespace(name="again", overrides={}), analysis(C=50.0, C_eff=1.0, C_eff_se=0.01),
                     dict(cfg(), config=dict(cfg()["config"], run={"t_end": 3000.0, "rtol": 1e-4}))))
    return [(SimpleNamespace(name="s"), rows, None)]


def test_two_starts_differ_only_beyond_the_run_to_run_spread_of_one_start():
    recs = case_records(_repeat_entries(1.2))
    rr = recs[0]["run_to_run"]
    assert rr["n"] == 3 and rr["sd"] == pytest.approx(0.2, rel=1e-9)
    # 1.2 against 0.8 is 28 within-run errors apart but 1.4σ with the spread: the same orbit
    text, used, v = long_time_orbits(recs)
    assert v == ("yes",) and "run-to-run spread 0.2" in text
    assert long_time_orbits(case_records(_repeat_entries(2.5)))[2] == ("no",)     # 5σ with the spread
    # copies and a second run of one configuration are not independent repeats
    same = case_records(_repeat_entries(1.2, copies=[("copy", 1.0), ("copy2", 1.0)], duplicate=True))
    assert same[0]["run_to_run"]["n"] == 3 and same[0]["run_to_run"]["sd"] == pytest.approx(0.2, rel=1e-9)
    # without repeats of one start the within-run errors decide, and the answer says so
    two = [(SimpleNamespace(name="s"), _repeat_entries(1.2)[0][1][::3], None)]
    text, _, v = long_time_orbits(case_records(two))
    assert v == ("no",) and "within-run ones only" in text


def test_starts_exactly_repeat_deg_apart_are_repeats_of_one_start():
    """α = 30° and 32° (REPEAT_DEG = 2° apart, which radians() rounds to a hair more) are one start's
    repeats (with a second run at 30°); 2.1° apart they are not."""
    def run(name, a_deg, c):
        return ("s", name, analysis(C=50.0, alpha=math.radians(a_deg), C_eff=c, C_eff_se=0.01), None)
    rr = case_records(entries(run("a30", 30.0, 1.0), run("a32", 32.0, 1.2), run("a30-rtol", 30.0, 0.8)))
    assert all(r["run_to_run"]["n"] == 3 for r in rr)
    assert rr[0]["run_to_run"]["sd"] == pytest.approx(0.2, rel=1e-9)
    far = case_records(entries(run("a30", 30.0, 1.0), run("a321", 32.1, 1.2), run("a30-rtol", 30.0, 0.8)))
    assert far[0]["run_to_run"] is None or far[0]["run_to_run"]["n"] < 3


def test_drift_counts_only_significant_drifts_and_skips_numerics_cases():
    kw = dict(com_y_drift=1e-3, com_y_drift_se=1e-4, com_y_drift_significant=True,
              com_z_drift=1e-5, com_z_drift_se=1e-4, com_z_drift_significant=False)
    recs = case_records(entries(("s", "a", analysis(C=50.0, **kw), None)))
    text, used, v = drift(recs)
    assert v == ("y drift", "z none") and "significant drift in 1 of 1" in text
    # a round-off drift resolved at 100σ but below the floor (not significant) is not "the largest"
    tiny = dict(com_y_drift=1e-9, com_y_drift_se=1e-11, com_y_drift_significant=False,
                com_z_drift=2e-9, com_z_drift_se=1e-11, com_z_drift_significant=False)
    recs = case_records(entries(("s", "a", analysis(C=50.0, **kw), None),
                                ("s", "straight", analysis(C=50.0, K=0.0, **tiny), None)))
    text = drift(recs)[0]
    assert "fastest significant |v_y| = 0.001 ± 0.0001 c γ̇ (s/a)" in text
    assert "largest |v_z| = 1e-05 ± 0.0001 c γ̇ (s/a)" in text
    # the same case with an opt-in numerics setting is left out of the C = 50 column
    L = findings_lines(entries(("s", "a", analysis(C=50.0, **kw), {"run.near_plan_rebuild": 0.1})))
    row = next(r for r in L if r.startswith("| Centre-of-mass drift"))
    assert row.split(" | ")[3].startswith("not decided")


def test_slopes_along_the_map_have_the_right_sign_and_significance():
    cases = []
    for K in (0.12, 0.24):
        for Ca in (0.03, 0.06, 0.09, 0.12):
            C_eff = 1.0 + 10.0 * Ca if K == 0.12 else 2.0          # rises with Ca at K 0.12 only
            cases.append(("sweep", f"Ca{Ca}-K{K}", analysis(K=K, Ca=Ca, C_eff=C_eff, C_eff_se=0.01), None))
    text, used, v = slopes(case_records(entries(*cases)))
    assert ("Ca", 0.12, "+") in v and ("Ca", 0.24, "0") in v
    assert "K 0.12: +10 ± " in text and len(used) == 8


def test_plane_crossing_cases_get_folded_slopes_outside_the_verdict():
    # along K 0.12 the orbits cross the plane: no Jeffery slope, but the folded fits' slope is
    # given and marked; along K 0.48 they are kayaking: the verdict rests on those alone
    cases = []
    for Ca in (0.03, 0.06, 0.09, 0.12):
        cases.append(("sweep", f"Ca{Ca}-K0.12", analysis(K=0.12, Ca=Ca, cls="plane-crossing", C_eff=None,
                      C_eff_status="folded", C_eff_folded=4.0 + 20.0 * Ca, C_eff_folded_se=0.05), None))
        cases.append(("sweep", f"Ca{Ca}-K0.48", analysis(K=0.48, Ca=Ca, C_eff=1.0 + 5.0 * Ca, C_eff_se=0.01), None))
    text, used, v = slopes(case_records(entries(*cases)))
    assert set(v) == {("Ca", 0.48, "+")} and len(used) == 8
    ca = text.split("; dC_eff/dK")[0]
    assert "K 0.48: +5 ± " in ca and "(folded fits of the plane-crossing" in ca and "K 0.12: +20 ± " in ca
    assert "not decided (no line at fixed Ca" in text


def test_findings_say_which_answers_change_with_C():
    def early(C, cls):
        return ("curved-early" + ("" if C == 1 else "-C50"), "a0-b0", analysis(C=C, window=(0, 500), cls=cls), None)
    same = findings_lines(entries(early(1.0, "tumbling"), early(50.0, "tumbling")))
    differ = findings_lines(entries(early(1.0, "tumbling"), early(50.0, "kayaking")))
    line = next(x for x in same if x.startswith("Which answers"))
    assert "change with C, among the rows decided for two or more C: none" in line and "Alike: Early time" in line
    line = next(x for x in differ if x.startswith("Which answers"))
    assert "two or more C: Early time" in line
    table = [x for x in differ if x.startswith("| Early time")][0]
    assert "a0-b0: tumbling" in table.split(" | ")[1] and "a0-b0: kayaking" in table.split(" | ")[3]


def test_n_excursion_measures_how_far_the_normal_turns():
    from comparisons.analysis.observables import n_excursion
    a = np.radians(np.linspace(0, 30, 31))
    n = np.stack([np.zeros_like(a), np.sin(a), np.cos(a)], axis=1)
    e = n_excursion(n)
    assert e["n_angle_max_deg"] == pytest.approx(30.0) and e["n_angle_end_deg"] == pytest.approx(30.0)
    assert n_excursion(np.tile([0, 0, 2.0], (5, 1)))["n_angle_max_deg"] == 0.0      # fixed (any length)
    back = np.concatenate([n, n[::-1]])                                            # turns and returns
    assert n_excursion(back)["n_angle_end_deg"] == pytest.approx(0.0, abs=1e-6)


def test_early_orbits_say_whether_n_stays_fixed():
    from comparisons.study.findings import early_orbits
    recs = case_records(entries(("curved-early", "a", analysis(window=(0, 500), n_angle_max_deg=3.0), None),
                                ("curved-early", "b", analysis(window=(0, 500), n_angle_max_deg=40.0), None),
                                ("curved-early", "c", analysis(window=(0, 500)), None)))
    text = early_orbits(recs)[0]
    assert "a: kayaking, n fixed (up to 3°" in text and "b: kayaking, n turns (up to 40°" in text
    assert "c: kayaking, n not measured" in text


def test_findings_figures_have_one_column_per_C(tmp_path):
    from comparisons.study.plots import plot_findings_maps
    cases = [("sweep", f"Ca{Ca}-K{K}", analysis(K=K, Ca=Ca, C_eff=1 + Ca, C_eff_se=0.1, l_eff=3.0, l_eff_se=0.1), None)
             for K in (0.12, 0.24) for Ca in (0.03, 0.06, 0.09)]
    cases.append(("sweep", "Ca0.12-K0.12", analysis(K=0.12, Ca=0.12, cls="plane-crossing", C_eff=None,
                  C_eff_folded=2.0, C_eff_folded_se=0.3, l_eff_folded=3.0), None))   # drawn open
    paths = plot_findings_maps(case_records(entries(*cases)), str(tmp_path / "f"), "Ca", "K", (1.0, 50.0))
    assert [os.path.basename(p) for p in paths] == ["f.png", "f.pdf"]
    assert all(os.path.getsize(p) > 10_000 for p in paths)


@pytest.mark.parametrize("c3, se, verdict, five", [
    (2.9, 0.1, "not converged", "not shown (change + 2σ = 27 % of level 3's)"),
    (2.5, 0.3, "converged", "not shown (change + 2σ = 38 % of level 3's)"),   # agrees, but ±34 %
    (2.41, 0.01, "converged", "shown")])                                       # 0.4 % + 2σ = 1.6 %
def test_the_mesh_row_compares_levels_of_one_case_within_their_errors(c3, se, verdict, five):
    from comparisons.study.findings import mesh_convergence
    recs = case_records(entries(
        ("sens", "baseline", analysis(C_eff=2.4, C_eff_se=se), None),
        ("sens", "level3", analysis(level=3, C_eff=c3, C_eff_se=se), None),
        ("sens", "C50", analysis(C=50.0, C_eff=0.97, C_eff_se=0.01), None)))   # not a mesh pair
    text, used, v = mesh_convergence(recs)
    assert v == (("sens", 0.36, 3, verdict),) and len(used) == 2
    assert f"{100 * (c3 - 2.4) / 2.4:+.0f} %" in text and f"; within 5%: {five})" in text
    # a plane-crossing pair compares the folded values, and says so
    recs = case_records(entries(
        ("sens", "baseline", analysis(cls="plane-crossing", C_eff_folded=2.4, C_eff_folded_se=0.5), None),
        ("sens", "level3", analysis(level=3, cls="plane-crossing", C_eff_folded=2.9, C_eff_folded_se=0.5), None)))
    text, _, v = mesh_convergence(recs)
    assert "folded" in text and v == (("sens", 0.36, 3, "converged"),)
    assert mesh_convergence(case_records(entries(("s", "a", analysis(C_eff=1.0), None))))[2] is None


def test_the_mesh_row_counts_the_run_to_run_spread_of_the_coarse_level():
    from comparisons.study.findings import cases_at_C, mesh_convergence
    ent = _repeat_entries(1.2)
    ent[0][1].append((SimpleNamespace(name="L3", overrides={}),
                      analysis(C=50.0, level=3, C_eff=1.4, C_eff_se=0.01), {}))
    text, used, v = mesh_convergence(cases_at_C(case_records(ent), 50.0))
    # 1.4 against 1.0: 28 within-run errors, 1.4σ with level 2's spread 0.2 taken alike at level 3
    assert v == (("s", 0.36, 3, "converged"),) and "run-to-run spread 0.2" in text and "+1.4σ" in text
    alone = [(SimpleNamespace(name="s"), [ent[0][1][0], ent[0][1][-1]], None)]
    assert mesh_convergence(case_records(alone))[2] == (("s", 0.36, 3, "not converged"),)


def test_a_level_with_two_runs_counts_their_spread_where_it_is_larger_than_the_borrowed_one():
    """Two level-3 runs of one start 0.41 apart (the energy scheme's C = 50: 1.19 and 1.60) scatter
    far more than level 2's three repeats (s.d. 0.2 here): the mesh row counts the pair's s.d.
    (0.29) at level 3, not level 2's, and the level-2 → 3 change is no longer significant; a pair
    that scatters less than the borrowed spread leaves the borrowed one; three runs give a spread."""
    from comparisons.study.findings import cases_at_C, counted_spread, mesh_convergence
    assert counted_spread(0.1, 0.5, 0.2) == (0.1, "own")
    assert counted_spread(None, 0.5, 0.2) == (0.5, "pair")
    assert counted_spread(None, 0.05, 0.2) == (0.2, "other")
    assert counted_spread(None, 0.05, None) == (0.05, "pair")
    assert counted_spread(None, None, None) == (None, None)

    def with_level3(*c_effs):
        ent = _repeat_entries(1.2)
        for i, v in enumerate(c_effs):   # level-3 runs of the start β = 0.5, 0.5° apart in α
            ent[0][1].append((SimpleNamespace(name=f"L3-{i}", overrides={}),
                              analysis(C=50.0, level=3, alpha=math.radians(0.5 * i), C_eff=v,
                                       C_eff_se=0.01), {}))
        return cases_at_C(case_records(ent), 50.0)
    one = with_level3(1.6)
    assert one[-1]["run_to_run"] is None and one[-1]["run_pair"] is None
    # one level-3 run at 1.6: +0.6 over 0.2√2 (level 2's spread taken alike) = +2.1σ
    assert "+2.1σ" in mesh_convergence(one)[0]
    recs = with_level3(1.6, 1.19)
    l3 = [r for r in recs if r["level"] == 3]
    assert all(r["run_to_run"] is None and r["run_pair"]["n"] == 2 for r in l3)
    sd = float(np.std([1.6, 1.19], ddof=1))
    assert l3[0]["run_pair"]["sd"] == pytest.approx(sd, rel=1e-12)
    text = mesh_convergence(recs)[0]
    z = 0.6 / math.sqrt(2 * 0.01 ** 2 + 0.2 ** 2 + sd ** 2)
    assert f"{z:+.1f}σ" in text and "0.29 (level 3, its two runs)" in text and "0.2 (level 2)" in text
    # a pair 0.02 apart: level 2's spread is counted at level 3, as without the pair
    assert "taken alike at level 3" in mesh_convergence(with_level3(1.6, 1.62))[0]
    # three level-3 runs: their own spread, no pair
    three = [r for r in with_level3(1.6, 1.19, 1.4) if r["level"] == 3]
    assert three[0]["run_to_run"]["n"] == 3 and three[0]["run_pair"] is None


def test_answers_resting_on_an_unconverged_level_2_say_so_with_the_finer_level_beside_them():
    """Issue 19: where the mesh row finds level 2 not converged, each other answer that uses a
    level-2 case of that model carries the level-3 value; a converged level 2 adds nothing."""
    def cases(c3, se):
        return entries(
            ("sens", "baseline", analysis(alpha=0.0, C_eff=1.0, C_eff_se=se), None),
            ("sens", "level3", analysis(alpha=0.0, level=3, C_eff=c3, C_eff_se=se), None),
            ("long", "b", analysis(alpha=0.3, C_eff=1.02, C_eff_se=se), None),
            ("long", "other-Ca", analysis(Ca=0.06, alpha=0.3, C_eff=1.0, C_eff_se=se), None))
    L = "\n".join(findings_lines(cases(1.5, 0.01)))
    long_row = next(l for l in L.splitlines() if l.startswith("| Long time"))
    mesh_row = next(l for l in L.splitlines() if l.startswith("| Mesh"))
    # the C = 1 cell of the long-time row: level 3's 1.5 beside level 2's 1.0 (+50 %, 35σ)
    c1 = long_row.split(" | ")[1]
    assert "level 2 is not converged for K 0.36, Ca 0.12" in c1
    assert "level 3 gives C_eff 1.5 ± 0.01 (sens/level3) against 1 ± 0.01 at level 2" in c1
    assert "+50 %" in c1 and "sens/baseline" in c1 and "other-Ca" not in c1.split("not converged")[1]
    assert "level 2 is not converged for" not in mesh_row                  # the mesh row says it itself
    assert "level 2 is not converged for" not in long_row.split(" | ")[3]   # C = 50: no cases
    # level 3 within the errors: no caveat anywhere
    L = "\n".join(findings_lines(cases(1.01, 0.01)))
    assert "level 2 is not converged for" not in L


def test_two_starts_reach_one_orbit_only_if_their_l_eff_agree_too():
    """Equal C_eff but ℓ_eff 10 errors apart: not the same orbit; within the errors: the same; and
    the run-to-run spread of ℓ_eff over repeats of one start enters like C_eff's."""
    def recs(l2, se=0.01):
        return case_records(entries(
            ("curved-long", "a", analysis(C_eff=1.0, C_eff_se=0.1, l_eff=3.0, l_eff_se=se), None),
            ("curved-long", "b", analysis(beta=1.0, C_eff=1.0, C_eff_se=0.1, l_eff=l2, l_eff_se=se), None)))
    text, _, v = long_time_orbits(recs(3.14))
    assert v == ("no",) and "ℓ_eff: a 3 ± 0.01, b 3.14 ± 0.01; largest difference 9.9σ" in text
    assert long_time_orbits(recs(3.01))[2] == ("yes",)
    # three repeats of start a with ℓ_eff 2.9, 3.0, 3.1 (s.d. 0.1): b's 3.14 is 1σ away from 3.0
    ent = entries(("s", "a", analysis(C=50.0, C_eff=1.0, C_eff_se=0.1, l_eff=3.0, l_eff_se=0.01), None),
                  ("s", "a2", analysis(C=50.0, C_eff=1.0, C_eff_se=0.1, l_eff=2.9, l_eff_se=0.01, rtol=2e-5), None),
                  ("s", "a3", analysis(C=50.0, C_eff=1.0, C_eff_se=0.1, l_eff=3.1, l_eff_se=0.01, rtol=3e-5), None),
                  ("s", "b", analysis(C=50.0, beta=1.0, C_eff=1.0, C_eff_se=0.1, l_eff=3.14, l_eff_se=0.01), None))
    r = case_records(ent)
    assert r[0]["run_to_run"]["sd_l"] == pytest.approx(0.1, rel=1e-9)
    text, _, v = long_time_orbits([x for x in r if x["rtol"] == 1e-4])
    assert v == ("yes",) and "0.1 (ℓ_eff)" in text


def test_the_straight_row_changes_with_C_when_only_one_C_comes_near_tumbling():
    """Kayaking straight capsules at both C: the row is alike only if as many come near tumbling
    (window-mean C_b ≥ 0.9) at each C."""
    def straight(C, Ca, cb):
        study = "sweep" if C == 1 else "sweep-C50"
        return (study, f"Ca{Ca}-K0", analysis(C=C, K=0.0, Ca=Ca, window=(1000.0, 3000.0), cls="kayaking",
                                              C_b_mean=cb, C_b_mean_se=0.01), None)
    differ = findings_lines(entries(straight(1.0, 0.06, 0.6), straight(1.0, 0.12, 0.95),
                                    straight(50.0, 0.06, 0.35), straight(50.0, 0.12, 0.4)))
    row = next(x for x in differ if x.startswith("| Straight")).split(" | ")
    assert "near in-plane tumbling) over the window in 1 of 2 cases, C_b from 0.6 to 0.95" in row[1]
    assert "in 0 of 2 cases, C_b from 0.35 to 0.4" in row[3]
    line = next(x for x in differ if x.startswith("Which answers"))
    assert "two or more C: Straight capsule (K = 0)" in line
    same = findings_lines(entries(straight(1.0, 0.06, 0.6), straight(1.0, 0.12, 0.8),
                                  straight(50.0, 0.06, 0.35), straight(50.0, 0.12, 0.4)))
    line = next(x for x in same if x.startswith("Which answers"))
    assert "Alike: Straight capsule (K = 0) (C = 1, 50)" in line


def test_repeats_of_one_start_are_not_different_orientations_and_their_own_spread_is_not_used():
    """Four starts 29°–32° (all within REPEAT_DEG of 31°) on two orbits 20 within-run errors apart:
    the long-time row calls them one start, finds more than one orbit on the within-run errors, and
    gives no verdict; the run-to-run spread of these very runs (0.226) would have called them one orbit."""
    def run(name, a_deg, c):
        return ("s", name, analysis(C=50.0, alpha=math.radians(a_deg), C_eff=c, C_eff_se=0.02,
                                    window=(750.0, 1500.0)), None)
    recs = case_records(entries(run("a29", 29.0, 1.56), run("a30", 30.0, 1.19), run("a31", 31.0, 1.60),
                                run("a32", 32.0, 1.19)))
    assert recs[0]["run_to_run"]["sd"] == pytest.approx(statistics.stdev([1.56, 1.19, 1.60, 1.19]), rel=1e-9)
    text, used, v = long_time_orbits(recs)
    assert v is None and len(used) == 4
    assert "one start only (4 runs within 2° of one of them" in text and "more than one orbit" in text
    # the same runs with a start far away: a comparison of orientations again, with the spread
    far = case_records(entries(run("a29", 29.0, 1.56), run("a30", 30.0, 1.19), run("a31", 31.0, 1.60),
                               run("a60", 60.0, 1.19)))
    text, _, v = long_time_orbits(far)
    assert v is not None and "one start only" not in text
    # repeats of one start in different classes: still one start, more than one orbit, no verdict
    # (before, the classes' branch came first and gave this start a "no" about orientations)
    mixed = case_records(entries(run("a29", 29.0, 1.56), run("a30", 30.0, 1.19),
                                 ("s", "a31", analysis(C=50.0, alpha=math.radians(31.0), C_eff=2.5, C_eff_se=0.1,
                                                       window=(750.0, 1500.0), cls="plane-crossing"), None)))
    text, used, v = long_time_orbits(mixed)
    assert v is None and len(used) == 3
    assert ("one start only (3 runs within 2° of one of them: repeats, not different orientations); they reach "
            "more than one orbit: the classes differ (a29 kayaking, a30 kayaking, a31 plane-crossing)") in text
