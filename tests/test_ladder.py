"""Mesh convergence of study answers (comparisons/study/ladder.py, issue 19) on sequences with
known limits and orders."""
from types import SimpleNamespace

import pytest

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
