"""Subcommands of the production solver: `capsule run`, `capsule demo`.

`register(subparsers)` adds them to the `capsule` parser (comparisons/cli.py builds it).
Exit status: 0 done, 2 bad input (configuration, output folder, resume rules, a folder another
run holds), 3 run went unstable (its data so far kept), 130 / 143 interrupted by SIGINT / SIGTERM
(its checkpoint written: `--resume` continues it).
"""
import os
import shlex
import sys
import time


def check_out_dir(out, config_path=None, resume=False):
    """A message if `out` cannot take a run's output (not writable, or its config.toml is the
    configuration file itself), else None. Cheap: run before the model is built; simulate()
    refuses an out that is a file."""
    folder = out if os.path.isdir(out) else os.path.dirname(os.path.abspath(out))
    while not os.path.exists(folder):                  # the nearest ancestor that exists
        folder = os.path.dirname(folder)
    if not os.access(folder, os.W_OK | os.X_OK):
        return f"--out {out}: {folder} is not writable"
    target = os.path.join(out, "config.toml")
    if config_path and not resume and os.path.exists(target) and os.path.samefile(config_path, target):
        return (f"--out {out} would overwrite the configuration {config_path} itself "
                "(the run writes its resolved configuration to OUT/config.toml); choose another folder")
    return None


def _command(config_path, out, sets, resume, force):
    parts = ["capsule", "run", config_path, "--out", out] + [a for s in sets for a in ("--set", s)]
    return " ".join(shlex.quote(p) for p in parts + ["--resume"] * resume + ["--force"] * force)


def _run(config_path, out, sets=(), resume=False, progress=None, force=False):
    from .dynamics.interrupt import RunInterrupted
    from .dynamics.simulation import RunUnstable, simulate
    from .io.config import load_config
    from .io.lock import FolderLocked

    def fail(msg, status=2):
        print(f"capsule run: error: {msg}", file=sys.stderr)
        return status, None

    try:
        cfg, _ = load_config(config_path, sets)
    except (ValueError, OSError) as e:
        return fail(e)
    problem = check_out_dir(out, config_path, resume)
    if problem:
        return fail(problem)
    if progress is None and not sys.stderr.isatty():
        progress = "lines"                  # in the background: a line per checkpoint, no bar
    t0 = time.perf_counter()
    try:
        traj = simulate(cfg, out_dir=out, resume=resume, progress=progress, force=force,
                        command=_command(config_path, out, sets, resume, force))
    except RunUnstable as e:
        print(f"capsule run: {e} (data so far kept in {os.path.join(out, 'trajectory.h5')}; "
              "--resume --force continues it anyway)", file=sys.stderr)
        return 3, e.trajectory
    except RunInterrupted as e:
        if e.trajectory is None:
            print(f"capsule run: interrupted before the first step at γ̇t = {e.t:.6g} (nothing new "
                  f"written); run again with: {_command(config_path, out, sets, resume, force)}",
                  file=sys.stderr)
        else:
            print(f"capsule run: interrupted at γ̇t = {e.t:.6g} (checkpoint written); resume with: "
                  f"{_command(config_path, out, sets, True, False)}", file=sys.stderr)
        return e.exit_status, e.trajectory
    except (ValueError, FolderLocked, OSError) as e:
        return fail(e)
    wall = time.perf_counter() - t0
    st = {k[6:]: v for k, v in traj["attrs"].items() if k.startswith("stats_")}
    t_a, t_b = traj["interval"]
    print(f"capsule run: γ̇t = {t_a:g} → {t_b:g} ({cfg.run.scheme}, level {cfg.capsule.level}, "
          f"{len(traj['x_rest'])} nodes) in {wall:.1f} s; {st}")
    print(f"capsule run: wrote {os.path.join(out, 'trajectory.h5')} and {os.path.join(out, 'config.toml')}")
    return 0, traj


def _cmd_run(args):
    return _run(args.config, args.out, args.set, args.resume, args.progress, args.force)[0]


def _cmd_demo(args):
    rc, traj = _run(args.config, args.out, resume=False, force=True)
    if rc == 0:
        p, t = traj["p"], traj["t"]
        import numpy as np
        phi = np.unwrap(np.arctan2(p[:, 0], p[:, 1]))
        print(f"capsule demo: the capsule turned by Δφ = {phi[-1] - phi[0]:.3f} rad in γ̇t = {t[-1]:g}; "
              f"volume change {traj['volume'][-1] / traj['volume'][0] - 1:+.2e}")
    return rc


def register(sub):
    """Add the solver's subcommands to an argparse subparsers object."""
    r = sub.add_parser("run", help="simulate a capsule in shear (BIM) from a TOML configuration")
    r.add_argument("config", help="TOML configuration ([capsule], [membrane], [initial], [run])")
    r.add_argument("--out", required=True, help="output folder (trajectory.h5, config.toml)")
    r.add_argument("--set", action="append", default=[], metavar="TABLE.KEY=VALUE",
                   help="override a configuration value (repeatable)")
    r.add_argument("--resume", action="store_true",
                   help="continue the folder's run from its last checkpoint (run.t_end may grow)")
    r.add_argument("--force", action="store_true",
                   help="replace the run the folder holds (kept until the new run's first "
                        "checkpoint); with --resume: continue a run that went unstable")
    r.add_argument("--progress", action="store_true", default=None,
                   help="always show the progress bar (default: only on a terminal; otherwise a line "
                        "per checkpoint on stdout: γ̇t reached, the rate, the time left)")
    r.set_defaults(func=_cmd_run)
    d = sub.add_parser("demo", help="a short demonstration run and its summary")
    d.add_argument("--config", default="examples/demo.toml", help="configuration (default examples/demo.toml)")
    d.add_argument("--out", default="demo-out", help="output folder (default demo-out)")
    d.set_defaults(func=_cmd_demo)
