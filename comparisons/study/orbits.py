"""Which long-time orbit each repeat reached (issue 19): where runs of one start at one level fall
apart into separate orbits (the energy scheme's C = 50 at level 3: C_eff 1.19 and 1.19 against 1.56
and 1.60, each run's own error 0.02–0.17), a mean over all of them mixes orbits, and its change with
the mesh says nothing about either. This module splits a level's repeats into orbits by a fixed
rule (a conventional 3σ, written down after the two level-3 orbits had been seen by eye; the report
gives, per level, the gaps that split and the largest that did not, so that how far the split depends
on the threshold can be read), matches the orbits of successive levels, and gives each orbit's sample.

    split_orbits(values, ses)            index groups of one level's runs, one per orbit (the gap rule)
    mean_sample(xs, ses)                 (mean, s, n) of runs: s the larger of their scatter and own errors
    orbit_samples(entry)                 per orbit: its runs' indices, cases and (mean, s, n) per quantity
    orbit_chains(levels)                 the orbits of successive levels (or schemes) matched one to one

The gap rule: sort the runs by C_eff; two neighbours i, j belong to different orbits when

    |C_j − C_i| > Z_SPLIT · √(σ_i² + σ_j²)           σ each run's own (sub-window) standard error

with Z_SPLIT = 3: two runs of one orbit, each off its value by its own error, are that far apart
with probability 0.27 % (normal errors), so a split is not a run's noise. Runs whose neighbour gaps
are all smaller form one orbit. The rule uses C_eff alone (the headline quantity; the other
quantities follow its split). Matching: at each level the pair of orbits (one per level) with the
closest mean C_eff is matched first, then the next among the rest; an orbit left over starts a new
chain (an orbit found at that level only). Pure functions of findings.run_to_run's entries.
"""
import math
import statistics

Z_SPLIT = 3.0            # neighbours farther apart than this many combined own errors: two orbits


def mean_sample(xs, ses=None):
    """(mean, s, n) of the runs' values xs, s the larger of their sample s.d. and the rms of their
    own standard errors ses (where every run has one): the mean of n runs is known no better than
    their own window noise allows, s/√n, even where they scatter less (runs that follow nearly the
    same trajectory, e.g. a start and its mirror image, are not independent); s None for one run
    without an own error."""
    n = len(xs)
    own = math.sqrt(statistics.fmean([e * e for e in ses])) if ses and None not in ses and n else None
    sd = statistics.stdev(xs) if n >= 2 else None
    s = max(v for v in (sd, own) if v is not None) if (sd is not None or own is not None) else None
    return statistics.fmean(xs), s, n


def split_orbits(values, ses, z=Z_SPLIT):
    """Index groups (lists into values, each sorted by value; groups in increasing value) of runs
    of one level that reached one orbit, by the gap rule above: values the runs' C_eff, ses their
    own standard errors (None or non-positive: the gap to that run is never a split)."""
    if len(values) != len(ses):
        raise ValueError(f"values and ses must have one entry per run: {len(values)} against {len(ses)}")
    order = sorted(range(len(values)), key=lambda i: values[i])
    groups = []
    for i in order:
        if groups:
            j = groups[-1][-1]
            se = [s for s in (ses[i], ses[j]) if s is not None and s > 0]
            if len(se) == 2 and abs(values[i] - values[j]) > z * math.hypot(*se):
                groups.append([i])
                continue
            groups[-1].append(i)
        else:
            groups.append([i])
    return groups


def orbit_samples(entry, keys=None, z=Z_SPLIT):
    """The orbits of one level's repeats (a findings.run_to_run entry with "values_by_key" and
    "se_by_key"): [{"runs": indices, "cases": names, "stats": {key: mean_sample's (mean, s, n)},
    "values": {key: [values]}}] in increasing mean C_eff. keys: the quantities (default
    all the entry has)."""
    vals, ses = entry["values_by_key"], entry.get("se_by_key") or {}
    cv = vals["C_eff"]
    groups = split_orbits(cv, ses.get("C_eff") or [None] * len(cv), z)
    out = []
    for g in groups:
        stats_, values = {}, {}
        for k in (keys or vals):
            if k not in vals:
                continue
            xs = [vals[k][i] for i in g]
            values[k] = xs
            stats_[k] = mean_sample(xs, [(ses.get(k) or [None] * len(cv))[i] for i in g])
        out.append({"runs": g, "cases": [entry["cases"][i] for i in g], "stats": stats_, "values": values})
    return out


def orbit_chains(levels):
    """Orbits of successive levels matched one to one: levels [(level, [orbit])] in increasing level
    (orbit as orbit_samples gives it; any labels in place of levels, e.g. two bending schemes at one
    level). Returns chains [{level: orbit}], by their first level and then their mean C_eff
    there: at each level the closest pair (mean C_eff) of a chain present at the level
    before and an orbit of this level is joined first, then the closest among the rest; orbits left
    over start chains of their own."""
    chains, prev = [], None
    mean = lambda o: o["stats"]["C_eff"][0]                          # noqa: E731
    for lv, orbits in levels:
        open_ = [c for c in chains if prev in c]
        pairs = sorted(((abs(mean(c[prev]) - mean(o)), ci, oi) for ci, c in enumerate(open_)
                        for oi, o in enumerate(orbits)), key=lambda t: t[0])
        used_c, used_o = set(), set()
        for _, ci, oi in pairs:
            if ci not in used_c and oi not in used_o:
                open_[ci][lv] = orbits[oi]
                used_c.add(ci)
                used_o.add(oi)
        chains += [{lv: o} for oi, o in enumerate(orbits) if oi not in used_o]
        prev = lv
    rank = {lv: i for i, (lv, _) in enumerate(levels)}
    start = lambda c: min(c, key=rank.get)                            # noqa: E731
    return sorted(chains, key=lambda c: (rank[start(c)], c[start(c)]["stats"]["C_eff"][0]))
