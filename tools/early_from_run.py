"""Take a ladder case's early samples (comparisons/study/early.py) from another run folder: a rerun
of the case's first γ̇t when its trajectory was not kept (CASE/early.h5), or with --floor the same
case at a tighter tolerance, the time-integration floor of the short-time table (CASE/early-tight.h5):

    capsule run results/ladder/CASE/config.toml --set run.t_end=101 --out /tmp/CASE
    python tools/early_from_run.py /tmp/CASE results/ladder/CASE
    capsule run results/ladder/CASE/config.toml --set run.t_end=101 --set run.rtol=1e-6 \\
        --set run.atol=1e-8 --out /tmp/CASE-tight
    python tools/early_from_run.py /tmp/CASE-tight results/ladder/CASE --floor

The run's configuration must be the case's (CASE/config.toml) except the resumable keys (run.t_end,
run.checkpoint_every, run.dense_output), and with --floor also run.rtol and run.atol, which must
then be tighter: checked before anything is written. The samples are written when the case has
none yet or the run reaches further than those it has; --replace writes them anyway, e.g. to
replace samples taken with run.dense_output = "hermite" by a rerun's with "states".
"""
import argparse
import os
import sys

from bim_capsule.io.config import RESUMABLE_KEYS, config_difference, load_config
from comparisons.study.early import EARLY_FILE, FLOOR_FILE, extract_early, refresh_early, write_early


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("run_dir", help="folder with trajectory.h5 and config.toml of the rerun")
    ap.add_argument("case_dir", help="the case's results folder (its config.toml is the reference)")
    ap.add_argument("--t-max", type=float, default=100.0, help="γ̇t kept (default 100)")
    ap.add_argument("--floor", action="store_true",
                    help=f"the run is the case at a tighter rtol/atol: write {FLOOR_FILE}")
    ap.add_argument("--replace", action="store_true",
                    help="write the samples even when the case's reach as far (another dense output)")
    a = ap.parse_args(argv)
    mine, ref = (load_config(os.path.join(d, "config.toml"))[0] for d in (a.run_dir, a.case_dir))
    ignore = RESUMABLE_KEYS + (("run.rtol", "run.atol") if a.floor else ())
    diff = config_difference(mine, ref, ignore=ignore)
    if diff:
        sys.exit(f"{a.run_dir}/config.toml is not the configuration of {a.case_dir}: differs in {', '.join(diff)}")
    if a.floor and not (mine.run.rtol < ref.run.rtol and mine.run.atol <= ref.run.atol):
        sys.exit(f"--floor: run.rtol {mine.run.rtol:g} / run.atol {mine.run.atol:g} must be tighter than the "
                 f"case's {ref.run.rtol:g} / {ref.run.atol:g}")
    name = FLOOR_FILE if a.floor else EARLY_FILE
    if a.replace:
        write_early(a.case_dir, extract_early(os.path.join(a.run_dir, "trajectory.h5"), a.t_max), name)
        wrote = True
    else:
        wrote = refresh_early(a.run_dir, a.case_dir, a.t_max, name)
    print(f"{os.path.join(a.case_dir, name)}: {'written' if wrote else 'kept (the run does not reach further)'}")


if __name__ == "__main__":
    main()
