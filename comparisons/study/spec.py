"""The study file format: StudyError, the AnalysisSpec/ReportSpec/Case/Study dataclasses, parsing
and validation of studies/NAME.toml, case selection and the --set/--quick overrides."""
from dataclasses import dataclass, field
import fnmatch
import glob
import itertools
import math
import os
import re
import tomllib

RUN_TABLES = ("capsule", "membrane", "initial", "run")
CASE_FIGURES = ("sphere", "pz_nz", "com", "theta_phi", "phi_jeffery")
# the ids of physics.md's study table, in its order, then the extra studies
STUDY_ORDER = ("jeffery-2", "jeffery-4.8", "straight-aligned", "straight-perturbed",
               "curved-early", "curved-long", "curved-fit", "sweep", "curved-fit-sensitivity")
RESERVED_NAMES = ("list", "report")
QUICK_T_END = 0.2                       # γ̇t of a --quick smoke test
QUICK_OUTPUT = (0.005, 0.05)            # its output_every, snapshot_every (fixed: a quick run may grow)
QUICK_RESULTS = "results-quick"
_NAME_RE = re.compile(r"^[A-Za-z0-9][A-Za-z0-9._+-]*$")
_TEMPLATE_RE = re.compile(r"\{([A-Za-z_]+)\.([A-Za-z_]+)\}")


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
    ladder    : a "table.key" refinement axis (e.g. "capsule.level"): the report adds the mesh
                convergence of each group of cases that differ only in it (ladder.py)
    early     : with ladder, times T (γ̇t, increasing): the report adds the short-time convergence
                of each group's trajectories over γ̇t ∈ [0, T] (early.py; each case keeps its first
                max(T) γ̇t in CASE/early.h5)
    """
    figures: tuple = ("sphere", "theta_phi")
    map: tuple = None
    reference: str = None
    overview: bool = None
    ladder: str = None
    early: tuple = ()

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
        if self.ladder is not None:
            if not isinstance(self.ladder, str):
                raise StudyError(f"[report].ladder must be one \"table.key\" axis, got {self.ladder!r}")
            _split_key(self.ladder, "[report].ladder")
        early = tuple(self.early or ())
        if early and self.ladder is None:
            raise StudyError("[report].early needs [report].ladder (the refinement axis to compare along)")
        if not all(isinstance(T, (int, float)) and not isinstance(T, bool) and T > 0 for T in early) \
                or any(b <= a for a, b in zip(early, early[1:])):
            raise StudyError(f"[report].early must be increasing times > 0 (γ̇t), got {self.early!r}")
        object.__setattr__(self, "early", tuple(float(T) for T in early))


@dataclass(frozen=True)
class Case:
    """One run of a study: its name (folder), label, overrides of [base] and resolved config.

    overrides  : {"table.key": value} from the study file (the grid's values included)
    config     : the raw run configuration (tables capsule, membrane, initial, run), as recorded
    run_config : the same, validated once (bim_capsule.io.config.RunConfig)
    """
    name: str
    label: str
    overrides: dict
    config: dict
    run_config: object = None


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
    """A copy of the raw run configuration with "table.key" (a run table's) set to value (pure;
    bim_capsule.io.config.set_value, which drops an angle's other unit)."""
    from bim_capsule.io.config import set_value
    _split_key(key, "override")
    return set_value(raw, key, value)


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
    from bim_capsule.io.config import parse_set
    out = {}
    for item in items or ():
        try:
            key, value = parse_set(item)
        except ValueError as e:
            raise StudyError(str(e)) from None
        _split_key(key, "--set")
        out[key] = value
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
        raw = resolve_config(base, ov)
        cases.append(Case(name=cname, label=label, overrides=ov, config=raw,
                          run_config=validate_config(raw, f"{where} ({cname!r})")))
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
    root = os.path.dirname(os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
    here = os.path.join(root, "studies")                # comparisons/study/spec.py → the checkout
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
    except UnicodeDecodeError as e:
        raise StudyError(f"{os.path.basename(path)}: not UTF-8 ({e})") from None
    except OSError as e:
        raise StudyError(f"{path}: cannot be read ({e.strerror})") from None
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
