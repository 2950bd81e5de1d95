"""The estimated cost of a study: γ̇t over its cases and the wall time it takes."""

COST_PER_UNIT = 1.0                     # s of wall time per γ̇t, implicit, level 2 (lead's estimate)


def estimate_cost(study, cost_per_unit=COST_PER_UNIT):
    """Cost of a study: γ̇t summed over cases (min: as written; max: with extension to t_max),
    and the wall-time estimate in seconds assuming cost_per_unit s per γ̇t at level 2, scaled
    by (nodes/162)² for other levels (the BIM's dense N² interactions). Returns a dict."""
    from bim_capsule.io.config import parse_config
    units = units_max = secs = secs_max = 0.0
    for c in study.cases:
        cfg = parse_config(c.config)
        n = 10 * 4 ** cfg.capsule.level + 2
        f = (n / 162.0) ** 2
        t = cfg.run.t_end
        tm = max(t, study.analysis.t_max or t) if study.analysis.extend_by else t
        units += t
        units_max += tm
        secs += t * f * cost_per_unit
        secs_max += tm * f * cost_per_unit
    return {"cases": len(study.cases), "time_units": units, "time_units_max": units_max,
            "seconds": secs, "seconds_max": secs_max}
