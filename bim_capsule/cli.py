"""Subcommands of the production solver: `capsule run`, `capsule demo`.

`register(subparsers)` adds them to the `capsule` parser (comparisons/cli.py builds it).
Exit status: 0 done, 2 bad configuration, 3 run went unstable (its data so far kept).
"""
import os
import sys
import time


def _run(config_path, out, sets=(), resume=False, progress=None):
    from .dynamics.simulation import RunUnstable, simulate
    from .io.config import load_config
    try:
        cfg, _ = load_config(config_path, sets)
    except (ValueError, OSError) as e:
        print(f"capsule run: error: {e}", file=sys.stderr)
        return 2, None
    t0 = time.perf_counter()
    try:
        traj = simulate(cfg, out_dir=out, resume=resume, progress=progress)
    except RunUnstable as e:
        print(f"capsule run: {e} (data so far kept in {os.path.join(out, 'trajectory.h5')})", file=sys.stderr)
        return 3, e.trajectory
    except ValueError as e:
        print(f"capsule run: error: {e}", file=sys.stderr)
        return 2, None
    wall = time.perf_counter() - t0
    st = {k[6:]: v for k, v in traj["attrs"].items() if k.startswith("stats_")}
    print(f"capsule run: γ̇t = 0 → {cfg.run.t_end:g} ({cfg.run.scheme}, level {cfg.capsule.level}, "
          f"{len(traj['x_rest'])} nodes) in {wall:.1f} s; {st}")
    print(f"capsule run: wrote {os.path.join(out, 'trajectory.h5')} and {os.path.join(out, 'config.toml')}")
    return 0, traj


def _cmd_run(args):
    return _run(args.config, args.out, args.set, args.resume, args.progress)[0]


def _cmd_demo(args):
    rc, traj = _run(args.config, args.out, resume=False)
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
    r.add_argument("--resume", action="store_true", help="continue from the folder's last checkpoint")
    r.add_argument("--progress", action="store_true", default=None,
                   help="always show the progress bar (default: only on a terminal)")
    r.set_defaults(func=_cmd_run)
    d = sub.add_parser("demo", help="a short demonstration run and its summary")
    d.add_argument("--config", default="examples/demo.toml", help="configuration (default examples/demo.toml)")
    d.add_argument("--out", default="demo-out", help="output folder (default demo-out)")
    d.set_defaults(func=_cmd_demo)
