"""`capsule fem rigid | velocity` on coarse meshes: files, keys, values; `mpirun -n 2` agrees."""
import json
import os
import shutil
import subprocess
import sys

import numpy as np
import pytest

pytestmark = pytest.mark.fem

CONFIG = """
[capsule]
shape = "sphere"
level = 3

[fem]
L = 8.0
h_s = 0.25
h_far = 3.0
curvature = 0
"""


def _run(argv):
    from comparisons.cli import main
    return main(argv)


@pytest.fixture
def config(tmp_path):
    path = tmp_path / "sphere.toml"
    path.write_text(CONFIG)
    return path


def test_fem_rigid_writes_resistance_json(config, tmp_path):
    out = tmp_path / "rigid"
    assert _run(["fem", "rigid", str(config), "--out", str(out)]) == 0
    data = json.loads((out / "resistance.json").read_text())
    for k in ("XA", "YA", "XC", "YC", "YH", "B", "ell", "resistance", "free", "raw", "n_dofs", "peak_memory_gb"):
        assert k in data, k
    for k in ("XA", "YA", "XC", "YC"):
        assert data[k] == pytest.approx(1.0, abs=0.01)
    assert np.allclose(data["free"]["spin"], [0, 0, -0.5], atol=2e-3)
    assert np.array(data["resistance"]["matrix"]).shape == (6, 6)
    assert (out / "rigid_fields.xdmf").exists()


def test_fem_velocity_case_and_input_file(config, tmp_path):
    out = tmp_path / "vel"
    assert _run(["fem", "velocity", str(config), "--out", str(out), "--case", "rotate",
                 "--set", "fem.L=6", "--set", "fem.xdmf=false"]) == 0
    import h5py
    with h5py.File(out / "velocity.h5") as f:
        assert f["velocity"].shape == (642, 3) and f["points"].shape == (642, 3)
        assert f.attrs["max_error"] < 0.01
        assert np.abs(f["velocity"][()] - f["exact"][()]).max() < 0.01
    # a triangulated surface with nodal traction in units of G (BIM convention), Ca as attribute
    from bim_capsule.geometry import icosphere
    x, faces = icosphere(3)
    Ca, U = 0.1, np.array([0.0, 0.0, 1.0])
    inp = tmp_path / "traction.h5"
    with h5py.File(inp, "w") as f:
        f["x"], f["faces"], f["traction"] = x, faces, np.tile(1.5 * U * Ca, (len(x), 1))
        f.attrs["Ca"] = Ca
    out2 = tmp_path / "vel2"
    assert _run(["fem", "velocity", str(config), "--out", str(out2), "--input", str(inp), "--rest",
                 "--set", "fem.L=6", "--set", "fem.xdmf=false"]) == 0
    with h5py.File(out2 / "velocity.h5") as f:
        u = f["velocity"][()]
    # flat level-3 triangles instead of the sphere: a few tenths of a per cent
    assert np.abs(u - U).max() < 0.02


def test_fem_config_errors_name_the_key(config, tmp_path):
    with pytest.raises(ValueError, match=r"fem\.h_s"):
        _run(["fem", "rigid", str(config), "--out", str(tmp_path / "x"), "--set", "fem.h_s=7.0"])


@pytest.mark.skipif(shutil.which("mpirun") is None, reason="no mpirun")
def test_fem_rigid_under_mpirun_two_ranks(config, tmp_path):
    out = tmp_path / "mpi"
    env = dict(os.environ, OMPI_ALLOW_RUN_AS_ROOT="1", OMPI_ALLOW_RUN_AS_ROOT_CONFIRM="1",
               OPENBLAS_NUM_THREADS="1", OMP_NUM_THREADS="1")
    cmd = ["mpirun", "-n", "2", "--oversubscribe", sys.executable, "-m", "comparisons.cli", "fem", "rigid",
           str(config), "--out", str(out), "--set", "fem.xdmf=false"]
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stdout[-2000:] + proc.stderr[-2000:]
    data = json.loads((out / "resistance.json").read_text())
    assert data["mpi_ranks"] == 2
    for k in ("XA", "YA", "XC", "YC"):
        assert data[k] == pytest.approx(1.0, abs=0.01)
