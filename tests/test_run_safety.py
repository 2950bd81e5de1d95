"""Runs that cannot be lost (issue 17): output folders, the writer lock, interrupts, resume rules,
unreadable files, output bounds, and prompt exits. Each test drives the real `capsule` command
in a subprocess where the behaviour is a process's (signals, locks, exit)."""
import json
import os
import random
import shutil
import signal
import socket
import subprocess
import sys
import time

import numpy as np
import pytest

from bim_capsule.dynamics.simulation import RunExists, simulate
from bim_capsule.io.config import parse_config
from bim_capsule.io.lock import FolderLocked, folder_lock
from bim_capsule.io.trajectory import SERIES, read_trajectory
from comparisons.cli import main as capsule

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
CONFIG = ('[capsule]\nshape = "prolate"\nr_p = 2.0\nlevel = 1\n[membrane]\nCa = 0.1\n'
          '[initial]\nalpha = 0.2\nbeta = 1.0\n[run]\nt_end = {t_end}\noutput_every = 0.01\n'
          'snapshot_every = 0.1\ncheckpoint_every = {ck}\n')


def write_config(folder, t_end=0.05, ck=60.0, name="c.toml"):
    path = folder / name
    path.write_text(CONFIG.format(t_end=t_end, ck=ck))
    return path


def cli(*args, cwd, wait=True):
    """`capsule ARGS` in a subprocess (the checkout's code); (status, stderr) or the Popen."""
    env = dict(os.environ, PYTHONPATH=ROOT)
    p = subprocess.Popen([sys.executable, "-m", "comparisons.cli", *map(str, args)], cwd=cwd, env=env,
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    if not wait:
        return p
    out, err = p.communicate(timeout=300)
    return p.returncode, out + err


def wait_for(pred, timeout=120.0):
    t0 = time.monotonic()
    while not pred():
        if time.monotonic() - t0 > timeout:
            raise TimeoutError("condition not reached")
        time.sleep(0.02)


def assert_same_run(a, b):
    for k in SERIES:
        np.testing.assert_allclose(a[k], b[k], rtol=1e-11, atol=1e-13, err_msg=k)
    np.testing.assert_allclose(a["snapshots_x"], b["snapshots_x"], rtol=1e-11, atol=1e-13)


def holds_lock(folder, proc):
    """Whether proc holds folder's writer lock (it is then inside `capsule`, past start-up)."""
    try:
        return json.loads((folder / ".lock").read_text()).get("pid") == proc.pid
    except (OSError, ValueError):
        return False


def temporaries(folder):
    return [f for f in os.listdir(folder) if f.endswith(".tmp")]


# 1. output folders --------------------------------------------------------------------------

def test_a_folder_holding_a_run_is_refused_unless_resume_or_force(tmp_path, capsys):
    cfg = write_config(tmp_path)
    out = tmp_path / "o"
    assert capsule(["run", str(cfg), "--out", str(out)]) == 0
    before = (out / "trajectory.h5").read_bytes()
    assert capsule(["run", str(cfg), "--out", str(out), "--set", "membrane.Ca=0.2"]) == 2
    err = capsys.readouterr().err
    assert "already holds a run" in err and "--resume" in err and "--force" in err
    assert (out / "trajectory.h5").read_bytes() == before
    # a folder with only a config.toml (a run killed before its first checkpoint) counts too
    (tmp_path / "k").mkdir()
    (tmp_path / "k" / "config.toml").write_text("# a run's\n")
    assert capsule(["run", str(cfg), "--out", str(tmp_path / "k")]) == 2
    # --force replaces it, and the replaced run's analysis.json goes with it
    (out / "analysis.json").write_text("{}")
    assert capsule(["run", str(cfg), "--out", str(out), "--set", "membrane.Ca=0.2", "--force"]) == 0
    assert "Ca = 0.2" in (out / "config.toml").read_text() and not (out / "analysis.json").exists()


def test_force_keeps_the_old_run_until_the_new_one_has_a_checkpoint(tmp_path):
    cfg = parse_config({"capsule": {"shape": "prolate", "r_p": 2.0, "level": 1},
                        "run": {"t_end": 0.05, "output_every": 0.01}})
    simulate(cfg, out_dir=tmp_path)
    before = {f: (tmp_path / f).read_bytes() for f in ("trajectory.h5", "config.toml")}
    with pytest.raises(RunExists):
        simulate(cfg.with_run(t_end=0.06), out_dir=tmp_path)

    class Boom(Exception):
        pass

    from bim_capsule.dynamics.model import CapsuleModel

    class Dies(CapsuleModel):
        calls = 0

        def velocity(self, x):
            Dies.calls += 1
            if Dies.calls > 3:              # after the start, before any checkpoint
                raise Boom()
            return super().velocity(x)

    with pytest.raises(Boom):
        simulate(cfg.with_run(t_end=0.06), out_dir=tmp_path, force=True, model=Dies.from_config(cfg))
    assert {f: (tmp_path / f).read_bytes() for f in before} == before
    assert not (tmp_path / ".lock").exists() and not temporaries(tmp_path)


def test_unusable_out_folders_are_refused_before_the_model_is_built(tmp_path, capsys, monkeypatch):
    cfg = write_config(tmp_path)
    (tmp_path / "afile").write_text("x")
    assert capsule(["run", str(cfg), "--out", str(tmp_path / "afile")]) == 2
    assert "is a file" in capsys.readouterr().err
    # the configuration's own folder: OUT/config.toml is the configuration itself
    own = write_config(tmp_path, name="config.toml")
    assert capsule(["run", str(own), "--out", str(tmp_path), "--force"]) == 2
    assert "would overwrite the configuration" in capsys.readouterr().err
    assert own.read_text() == CONFIG.format(t_end=0.05, ck=60.0)
    # a folder that is not writable (tests run as root, who may write anywhere: ask os.access)
    import bim_capsule.dynamics.model as model_mod
    built = []
    monkeypatch.setattr(model_mod.CapsuleModel, "from_config", classmethod(lambda c, cfg: built.append(1)))
    real_access = os.access
    monkeypatch.setattr(os, "access", lambda p, m: False if str(p).startswith(str(tmp_path / "ro")) else real_access(p, m))
    (tmp_path / "ro").mkdir()
    assert capsule(["run", str(cfg), "--out", str(tmp_path / "ro" / "x")]) == 2
    assert "is not writable" in capsys.readouterr().err and not built


# 2. one writer per folder ----------------------------------------------------------------------

def test_a_second_writer_is_refused_and_a_dead_ones_lock_taken_over(tmp_path):
    cfg = write_config(tmp_path, t_end=1000.0)
    first = cli("run", cfg, "--out", "o", cwd=tmp_path, wait=False)
    try:
        wait_for(lambda: holds_lock(tmp_path / "o", first))
        rc, err = cli("run", cfg, "--out", "o", "--force", cwd=tmp_path)
        assert rc == 2 and f"in use by process {first.pid} on {socket.gethostname()}" in err
        rc, err = cli("run", cfg, "--out", "o", "--resume", cwd=tmp_path)
        assert rc == 2 and f"process {first.pid}" in err
    finally:
        first.kill()
        first.wait()
    assert (tmp_path / "o" / ".lock").exists()             # SIGKILL: the file stays, the flock is gone
    small = write_config(tmp_path, t_end=0.02, name="small.toml")
    rc, err = cli("run", small, "--out", "o", "--force", cwd=tmp_path)
    assert rc == 0, err
    assert f"took over the lock of process {first.pid}" in err
    assert not (tmp_path / "o" / ".lock").exists()


def test_the_lock_is_reentrant_and_refuses_other_hosts(tmp_path):
    with folder_lock(tmp_path):
        with folder_lock(tmp_path):                        # a study worker, then simulate()
            assert (tmp_path / ".lock").exists()
        assert (tmp_path / ".lock").exists()
    assert not (tmp_path / ".lock").exists()
    (tmp_path / ".lock").write_text(json.dumps({"pid": 1, "host": "elsewhere", "since": "then"}))
    with pytest.raises(FolderLocked, match="another host"):
        with folder_lock(tmp_path):
            pass


# 3. SIGINT and SIGTERM --------------------------------------------------------------------------

@pytest.mark.parametrize("sig, status", [(signal.SIGINT, 130), (signal.SIGTERM, 143)])
def test_a_signal_writes_a_checkpoint_and_one_line(tmp_path, sig, status):
    cfg = write_config(tmp_path, t_end=1000.0, ck=0.2)
    p = cli("run", cfg, "--out", "o", cwd=tmp_path, wait=False)
    wait_for(lambda: (tmp_path / "o" / "trajectory.h5").exists())       # the run loop is running
    p.send_signal(sig)
    out, err = p.communicate(timeout=60)
    assert p.returncode == status, err
    assert "Traceback" not in err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and "interrupted at γ̇t = " in lines[0] and "--resume" in lines[0]
    t_said = float(lines[0].split("γ̇t = ")[1].split()[0])
    traj = read_trajectory(tmp_path / "o" / "trajectory.h5")
    assert traj["attrs"]["status"] == "running"
    assert float(traj["checkpoint"]["last_t1"]) == pytest.approx(t_said, rel=1e-5)
    assert not (tmp_path / "o" / ".lock").exists() and not temporaries(tmp_path / "o")


def test_a_run_in_the_background_prints_a_line_per_checkpoint(tmp_path):
    """No terminal, no bar: `capsule run` prints how far it is at each checkpoint (stdout), with its
    rate and the time left; stderr stays free of it."""
    from bim_capsule.dynamics.simulation import progress_line
    assert progress_line(50.0, 100.0, 0.0, 3600.0) == ("checkpoint: γ̇t 50.00 of 100 (50.0 %), 50 γ̇t/h "
                                                      "since γ̇t 0.00, about 1.0 h left")
    assert progress_line(90.0, 100.0, 80.0, 360.0).endswith("100 γ̇t/h since γ̇t 80.00, about 6 min left")
    assert progress_line(80.0, 100.0, 80.0, 0.0) == "checkpoint: γ̇t 80.00 of 100 (80.0 %)"
    cfg = write_config(tmp_path, t_end=0.4, ck=1e-3)
    p = cli("run", cfg, "--out", "o", cwd=tmp_path, wait=False)
    out, err = p.communicate(timeout=300)
    assert p.returncode == 0, err
    lines = [ln for ln in out.splitlines() if ln.startswith("checkpoint: ")]
    assert len(lines) >= 2 and all(" of 0.4 (" in ln and "γ̇t/h since γ̇t 0.00" in ln for ln in lines)
    t = [float(ln.split("γ̇t ")[1].split()[0]) for ln in lines]
    assert t == sorted(t) and 0.0 < t[0] and t[-1] <= 0.4
    assert "checkpoint:" not in err and "it/s" not in err and "γ̇t/s" not in err   # no tqdm bar either


def test_a_signal_during_the_model_build_stops_before_the_first_step(tmp_path, monkeypatch):
    # numba compiles while the model is built; a Ctrl-C then waits for the next safe point
    from bim_capsule.dynamics.interrupt import RunInterrupted
    from bim_capsule.dynamics.model import CapsuleModel
    build = CapsuleModel.from_config.__func__

    def interrupted_build(cls, cfg):
        os.kill(os.getpid(), signal.SIGINT)         # arrives in the middle of the build
        return build(cls, cfg)

    monkeypatch.setattr(CapsuleModel, "from_config", classmethod(interrupted_build))
    cfg = parse_config({"capsule": {"shape": "prolate", "r_p": 2.0, "level": 1}, "run": {"t_end": 0.05}})
    with pytest.raises(RunInterrupted) as info:
        simulate(cfg, out_dir=tmp_path / "o")
    assert info.value.trajectory is None and info.value.exit_status == 130 and info.value.t == 0.0
    assert not (tmp_path / "o" / "trajectory.h5").exists() and not (tmp_path / "o" / ".lock").exists()


# the fault injection: kill a run at random moments, resume each time --------------------------

@pytest.mark.parametrize("sig", [signal.SIGKILL, signal.SIGINT])
def test_killed_and_resumed_at_random_moments_equals_an_uninterrupted_run(tmp_path, sig):
    # checkpoint after every step: most of the run's time is spent writing trajectory.h5, so many
    # of the kills land inside a write
    cfg = write_config(tmp_path, t_end=1.5, ck=1e-9)
    assert cli("run", cfg, "--out", "ref", cwd=tmp_path)[0] == 0
    rng = random.Random(17 + sig)
    out = tmp_path / "o"
    ref = read_trajectory(tmp_path / "ref" / "trajectory.h5")
    kills = restarts = 0
    for _ in range(80):
        args = ["run", cfg, "--out", "o"] + (["--resume"] if (out / "trajectory.h5").exists() else [])
        p = cli(*args, cwd=tmp_path, wait=False)
        if kills < 10:
            wait_for(lambda: holds_lock(out, p) or p.poll() is not None)
            time.sleep(rng.uniform(0.0, 1.5))
            if p.poll() is None:
                p.send_signal(sig)
                kills += 1
        _, err = p.communicate(timeout=120)
        if sig == signal.SIGINT and kills:
            # 130, or the run had finished and the signal came during the interpreter's own exit,
            # where Python has restored the default action (-2; all was written)
            done = p.returncode == -2 and read_trajectory(out / "trajectory.h5")["attrs"]["status"] == "completed"
            assert "Traceback" not in err and (p.returncode in (0, 130) or done), (p.returncode, err)
        if (out / "trajectory.h5").exists() and not (out / ".lock").exists():
            final = read_trajectory(out / "trajectory.h5")
            if final["attrs"]["status"] == "completed":
                # every completed run, however often it was killed on the way, is the uninterrupted one
                assert_same_run(final, ref)
                assert not temporaries(out)
                if kills >= 10:
                    break
                # finished before ten kills landed (a slow start, short sleeps): start it again
                shutil.rmtree(out)
                restarts += 1
    assert kills == 10, (kills, restarts)
    assert read_trajectory(out / "trajectory.h5")["attrs"]["status"] == "completed"
    assert not temporaries(out) and not (out / ".lock").exists()


# 4. resume rules ---------------------------------------------------------------------------------

def test_resume_rules(tmp_path):
    cfg = write_config(tmp_path, t_end=0.04)
    rc, err = cli("run", cfg, "--out", "typo", "--resume", cwd=tmp_path)
    assert rc == 2 and "holds no run to resume" in err and not (tmp_path / "typo" / "trajectory.h5").exists()
    assert cli("run", cfg, "--out", "o", cwd=tmp_path)[0] == 0
    rc, err = cli("run", cfg, "--out", "o", "--resume", "--set", "run.t_end=0.02", cwd=tmp_path)
    assert rc == 2 and "would shorten the run" in err
    assert read_trajectory(tmp_path / "o" / "trajectory.h5")["t"][-1] == pytest.approx(0.04)
    rc, out = cli("run", cfg, "--out", "o", "--resume", "--set", "run.t_end=0.06", cwd=tmp_path)
    assert rc == 0 and "γ̇t = 0.04 → 0.06" in out
    traj = read_trajectory(tmp_path / "o" / "trajectory.h5")
    assert traj["t"][-1] == pytest.approx(0.06) and "t_end = 0.06" in traj["attrs"]["config"]


class _InterruptingModel:
    """The run's model (delegated to), whose velocity sends this process SIGINT at its `after`-th call."""

    def __init__(self, cfg, after):
        from bim_capsule.dynamics.model import CapsuleModel
        self._model, self._after, self._calls = CapsuleModel.from_config(cfg), after, 0

    def __getattr__(self, name):
        return getattr(self._model, name)

    def velocity(self, x):
        self._calls += 1
        if self._calls == self._after:
            os.kill(os.getpid(), signal.SIGINT)
        return self._model.velocity(x)


def test_an_unfinished_run_resumes_from_its_restart_file_alone(tmp_path):
    """A machine lost with trajectory.h5 (and its dense Jacobian): restart.h5, kept in git, resumes it."""
    from bim_capsule.dynamics.interrupt import RunInterrupted
    from comparisons.study.state import stored_run
    cfg = parse_config({"capsule": {"shape": "prolate", "r_p": 2.0, "level": 1},
                        "membrane": {"Ca": 0.1}, "initial": {"alpha": 0.2, "beta": 1.0},
                        "run": {"t_end": 3.0, "output_every": 0.01, "snapshot_every": 0.5}})
    ref = simulate(cfg, out_dir=tmp_path / "ref")
    assert not (tmp_path / "ref" / "restart.h5").exists()          # a completed run needs none
    run = tmp_path / "run"
    with pytest.raises(RunInterrupted):
        simulate(cfg, out_dir=run, model=_InterruptingModel(cfg, 60))
    full, light = read_trajectory(run / "trajectory.h5"), read_trajectory(run / "restart.h5")
    assert "J" in full["checkpoint"] and "J" not in light["checkpoint"]
    assert set(full["checkpoint"]) - set(light["checkpoint"]) == {"J"}
    t_cut = float(light["checkpoint"]["last_t1"])
    assert 0.1 < t_cut < 2.0 and light["t"][-1] <= t_cut
    for k in SERIES:
        np.testing.assert_array_equal(light[k], full[k], err_msg=k)
    os.unlink(run / "trajectory.h5")                                # the machine is gone
    assert stored_run(run)["t_last"] == pytest.approx(light["t"][-1])
    with pytest.raises(RunExists, match="restart.h5"):
        simulate(cfg, out_dir=run)
    notes = []
    out = simulate(cfg, out_dir=run, resume=True, log=notes.append)
    assert any("resuming from" in n and "restart.h5" in n for n in notes)
    assert not (run / "restart.h5").exists() and (run / "trajectory.h5").exists()
    assert out["attrs"]["status"] == "completed" and len(out["t"]) == len(ref["t"])
    before = ref["t"] <= t_cut
    np.testing.assert_allclose(out["p"][before], ref["p"][before], rtol=0, atol=1e-13)
    # after it, a new Jacobian: the same trajectory to the integration tolerance, not to round-off
    dp = np.abs(out["p"] - ref["p"]).max()
    assert dp < 1e-4, dp


def test_an_unstable_run_resumes_only_with_force(tmp_path, monkeypatch):
    from bim_capsule.dynamics import ab2
    monkeypatch.setattr(ab2, "AB2_STABILITY", np.inf)      # let the over-long AB2 step start
    cfg = parse_config({"capsule": {"shape": "prolate", "r_p": 2.0, "level": 1},
                        "membrane": {"Ca": 0.1}, "initial": {"alpha": 0.2, "beta": 1.0},
                        "run": {"scheme": "ab2", "step_factor": 8.0, "t_end": 1.0, "output_every": 0.002}})
    from bim_capsule.dynamics.simulation import RunUnstable
    with pytest.raises(RunUnstable):
        simulate(cfg, out_dir=tmp_path)
    with pytest.raises(ValueError, match="went unstable"):
        simulate(cfg, out_dir=tmp_path, resume=True)
    notes = []
    with pytest.raises(RunUnstable):                       # it is unstable still, but it was let go on
        simulate(cfg, out_dir=tmp_path, resume=True, force=True, log=notes.append)
    assert any("continuing a run that went unstable" in n for n in notes)


# 5. unreadable files, leftover temporaries ------------------------------------------------------

@pytest.mark.parametrize("damage", ["empty", "truncated", "garbage"])
def test_a_damaged_trajectory_gives_one_line_naming_it(tmp_path, damage):
    cfg = write_config(tmp_path)
    assert cli("run", cfg, "--out", "o", cwd=tmp_path)[0] == 0
    f = tmp_path / "o" / "trajectory.h5"
    data = f.read_bytes()
    f.write_bytes({"empty": b"", "truncated": data[: len(data) // 2], "garbage": os.urandom(len(data))}[damage])
    for args in (["analyze", "o"], ["run", cfg, "--out", "o", "--resume"], ["render", "o"]):
        rc, err = cli(*args, cwd=tmp_path)
        lines = [ln for ln in err.splitlines() if ln.strip()]
        assert rc == 2 and "Traceback" not in err, err
        assert len(lines) == 1 and "o/trajectory.h5" in lines[0] and "not a readable trajectory" in lines[0]


def test_damaged_study_and_json_files_are_named(tmp_path):
    from comparisons import study as S
    studies = tmp_path / "studies"
    studies.mkdir()
    (studies / "bad.toml").write_bytes(b'[study]\ntitle = "\xff\xfe"\n')
    (studies / "ok.toml").write_text('[study]\nname = "ok"\ntitle = "fine"\n[base.capsule]\nlevel = 1\n'
                                     '[[cases]]\nname = "a"\n')
    rc, out = cli("study", "list", "--studies", studies, "--results", tmp_path / "r", cwd=tmp_path)
    assert rc == 0, out
    row = {ln.split()[0]: ln for ln in out.splitlines() if ln.split()}
    assert "INVALID" in row["bad"] and "not UTF-8" in row["bad"] and "fine" in row["ok"]
    j = tmp_path / "analysis.json"
    j.write_text('{"C_eff": 1.')
    with pytest.raises(S.StudyError, match="analysis.json: not valid JSON"):
        S.read_json(j)
    assert S.read_json(tmp_path / "missing.json") is None


def test_leftover_temporaries_are_removed_on_the_next_start(tmp_path):
    cfg = write_config(tmp_path)
    out = tmp_path / "o"
    out.mkdir()
    for name in ("tmpab12.h5.tmp", ".config.toml.tmp", ".x7f.tmp"):
        (out / name).write_text("left by a kill")
    (out / "notes.tmp.txt").write_text("the user's")
    rc, err = cli("run", cfg, "--out", "o", cwd=tmp_path)
    assert rc == 0 and "tmpab12.h5.tmp" in err
    assert not temporaries(out) and (out / "notes.tmp.txt").exists()


# 6. output bounds --------------------------------------------------------------------------------

def test_outputs_a_run_asks_for_are_bounded():
    base = {"capsule": {"level": 2}, "run": {"t_end": 2000.0}}
    with pytest.raises(ValueError, match="run.output_every.*at most 1e\\+06"):
        parse_config({**base, "run": {"t_end": 2000.0, "output_every": 1e-6}})
    with pytest.raises(ValueError, match="run.snapshot_every"):
        parse_config({**base, "run": {"t_end": 2000.0, "snapshot_every": 1e-3}})
    with pytest.raises(ValueError, match="GiB at level 6"):             # 2e4 snapshots of 40962 nodes
        parse_config({"capsule": {"level": 6}, "run": {"t_end": 2000.0, "snapshot_every": 0.1}})
    parse_config({**base, "run": {"t_end": 3000.0, "output_every": 0.05}})   # the studies' runs pass


# 7. prompt exits ---------------------------------------------------------------------------------

def test_numba_runs_on_the_threading_layer_the_package_chose():
    import numba
    import bim_capsule
    from bim_capsule.dynamics.model import CapsuleModel
    m = CapsuleModel.from_config(parse_config({"capsule": {"level": 1}}))
    m.velocity(m.rest.x)
    assert numba.threading_layer() == bim_capsule.THREADING_LAYER != "tbb"


def test_exit_watch_kills_a_command_that_outlives_its_summary(tmp_path):
    watch = os.path.join(ROOT, "tools", "exit_watch.py")
    hang = "print('3 passed, 1 xfailed in 2.00s', flush=True); import time; time.sleep(60)"
    t0 = time.monotonic()
    p = subprocess.run([sys.executable, watch, "--limit", "1", "--", sys.executable, "-c", hang],
                       capture_output=True, text=True, timeout=30)
    assert p.returncode == 124 and "had not exited 1 s later" in p.stdout
    assert time.monotonic() - t0 < 10
    ok = "print('3 passed in 2.00s'); import sys; sys.exit(5)"
    p = subprocess.run([sys.executable, watch, "--limit", "5", "--verbose", "--", sys.executable, "-c", ok],
                       capture_output=True, text=True, timeout=30)
    assert p.returncode == 5 and "3 passed in 2.00s" in p.stdout and "after its summary line" in p.stdout


def test_the_cli_exits_promptly_after_a_parallel_run(tmp_path):
    cfg = write_config(tmp_path, t_end=0.05)
    t0 = time.monotonic()
    p = cli("run", cfg, "--out", "o", cwd=tmp_path, wait=False)
    out, err = p.communicate(timeout=300)
    wall = time.monotonic() - t0
    said = float(out.split(" in ")[1].split(" s;")[0])      # "capsule run: γ̇t = 0 → 0.05 (...) in 0.6 s;"
    assert p.returncode == 0 and wall < said + 30, (wall, said)


def test_a_closed_pipe_ends_the_command_quietly(tmp_path):
    # `capsule study list | true`: the reader has gone before the first line; no BrokenPipeError,
    # whether the write fails inside the command, at the final flush, or in argparse's --help
    env = dict(os.environ, PYTHONPATH=ROOT)
    for args in ("study list", "--help"):
        p = subprocess.run(f"{sys.executable} -m comparisons.cli {args} | true", shell=True, cwd=ROOT,
                           env=env, capture_output=True, text=True, timeout=120)
        assert "Traceback" not in p.stderr and "BrokenPipeError" not in p.stderr, (args, p.stderr)


# 8. README's Quick start, verbatim --------------------------------------------------------------

def _quick_start():
    text = open(os.path.join(ROOT, "README.md"), encoding="utf-8").read()
    block = text.split("## Quick start", 1)[1].split("```sh\n", 1)[1].split("```", 1)[0]
    return [ln.split("  #")[0].strip() for ln in block.splitlines() if ln.strip()]


def test_readme_quick_start_runs_verbatim(tmp_path):
    cmds = _quick_start()
    assert len(cmds) >= 5 and all(c.startswith(".venv/bin/capsule ") for c in cmds)
    os.symlink(os.path.join(ROOT, "examples"), tmp_path / "examples")
    bindir = os.path.dirname(sys.executable)
    env = dict(os.environ, PYTHONPATH=ROOT)
    for c in cmds:
        argv = [os.path.join(bindir, "capsule")] + c.split()[1:]
        p = subprocess.run(argv, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=600)
        assert p.returncode == 0, f"{c}\n{p.stdout}\n{p.stderr}"
