"""Run configuration: TOML schema, `--set table.key=value` overrides, validation.

The file has the tables [capsule], [membrane], [initial] and [run] (README, "Configuration");
unknown tables or keys, wrong types and out-of-range values are rejected with a ValueError that
names the key and the allowed range. Other packages may declare extra tables of their own
(e.g. fem_capsule's [fem]) via `extra_tables`; those are passed through unvalidated.
"""
from dataclasses import asdict, dataclass, field, replace
import math
import tomllib

from ..geometry.shapes import CapsuleShape
from ..membrane import MembraneParams

SCHEMES = ("ab2", "implicit")
SCHEME_ALIASES = {"stiff": "implicit", "rosenbrock": "implicit", "adams-bashforth": "ab2"}
CA_RANGE = (1e-4, 10.0)
# what one run may ask to record (README, "Configuration"): beyond these a typo such as
# output_every = 1e-9 would fill the memory and the disk instead of failing at once
MAX_OUTPUTS = 1_000_000             # samples of the observables, t_end / output_every
MAX_SNAPSHOTS = 100_000             # node-position snapshots, t_end / snapshot_every
MAX_SNAPSHOT_BYTES = 2 * 1024 ** 3  # their size in memory and in trajectory.h5 (float64)


def _check_range(name, value, lo, hi, lo_open=False):
    ok = (lo < value if lo_open else lo <= value) and value <= hi
    if not ok or math.isnan(value):
        bra = "(" if lo_open else "["
        raise ValueError(f"{name} must be in {bra}{lo}, {hi}], got {value!r}")


@dataclass(frozen=True)
class Initial:
    """Initial orientation (physics.md): p = (cos α, 0, sin α), n = cos β n' + sin β ŷ (radians)."""
    alpha: float = 0.0
    beta: float = math.pi / 2

    def __post_init__(self):
        _check_range("initial.alpha", self.alpha, -math.pi, math.pi)
        _check_range("initial.beta", self.beta, -math.pi, math.pi)


#: run.lu_precision: the implicit scheme's LU of I − γhJ (dynamics/rosenbrock.py)
LU_PRECISIONS = ("auto", "double", "mixed")
#: run.dense_output: how the samples inside a step are interpolated (dynamics/dense_output.py)
DENSE_OUTPUTS = ("auto", "hermite", "states")


@dataclass(frozen=True)
class RunParams:
    """Time integration and output (times in units of 1/γ̇).

    t_end            : final time γ̇t
    scheme           : "implicit" (ROS34PW2, adaptive; the default) or "ab2" (the study's
                       Adams–Bashforth, Δt = step_factor·Ca·l_min, its reference scheme)
    output_every     : interval of the observables (t, p, n, com, volume, area, energy)
    snapshot_every   : interval of the node positions
    step_factor      : AB2 step factor (the study's 0.02)
    rtol, atol       : error tolerances of the implicit integrator (defaults: halving them moves p
                       of the headline case at γ̇t = 200 by 7e-4, benchmarks/bench_stiff.py)
    dt_max           : largest step of the implicit integrator
    checkpoint_every : wall-clock seconds between checkpoints
    max_volume_change: relative volume change that stops the run as unstable
    volume_correction: hold the enclosed volume at its rest value (dynamics/model.py), default on
    near_plan_rebuild: implicit scheme: reuse the single layer's near-field quadrature plan
                       (stokes/near_plan.py) until the shape has moved this far from where it was
                       built (relative change of the watched squared distances; default 0.1, which
                       changes u by ≤ 3.4e-6 of max |u − u∞|); 0: choose the near-field rules
                       afresh at every velocity evaluation (the default before 2026-12-21: the
                       studies that ran so pin 0)
    jacobian_quadrature: implicit scheme: "full" (the default) computes the Jacobian's mobility with
                       the velocity's rules, "cheap" with fewer far-field points
                       (single_layer.JACOBIAN_SCHEME; a W-method keeps its order with any
                       approximate Jacobian)
    jacobian_every   : implicit scheme: steps between Jacobian rebuilds (besides the rebuild after a
                       step rejected with an old one); default 25. 1 rebuilds it at every step,
                       which pays where the stale J limits the step (the energy scheme at level 4:
                       4.4× the γ̇t per hour, README "Time integration") and costs more than it
                       saves elsewhere (Meyer's at level 4: 0.4×; levels 2–3). W-methods keep their order with any J, so it
                       changes the steps only within the tolerance and may change on resume
    mobility_every   : implicit scheme: a Jacobian rebuild after a rejected step keeps the mobility D
                       of the last full build (rotated with the body) and takes only new force
                       Jacobians ∂F/∂x — the stale part of an old J — while that full build is fewer
                       than mobility_every accepted steps old; 0 (the default) builds every J in full.
                       The mobility is most of a build at levels 3–4 (README "Time integration").
                       Changes the steps only within the tolerance and may change on resume
    lu_precision     : implicit scheme: precision of the LU of I − γhJ: "double", "mixed" (single-
                       precision LU, every solve refined in double: the same solves to ≲ 1e-10
                       relative, half the LU time; dynamics/rosenbrock.py) or "auto" (the
                       default: mixed from 2000 nodes on, i.e. level 4; double below)
    dense_output     : the samples inside a step: "states" (the default: quadratic through the
                       last three states, no velocity, so no overshoot from the stiff modes),
                       "hermite" (cubic from the end states and velocities) or "auto" (states
                       from 2000 nodes on, i.e. level 4, hermite below: the default of
                       2026-12-15 … 12-21); dynamics/dense_output.py. An output setting: the
                       steps are the same, so it may change when a run is resumed
    Each study file pins the values its results were run with: at the study case (curved,
    K 0.36, Ca 0.12, C 50) 0.1 / "cheap" led to another long-time orbit, as did rtol / 4 and a
    start 1° away (README, "Near-field plan").
    """
    t_end: float = 10.0
    scheme: str = "implicit"
    output_every: float = 0.05
    snapshot_every: float = 5.0
    step_factor: float = 0.02
    rtol: float = 2.5e-5
    atol: float = 2.5e-7
    dt_max: float = 0.5
    checkpoint_every: float = 60.0
    max_volume_change: float = 0.05
    volume_correction: bool = True
    near_plan_rebuild: float = 0.1
    jacobian_quadrature: str = "full"
    jacobian_every: int = 25
    mobility_every: int = 0
    lu_precision: str = "auto"
    dense_output: str = "states"

    def __post_init__(self):
        scheme = SCHEME_ALIASES.get(self.scheme, self.scheme)
        if scheme not in SCHEMES:
            raise ValueError(f"run.scheme must be one of {SCHEMES} (aliases {sorted(SCHEME_ALIASES)}), "
                             f"got {self.scheme!r}")
        object.__setattr__(self, "scheme", scheme)
        _check_range("run.t_end", self.t_end, 0.0, 1e7, lo_open=True)
        _check_range("run.output_every", self.output_every, 0.0, 1e7, lo_open=True)
        _check_range("run.snapshot_every", self.snapshot_every, 0.0, 1e7, lo_open=True)
        _check_range("run.step_factor", self.step_factor, 0.0, 10.0, lo_open=True)
        _check_range("run.rtol", self.rtol, 1e-12, 0.1)
        _check_range("run.atol", self.atol, 1e-14, 0.1)
        _check_range("run.dt_max", self.dt_max, 0.0, 100.0, lo_open=True)
        _check_range("run.checkpoint_every", self.checkpoint_every, 0.0, 1e6, lo_open=True)
        _check_range("run.max_volume_change", self.max_volume_change, 0.0, 1.0, lo_open=True)
        _check_range("run.near_plan_rebuild", self.near_plan_rebuild, 0.0, 0.5)
        _check_range("run.jacobian_every", self.jacobian_every, 1, 10000)
        if self.jacobian_every != int(self.jacobian_every):
            raise ValueError(f"run.jacobian_every must be a whole number of steps in [1, 10000], "
                             f"got {self.jacobian_every!r}")
        object.__setattr__(self, "jacobian_every", int(self.jacobian_every))
        _check_range("run.mobility_every", self.mobility_every, 0, 10000)
        if self.mobility_every != int(self.mobility_every):
            raise ValueError(f"run.mobility_every must be a whole number of steps in [0, 10000], "
                             f"got {self.mobility_every!r}")
        object.__setattr__(self, "mobility_every", int(self.mobility_every))
        if self.jacobian_quadrature not in ("cheap", "full"):
            raise ValueError(f"run.jacobian_quadrature must be 'cheap' or 'full', "
                             f"got {self.jacobian_quadrature!r}")
        if self.lu_precision not in LU_PRECISIONS:
            raise ValueError(f"run.lu_precision must be one of {LU_PRECISIONS}, "
                             f"got {self.lu_precision!r}")
        if self.dense_output not in DENSE_OUTPUTS:
            raise ValueError(f"run.dense_output must be one of {DENSE_OUTPUTS}, "
                             f"got {self.dense_output!r}")


@dataclass(frozen=True)
class RunConfig:
    """A whole run: rest shape, membrane, capillary number Ca = ηγ̇c/G, initial orientation, run."""
    capsule: CapsuleShape = field(default_factory=CapsuleShape)
    membrane: MembraneParams = field(default_factory=MembraneParams)
    Ca: float = 0.12
    initial: Initial = field(default_factory=Initial)
    run: RunParams = field(default_factory=RunParams)

    def __post_init__(self):
        _check_range("membrane.Ca", self.Ca, *CA_RANGE)
        _check_output_size(self.run, self.capsule.level)

    def with_run(self, **kw):
        """A copy with some [run] values changed."""
        return replace(self, run=replace(self.run, **kw))


def _check_output_size(run: RunParams, level: int):
    """Refuse a run whose outputs would not fit (MAX_OUTPUTS, MAX_SNAPSHOTS, MAX_SNAPSHOT_BYTES)."""
    n_out = math.floor(run.t_end / run.output_every) + 1
    if n_out > MAX_OUTPUTS:
        raise ValueError(f"run.t_end / run.output_every asks for {n_out:.3g} output samples; at most "
                         f"{MAX_OUTPUTS:.0e} (raise run.output_every to ≥ {run.t_end / (MAX_OUTPUTS - 1):.3g})")
    n_snap = math.floor(run.t_end / run.snapshot_every) + 1
    nbytes = n_snap * (10 * 4 ** level + 2) * 3 * 8
    if n_snap > MAX_SNAPSHOTS or nbytes > MAX_SNAPSHOT_BYTES:
        raise ValueError(f"run.t_end / run.snapshot_every asks for {n_snap:.3g} snapshots ({nbytes / 2**30:.3g} GiB "
                         f"at level {level}); at most {MAX_SNAPSHOTS:.0e} and {MAX_SNAPSHOT_BYTES / 2**30:g} GiB "
                         "(raise run.snapshot_every)")


# table → key → expected python type(s); defaults and ranges live in the dataclasses
_NUM = (int, float)
SCHEMA = {
    "capsule": {"shape": str, "r_p": _NUM, "K": _NUM, "level": int},
    "membrane": {"law": str, "Ca": _NUM, "C": _NUM, "kappa_b": _NUM, "bending_tangential": bool,
                 "balance_bending": bool, "bending_scheme": str},
    "initial": {"alpha": _NUM, "beta": _NUM, "alpha_deg": _NUM, "beta_deg": _NUM},
    "run": {k: (str if k in ("scheme", "jacobian_quadrature", "lu_precision", "dense_output") else bool if k == "volume_correction"
                else _NUM)
            for k in RunParams.__dataclass_fields__},
}


def _check_types(raw, extra_tables):
    for table, body in raw.items():
        if table in extra_tables:
            continue
        if table not in SCHEMA:
            raise ValueError(f"unknown table [{table}]; allowed: {sorted(SCHEMA) + sorted(extra_tables)}")
        if not isinstance(body, dict):
            raise ValueError(f"[{table}] must be a table")
        for key, value in body.items():
            if key not in SCHEMA[table]:
                raise ValueError(f"unknown key {table}.{key}; allowed: {sorted(SCHEMA[table])}")
            want = SCHEMA[table][key]
            if (isinstance(value, bool) and want is not bool) or not isinstance(value, want):
                raise ValueError(f"{table}.{key} has the wrong type ({type(value).__name__}: {value!r})")


def _angle(tab, name):
    if name in tab and f"{name}_deg" in tab:
        raise ValueError(f"give initial.{name} (radians) or initial.{name}_deg (degrees), not both")
    if f"{name}_deg" in tab:
        return math.radians(tab[f"{name}_deg"])
    return tab.get(name)


def parse_config(raw: dict, extra_tables=()) -> RunConfig:
    """Validate a raw TOML dictionary and build the RunConfig (ValueError names the bad key)."""
    _check_types(raw, extra_tables)
    cap = dict(raw.get("capsule", {}))
    if cap.get("shape") == "sphere":
        cap.setdefault("r_p", 1.0)
    mem = dict(raw.get("membrane", {}))
    Ca = mem.pop("Ca", RunConfig.Ca)
    ini = raw.get("initial", {})
    angles = {k: v for k in ("alpha", "beta") if (v := _angle(ini, k)) is not None}
    return RunConfig(capsule=CapsuleShape(**{k: (float(v) if k in ("r_p", "K") else v) for k, v in cap.items()}),
                     membrane=MembraneParams(**{k: (float(v) if isinstance(v, _NUM) and not isinstance(v, bool)
                                                  else v) for k, v in mem.items()}),
                     Ca=float(Ca), initial=Initial(**{k: float(v) for k, v in angles.items()}),
                     run=RunParams(**{k: (v if isinstance(v, (str, bool)) else float(v))
                                    for k, v in raw.get("run", {}).items()}))


# an angle given in one unit replaces the other (initial.alpha vs initial.alpha_deg)
ANGLE_UNITS = {"alpha": "alpha_deg", "alpha_deg": "alpha", "beta": "beta_deg", "beta_deg": "beta"}


def set_value(raw: dict, key: str, value) -> dict:
    """A copy of a raw configuration with "table.key" set to value (pure; the one override of
    `--set`, the studies' [[cases]] and build_config). An initial angle set in one unit drops the
    other. The value is validated later, by parse_config."""
    if not isinstance(key, str) or "." not in key:
        raise ValueError(f"an override key is \"table.key\", got {key!r}")
    table, k = key.split(".", 1)
    out = {t: dict(b) if isinstance(b, dict) else b for t, b in raw.items()}
    tab = out.setdefault(table, {})
    if not isinstance(tab, dict):
        raise ValueError(f"[{table}] must be a table")
    if table == "initial" and k in ANGLE_UNITS:
        tab.pop(ANGLE_UNITS[k], None)
    tab[k] = value
    return out


def parse_set(item: str):
    """One command-line override "table.key=value" → ("table.key", value); the value is parsed
    as TOML (5, 1e-4, true, "x"), else taken as a string."""
    if not isinstance(item, str) or "=" not in item or "." not in item.split("=", 1)[0]:
        raise ValueError(f"--set expects table.key=value, got {item!r}")
    lhs, rhs = item.split("=", 1)
    try:
        value = tomllib.loads(f"v = {rhs.strip()}")["v"]
    except tomllib.TOMLDecodeError:
        value = rhs.strip()
    return lhs.strip(), value


def apply_sets(raw: dict, sets=()) -> dict:
    """Apply command-line overrides "table.key=value" in order (parse_set, set_value)."""
    for item in sets:
        raw = set_value(raw, *parse_set(item))
    return raw


def build_config(values: dict, raw: dict = None) -> RunConfig:
    """A validated RunConfig from {"table.key": value} (angles in radians, or *_deg), applied
    over raw (default: all defaults). The programmatic twin of a TOML file with --set lines:

        build_config({"capsule.shape": "curved", "capsule.r_p": 4.8, "capsule.K": 0.36,
                      "membrane.Ca": 0.12, "run.t_end": 10.0})
    """
    raw = raw or {}
    for key, value in values.items():
        raw = set_value(raw, key, value)
    return parse_config(raw)


def load_config(path, sets=(), extra_tables=()):
    """Read a TOML file, apply overrides, validate. Returns (RunConfig, raw dict with overrides)."""
    with open(path, "rb") as fh:
        raw = tomllib.load(fh)
    raw = apply_sets(raw, sets)
    return parse_config(raw, extra_tables), raw


def config_to_dict(cfg: RunConfig) -> dict:
    """The resolved configuration as a TOML-ready dictionary (angles in radians)."""
    d = asdict(cfg)
    mem = d.pop("membrane")
    mem["Ca"] = d.pop("Ca")
    return {"capsule": d["capsule"], "membrane": mem, "initial": d["initial"], "run": d["run"]}


# what may differ between a run and its resumption (or a study case and its extension): the end,
# the checkpoints, how the samples between the (identical) steps are interpolated, and how often
# the implicit scheme rebuilds its approximate Jacobian (the same W-method at the same tolerance:
# the steps differ only within it, as after a restart file's rebuilt Jacobian)
RESUMABLE_KEYS = ("run.t_end", "run.checkpoint_every", "run.dense_output", "run.jacobian_every",
                  "run.mobility_every")

# defaults that have changed: "table.key" → the default before. A raw configuration recorded
# by an older version (a study's case.json "config", which lists only what the study set) ran
# with these values where it does not set the key (with_previous_defaults).
PREVIOUS_DEFAULTS = {"run.near_plan_rebuild": 0.0,       # 0.1 since 2026-12-21
                     "run.dense_output": "hermite"}       # before the key existed (auto, then states)


def with_previous_defaults(raw: dict) -> dict:
    """A copy of the raw configuration dict (tables → keys) with every key of PREVIOUS_DEFAULTS
    that it does not set given its previous default: the configuration an older version ran."""
    out = {t: dict(v) if isinstance(v, dict) else v for t, v in raw.items()}
    for key, value in PREVIOUS_DEFAULTS.items():
        table, name = key.split(".")
        out.setdefault(table, {}).setdefault(name, value)
    return out


def config_difference(a: RunConfig, b: RunConfig, ignore=RESUMABLE_KEYS) -> list:
    """The "table.key"s in which two configurations differ, other than those in ignore (sorted
    within each table)."""
    da, db = config_to_dict(a), config_to_dict(b)
    return [f"{t}.{k}" for t in da for k in sorted(set(da[t]) | set(db.get(t, {})))
            if f"{t}.{k}" not in ignore and da[t].get(k) != db.get(t, {}).get(k)]


def dumps_config(cfg: RunConfig) -> str:
    """The resolved configuration as TOML text."""
    import tomli_w
    return tomli_w.dumps(config_to_dict(cfg))


def loads_config(text: str) -> RunConfig:
    """Parse TOML text (e.g. the resolved configuration stored in a trajectory file)."""
    return parse_config(tomllib.loads(text))
