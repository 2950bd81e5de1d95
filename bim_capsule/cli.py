"""The `capsule` command line: `capsule --help` lists the subcommands."""
import argparse
import sys

from . import __version__


def _cmd_demo(args):
    from .geometry import CapsuleShape, build_rest_mesh, mesh_statistics
    mesh = build_rest_mesh(CapsuleShape("curved", r_p=4.8, K=0.36, level=2))
    for k, v in mesh_statistics(mesh.x, mesh.faces).items():
        print(f"{k:>14}: {v}")
    return 0


def build_parser():
    p = argparse.ArgumentParser(prog="capsule", description=__doc__)
    p.add_argument("--version", action="version", version=f"capsule {__version__}")
    sub = p.add_subparsers(dest="command", metavar="COMMAND")
    d = sub.add_parser("demo", help="a short demonstration run")
    d.set_defaults(func=_cmd_demo)
    return p


def main(argv=None):
    """Entry point of the `capsule` console script."""
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 0
    return args.func(args)


if __name__ == "__main__":
    sys.exit(main())
