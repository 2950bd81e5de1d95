"""The estimated cost of a study: γ̇t over its cases and the wall time it takes, from a fixed rate
or from the rate its finished runs measured."""
import os

# s of wall time per γ̇t, implicit, level 2, one case per core (measured in session 8 on the 2-core
# machine, rtol 1e-4, near-field plan reused: 0.12–0.17 s at Skalak C = 1, ≈ 0.35 s at C = 50;
# about 1.9× that with the plan rebuilt at every evaluation, the default of `capsule run`)
COST_PER_UNIT = 0.25
# cost of a γ̇t relative to level 2, measured on the ladder study's runs (2026-12-20 … 12-24, one
# case per core, rtol 1e-4, plan reused; results/ladder/CASE/case.json histories): level 3 / level 2
# wall time per γ̇t 4.5–18 over its 7 pairs of cases (median 5.7; C = 1 Meyer 3.40 / 0.426 s = 8.0,
# the energy scheme's C = 1 18); level 4: C1-L4-meyer 63–164 s per γ̇t (22–57 γ̇t per hour) against
# 0.43 s at level 2, 150–390× (session 8's short windows from rest gave 22× and 560×); other levels:
# (nodes/162)², the dense N² sums
LEVEL_FACTOR = {2: 1.0, 3: 7.0, 4: 300.0}


def _level_factor(level):
    """Cost of a γ̇t at `level` relative to level 2 (LEVEL_FACTOR, else (nodes/162)²)."""
    return LEVEL_FACTOR.get(int(level), ((10 * 4 ** level + 2) / 162.0) ** 2)


def estimate_cost(study, cost_per_unit=COST_PER_UNIT):
    """Cost of a study: γ̇t summed over cases (min: as written; max: with extension to t_max),
    and the wall-time estimate in seconds assuming cost_per_unit s per γ̇t at level 2, scaled
    by _level_factor for other levels. Returns a dict."""
    units = units_max = secs = secs_max = 0.0
    for c in study.cases:
        cfg = c.run_config
        f = _level_factor(cfg.capsule.level)
        t = cfg.run.t_end
        tm = max(t, study.analysis.t_max or t) if study.analysis.extend_by else t
        units += t
        units_max += tm
        secs += t * f * cost_per_unit
        secs_max += tm * f * cost_per_unit
    return {"cases": len(study.cases), "time_units": units, "time_units_max": units_max,
            "seconds": secs, "seconds_max": secs_max}


def measured_rate(study, results_dir):
    """What the study's runs so far cost, from each case.json's history: {"wall_s": wall time of all
    recorded runs (s), "units": the γ̇t they covered, weighted to level 2 by _level_factor,
    "per_unit": wall_s / units (s per level-2 γ̇t) or None when nothing has run, "units_left": the
    level-2-weighted γ̇t still to run up to each case's t_end (extensions not counted)}.
    A run killed or interrupted before it recorded its history counts as run as far as its
    trajectory reaches (units_left), its wall time as unknown (not in wall_s, units)."""
    from .state import read_json, stored_run
    wall = units = left = 0.0
    for c in study.cases:
        cfg = c.run_config
        info = read_json(os.path.join(results_dir, study.name, c.name, "case.json")) or {}
        f = _level_factor(cfg.capsule.level)
        t_done = 0.0
        for h in info.get("history") or []:
            if h.get("t_to") is None or h.get("t_from") is None:
                continue
            t_done = max(t_done, h["t_to"])
            if h.get("wall_s"):
                wall += h["wall_s"]
                units += (h["t_to"] - h["t_from"]) * f
        if not info.get("history"):
            run = stored_run(os.path.join(results_dir, study.name, c.name))
            t_done = run["t_last"] if run else 0.0
        left += max(0.0, cfg.run.t_end - t_done) * f
    return {"wall_s": wall, "units": units, "per_unit": wall / units if units > 0 else None,
            "units_left": left}
