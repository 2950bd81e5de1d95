"""Run configuration: the TOML schema of `capsule run`, overrides, validation messages."""
import math

import pytest

from bim_capsule.io.config import apply_sets, dumps_config, load_config, loads_config, parse_config

ISSUE_EXAMPLE = """
[capsule]
shape = "curved"
r_p = 4.8
K = 0.36
level = 2
[membrane]
law = "skalak"
Ca = 0.12
C = 1.0
kappa_b = 0.04
[initial]
alpha = 0.0
beta = 0.5235987755982988
[run]
t_end = 2000.0
scheme = "ab2"
output_every = 0.05
snapshot_every = 5.0
"""


def test_issue_example_parses(tmp_path):
    f = tmp_path / "c.toml"
    f.write_text(ISSUE_EXAMPLE)
    cfg, raw = load_config(f)
    assert cfg.capsule.shape == "curved" and cfg.capsule.K == 0.36 and cfg.capsule.level == 2
    assert cfg.Ca == 0.12 and cfg.membrane.kappa_b == 0.04 and cfg.membrane.law == "skalak"
    assert cfg.initial.beta == pytest.approx(math.pi / 6)
    assert cfg.run.t_end == 2000.0 and cfg.run.scheme == "ab2"
    # round trip through the resolved TOML
    assert loads_config(dumps_config(cfg)) == cfg


def test_degrees_and_sets(tmp_path):
    f = tmp_path / "c.toml"
    f.write_text(ISSUE_EXAMPLE.replace("beta = 0.5235987755982988", "beta_deg = 30.0"))
    cfg, _ = load_config(f, ["membrane.Ca=0.06", "run.scheme=\"implicit\"", "capsule.level=3"])
    assert cfg.initial.beta == pytest.approx(math.pi / 6, rel=1e-15)
    assert cfg.Ca == 0.06 and cfg.run.scheme == "implicit" and cfg.capsule.level == 3
    # bare strings work too
    assert apply_sets({}, ["run.scheme=implicit"])["run"]["scheme"] == "implicit"


@pytest.mark.parametrize("table,key,value,match", [
    ("membrane", "Ca", "-1.0", r"membrane.Ca must be in \[0.0001, 10.0\]"),
    ("capsule", "r_p", "0.3", r"capsule.r_p must be in"),
    ("capsule", "level", "9", r"capsule.level must be an integer in 1..6"),
    ("capsule", "shape", "\"torus\"", r"capsule.shape must be one of"),
    ("membrane", "law", "\"hooke\"", r"membrane.law"),
    ("membrane", "kappa_b", "-0.1", r"membrane.kappa_b"),
    ("run", "scheme", "\"rk4\"", r"run.scheme must be one of"),
    ("run", "t_end", "0", r"run.t_end must be in \(0.0"),
    ("run", "colour", "1", r"unknown key run.colour"),
    ("capsule", "level", "2.5", r"capsule.level has the wrong type"),
])
def test_bad_values_name_the_key(table, key, value, match):
    raw = apply_sets({}, [f"{table}.{key}={value}"])
    with pytest.raises(ValueError, match=match):
        parse_config(raw)


def test_unknown_table_and_both_angle_forms():
    with pytest.raises(ValueError, match=r"unknown table \[fluid\]"):
        parse_config({"fluid": {}})
    with pytest.raises(ValueError, match="not both"):
        parse_config({"initial": {"alpha": 0.1, "alpha_deg": 5.0}})
    # extra tables belong to other packages and pass through
    parse_config({"fem": {"L": 8.0}}, extra_tables=("fem",))
