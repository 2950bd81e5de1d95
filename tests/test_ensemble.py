"""Mesh convergence of the repeats' means (comparisons/study/ensemble.py): Welch's comparison of
two levels' means against scipy's, and the section's verdicts on synthetic repeats."""
from types import SimpleNamespace

import numpy as np
import pytest
from scipy import stats

from comparisons.study.ensemble import ensemble_groups, ensemble_lines, welch
from comparisons.study.findings import case_records, run_to_run


def test_rank_p_is_the_exact_mann_whitney_p():
    from comparisons.study.ensemble import rank_p
    assert rank_p([1.0, 2.0, 3.0], [4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0]) == pytest.approx(2 / 120, rel=1e-12)
    assert rank_p([1.0, 5.0, 3.0], [4.0, 2.0, 6.0]) == pytest.approx(0.7, rel=1e-12)
    assert rank_p([], [1.0]) is None


def test_welch_is_scipys_unequal_variance_t_test():
    rng = np.random.default_rng(1)
    a, b = rng.normal(1.2, 0.2, 6), rng.normal(1.5, 0.05, 3)
    w = welch((a.mean(), a.std(ddof=1), 6), (b.mean(), b.std(ddof=1), 3))
    ref = stats.ttest_ind(b, a, equal_var=False)
    assert w["t"] == pytest.approx(ref.statistic, rel=1e-12)
    assert w["p"] == pytest.approx(ref.pvalue, rel=1e-10)
    assert w["d"] == pytest.approx(b.mean() - a.mean(), rel=1e-14)
    assert w["se"] == pytest.approx(np.sqrt(a.var(ddof=1) / 6 + b.var(ddof=1) / 3), rel=1e-12)
    # Welch–Satterthwaite: equal variances and sizes give ν = 2(n − 1)
    assert welch((0.0, 1.0, 4), (1.0, 1.0, 4))["nu"] == pytest.approx(6.0, rel=1e-12)
    assert welch((0.0, 1.0, 4), (1.0, 1.0, 4))["t95"] == pytest.approx(stats.t.ppf(0.975, 6), rel=1e-12)
    assert welch((1.0, 0.0, 2), (1.0, 0.0, 2))["p"] == 1.0


def _runs(level, c_effs, alpha0=0.5, bending="meyer"):
    """Analysis rows of runs of one start (starts 0.5° apart in α) at one level."""
    rows = []
    for i, v in enumerate(c_effs):
        s = {"C": 50.0, "K": 0.36, "Ca": 0.12, "shape": "curved", "r_p": 4.8, "level": level,
             "bending_scheme": bending,
             "rtol": 1e-4, "alpha": np.radians(alpha0 + 0.5 * i), "beta": 0.5, "window": [750.0, 1500.0],
             "orbit_type": "kayaking", "C_eff": v, "C_eff_se": 0.01, "l_eff": 3.2, "l_eff_se": 0.01}
        rows.append((SimpleNamespace(name=f"L{level}-{bending}-{i}", overrides={}), s, {}))
    return rows


def _spreads(level2, level3):
    rows = _runs(2, level2) + _runs(3, level3)
    return run_to_run(case_records([(SimpleNamespace(name="s"), rows, None)]), min_runs=2)


def test_the_section_compares_the_levels_means_with_their_scatter():
    """Level 2's runs at C_eff 1.0, 1.2, 0.8 (mean 1.0, s.e. 0.115), level 3's at 1.5, 1.6, 1.4
    (mean 1.5): +50 % at t = 3.06 with ν = 4, p 0.037 — shown; level 3's repeats alone, or level
    2's alone, give no group; a second quantity without scatter (ℓ_eff the same in every run) has
    a change of 0 and p 1."""
    spreads = _spreads([1.0, 1.2, 0.8], [1.5, 1.6, 1.4])
    groups = ensemble_groups(spreads)
    assert len(groups) == 1
    (lv2, e2), (lv3, e3) = next(iter(groups.values()))
    assert (lv2, lv3) == (2, 3) and e2["mean_by_key"]["C_eff"] == pytest.approx(1.0, rel=1e-12)
    w = welch((1.0, 0.2, 3), (1.5, 0.1, 3))
    assert w["p"] == pytest.approx(stats.ttest_ind([1.5, 1.6, 1.4], [1.0, 1.2, 0.8], equal_var=False).pvalue)
    text = "\n".join(ensemble_lines(spreads))
    row = next(line for line in text.splitlines() if line.startswith("| C_eff"))
    assert "| 1 ± 0.12 [3] | 1.5 ± 0.058 [3] |" in row
    # the rank test's check: three against three wholly separated runs give its smallest p, 0.1
    assert f"+50.0 % (+{w['t']:.1f}, {w['nu']:.1f}, {w['p']:.2g}; rank p 0.1)" in row
    assert "change shown" in row and "within 5% not shown" in row
    # ℓ_eff the same in every run: its mean is known to the runs' own errors (0.01 / √3), not to 0
    assert "ℓ_eff | 3.2 ± 0.0058 [3] | 3.2 ± 0.0058 [3] | +0.0 % (+0.0, 4.0, 1; rank p 1) | L2→L3: change not shown; within 5% |" \
        in text
    # the same means closer together than their scatter: not shown
    close = "\n".join(ensemble_lines(_spreads([1.0, 1.2, 0.8], [1.1, 1.3, 0.9])))
    assert "L2→L3: change not shown" in close.split("| C_eff")[1].splitlines()[0]
    one_level = _spreads([1.0, 1.2], [])
    assert ensemble_groups(one_level) == {} and "No physical parameters" in ensemble_lines(one_level)[0]


def test_the_findings_mesh_row_and_caveats_use_the_means_of_the_repeats():
    """The Findings' mesh row gives the means' comparison; a change shown (p < 0.05) puts the caveat
    beside the level-2 answers of that model, one within the scatter does not."""
    from comparisons.study.findings import level2_caveats, mesh_convergence

    def recs(level3):
        rows = _runs(2, [1.0, 1.2, 0.8]) + _runs(3, level3)
        return case_records([(SimpleNamespace(name="s"), rows, None)])
    text, used, _ = mesh_convergence(recs([1.5, 1.6, 1.4]))
    w = welch((1.0, 0.2, 3), (1.5, 0.1, 3))
    assert (f"level 3 1.5 ± 0.058 [3 runs] against 1 ± 0.12 [3 runs] at level 2, +50 %, t +{w['t']:.1f} "
            f"(ν {w['nu']:.1f}), p {w['p']:.2g}: the mesh moves the mean long-time orbit") in text
    assert len(used) == 6 and len({id(r) for r in used}) == 6
    cav = level2_caveats(recs([1.5, 1.6, 1.4]))
    assert list(cav) == [("curved", 4.8, 0.36, 0.12, 50.0, "meyer")]
    assert "the mean C_eff over repeats of one start moves" in cav[("curved", 4.8, 0.36, 0.12, 50.0, "meyer")]
    assert "no change of the mean shown" in mesh_convergence(recs([1.1, 1.3, 0.9]))[0]
    assert level2_caveats(recs([1.1, 1.3, 0.9])) == {}


def test_the_bending_schemes_are_compared_level_by_level():
    """Meyer 1.0, 1.2, 0.8 against energy 1.6, 1.7, 1.5 at level 2 (+60 %: differ); 1.5, 1.6, 1.4
    against 1.55, 1.45, 1.5 at level 3 (no difference shown); a level with one scheme only has no row."""
    from comparisons.study.ensemble import scheme_groups, scheme_lines
    rows = (_runs(2, [1.0, 1.2, 0.8]) + _runs(2, [1.6, 1.7, 1.5], bending="energy")
            + _runs(3, [1.5, 1.6, 1.4]) + _runs(3, [1.55, 1.45, 1.5], bending="energy") + _runs(4, [1.5, 1.52]))
    spreads = run_to_run(case_records([(SimpleNamespace(name="s"), rows, None)]), min_runs=2)
    g = scheme_groups(spreads)
    assert list(g) == [(50.0, "curved", 4.8, 0.36, 0.12)] and sorted(g[(50.0, "curved", 4.8, 0.36, 0.12)]) == [2, 3]
    text = "\n".join(scheme_lines(spreads))
    w2 = welch((1.0, 0.2, 3), (1.6, 0.1, 3))
    assert (f"| C_eff | 2 | 1 ± 0.12 [3] | 1.6 ± 0.058 [3] | +60.0 % (+{w2['t']:.1f}, {w2['nu']:.1f}, "
            f"{w2['p']:.2g}); differ |") in text and w2["p"] < 0.05
    assert "| C_eff | 3 | 1.5 ± 0.058 [3] | 1.5 ± 0.029 [3] | +0.0 % (+0.0, 2.9, 1); no difference shown |" in text
    assert "| C_eff | 4 |" not in text
    assert scheme_lines(run_to_run(case_records([(SimpleNamespace(name="s"), _runs(2, [1.0, 1.2]), None)]),
                                   min_runs=2)) == []
