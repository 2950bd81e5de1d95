"""Subcommands of the production solver: `capsule run`, `capsule demo`, `capsule bench`.

`register(subparsers)` adds them to the `capsule` parser (comparisons/cli.py builds it).
"""


def _cmd_demo(args):
    from .geometry import CapsuleShape, build_rest_mesh, mesh_statistics
    mesh = build_rest_mesh(CapsuleShape("curved", r_p=4.8, K=0.36, level=2))
    for k, v in mesh_statistics(mesh.x, mesh.faces).items():
        print(f"{k:>14}: {v}")
    return 0


def register(sub):
    """Add the solver's subcommands to an argparse subparsers object."""
    d = sub.add_parser("demo", help="a short demonstration run")
    d.set_defaults(func=_cmd_demo)
