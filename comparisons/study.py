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
resume=True): a finished case is skipped, a killed or shortened one continued, never recomputed.
Then comparisons.analysis_cli.analyze_run writes CASE/analysis.json (plus the case's r_p, K, Ca,
alpha, beta, level, C, the orbit type and the convergence of C_eff over successive blocks of the
window) and CASE/figures/; the study writes NAME/figures/ (C_eff and ℓ_eff maps, convergence,
overview), NAME/study.json and NAME/report.md, whose numbers all come from the analysis files.

Units: time 1/γ̇, lengths c, angles radians (the files also accept alpha_deg/beta_deg).

This module imports only the standard library at load time (numpy, numba and the solver are
imported inside the functions), so that a worker process can limit its threads before numpy
and numba start theirs.
"""
from dataclasses import asdict, dataclass, field
import datetime as _dt
import fnmatch
import glob
import itertools
import json
import math
import os
import re
import shutil
import socket
import sys
import time
import tomllib
import traceback

from bim_capsule.io.atomic import write_json_atomic, write_text_atomic

RUN_TABLES = ("capsule", "membrane", "initial", "run")
CASE_FIGURES = ("sphere", "pz_nz", "com", "theta_phi", "phi_jeffery")
# the ids of physics.md's study table, in its order, then the extra studies
STUDY_ORDER = ("jeffery-2", "jeffery-4.8", "straight-aligned", "straight-perturbed",
               "curved-early", "curved-long", "curved-fit", "sweep", "curved-fit-sensitivity")
RESERVED_NAMES = ("list", "report")
QUICK_T_END = 0.2                       # γ̇t of a --quick smoke test
QUICK_OUTPUT = (0.005, 0.05)            # its output_every, snapshot_every (fixed: a quick run may grow)
QUICK_RESULTS = "results-quick"
COST_PER_UNIT = 1.0                     # s of wall time per γ̇t, implicit, level 2 (lead's estimate)
ORBIT_TUMBLING_CB = 0.95                # C_b = C/(1 + C) at or above: tumbling
ORBIT_LOGROLL_CB = 0.05                 # at or below: log-rolling
DRIFT_SIGNIFICANT = 0.01                # |v| · window length (units c) above this: a drift
TREND_SIGNIFICANT = 0.02                # change of C_b per period over the window above this: drifting
_NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._+-]*$")
_TEMPLATE_RE = re.compile(r"\{([A-Za-z_]+)\.([A-Za-z_]+)\}")
_ANGLE_ALIASES = {"alpha": "alpha_deg", "alpha_deg": "alpha", "beta": "beta_deg", "beta_deg": "beta"}
_STATE_FILES = ("analysis.json", "case.json", "config.toml")


class StudyError(ValueError):
    """A study file, a case selection or an override is invalid (the message names the key)."""


# ====================================================================== schema

@dataclass(frozen=True)
class AnalysisSpec:
    """How each case is analysed (times in γ̇t).

    window       : (t0, t1) absolute window, or None
    window_start : window from t0 to the end of the run, or None
    window_last  : the last L of the run, or None  (at most one of the three; none: whole run)
    bins         : φ bins of θ̄(φ) over [0, 2π)
    blocks       : successive equal blocks of the window over which C_eff, ℓ_eff are re-fitted
    tol          : convergence: the last two blocks' C_eff (and ℓ_eff) agree within this fraction
    extend_by    : when not converged, continue the run by this much (0: never)
    t_max        : ... up to this final time
    """
    window: tuple = None
    window_start: float = None
    window_last: float = None
    bins: int = 72
    blocks: int = 4
    tol: float = 0.05
    extend_by: float = 0.0
    t_max: float = None

    def __post_init__(self):
        given = [k for k in ("window", "window_start", "window_last") if getattr(self, k) is not None]
        if len(given) > 1:
            raise StudyError(f"[analysis]: give at most one of window, window_start, window_last "
                             f"(got {', '.join(given)})")
        if self.window is not None:
            w = self.window
            if not (len(w) == 2 and all(_is_num(v) for v in w) and 0 <= w[0] < w[1]):
                raise StudyError(f"[analysis].window must be [t0, t1] with 0 <= t0 < t1, got {list(w)!r}")
            object.__setattr__(self, "window", (float(w[0]), float(w[1])))
        for k, lo_open in (("window_start", False), ("window_last", True), ("extend_by", False),
                           ("t_max", True)):
            v = getattr(self, k)
            if v is None:
                continue
            if not _is_num(v) or not math.isfinite(v) or (v <= 0 if lo_open else v < 0):
                raise StudyError(f"[analysis].{k} must be a number {'> 0' if lo_open else '>= 0'} "
                                 f"(γ̇t), got {v!r}")
            object.__setattr__(self, k, float(v))
        if not (isinstance(self.bins, int) and not isinstance(self.bins, bool) and 4 <= self.bins <= 10000):
            raise StudyError(f"[analysis].bins must be an integer in [4, 10000], got {self.bins!r}")
        if not (isinstance(self.blocks, int) and not isinstance(self.blocks, bool) and 1 <= self.blocks <= 50):
            raise StudyError(f"[analysis].blocks must be an integer in [1, 50], got {self.blocks!r}")
        if not (_is_num(self.tol) and 0 < self.tol < 1):
            raise StudyError(f"[analysis].tol must be a number in (0, 1), got {self.tol!r}")
        if self.extend_by and self.window is not None:
            raise StudyError("[analysis].extend_by needs window_start or window_last (an absolute "
                             "window does not move when the run is extended)")
        if self.extend_by and self.t_max is None:
            raise StudyError("[analysis].extend_by needs t_max (the longest run, γ̇t)")

    def window_for(self, t_first, t_last, t_end_run, t_end_ref):
        """The analysis window (t0, t1) of a run whose data span [t_first, t_last].

        t_end_run : the t_end the case was run to; t_end_ref : the study's t_end for the case.
        A shortened run (t_end_run < t_end_ref: --quick, --set run.t_end) scales the study's
        window by t_end_run/t_end_ref. Returns (window or None for the whole run, note).
        """
        scale = t_end_run / t_end_ref if t_end_run < t_end_ref else 1.0
        notes = [f"window scaled by {scale:.4g} for a run shortened to γ̇t = {t_end_run:g}"] \
            if scale != 1.0 else []
        if self.window is not None:
            w = (self.window[0] * scale, self.window[1] * scale)
        elif self.window_start is not None:
            w = (self.window_start * scale, t_last)
        elif self.window_last is not None:
            w = (max(t_first, t_last - self.window_last * scale), t_last)
        else:
            return None, "; ".join(notes)
        if w[0] >= t_last:
            notes.append(f"the run's data end at γ̇t = {t_last:g}, before the window's start "
                         f"{w[0]:g}: whole run analysed")
            return None, "; ".join(notes)
        if w[1] > t_last:
            notes.append(f"window end {w[1]:g} clipped to the data's end {t_last:g}")
        return (max(w[0], t_first), min(w[1], t_last)), "; ".join(notes)

    def describe(self):
        """The window as text (γ̇t)."""
        if self.window is not None:
            return f"[{self.window[0]:g}, {self.window[1]:g}]"
        if self.window_start is not None:
            return f"[{self.window_start:g}, end]"
        if self.window_last is not None:
            return f"last {self.window_last:g}"
        return "whole run"


@dataclass(frozen=True)
class ReportSpec:
    """What the study's report shows.

    figures   : names of the per-case figures embedded (CASE_FIGURES)
    map       : two "table.key" axes (e.g. ("membrane.Ca", "capsule.K")): C_eff and ℓ_eff
                plotted against each, grouped by the other
    reference : a case name; the report adds a table of each case's change of C_eff, ℓ_eff
    overview  : draw θ(t), y_cm(t), z_cm(t) of all cases together (default: when 2 … 8 cases)
    """
    figures: tuple = ("sphere", "theta_phi")
    map: tuple = None
    reference: str = None
    overview: bool = None

    def __post_init__(self):
        bad = [f for f in self.figures if f not in CASE_FIGURES]
        if bad:
            raise StudyError(f"[report].figures: unknown {bad}; allowed: {list(CASE_FIGURES)}")
        object.__setattr__(self, "figures", tuple(self.figures))
        if self.map is not None:
            if len(self.map) != 2 or len(set(self.map)) != 2:
                raise StudyError(f"[report].map must name two different \"table.key\" axes, got {self.map!r}")
            for k in self.map:
                _split_key(k, "[report].map")
            object.__setattr__(self, "map", tuple(self.map))


@dataclass(frozen=True)
class Case:
    """One run of a study: its name (folder), label, overrides of [base] and resolved config.

    overrides : {"table.key": value} from the study file (the grid's values included)
    config    : the validated raw run configuration (tables capsule, membrane, initial, run)
    """
    name: str
    label: str
    overrides: dict
    config: dict


@dataclass(frozen=True)
class Study:
    """A validated study file."""
    name: str
    title: str
    description: str
    reproduces: str
    notes: str
    path: str
    base: dict
    analysis: AnalysisSpec
    report: ReportSpec
    cases: tuple = field(default_factory=tuple)

    def case(self, name):
        """The case called name (StudyError when there is none)."""
        for c in self.cases:
            if c.name == name:
                return c
        raise StudyError(f"study {self.name!r} has no case {name!r}; cases: {[c.name for c in self.cases]}")


# ====================================================================== validation helpers

def _is_num(v):
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _split_key(key, where):
    if not isinstance(key, str) or key.count(".") != 1:
        raise StudyError(f"{where}: override keys are \"table.key\" (tables {list(RUN_TABLES)}), got {key!r}")
    table, k = key.split(".")
    if table not in RUN_TABLES:
        raise StudyError(f"{where}: unknown table {table!r} in {key!r}; allowed: {list(RUN_TABLES)}")
    return table, k


def _check_keys(tab, allowed, where):
    if not isinstance(tab, dict):
        raise StudyError(f"{where} must be a table")
    bad = sorted(set(tab) - set(allowed))
    if bad:
        raise StudyError(f"{where}: unknown key{'s' if len(bad) > 1 else ''} {', '.join(bad)}; "
                         f"allowed: {', '.join(allowed)}")


def _string(tab, key, where, required=False, default=""):
    if key not in tab:
        if required:
            raise StudyError(f"{where}.{key} is required")
        return default
    if not isinstance(tab[key], str):
        raise StudyError(f"{where}.{key} must be a string, got {tab[key]!r}")
    return tab[key]


def _check_name(name, where):
    if not isinstance(name, str) or not _NAME_RE.match(name):
        raise StudyError(f"{where}: a name is letters, digits and . _ + - (not starting with "
                         f"a punctuation mark), got {name!r}")
    return name


def set_override(raw, key, value):
    """A copy of the raw run configuration with "table.key" set to value (pure).

    Setting an angle in one unit drops it in the other (initial.alpha vs initial.alpha_deg).
    """
    table, k = _split_key(key, "override")
    out = {t: dict(b) for t, b in raw.items()}
    tab = out.setdefault(table, {})
    if table == "initial" and k in _ANGLE_ALIASES:
        tab.pop(_ANGLE_ALIASES[k], None)
    tab[k] = value
    return out


def resolve_config(base, overrides=None, sets=None):
    """The raw run configuration of a case: [base] ← the case's overrides ← --set overrides."""
    raw = {t: dict(base.get(t, {})) for t in base}
    for src in (overrides or {}, sets or {}):
        for key, value in src.items():
            raw = set_override(raw, key, value)
    return raw


def validate_config(raw, where):
    """parse_config(raw) with the error prefixed by where; returns the RunConfig."""
    from bim_capsule.io.config import parse_config
    try:
        return parse_config(raw)
    except (ValueError, TypeError) as e:
        raise StudyError(f"{where}: {e}") from None


def parse_sets(items):
    """Command-line overrides ["table.key=value", ...] → {"table.key": value} (TOML values)."""
    from bim_capsule.io.config import apply_sets
    try:
        nested = apply_sets({}, items or ())
    except ValueError as e:
        raise StudyError(str(e)) from None
    out = {}
    for item in items or ():
        table, key = item.split("=", 1)[0].strip().split(".", 1)
        _split_key(f"{table}.{key}", "--set")
        out[f"{table}.{key}"] = nested[table][key]
    return out


def _template_name(template, values, where):
    def sub(m):
        key = f"{m.group(1)}.{m.group(2)}"
        if key not in values:
            raise StudyError(f"{where}.name: {{{key}}} is neither an axis nor a set key")
        v = values[key]
        return format(v, "g") if _is_num(v) else str(v)
    return _TEMPLATE_RE.sub(sub, template)


def expand_grid(grid, where):
    """Cases of one [[grids]] entry: the product of its axes, in their order.

    Returns [(name, label, overrides)], overrides = grid.set ∪ this point's axis values.
    """
    _check_keys(grid, ("name", "label", "axes", "set"), where)
    template = _string(grid, "name", where, required=True)
    label = _string(grid, "label", where)
    axes = grid.get("axes")
    if not isinstance(axes, dict) or not axes:
        raise StudyError(f"{where}.axes must be a non-empty table of \"table.key\" = [values]")
    fixed = grid.get("set", {})
    _check_keys(fixed, list(fixed), f"{where}.set")
    for k in list(axes) + list(fixed):
        _split_key(k, where)
    for k, vals in axes.items():
        if not isinstance(vals, list) or not vals:
            raise StudyError(f"{where}.axes.\"{k}\" must be a non-empty list, got {vals!r}")
        if len(set(map(repr, vals))) != len(vals):
            raise StudyError(f"{where}.axes.\"{k}\" repeats a value: {vals!r}")
    both = sorted(set(axes) & set(fixed))
    if both:
        raise StudyError(f"{where}: {both} given both in axes and in set")
    out = []
    for point in itertools.product(*axes.values()):
        ov = dict(fixed)
        ov.update(zip(axes.keys(), point))
        out.append((_template_name(template, ov, where), label, ov))
    return out


def parse_study(raw, path="<study>", name_hint=None):
    """Validate a study dictionary (the TOML) and build the Study with its expanded cases.

    Every case's run configuration is validated (bim_capsule.io.config.parse_config); errors
    are StudyError naming the file, the table and the key.
    """
    src = os.path.basename(path)
    _check_keys(raw, ("study", "base", "analysis", "report", "cases", "grids"), src)
    st = raw.get("study")
    if not isinstance(st, dict):
        raise StudyError(f"{src}: the [study] table is required (name, title, description, reproduces)")
    _check_keys(st, ("name", "title", "description", "reproduces", "notes"), f"{src}: [study]")
    name = _check_name(_string(st, "name", f"{src}: [study]", required=True), f"{src}: [study].name")
    if name in RESERVED_NAMES:
        raise StudyError(f"{src}: [study].name {name!r} is reserved (a subcommand)")
    if name_hint is not None and name != name_hint:
        raise StudyError(f"{src}: [study].name {name!r} must equal the file's name {name_hint!r}")
    base = raw.get("base", {})
    _check_keys(base, RUN_TABLES, f"{src}: [base]")
    for t, body in base.items():
        if not isinstance(body, dict):
            raise StudyError(f"{src}: [base.{t}] must be a table")
    an = raw.get("analysis", {})
    _check_keys(an, [f for f in AnalysisSpec.__dataclass_fields__], f"{src}: [analysis]")
    try:
        analysis = AnalysisSpec(**an)
    except StudyError as e:
        raise StudyError(f"{src}: {e}") from None
    rep = dict(raw.get("report", {}))
    _check_keys(rep, [f for f in ReportSpec.__dataclass_fields__], f"{src}: [report]")
    if "figures" in rep and not (isinstance(rep["figures"], list) and all(isinstance(f, str) for f in rep["figures"])):
        raise StudyError(f"{src}: [report].figures must be a list of names, got {rep['figures']!r}")
    if "reference" in rep and not isinstance(rep["reference"], str):
        raise StudyError(f"{src}: [report].reference must be a case name, got {rep['reference']!r}")
    if "overview" in rep and not isinstance(rep["overview"], bool):
        raise StudyError(f"{src}: [report].overview must be true or false, got {rep['overview']!r}")
    try:
        report = ReportSpec(**rep)
    except (StudyError, TypeError) as e:
        raise StudyError(f"{src}: {e}") from None

    specs = []
    cases_raw = raw.get("cases", [])
    if not isinstance(cases_raw, list):
        raise StudyError(f"{src}: cases must be an array of tables ([[cases]])")
    for i, c in enumerate(cases_raw):
        where = f"{src}: cases[{i}]"
        _check_keys(c, ("name", "label", "set"), where)
        cname = _string(c, "name", where, required=True)
        ov = c.get("set", {})
        if not isinstance(ov, dict):
            raise StudyError(f"{where}.set must be a table of \"table.key\" = value")
        for k in ov:
            _split_key(k, f"{where}.set")
        specs.append((cname, _string(c, "label", where), dict(ov), where))
    grids_raw = raw.get("grids", [])
    if not isinstance(grids_raw, list):
        raise StudyError(f"{src}: grids must be an array of tables ([[grids]])")
    for i, g in enumerate(grids_raw):
        where = f"{src}: grids[{i}]"
        specs += [(n, lab, ov, where) for n, lab, ov in expand_grid(g, where)]
    if not specs:
        specs = [("main", "", {}, f"{src}: [base]")]

    cases, seen = [], {}
    for cname, label, ov, where in specs:
        _check_name(cname, f"{where}.name")
        if cname in seen:
            raise StudyError(f"{where}: case name {cname!r} repeats {seen[cname]}")
        seen[cname] = where
        for k, v in ov.items():
            if not isinstance(v, (str, int, float, bool)):
                raise StudyError(f"{where}: override {k} must be a number, string or boolean, got {v!r}")
        cfg = resolve_config(base, ov)
        validate_config(cfg, f"{where} ({cname!r})")
        cases.append(Case(name=cname, label=label, overrides=ov, config=cfg))
    if report.reference is not None and report.reference not in seen:
        raise StudyError(f"{src}: [report].reference {report.reference!r} is not a case; "
                         f"cases: {list(seen)}")
    return Study(name=name, title=_string(st, "title", "[study]") or name,
                 description=_string(st, "description", "[study]"),
                 reproduces=_string(st, "reproduces", "[study]"),
                 notes=_string(st, "notes", "[study]"), path=os.path.abspath(path) if path != "<study>" else path,
                 base=base, analysis=analysis, report=report, cases=tuple(cases))


def default_studies_dir():
    """./studies when it exists, else the studies/ folder of this checkout (None if neither)."""
    if os.path.isdir("studies"):
        return os.path.abspath("studies")
    here = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "studies")
    return here if os.path.isdir(here) else None


def study_path(name_or_path, studies_dir=None):
    """The file of a study given by id (studies_dir/ID.toml) or by path to a .toml file."""
    if name_or_path.endswith(".toml") or os.sep in name_or_path:
        if not os.path.isfile(name_or_path):
            raise StudyError(f"no study file {name_or_path!r}")
        return name_or_path
    d = studies_dir or default_studies_dir()
    p = os.path.join(d, f"{name_or_path}.toml") if d else None
    if not p or not os.path.isfile(p):
        known = list_study_ids(d) if d else []
        raise StudyError(f"unknown study {name_or_path!r}" + (f" in {d}" if d else "")
                         + (f"; known: {', '.join(known)}" if known else ""))
    return p


def load_study(name_or_path, studies_dir=None):
    """Read and validate a study (by id or by path). Raises StudyError on any problem."""
    path = study_path(name_or_path, studies_dir)
    try:
        with open(path, "rb") as fh:
            raw = tomllib.load(fh)
    except tomllib.TOMLDecodeError as e:
        raise StudyError(f"{os.path.basename(path)}: not valid TOML: {e}") from None
    return parse_study(raw, path, name_hint=os.path.splitext(os.path.basename(path))[0])


def list_study_ids(studies_dir):
    """Study ids of a folder: physics.md's table order first, then the others alphabetically."""
    ids = [os.path.splitext(os.path.basename(p))[0] for p in glob.glob(os.path.join(studies_dir, "*.toml"))]
    rank = {s: i for i, s in enumerate(STUDY_ORDER)}
    return sorted(ids, key=lambda s: (rank.get(s, len(rank)), s))


def select_cases(study, patterns=None):
    """The study's cases whose names match any of the patterns (fnmatch; None: all)."""
    if not patterns:
        return list(study.cases)
    out, names = [], [c.name for c in study.cases]
    for pat in patterns:
        if not any(fnmatch.fnmatchcase(n, pat) for n in names):
            raise StudyError(f"--cases: {pat!r} matches no case of {study.name!r}; cases: {', '.join(names)}")
    for c in study.cases:
        if any(fnmatch.fnmatchcase(c.name, pat) for pat in patterns):
            out.append(c)
    return out


def quick_sets(t_end=QUICK_T_END):
    """Overrides of a --quick smoke test: level 1, t_end (γ̇t), dense enough outputs."""
    if not (_is_num(t_end) and 0 < t_end <= 100):
        raise StudyError(f"--quick: t_end must be in (0, 100] (γ̇t), got {t_end!r}")
    return {"capsule.level": 1, "run.t_end": float(t_end), "run.output_every": QUICK_OUTPUT[0],
            "run.snapshot_every": QUICK_OUTPUT[1]}


# ====================================================================== case state on disk

def _now():
    return _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")


def read_json(path):
    """JSON of path, or None when missing or unreadable."""
    try:
        with open(path) as fh:
            return json.load(fh)
    except (OSError, ValueError):
        return None


def stored_run(case_dir):
    """What a case folder holds: None, or {status, message, config (RunConfig), t_last, t_end}."""
    path = os.path.join(case_dir, "trajectory.h5")
    if not os.path.isfile(path):
        return None
    import h5py
    from bim_capsule.io.config import loads_config
    with h5py.File(path, "r") as f:
        attrs = {k: (v.decode() if isinstance(v, bytes) else v) for k, v in f.attrs.items()}
        t = f["t"]
        t_last = float(t[-1]) if len(t) else 0.0
    cfg = loads_config(attrs.get("config", ""))
    return {"status": attrs.get("status"), "message": attrs.get("message", ""), "config": cfg,
            "t_last": t_last, "t_end": cfg.run.t_end}


def config_difference(stored_cfg, cfg):
    """Keys "table.key" in which two RunConfigs differ, other than run.t_end/checkpoint_every."""
    from bim_capsule.io.config import config_to_dict
    a, b = config_to_dict(stored_cfg), config_to_dict(cfg)
    out = []
    for t in a:
        for k in sorted(set(a[t]) | set(b.get(t, {}))):
            if t == "run" and k in ("t_end", "checkpoint_every"):
                continue
            if a[t].get(k) != b.get(t, {}).get(k):
                out.append(f"{t}.{k}")
    return out


def plan_case(case_dir, cfg):
    """What running a case to cfg.run.t_end would do: (action, detail).

    action: "new" (nothing there), "resume" (a killed run: continue from its checkpoint),
    "extend" (a finished run with a smaller t_end: continue), "skip" (finished, long enough),
    "unstable" (it went unstable: kept, not retried), "conflict" (a run of another
    configuration: detail lists the keys).
    """
    st = stored_run(case_dir)
    if st is None:
        return "new", ""
    diff = config_difference(st["config"], cfg)
    if diff:
        return "conflict", (f"{case_dir} holds a run with another configuration (differs in "
                            f"{', '.join(diff)}); remove the folder or use --results/--runs elsewhere")
    if st["status"] == "unstable":
        return "unstable", st["message"]
    if st["status"] == "completed" and st["t_end"] >= cfg.run.t_end - 1e-9:
        return "skip", f"finished to γ̇t = {st['t_end']:g}"
    if st["status"] == "completed":
        return "extend", f"γ̇t {st['t_end']:g} → {cfg.run.t_end:g}"
    return "resume", f"from γ̇t ≈ {st['t_last']:g}"


def _pid_alive(pid):
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def acquire_lock(case_dir):
    """Mark a case as running (case_dir/.running); None on success, else who holds it.

    A lock of a process that no longer runs on this host is taken over; a lock written on
    another host is taken over too (with no way to check it, it is most likely stale).
    """
    os.makedirs(case_dir, exist_ok=True)
    path = os.path.join(case_dir, ".running")
    me = {"host": socket.gethostname(), "pid": os.getpid(), "since": _now()}
    held = read_json(path)
    if held and held.get("host") == me["host"] and held.get("pid") != me["pid"] \
            and _pid_alive(int(held.get("pid", -1))):
        return f"running in process {held['pid']} since {held.get('since')}"
    write_json_atomic(path, me)
    return None


def release_lock(case_dir):
    """Remove the case's running mark (when it is this process's)."""
    path = os.path.join(case_dir, ".running")
    held = read_json(path)
    if held and held.get("pid") == os.getpid() and held.get("host") == socket.gethostname():
        try:
            os.unlink(path)
        except OSError:
            pass


# ====================================================================== analysis of one case

def classify_orbit(s):
    """Orbit type from an analysis summary: tumbling / kayaking / log-rolling / undetermined.

    From the fitted C_b,eff = C_eff/(1 + C_eff) (C_b ≥ 0.95: tumbling, ≤ 0.05: log-rolling, else
    kayaking); without a fit, from the window's mean folded θ (≥ 80°: tumbling, ≤ 10°:
    log-rolling). Undetermined when the window holds less than one half-turn of φ (and θ is
    not near the vorticity axis).
    """
    th = s.get("theta_mean")
    if th is not None and th <= math.radians(10):
        return "log-rolling"
    if (s.get("n_half_turns") or 0) < 1 and (s.get("n_periods") or 0) < 1:
        return "undetermined"
    if s.get("fit_tumbling"):
        return "tumbling"
    cb = s.get("C_b_eff")
    if cb is not None and s.get("fit_success"):
        return "tumbling" if cb >= ORBIT_TUMBLING_CB else ("log-rolling" if cb <= ORBIT_LOGROLL_CB else "kayaking")
    if th is None:
        return "undetermined"
    return "tumbling" if th >= math.radians(80) else "kayaking"


def _rel_change(a, b):
    if a is None or b is None:
        return None
    scale = max(abs(a), abs(b))
    return 0.0 if scale == 0 else abs(a - b) / scale


def convergence(traj, window, blocks, tol, n_bins):
    """C_eff and ℓ_eff fitted over `blocks` successive equal parts of the window (γ̇t).

    Criterion: the last two blocks agree within tol (relative) in C_eff, and in ℓ_eff unless
    the orbit is near log-rolling (C_b < 0.05, where θ(φ) hardly depends on ℓ); two tumbling
    blocks (C_eff = ∞) agree. Returns a JSON-ready dict with the blocks and the verdict.
    """
    from . import orbits
    import numpy as np
    t = np.asarray(traj["t"], float)
    t0, t1 = window if window is not None else (float(t[0]), float(t[-1]))
    edges = np.linspace(t0, t1, blocks + 1)
    rows = []
    for a, b in zip(edges[:-1], edges[1:]):
        row = {"t0": float(a), "t1": float(b)}
        try:
            s = orbits.analyze(traj, window=(a, b), n_bins=n_bins)["summary"]
            row.update({k: s[k] for k in ("C_eff", "C_eff_err", "l_eff", "l_eff_err", "C_b_eff",
                                          "fit_tumbling", "fit_success", "n_periods")})
        except ValueError as e:
            row.update(C_eff=None, l_eff=None, C_b_eff=None, fit_tumbling=False,
                       fit_success=False, n_periods=0, error=str(e))
        rows.append(row)
    out = {"blocks": rows, "tol": tol, "criterion":
           f"last two of {blocks} successive blocks of the window agree within {tol:.0%} in C_eff "
           "(and ℓ_eff unless C_b < 0.05)", "rel_change_C": None, "rel_change_l": None}
    if blocks < 2:
        out.update(converged=None, verdict="not checked (blocks = 1)")
        return out
    p, q = rows[-2], rows[-1]
    if p["fit_tumbling"] and q["fit_tumbling"]:
        out.update(converged=True, verdict="converged: tumbling in both of the last two blocks")
        return out
    if not (p["fit_success"] and q["fit_success"]):
        out.update(converged=False, verdict="not converged: the fit failed in one of the last two blocks")
        return out
    dC, dl = _rel_change(p["C_eff"], q["C_eff"]), _rel_change(p["l_eff"], q["l_eff"])
    out.update(rel_change_C=dC, rel_change_l=dl)
    need_l = min(p["C_b_eff"] or 0, q["C_b_eff"] or 0) >= ORBIT_LOGROLL_CB
    ok = dC <= tol and (dl <= tol or not need_l)
    out.update(converged=bool(ok), verdict=("converged" if ok else "not converged")
               + f": ΔC_eff/C_eff = {dC:.3g}" + (f", Δℓ_eff/ℓ_eff = {dl:.3g}" if need_l else ""))
    return out


def _angles_stats(traj, window):
    from . import orbits
    import numpy as np
    t = np.asarray(traj["t"], float)
    m = orbits.window_mask(t, window)
    p = np.asarray(traj["p"], float)
    th = orbits.fold_theta(orbits.jeffery_angles(p)[0])[m]
    return {"theta_mean": float(th.mean()), "theta_min": float(th.min()), "theta_max": float(th.max()),
            "pz_abs_max": float(np.abs(p[m, 2]).max())}


def case_metadata(study_name, case_name, label, cfg):
    """The case's parameters recorded in analysis.json (angles in radians)."""
    c, m, r = cfg.capsule, cfg.membrane, cfg.run
    return {"study": study_name, "case": case_name, "label": label,
            "r_p": 1.0 if c.shape == "sphere" else float(c.r_p), "K": float(c.K), "Ca": float(cfg.Ca),
            "alpha": float(cfg.initial.alpha), "beta": float(cfg.initial.beta),
            "level": int(c.level), "C": float(m.C), "shape": c.shape, "law": m.law,
            "kappa_b": float(m.kappa_b), "scheme": r.scheme, "rtol": float(r.rtol),
            "atol": float(r.atol), "t_end": float(r.t_end)}


def analyze_case(case_dir, meta, spec: AnalysisSpec, t_end_ref, figures=True, extra=None):
    """Analyse a case folder: analysis.json = analyze_run's summary + metadata + convergence.

    meta: case_metadata(...); t_end_ref: the study's t_end of this case (window scaling).
    Returns the summary written.
    """
    from bim_capsule.io.trajectory import read_trajectory
    from .analysis_cli import analyze_run
    traj = read_trajectory(os.path.join(case_dir, "trajectory.h5"))
    t = traj["t"]
    window, note = spec.window_for(float(t[0]), float(t[-1]), meta["t_end"], t_end_ref)
    conv = convergence(traj, window, spec.blocks, spec.tol, spec.bins)
    s = analyze_run(case_dir, window=window, n_bins=spec.bins, figures=figures)
    s.update(meta)
    s.update(_angles_stats(traj, window))
    s["window_requested"] = spec.describe()
    s["window_note"] = note
    s["convergence"] = conv
    s["orbit_type"] = classify_orbit(s)
    s.update(extra or {})
    write_json_atomic(os.path.join(case_dir, "analysis.json"), s)
    return s


def _analysis_key(case_dir, spec, meta, figures):
    st = os.stat(os.path.join(case_dir, "trajectory.h5"))
    key = {"trajectory_mtime_ns": st.st_mtime_ns, "trajectory_size": st.st_size,
           "analysis": asdict(spec), "figures": bool(figures), "meta": meta}
    return json.loads(json.dumps(key))              # as it reads back from analysis.json


# ====================================================================== running one case

def _limit_threads(n):
    """Worker initialiser: n threads for BLAS, OpenMP and numba (before they are imported)."""
    for var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
        os.environ[var] = str(n)


def _mirror(src, dst):
    """Copy a case's small outputs (JSON, TOML, figures; not HDF5) from src to dst."""
    if os.path.abspath(src) == os.path.abspath(dst):
        return
    os.makedirs(dst, exist_ok=True)
    for f in _STATE_FILES:
        if os.path.isfile(os.path.join(src, f)):
            shutil.copy2(os.path.join(src, f), os.path.join(dst, f))
    fig = os.path.join(src, "figures")
    if os.path.isdir(fig):
        shutil.copytree(fig, os.path.join(dst, "figures"), dirs_exist_ok=True)


def run_case(spec):
    """Run, resume or extend one case, then analyse it (the worker's task; plain data in and out).

    spec: {"study", "case", "label", "config" (raw run configuration), "t_end_ref" (γ̇t),
           "run_dir" (trajectory.h5 lives here), "out_dir" (small outputs, may equal run_dir),
           "analysis" (AnalysisSpec fields), "extend" (bool), "figures" (bool),
           "reanalyze" (bool), "progress" (bool or None), "threads" (int or None)}
    Returns {"case", "status" (completed | unstable | error | conflict | locked), "action",
             "t_end", "wall_s" (simulation, this call), "message", "orbit_type", "converged"}.
    Never raises: an unexpected error comes back as status "error" with its traceback.
    """
    name, run_dir, out_dir = spec["case"], spec["run_dir"], spec["out_dir"]
    rec = {"case": name, "status": "error", "action": None, "t_end": None, "wall_s": 0.0,
           "message": "", "orbit_type": None, "converged": None}
    if spec.get("threads"):
        _limit_threads(spec["threads"])
        try:
            import numba
            numba.set_num_threads(min(spec["threads"], numba.config.NUMBA_NUM_THREADS))
        except Exception:
            pass
    held = acquire_lock(run_dir)
    if held:
        rec.update(status="locked", message=f"{run_dir}: {held}")
        return rec
    try:
        _run_case(spec, rec)
    except Exception as e:                      # report, don't kill the other cases
        rec.update(status="error", message=f"{type(e).__name__}: {e}\n{traceback.format_exc(limit=6)}")
    finally:
        release_lock(run_dir)
    return rec


def _run_case(spec, rec):
    from bim_capsule.dynamics.simulation import RunUnstable, simulate
    from bim_capsule.io.config import parse_config
    an = AnalysisSpec(**{k: (tuple(v) if k == "window" and v is not None else v)
                         for k, v in spec["analysis"].items()})
    run_dir, out_dir = spec["run_dir"], spec["out_dir"]
    cfg = parse_config(spec["config"])
    stored = stored_run(run_dir)
    if stored and stored["status"] in ("running", "completed") and stored["t_end"] > cfg.run.t_end:
        cfg = cfg.with_run(t_end=stored["t_end"])          # it was extended earlier: keep that
    case_json = os.path.join(run_dir, "case.json")
    info = read_json(case_json) or {"study": spec["study"], "case": spec["case"], "history": [],
                                    "wall_s_total": 0.0}
    status, actions = "completed", []

    def simulate_to(cfg, action):
        nonlocal status
        t_from = stored_run(run_dir)
        t_from = t_from["t_last"] if t_from else 0.0
        t0 = time.perf_counter()
        try:
            simulate(cfg, out_dir=run_dir, resume=True, progress=spec.get("progress"))
        except RunUnstable as e:
            status = "unstable"
            rec["message"] = str(e)
        wall = time.perf_counter() - t0
        rec["wall_s"] += wall
        info["history"].append({"action": action, "t_from": t_from, "t_to": cfg.run.t_end,
                                "wall_s": wall, "finished": _now(), "host": socket.gethostname(),
                                "status": status})
        info["wall_s_total"] = info.get("wall_s_total", 0.0) + wall
        info.update(status=status, t_end=cfg.run.t_end, label=spec.get("label", ""),
                    overrides=spec.get("overrides", {}), config=spec["config"])
        write_json_atomic(case_json, info)
        actions.append(action)

    action, detail = plan_case(run_dir, cfg)
    if action == "conflict":
        rec.update(status="conflict", action=action, message=detail)
        return
    if action in ("new", "resume", "extend"):
        simulate_to(cfg, action)
    elif action == "unstable":
        status = "unstable"
        rec["message"] = f"kept from an earlier call: {detail} (remove the folder to rerun)"
    figures = spec.get("figures", True)

    def meta_of(cfg):
        return case_metadata(spec["study"], spec["case"], spec.get("label", ""), cfg)

    old = read_json(os.path.join(run_dir, "analysis.json"))
    fresh = (old is not None and not spec.get("reanalyze")
             and old.get("study_analysis_key") == _analysis_key(run_dir, an, meta_of(cfg), figures))
    s = old if fresh else None
    # extend an unconverged run (resume continues it exactly) up to t_max
    if spec.get("extend") and an.extend_by and status == "completed":
        conv = (s or analyze_case(run_dir, meta_of(cfg), an, spec["t_end_ref"], figures=False))["convergence"]
        while conv.get("converged") is False and cfg.run.t_end < an.t_max - 1e-9 and status == "completed":
            cfg = cfg.with_run(t_end=min(cfg.run.t_end + an.extend_by, an.t_max))
            simulate_to(cfg, "extend (not converged)")
            s = None
            conv = analyze_case(run_dir, meta_of(cfg), an, spec["t_end_ref"], figures=False)["convergence"]
    if s is None:
        extra = {"wall_s_total": info.get("wall_s_total", 0.0), "case_status": status,
                 "study_analysis_key": _analysis_key(run_dir, an, meta_of(cfg), figures)}
        try:
            s = analyze_case(run_dir, meta_of(cfg), an, spec["t_end_ref"], figures=figures, extra=extra)
        except ValueError as e:
            if status != "unstable":
                raise
            s = {}                                  # too little data before it went unstable
            rec["message"] += f"; not analysed: {e}"
    _mirror(run_dir, out_dir)
    rec.update(status=status, action="+".join(actions) or action, t_end=cfg.run.t_end,
               orbit_type=s.get("orbit_type"), converged=s.get("convergence", {}).get("converged"),
               message=rec["message"] or detail)


# ====================================================================== running a study

def case_specs(study, cases, results_dir, runs_dir, sets, extend, figures, reanalyze, threads):
    """The worker specs (plain dicts) of the selected cases, with validated configurations."""
    out = []
    for c in cases:
        raw = resolve_config(c.config, None, sets)
        cfg = validate_config(raw, f"case {c.name!r} with --set/--quick")
        out.append({"study": study.name, "case": c.name, "label": c.label, "overrides": c.overrides,
                    "config": raw, "t_end_ref": float(validate_config(c.config, c.name).run.t_end),
                    "run_dir": os.path.abspath(os.path.join(runs_dir, study.name, c.name)),
                    "out_dir": os.path.abspath(os.path.join(results_dir, study.name, c.name)),
                    "analysis": asdict(study.analysis), "extend": extend, "figures": figures,
                    "reanalyze": reanalyze, "progress": None, "threads": threads,
                    "_cfg": cfg})
    return out


def plan_study(specs):
    """[(case, action, detail)] of what running the specs would do (nothing is run)."""
    from bim_capsule.io.config import parse_config
    return [(s["case"],) + plan_case(s["run_dir"], parse_config(s["config"])) for s in specs]


def _failed(spec, e):
    """The record of a case whose worker died (the process was killed, the pool broke)."""
    return {"case": spec["case"], "status": "error", "action": None, "t_end": None, "wall_s": 0.0,
            "message": f"worker failed: {type(e).__name__}: {e}", "orbit_type": None, "converged": None}


def _executor_local(specs, workers, on_done):
    if workers <= 1:
        for s in specs:
            on_done(run_case(dict(s, progress=None)))
        return
    import multiprocessing as mp
    from concurrent.futures import ProcessPoolExecutor, as_completed
    threads = specs[0]["threads"] if specs else 1
    ex = ProcessPoolExecutor(max_workers=workers, mp_context=mp.get_context("spawn"),
                             initializer=_limit_threads, initargs=(threads,))
    try:
        futs = {ex.submit(run_case, dict(s, progress=False)): s for s in specs}
        for f in as_completed(futs):
            try:
                rec = f.result()
            except Exception as e:                  # e.g. BrokenProcessPool: a worker was killed
                rec = _failed(futs[f], e)
            on_done(rec)
    except KeyboardInterrupt:
        ex.shutdown(wait=False, cancel_futures=True)
        raise
    ex.shutdown(wait=True)


def _executor_dask(specs, address, on_done, timeout=20.0):
    try:
        from dask.distributed import Client, as_completed
    except ImportError:
        raise StudyError("--scheduler needs dask.distributed (pip install \"dask[distributed]\")") from None
    try:
        client = Client(address, timeout=f"{timeout:g}s")
    except (OSError, TimeoutError, ValueError) as e:
        raise StudyError(f"--scheduler: cannot connect to {address!r}: {e}") from None
    try:
        futs = {client.submit(run_case, dict(s, progress=False), pure=False,
                              key=f"capsule-study-{s['study']}-{s['case']}-{os.getpid()}-{time.time_ns()}"): s
                for s in specs}
        try:
            for f in as_completed(list(futs)):
                try:
                    rec = f.result()
                except Exception as e:              # e.g. KilledWorker
                    rec = _failed(futs[f], e)
                on_done(rec)
        except KeyboardInterrupt:
            client.cancel(list(futs))
            raise
    finally:
        client.close()


def default_workers(n_cases):
    """Local worker processes when --workers is not given: min(2, cases, CPUs)."""
    return max(1, min(2, n_cases, os.cpu_count() or 1))


def run_study(study, results_dir="results", runs_dir=None, workers=None, scheduler=None,
              sets=None, case_patterns=None, extend=True, figures=True, reanalyze=False,
              progress=None, log=None, command=None, scheduler_timeout=20.0):
    """Run (resume, extend, skip) the selected cases of a study, analyse them, write the report.

    results_dir : results root; the study writes results_dir/NAME/{CASE/, figures/, study.json,
                  report.md}
    runs_dir    : where trajectory.h5 files live (default: results_dir); small outputs are
                  copied to results_dir
    workers     : local processes (default min(2, cases, CPUs)); ignored with scheduler
    scheduler   : address of a Dask distributed scheduler: cases become its tasks
                  (scheduler_timeout: seconds to wait for it)
    sets        : {"table.key": value} applied to every case (after the study's overrides)
    Returns {"records": [per-case records], "report": path, "exit": 0 | 3}.
    Raises StudyError for bad input and for cases whose folder holds another configuration.
    """
    from tqdm.auto import tqdm
    log = log or (lambda msg: print(msg, file=sys.stderr))
    runs_dir = runs_dir or results_dir
    cases = select_cases(study, case_patterns)
    workers = workers or default_workers(len(cases))
    if workers < 1:
        raise StudyError(f"--workers must be >= 1, got {workers}")
    threads = None if scheduler or workers <= 1 else max(1, (os.cpu_count() or 1) // workers)
    specs = case_specs(study, cases, results_dir, runs_dir, sets or {}, extend, figures,
                       reanalyze, threads)
    plan = plan_study(specs)
    conflicts = [d for _, a, d in plan if a == "conflict"]
    if conflicts:
        raise StudyError("\n".join(conflicts))
    counts = {}
    for _, a, _ in plan:
        counts[a] = counts.get(a, 0) + 1
    log(f"study {study.name}: {len(specs)} case(s): "
        + ", ".join(f"{n} {a}" for a, n in counts.items())
        + (f"; Dask scheduler {scheduler}" if scheduler else f"; {workers} local worker(s)"))
    for s in specs:
        s.pop("_cfg")
    records = []
    bar = tqdm(total=len(specs), unit="case", desc=study.name, disable=None if progress is None else not progress)

    def on_done(rec):
        records.append(rec)
        bar.set_postfix_str(f"{rec['case']}: {rec['status']}", refresh=False)
        bar.update(1)
        if rec["status"] not in ("completed",):
            bar.write(f"  {rec['case']}: {rec['status']}: {rec['message'].splitlines()[0] if rec['message'] else ''}")

    t0 = time.perf_counter()
    try:
        if scheduler:
            _executor_dask(specs, scheduler, on_done, scheduler_timeout)
        else:
            _executor_local(specs, workers, on_done)
    finally:
        bar.close()
    wall = time.perf_counter() - t0
    report = write_study_outputs(study, results_dir, records, wall, figures=figures,
                                 runs_dir=runs_dir, sets=sets, command=command)
    bad = [r for r in records if r["status"] != "completed"]
    return {"records": records, "report": report, "exit": 3 if bad else 0, "wall_s": wall}


# ====================================================================== study-level outputs

def study_rows(study, results_dir):
    """Per case of the study: (Case, analysis summary or None, case.json or None), in order."""
    base = os.path.join(results_dir, study.name)
    return [(c, read_json(os.path.join(base, c.name, "analysis.json")),
             read_json(os.path.join(base, c.name, "case.json"))) for c in study.cases]


def _fmt(v, spec=".4g"):
    if v is None:
        return "–"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, (int, float)):
        return format(v, spec)
    return str(v)


def _pm(v, err, spec=".4g"):
    if v is None:
        return "–"
    return f"{v:{spec}} ± {err:.2g}" if err is not None else f"{v:{spec}}"


def _wall(sec):
    """Wall time as text: s, min or h."""
    if sec is None:
        return "–"
    return f"{sec:.0f} s" if sec < 120 else (f"{sec / 60:.0f} min" if sec < 7200 else f"{sec / 3600:.1f} h")


def _deg(rad):
    return "–" if rad is None else f"{math.degrees(rad):.4g}°"


def _cb_trend(s):
    """(first, last, change) of C_b per tumbling period inside the window, or None."""
    w = s.get("window") or [None, None]
    per = [(a, b) for a, b in (s.get("C_b_periods") or []) if a is not None and b is not None
           and w[0] is not None and w[0] - 1e-9 <= a <= w[1]]
    if len(per) < 2:
        return None
    return per[0][1], per[-1][1], per[-1][1] - per[0][1], len(per)


def _drift_text(s):
    w = s.get("window")
    L = (w[1] - w[0]) if w else None
    parts = []
    for ax in ("y", "z"):
        v = s.get(f"com_{ax}_drift")
        if v is None or L is None:
            continue
        parts.append(f"v_{ax} = {v:.3g} c γ̇ ({'drift' if abs(v) * L > DRIFT_SIGNIFICANT else 'none'}"
                     f" over the window: {v * L:+.3g} c)")
    return "; ".join(parts) if parts else "–"


def drift_summary(s):
    """'none' or 'y', 'z', 'y, z': the axes along which the centre of mass drifts measurably."""
    w = s.get("window")
    if not w:
        return "–"
    L = w[1] - w[0]
    axes = [ax for ax in ("y", "z") if s.get(f"com_{ax}_drift") is not None
            and abs(s[f"com_{ax}_drift"]) * L > DRIFT_SIGNIFICANT]
    return ", ".join(axes) if axes else "none"


def observations(s):
    """Sentences of what a case's analysis shows (every number from the summary s)."""
    out = []
    status = s.get("case_status") or s.get("run_status")
    out.append(f"Run: {status}, γ̇t = {_fmt(s['t_span'][0], 'g')} … {_fmt(s['t_span'][1], 'g')}, "
               f"largest volume change {_fmt(s.get('volume_change_max'), '.2e')}, area change "
               f"{_fmt(s.get('area_change_max'), '.2e')}." + (f" {s['window_note']}." if s.get("window_note") else ""))
    ot = s.get("orbit_type")
    fit = (f"C_eff = {_pm(s.get('C_eff'), s.get('C_eff_err'))}, ℓ_eff = {_pm(s.get('l_eff'), s.get('l_eff_err'))}, "
           f"C_b,eff = {_fmt(s.get('C_b_eff'))}" if s.get("fit_success") else
           ("C_eff = ∞ (in-plane tumbling, θ̄ ≈ π/2)" if s.get("fit_tumbling") else
            f"no Jeffery fit ({s.get('fit_message')})"))
    out.append(f"Orbit over γ̇t ∈ [{s['window'][0]:g}, {s['window'][1]:g}]: **{ot}**; {fit}; "
               f"folded θ from {_deg(s.get('theta_min'))} to {_deg(s.get('theta_max'))}, mean "
               f"{_deg(s.get('theta_mean'))}.")
    if s.get("n_pi_passages"):
        out.append(f"At φ = π ({s['n_pi_passages']} passages): θ̄ = {_deg(s.get('theta_bar_pi'))}, "
                   f"Δθ⁺/θ̄ = {_fmt(s.get('dtheta_plus_rel'), '.3g')}, Δθ⁻/θ̄ = {_fmt(s.get('dtheta_minus_rel'), '.3g')}.")
    if s.get("period_mean") is not None:
        jp = s.get("jeffery_period_ref")
        out.append(f"Tumbling period {_fmt(s['period_mean'])} ± {_fmt(s.get('period_std'), '.2g')} over "
                   f"{s['n_periods']} periods (Jeffery ℓ from it: {_fmt(s.get('l_period'))})"
                   + (f"; rigid Jeffery period for ℓ = r_p = {_fmt(s.get('l_ref'))}: {_fmt(jp)} "
                      f"(ratio {s['period_mean'] / jp:.4g})" if jp else "") + ".")
    tr = _cb_trend(s)
    if tr:
        a, b, d, n = tr
        trend = ("steady" if abs(d) <= TREND_SIGNIFICANT else
                 "moving towards tumbling (C_b → 1)" if d > 0 else "moving towards log-rolling (C_b → 0)")
        out.append(f"Stability: C_b per period goes from {a:.4g} to {b:.4g} over {n} periods in the window: {trend}.")
    out.append(f"p_z changes sign {s.get('pz_crossings')} times in the window ({s.get('pz_crossings_total')} in "
               f"the run); |p_z| ≤ {_fmt(s.get('pz_abs_max'), '.3g')} in the window.")
    out.append(f"Centre of mass: {_drift_text(s)}; oscillation amplitude y {_fmt(s.get('com_y_amplitude'), '.3g')}, "
               f"z {_fmt(s.get('com_z_amplitude'), '.3g')} c.")
    conv = s.get("convergence") or {}
    if conv.get("blocks"):
        cs = ", ".join(_fmt(b.get("C_eff")) if not b.get("fit_tumbling") else "∞" for b in conv["blocks"])
        out.append(f"Convergence: C_eff over {len(conv['blocks'])} successive blocks: {cs}; {conv.get('verdict')}.")
    return out


def _case_params(c, s):
    if s:
        return s
    from bim_capsule.io.config import parse_config
    cfg = parse_config(c.config)
    return case_metadata("", c.name, c.label, cfg)


def summary_table(rows):
    """Markdown table of a study's cases (parameters and results)."""
    head = ("| case | r_p | K | Ca | α | β | level | C | γ̇t | status | orbit | C_eff | ℓ_eff | "
            "Δθ⁺/θ̄ | Δθ⁻/θ̄ | drift | converged | wall |\n" + "|---" * 18 + "|\n")
    lines = []
    for c, s, info in rows:
        p = _case_params(c, s)
        wall = (info or {}).get("wall_s_total")
        if s is None:
            lines.append(f"| {c.name} | {_fmt(p['r_p'])} | {_fmt(p['K'])} | {_fmt(p['Ca'])} | "
                         f"{_deg(p['alpha'])} | {_deg(p['beta'])} | {p['level']} | {_fmt(p['C'])} | "
                         f"{_fmt(p['t_end'], 'g')} | {(info or {}).get('status', 'not run')} |"
                         + " – |" * 7 + f" {_wall(wall)} |")
            continue
        conv = (s.get("convergence") or {}).get("converged")
        C = "∞" if s.get("fit_tumbling") else _pm(s.get("C_eff"), s.get("C_eff_err"))
        lines.append(f"| {c.name} | {_fmt(s['r_p'])} | {_fmt(s['K'])} | {_fmt(s['Ca'])} | "
                     f"{_deg(s['alpha'])} | {_deg(s['beta'])} | {s['level']} | {_fmt(s['C'])} | "
                     f"{_fmt(s['t_span'][1], 'g')} | {s.get('case_status') or s.get('run_status')} | "
                     f"{s.get('orbit_type')} | {C} | {_pm(s.get('l_eff'), s.get('l_eff_err'))} | "
                     f"{_fmt(s.get('dtheta_plus_rel'), '.3g')} | {_fmt(s.get('dtheta_minus_rel'), '.3g')} | "
                     f"{drift_summary(s)} | {_fmt(conv)} | {_wall(wall)} |")
    return head + "\n".join(lines) + "\n"


def sensitivity_table(rows, reference):
    """Markdown table of each case's C_eff and ℓ_eff against the reference case's."""
    ref = next((s for c, s, _ in rows if c.name == reference), None)
    head = (f"| case | what changes | C_eff | ΔC_eff/C_eff({reference}) | ℓ_eff | "
            f"Δℓ_eff/ℓ_eff({reference}) | orbit |\n|---|---|---|---|---|---|---|\n")
    lines = []
    for c, s, _ in rows:
        what = c.label or ", ".join(f"{k} = {v}" for k, v in c.overrides.items()) or "(reference)"
        if s is None:
            lines.append(f"| {c.name} | {what} | not run | – | – | – | – |")
            continue
        def rel(k):
            if ref is None or s.get(k) is None or ref.get(k) in (None, 0):
                return "–"
            return f"{(s[k] - ref[k]) / ref[k]:+.3g}"
        lines.append(f"| {c.name} | {what} | {_pm(s.get('C_eff'), s.get('C_eff_err'))} | {rel('C_eff')} | "
                     f"{_pm(s.get('l_eff'), s.get('l_eff_err'))} | {rel('l_eff')} | {s.get('orbit_type')} |")
    return head + "\n".join(lines) + "\n"


def convergence_table(rows):
    """Markdown table: C_eff and ℓ_eff over the successive blocks of each case's window."""
    out = []
    for c, s, _ in rows:
        conv = (s or {}).get("convergence") or {}
        if not conv.get("blocks"):
            continue
        cells = "; ".join(f"[{b['t0']:g}, {b['t1']:g}]: "
                          + ("∞" if b.get("fit_tumbling") else f"{_fmt(b.get('C_eff'))} / {_fmt(b.get('l_eff'))}")
                          for b in conv["blocks"])
        out.append(f"| {c.name} | {cells} | {_fmt(conv.get('rel_change_C'), '.3g')} | "
                   f"{_fmt(conv.get('rel_change_l'), '.3g')} | {conv.get('verdict')} |")
    if not out:
        return ""
    return ("| case | C_eff / ℓ_eff per block (γ̇t) | ΔC/C last two | Δℓ/ℓ last two | verdict |\n"
            "|---|---|---|---|---|\n" + "\n".join(out) + "\n")


# ---------------------------------------------------------------------- study figures

def _key_value(s, key):
    _, k = key.split(".")
    return s.get(k) if k in s else None


def plot_map(rows, x_key, group_key, stem):
    """C_eff, C_b,eff and ℓ_eff against x_key, one line per value of group_key (PNG + PDF).

    Hollow markers: not converged (convergence check). Tumbling (C_eff = ∞) shows in C_b only.
    """
    from matplotlib.figure import Figure
    from .figures import _save
    data = [s for _, s, _ in rows if s]
    groups = sorted({_key_value(s, group_key) for s in data if _key_value(s, group_key) is not None})
    fig = Figure(figsize=(13, 4))
    axes = [fig.add_subplot(1, 3, i + 1) for i in range(3)]
    for g in groups:
        pts = sorted((s for s in data if _key_value(s, group_key) == g), key=lambda s: _key_value(s, x_key))
        xs = [_key_value(s, x_key) for s in pts]
        for ax, k, ek in zip(axes, ("C_eff", "C_b_eff", "l_eff"), ("C_eff_err", None, "l_eff_err")):
            ys = [s.get(k) if (k == "C_b_eff" or s.get("fit_success")) else None for s in pts]
            xv = [x for x, y in zip(xs, ys) if y is not None]
            yv = [y for y in ys if y is not None]
            ev = [(s.get(ek) or 0.0) if ek else 0.0 for s, y in zip(pts, ys) if y is not None]
            conv = [bool((s.get("convergence") or {}).get("converged")) for s, y in zip(pts, ys) if y is not None]
            if not xv:
                continue
            line = ax.errorbar(xv, yv, yerr=ev, fmt="-", lw=1, capsize=2, label=f"{group_key.split('.')[1]} = {g:g}")
            col = line[0].get_color()
            ax.scatter(xv, yv, s=22, zorder=3, facecolors=[col if c else "white" for c in conv], edgecolors=col)
    for ax, lab in zip(axes, ("C_eff", "C_b,eff = C_eff/(1 + C_eff)", "ℓ_eff")):
        ax.set_xlabel(x_key.split(".")[1])
        ax.set_ylabel(lab)
        ax.grid(alpha=0.3)
    if any(s.get("C_eff") for s in data if s.get("fit_success")):
        if all(s["C_eff"] > 0 for s in data if s.get("fit_success") and s.get("C_eff") is not None):
            axes[0].set_yscale("log")
    axes[1].set_ylim(-0.02, 1.02)
    if any(ax.get_legend_handles_labels()[0] for ax in axes):
        next(ax for ax in axes if ax.get_legend_handles_labels()[0]).legend(fontsize=7, loc="best")
    fig.suptitle(f"C_eff and ℓ_eff against {x_key.split('.')[1]} (hollow: not converged)")
    return _save(fig, stem)


def plot_convergence(rows, stem):
    """C_eff and ℓ_eff of each case over the successive blocks of its window (PNG + PDF)."""
    from matplotlib.figure import Figure
    from .figures import _save
    fig = Figure(figsize=(11, 4))
    a1, a2 = fig.add_subplot(1, 2, 1), fig.add_subplot(1, 2, 2)
    n = 0
    for c, s, _ in rows:
        blocks = ((s or {}).get("convergence") or {}).get("blocks") or []
        pts = [(0.5 * (b["t0"] + b["t1"]), b.get("C_eff"), b.get("l_eff")) for b in blocks if b.get("fit_success")]
        if not pts:
            continue
        n += 1
        t, C, l = zip(*pts)
        a1.plot(t, C, ".-", lw=0.8, label=c.name)
        a2.plot(t, l, ".-", lw=0.8, label=c.name)
    a1.set_ylabel("C_eff of the block")
    a2.set_ylabel("ℓ_eff of the block")
    for ax in (a1, a2):
        ax.set_xlabel("block centre γ̇t")
        ax.grid(alpha=0.3)
    if 0 < n <= 12:
        a2.legend(fontsize=7, loc="best")
    fig.suptitle("Convergence: the Jeffery fit over successive blocks of the window")
    return _save(fig, stem)


def plot_overview(case_dirs, stem, max_points=5000):
    """Folded θ(t), y_cm(t) and z_cm(t) of several cases together (PNG + PDF)."""
    import numpy as np
    from matplotlib.figure import Figure
    from bim_capsule.io.trajectory import read_trajectory
    from . import orbits
    from .figures import _save, _thin
    fig = Figure(figsize=(10, 8))
    axes = [fig.add_subplot(3, 1, i + 1) for i in range(3)]
    for name, d in case_dirs:
        path = os.path.join(d, "trajectory.h5")
        if not os.path.isfile(path):
            continue
        tr = read_trajectory(path)
        t = np.asarray(tr["t"], float)
        k = _thin(len(t), max_points)
        th = orbits.fold_theta(orbits.jeffery_angles(tr["p"])[0])
        axes[0].plot(t[k], th[k], lw=0.7, label=name)
        axes[1].plot(t[k], tr["com"][k, 1], lw=0.8, label=name)
        axes[2].plot(t[k], tr["com"][k, 2], lw=0.8, label=name)
    for ax, lab in zip(axes, ("θ folded onto [0, π/2]", "y_cm / c", "z_cm / c")):
        ax.set_ylabel(lab)
        ax.grid(alpha=0.3)
    axes[2].set_xlabel("γ̇t")
    if axes[0].get_legend_handles_labels()[0]:
        axes[0].legend(fontsize=7, loc="best")
    fig.suptitle("All cases: θ(t), y_cm(t), z_cm(t)")
    return _save(fig, stem)


def study_figures(study, rows, results_dir, runs_dir):
    """The study-level figures into results_dir/NAME/figures/; returns {name: [png, pdf]}."""
    folder = os.path.join(results_dir, study.name, "figures")
    out = {}
    analysed = [r for r in rows if r[1]]
    if not analysed:
        return out
    if study.report.map:
        x, g = study.report.map
        out[f"map_{x.split('.')[1]}"] = plot_map(rows, x, g, os.path.join(folder, f"map_vs_{x.split('.')[1]}"))
        out[f"map_{g.split('.')[1]}"] = plot_map(rows, g, x, os.path.join(folder, f"map_vs_{g.split('.')[1]}"))
    if any(len(bl := (((s or {}).get("convergence") or {}).get("blocks") or [])) > 1
           and any(b.get("fit_success") for b in bl) for _, s, _ in rows):
        out["convergence"] = plot_convergence(rows, os.path.join(folder, "convergence"))
    show = study.report.overview if study.report.overview is not None else 2 <= len(study.cases) <= 8
    if show:
        dirs = [(c.name, os.path.join(runs_dir, study.name, c.name)) for c, s, _ in rows if s]
        out["overview"] = plot_overview(dirs, os.path.join(folder, "overview"))
    return out


# ---------------------------------------------------------------------- report.md

def study_command(study, sets=None):
    """The command that (re)generates a study's results."""
    cmd = f"capsule study {study.name}"
    for k, v in (sets or {}).items():
        cmd += f" --set {k}={json.dumps(v) if isinstance(v, str) else v}"
    return cmd


def render_study_report(study, rows, figures, command, wall_s=None, generated=None):
    """report.md of a study (markdown text); numbers from the analysis files, paths relative."""
    L = [f"# {study.title}", "", f"Study `{study.name}` ({os.path.basename(study.path)}). {study.description}", ""]
    if study.reproduces:
        L += [f"Reproduces: {study.reproduces}.", ""]
    if study.notes:
        L += [study.notes, ""]
    L += [f"Regenerate: `{command}` (resumes; finished cases are kept), then `capsule study report`.", "",
          f"Analysis window: {study.analysis.describe()} (γ̇t); {study.analysis.bins} φ bins; convergence "
          f"over {study.analysis.blocks} blocks, tolerance {study.analysis.tol:.0%}"
          + (f"; unconverged runs extended by {study.analysis.extend_by:g} up to γ̇t = {study.analysis.t_max:g}"
             if study.analysis.extend_by else "") + ".", "",
          f"Generated {generated or _now()}" + (f"; this call took {wall_s:.0f} s of wall time" if wall_s else "")
          + ". Every number is read from the cases' analysis.json.", "",
          "## Summary", "", summary_table(rows), ""]
    if study.report.reference:
        L += ["## Sensitivity", "", f"Each case against `{study.report.reference}`:", "",
              sensitivity_table(rows, study.report.reference), ""]
    ct = convergence_table(rows)
    if ct:
        L += ["## Convergence of C_eff", "",
              "The window's samples are split into successive equal blocks and the Jeffery orbit "
              "is fitted in each; the window is long enough when the last two blocks agree.", "", ct, ""]
    if figures:
        L += ["## Study figures", ""]
        for name, paths in figures.items():
            L += [f"![{name}]({paths[0]})", ""]
    L += ["## Cases", ""]
    for c, s, info in rows:
        L += [f"### {c.name}" + (f" — {c.label}" if c.label else ""), ""]
        if c.overrides:
            L += ["Overrides: " + ", ".join(f"`{k} = {v}`" for k, v in c.overrides.items()), ""]
        if s is None:
            L += [f"Not analysed ({(info or {}).get('status', 'not run')}).", ""]
            continue
        L += [f"- {o}" for o in observations(s)] + [""]
        for f in study.report.figures:
            p = (s.get("figures") or {}).get(f)
            if p:
                L += [f"![{c.name} {f}]({c.name}/{p[0]})", ""]
    return "\n".join(L) + "\n"


def write_study_outputs(study, results_dir, records=(), wall_s=None, figures=True, runs_dir=None, sets=None,
                        command=None):
    """study.json, study figures and report.md of a study from its cases' analysis files."""
    runs_dir = runs_dir or results_dir
    base = os.path.join(results_dir, study.name)
    os.makedirs(base, exist_ok=True)
    rows = study_rows(study, results_dir)
    figs = study_figures(study, rows, results_dir, runs_dir) if figures else {}
    command = command or study_command(study, sets)
    old = read_json(os.path.join(base, "study.json")) or {}
    by_case = {r["case"]: r for r in records}
    doc = {"study": study.name, "title": study.title, "file": os.path.relpath(study.path) if study.path != "<study>" else None,
           "command": command, "generated": _now(), "last_call_wall_s": wall_s,
           "sets": sets or {}, "figures": {k: [os.path.relpath(p, base) for p in v] for k, v in figs.items()},
           "cases": []}
    for c, s, info in rows:
        r = by_case.get(c.name) or next((x for x in old.get("cases", []) if x.get("case") == c.name), {})
        doc["cases"].append({"case": c.name, "label": c.label, "status": (s or {}).get("case_status") or r.get("status")
                             or (info or {}).get("status") or "not run",
                             "last_action": r.get("action") or r.get("last_action"),
                             "message": (r.get("message") or "")[:2000],
                             "wall_s_total": (info or {}).get("wall_s_total"),
                             "orbit_type": (s or {}).get("orbit_type"), "C_eff": (s or {}).get("C_eff"),
                             "l_eff": (s or {}).get("l_eff"),
                             "converged": ((s or {}).get("convergence") or {}).get("converged")})
    write_json_atomic(os.path.join(base, "study.json"), doc)
    text = render_study_report(study, rows, doc["figures"], command, wall_s)
    path = os.path.join(base, "report.md")
    write_text_atomic(path, text)
    return path


# ---------------------------------------------------------------------- results/REPORT.md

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


def render_index(entries, results_dir):
    """results/REPORT.md text. entries: [(study, rows, study.json or None)] in order."""
    L = ["# Results of every study", "",
         "Generated by `capsule study report` from each study's results (never typed in). "
         "Regenerate one study with `capsule study NAME` (resumable), then this page with "
         "`capsule study report`. Units: time 1/γ̇, lengths c.", "",
         "## Summary", "",
         "| study | case | status | orbit | C_eff | ℓ_eff | Δθ⁺/θ̄ | Δθ⁻/θ̄ | drift | converged | wall |",
         "|---|---|---|---|---|---|---|---|---|---|---|"]
    for study, rows, doc in entries:
        if doc is None:
            L.append(f"| [{study.name}](#{study.name}) | – | not run | – | – | – | – | – | – | – | – |")
            continue
        for c, s, info in rows:
            wall = (info or {}).get("wall_s_total")
            if s is None:
                L.append(f"| {study.name} | {c.name} | {(info or {}).get('status', 'not run')} |"
                         + " – |" * 7 + f" {_wall(wall)} |")
                continue
            C = "∞" if s.get("fit_tumbling") else _pm(s.get("C_eff"), s.get("C_eff_err"))
            L.append(f"| {study.name} | {c.name} | {s.get('case_status') or s.get('run_status')} | {s.get('orbit_type')} | "
                     f"{C} | {_pm(s.get('l_eff'), s.get('l_eff_err'))} | {_fmt(s.get('dtheta_plus_rel'), '.3g')} | "
                     f"{_fmt(s.get('dtheta_minus_rel'), '.3g')} | {drift_summary(s)} | "
                     f"{_fmt((s.get('convergence') or {}).get('converged'))} | {_wall(wall)} |")
    L.append("")
    for study, rows, doc in entries:
        L += [f"## {study.name}", "", f"**{study.title}.** {study.description}", ""]
        if study.reproduces:
            L += [f"Reproduces: {study.reproduces}.", ""]
        if doc is None:
            L += [f"Not run yet: `capsule study {study.name}`.", ""]
            continue
        total = sum(((info or {}).get("wall_s_total") or 0.0) for _, _, info in rows)
        L += [f"Command: `{doc.get('command')}`; simulation wall time of all cases {total:.0f} s; "
              f"full report: [{study.name}/report.md]({study.name}/report.md).", "",
              summary_table(rows), ""]
        if study.report.reference:
            L += [sensitivity_table(rows, study.report.reference), ""]
        for name, paths in (doc.get("figures") or {}).items():
            L += [f"![{study.name} {name}]({study.name}/{paths[0]})", ""]
        for c, s, _ in rows:
            for f in study.report.figures:
                p = ((s or {}).get("figures") or {}).get(f)
                if p:
                    L += [f"![{study.name}/{c.name} {f}]({study.name}/{c.name}/{p[0]})", ""]
    return "\n".join(L) + "\n"


def write_index(results_dir="results", studies_dir=None):
    """Write results_dir/REPORT.md from every study of studies_dir; returns its path."""
    studies_dir = studies_dir or default_studies_dir()
    if not studies_dir:
        raise StudyError("no studies/ folder found (give --studies DIR)")
    entries = []
    for sid in list_study_ids(studies_dir):
        study = load_study(sid, studies_dir)
        doc = read_json(os.path.join(results_dir, study.name, "study.json"))
        entries.append((study, study_rows(study, results_dir), doc))
    os.makedirs(results_dir, exist_ok=True)
    path = os.path.join(results_dir, "REPORT.md")
    write_text_atomic(path, render_index(entries, results_dir))
    return path


__all__ = ["StudyError", "AnalysisSpec", "ReportSpec", "Case", "Study", "parse_study", "load_study",
           "expand_grid", "set_override", "resolve_config", "parse_sets", "select_cases", "quick_sets",
           "plan_case", "run_case", "run_study", "classify_orbit", "convergence", "observations",
           "write_study_outputs", "write_index", "estimate_cost", "list_study_ids", "study_path",
           "default_studies_dir", "STUDY_ORDER"]
