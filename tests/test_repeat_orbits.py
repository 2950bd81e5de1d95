"""Which long-time orbit each repeat of one start reached (comparisons/study/orbits.py, the gap rule) and the
per-orbit means of the ladder report and the Findings (comparisons/study/ensemble.py)."""
from types import SimpleNamespace

import numpy as np
import pytest

from comparisons.study.ensemble import orbit_changes, orbit_lines, scheme_orbit_lines, welch
from comparisons.study.findings import case_records, level2_caveats, mesh_convergence, run_to_run
from comparisons.study.orbits import orbit_chains, orbit_samples, split_orbits


def test_the_gap_rule_splits_where_neighbours_differ_by_more_than_three_combined_errors():
    """The energy scheme's four level-3 runs of the C = 50 start: 1.19, 1.19 against 1.56, 1.60
    (own errors 0.018–0.17): the gap 0.371 is 3.61 combined errors, so two orbits at z = 3 and one
    just above 3.61; the split follows the sorted values, not the input order."""
    v, e = [1.1918, 1.5624, 1.6040, 1.1881], [0.018, 0.101, 0.165, 0.019]
    assert split_orbits(v, e) == [[3, 0], [1, 2]]
    z = (1.5624 - 1.1918) / np.hypot(0.018, 0.101)
    assert z == pytest.approx(3.61, abs=0.01)
    assert split_orbits(v, e, z=z * 1.001) == [[3, 0, 1, 2]]
    assert split_orbits(v, e, z=z * 0.999) == [[3, 0], [1, 2]]
    # three orbits; a run without its own error never splits
    assert split_orbits([0.0, 0.01, 1.0, 1.01, 2.0], [0.01] * 5) == [[0, 1], [2, 3], [4]]
    assert split_orbits([0.0, 1.0, 2.0], [0.01, None, 0.01]) == [[0, 1, 2]]
    assert split_orbits([], []) == []
    with pytest.raises(ValueError, match="one entry per run"):
        split_orbits([1.0, 2.0], [0.1])


def _orbit(mean):
    return {"stats": {"C_eff": (mean, 0.01, 2)}}


def test_orbits_of_successive_levels_are_matched_one_to_one_by_the_closest_mean():
    """Level 2 one orbit at 1.58, level 3 orbits at 1.19 and 1.58: the 1.58 orbits form one chain
    and 1.19 is found at level 3 only (not joined to level 2's too); level 2 at 0.97 and 1.34,
    level 3 at 1.5: 1.5 continues 1.34, 0.97 ends at level 2; a third level continues the chains."""
    a2, b3, a3 = _orbit(1.58), _orbit(1.19), _orbit(1.58)
    chains = orbit_chains([(2, [a2]), (3, [b3, a3])])
    assert chains == [{2: a2, 3: a3}, {3: b3}]
    lo, hi, l3 = _orbit(0.97), _orbit(1.34), _orbit(1.5)
    assert orbit_chains([(2, [lo, hi]), (3, [l3])]) == [{2: lo}, {2: hi, 3: l3}]
    l4a, l4b = _orbit(1.0), _orbit(1.52)
    assert orbit_chains([(2, [lo, hi]), (3, [l3]), (4, [l4a, l4b])]) == [{2: lo}, {2: hi, 3: l3, 4: l4b}, {4: l4a}]
    # labels other than levels: two schemes at one level
    m, e = _orbit(1.34), _orbit(1.58)
    assert orbit_chains([("meyer", [_orbit(0.97), m]), ("energy", [e])])[1] == {"meyer": m, "energy": e}


def _runs(level, c_effs, se=0.01, bending="meyer", alpha0=0.5):
    """Analysis rows of runs of one start (0.5° apart in α) at one level, each with its own error."""
    rows = []
    for i, v in enumerate(c_effs):
        s = {"C": 50.0, "K": 0.36, "Ca": 0.12, "shape": "curved", "r_p": 4.8, "level": level,
             "bending_scheme": bending, "rtol": 1e-4, "alpha": np.radians(alpha0 + 0.5 * i), "beta": 0.5,
             "window": [750.0, 1500.0], "orbit_type": "kayaking", "C_eff": v, "C_eff_se": se,
             "l_eff": 3.0 + v, "l_eff_se": se}
        rows.append((SimpleNamespace(name=f"L{level}-{bending}-{i}", overrides={}), s, {}))
    return rows


def _records(rows):
    return case_records([(SimpleNamespace(name="s"), rows, None)])


def test_orbit_samples_follow_the_c_eff_split_for_every_quantity():
    spreads = run_to_run(_records(_runs(3, [1.0, 0.5, 1.02, 0.51])), min_runs=2)
    (e,) = spreads.values()
    assert e["se_by_key"]["C_eff"] == [0.01] * 4
    lower, upper = orbit_samples(e)
    assert lower["cases"] == ["s/L3-meyer-1", "s/L3-meyer-3"] and upper["runs"] == [0, 2]
    assert lower["stats"]["C_eff"][0] == pytest.approx(0.505) and lower["stats"]["C_eff"][2] == 2
    assert upper["stats"]["l_eff"][0] == pytest.approx(4.01)     # ℓ_eff = 3 + C_eff: the same split


def test_the_report_gives_each_orbit_its_own_mean_and_change():
    """Level 2 at 1.0, 1.02, 1.01 (one orbit), level 3 at 0.5, 0.51, 1.0, 1.02 (two): the mean over
    all level-3 runs drops by 25 %, but the orbit that level 2 has does not move (+0.5 %, p > 0.05),
    and the lower one is found at level 3 only; a group without a split adds nothing."""
    spreads = run_to_run(_records(_runs(2, [1.0, 1.02, 1.01]) + _runs(3, [0.5, 0.51, 1.0, 1.02])), min_runs=2)
    text = "\n".join(orbit_lines(spreads))
    assert "level 2: 1 orbit of 3 runs, one orbit" in text and "level 3: 2 orbits of 2 + 2 runs, split at 0.51 | 1" in text
    w = welch((1.01, 0.01, 3), (1.01, np.std([1.0, 1.02], ddof=1), 2))
    row = next(line for line in text.splitlines() if line.startswith("| A | C_eff"))
    assert "| 1.01 ± 0.0058 [3] | 1.01 ± 0.01 [2] |" in row and f"({w['t']:+.1f}, {w['nu']:.1f}, {w['p']:.2g};" in row
    assert "change not shown" in row
    # the lower orbit's two runs scatter less (s.d. 0.0071) than their own errors (0.01): the latter count
    assert "| B | C_eff | – | 0.505 ± 0.0071 [2] | – (orbit found at level 3 only) | – |" in text
    changes = orbit_changes(spreads)
    assert [(c["orbit"], c.get("lo"), c.get("only")) for c in changes] == [("A", 2, None), ("B", None, 3)]
    assert orbit_lines(run_to_run(_records(_runs(2, [1.0, 1.02]) + _runs(3, [1.01, 1.0])), min_runs=2)) == []


def test_a_level2_orbit_no_finer_level_reaches_is_a_caveat_and_the_mesh_row_names_the_orbits():
    """Level 2 at 0.5, 0.51 and 1.0, 1.02; level 3 at 1.0, 1.02: the mixture's change (+34 %) is
    not shown with four and two runs, but the lower level-2 orbit is found at level 2 only, which
    the caveat beside level-2 answers says; the orbit both levels have is compared on its own."""
    recs = _records(_runs(2, [0.5, 0.51, 1.0, 1.02]) + _runs(3, [1.0, 1.02]))
    cav = level2_caveats(recs)[("curved", 4.8, 0.36, 0.12, 50.0, "meyer")]
    assert "orbit A found at level 2 only" in cav and "C_eff 0.505 ± 0.0071 [2 runs]" in cav
    assert "the mean C_eff over repeats of one start moves" not in cav
    text = mesh_convergence(recs)[0]
    assert "per orbit: K 0.36, Ca 0.12, meyer bending, orbit A: found at level 2 only" in text
    assert "orbit B: level 3 1.01 ± 0.01 [2 runs] against 1.01 ± 0.01 [2 runs] at level 2, +0 %" in text
    # without a split there is no per-orbit text and no caveat
    plain = _records(_runs(2, [1.0, 1.02]) + _runs(3, [1.0, 1.02]))
    assert "per orbit" not in mesh_convergence(plain)[0] and level2_caveats(plain) == {}


def test_the_schemes_are_compared_per_orbit():
    """Meyer at level 3 splits (0.5, 0.51 | 1.0, 1.02), energy does not (1.2, 1.22): the energy
    orbit is matched with Meyer's upper one (+19.8 %), Meyer's lower one has no partner."""
    rows = _runs(3, [0.5, 0.51, 1.0, 1.02]) + _runs(3, [1.2, 1.22], bending="energy")
    text = "\n".join(scheme_orbit_lines(run_to_run(_records(rows), min_runs=2)))
    w = welch((1.01, np.std([1.0, 1.02], ddof=1), 2), (1.21, np.std([1.2, 1.22], ddof=1), 2))
    assert f"| C_eff | 3 | 1.01 ± 0.01 [2] | 1.21 ± 0.01 [2] | +19.8 % (+{w['t']:.1f}, {w['nu']:.1f}, {w['p']:.2g}); differ |" \
        in text
    assert text.count("| C_eff |") == 1
    assert scheme_orbit_lines(run_to_run(_records(_runs(3, [1.0, 1.02]) + _runs(3, [1.2, 1.22], bending="energy")),
                                         min_runs=2)) == []


def test_the_verdict_of_the_means_uses_welchs_test_per_change():
    """mean_verdict: a change of 1 % with a t·σ band of 2 % is within 5 % from level 2; one of 20 %
    at p < 0.05 is "not by level 3"; a 1 % change with a band of ±8 % is undecided; a level with one
    run gives no error; and the verdict table gets one row per orbit seen at two levels."""
    from comparisons.study.verdict import mean_rows, mean_verdict
    a, b = (1.0, 0.01, 5), (1.01, 0.01, 5)
    w = welch(a, b)
    assert mean_verdict([a, b], [2, 3]) == (f"level 2 (so level 3 too): changes ≤ "
                                            f"{100 * (0.01 + w['t95'] * w['se']) / 1.01:.2g} % incl. t·σ")
    assert mean_verdict([(1.0, 0.05, 6), (1.2, 0.05, 4)], [2, 3]).startswith("not by level 3: last change 17 % (p ")
    assert mean_verdict([(1.0, 0.05, 3), (1.01, 0.05, 3)], [2, 3]).startswith("undecided: last change 0.99 % ± ")
    assert mean_verdict([(1.0, None, 1), (1.01, 0.05, 3)], [2, 3]) == "undecided: last change 0.99 %, one run at a level"
    assert mean_verdict([None, (1.0, 0.1, 3)], [2, 3]) == "–"
    # three levels: within 5 % only from the level after which every change is
    assert mean_verdict([(0.8, 0.01, 4), (1.0, 0.01, 4), (1.005, 0.01, 4)], [2, 3, 4]).startswith("level 3 (so level 4 too)")
    # within 5 % from level 2 over two changes: the band printed is the larger (the first), not the last
    m = [(1.0, 0.002, 4), (1.02, 0.002, 4), (1.021, 0.002, 4)]
    w1 = welch(m[0], m[1])
    assert mean_verdict(m, [2, 3, 4]) == (f"level 2 (so level 4 too): changes ≤ "
                                          f"{100 * (0.02 + w1['t95'] * w1['se']) / 1.021:.2g} % incl. t·σ")
    spreads = run_to_run(_records(_runs(2, [1.0, 1.02, 1.01]) + _runs(3, [0.5, 0.51, 1.0, 1.02])), min_runs=2)
    rows = mean_rows(spreads)
    assert [(r[0].split(": ")[-1], r[1], r[2]) for r in rows] == [("repeats' means, orbit A", [2, 3], "means of 3/2 runs")]
    # the same mean at both levels, but with two runs at level 3 (ν ≈ 2) the band is ±5.9 %
    assert rows[0][3][0] == "undecided: last change 0 % ± 5.9 % (t·σ)"
    plain = mean_rows(run_to_run(_records(_runs(2, [1.0, 1.02]) + _runs(3, [1.01, 1.0])), min_runs=2))
    assert [r[0].split(": ")[-1] for r in plain] == ["repeats' means"]


def test_the_repeats_figure_is_drawn_per_group_and_an_interrupted_save_keeps_the_old_one(tmp_path, monkeypatch):
    from matplotlib.figure import Figure
    from comparisons.plots.save import save_figure
    from comparisons.study.plots import plot_repeats
    spreads = run_to_run(_records(_runs(2, [1.0, 1.02, 1.01]) + _runs(3, [0.5, 0.51, 1.0, 1.02])), min_runs=2)
    paths = plot_repeats(spreads, str(tmp_path / "repeats"))
    assert [p[-3:] for p in paths] == ["png", "pdf"] and all((tmp_path / p).stat().st_size > 1000 for p in paths)
    assert plot_repeats({}, str(tmp_path / "none")) is None and not (tmp_path / "none.png").exists()
    # save_figure writes a temporary file and renames it: a save that fails leaves the old figure
    before = (tmp_path / "repeats.png").read_bytes()

    def broken(self, fname, **kw):
        open(fname, "wb").write(b"partial")
        raise KeyboardInterrupt
    monkeypatch.setattr(Figure, "savefig", broken)
    with pytest.raises(KeyboardInterrupt):
        save_figure(Figure(), str(tmp_path / "repeats"))
    assert (tmp_path / "repeats.png").read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["repeats.pdf", "repeats.png"]


def test_a_mean_is_known_no_better_than_its_runs_own_errors():
    """mean_sample: two runs 0.004 apart with own errors 0.018 and 0.019 (the energy scheme's lower
    level-3 orbit, a start and its mirror image) give s = rms(0.018, 0.019), not their s.d.
    0.0028; runs that scatter more than their errors keep their s.d.; one run keeps its own error."""
    from comparisons.study.orbits import mean_sample
    m, s, n = mean_sample([1.1881, 1.1918], [0.018, 0.019])
    assert (m, n) == (pytest.approx(1.18995), 2) and s == pytest.approx(np.sqrt((0.018 ** 2 + 0.019 ** 2) / 2))
    assert mean_sample([1.0, 1.2, 0.8], [0.01] * 3)[1] == pytest.approx(0.2)
    assert mean_sample([1.0], [0.05]) == (1.0, 0.05, 1)
    assert mean_sample([1.0, 1.2], None)[1] == pytest.approx(np.std([1.0, 1.2], ddof=1))
    assert mean_sample([1.0], None) == (1.0, None, 1)
