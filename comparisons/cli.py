"""The `capsule` command line: one parser, each package registers its own subcommands.

bim_capsule.cli     run, demo, bench          (the production solver)
fem_capsule.cli     fem rigid, fem velocity   (the finite-element reference)
comparisons.*       analyze, render, validate (analysis and cross-checks)
This module is the only place that imports all three (comparisons may import both solvers).
"""
import argparse
import importlib
import sys

from bim_capsule import __version__

# modules that define register(subparsers); a missing one (not yet written) is skipped
_COMMAND_MODULES = ("bim_capsule.cli", "fem_capsule.cli", "comparisons.analysis_cli",
                    "comparisons.validate_cli", "comparisons.study_cli")


def build_parser():
    """The full argument parser of `capsule`."""
    p = argparse.ArgumentParser(prog="capsule",
                                description="Deformable capsules in Stokes shear flow: "
                                            "boundary-integral solver, FEM reference, comparisons.")
    p.add_argument("--version", action="version", version=f"capsule {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
    for name in _COMMAND_MODULES:
        try:
            mod = importlib.import_module(name)
        except ModuleNotFoundError as e:
            if e.name != name:
                raise
            continue
        mod.register(sub)
    return p


def main(argv=None):
    """Entry point of the `capsule` console script; returns the exit status."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 0
    return int(args.func(args) or 0)


if __name__ == "__main__":
    sys.exit(main())
