"""`capsule validate [--quick] [--out validation] [--report-only]`: run the validation suite, write its
report (or, with --report-only, rewrite report.md and figures/ from an existing summary.json)."""
import sys
import time


def _report_only(folder):
    import json
    import os
    from .validate import write_report_md
    path = os.path.join(folder, "summary.json")
    if not os.path.isfile(path):
        print(f"capsule validate: error: --report-only needs {path} (run capsule validate first)", file=sys.stderr)
        return 2
    with open(path) as fh:
        s = write_report_md(json.load(fh), folder)
    print(f"capsule validate: rewrote {folder}/report.md and its figures from {path}")
    return 0 if s["passed"] else 1


def _cmd_validate(args):
    from .validate import run_validation, write_report
    if args.report_only:
        return _report_only(args.out)
    t0 = time.perf_counter()
    cmd = "capsule validate" + (" --quick" if args.quick else "")

    def save(checks, extra):        # the report so far, after every group: nothing is lost
        return write_report(checks, dict(extra, wall_s=time.perf_counter() - t0), args.out, cmd)

    checks, extra = run_validation(quick=args.quick, on_group=save)
    s = save(checks, extra)
    for c in checks:
        print(f"{'PASS' if c.passed else 'FAIL'}  {c.name}: {c.value:.5g} (reference {c.reference:.5g}, "
              f"tolerance {c.tolerance:.3g} {c.kind})")
    print(f"capsule validate: {sum(c.passed for c in checks)}/{len(checks)} passed in "
          f"{time.perf_counter() - t0:.0f} s; report {args.out}/report.md, {args.out}/summary.json")
    return 0 if s["passed"] else 1


def register(sub):
    """Add `validate` to the capsule parser."""
    v = sub.add_parser("validate", help="run the validation suite (BIM vs exact, published, Jeffery, FEM)")
    v.add_argument("--quick", action="store_true", help="coarse checks only (≤ 15 min on 2 cores)")
    v.add_argument("--out", default="validation", help="output folder (default validation/)")
    v.add_argument("--report-only", action="store_true",
                   help="rewrite report.md and the figures from OUT/summary.json, running nothing")
    v.set_defaults(func=_cmd_validate)


