"""Old against new analysis of rerun study cases (issue 15): a markdown table.

    .venv/bin/python tools/rerun_table.py --old 51dec15 sweep curved-fit

For each case of the named studies: the analysis.json committed at --old (the analysis of the
first runs, before the orbit classes and the sub-window errors: its "±" is the fit's own standard
error) beside the one in the working tree (the rerun, analysed with the classes and the sub-window
standard errors). C_eff/ℓ_eff of an orbit that crosses the shear plane are the folded values,
marked "folded" (not Jeffery constants, README "Orbit classes"). Δ/σ: the new minus the old C_eff
in units of the new sub-window standard error. Δθ±/θ̄: old → new, with the new analysis's
block-extreme spread [blocks] (README "Uncertainties"). Reads only; writes nothing.
"""
import argparse
import json
import os
import subprocess
import sys

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
from comparisons.study.tables import dev_se  # noqa: E402  (the report's rule for Δθ±'s error)

ROOT = "."          # the checkout whose results/ are compared (--root)


def old_json(commit, path):
    """The file at path (relative to the repository) as committed at commit, parsed; None if absent."""
    try:
        text = subprocess.run(["git", "-C", ROOT, "show", f"{commit}:{path}"], check=True,
                              capture_output=True, text=True).stdout
    except subprocess.CalledProcessError:
        return None
    return json.loads(text)


def new_json(path):
    full = os.path.join(ROOT, path)
    return json.load(open(full)) if os.path.isfile(full) else None


def pm(v, se, n=None, f=".3g"):
    if v is None:
        return "–"
    s = f"{v:{f}}"
    if se is not None:
        s += f" ± {se:.2g}"
    return s + (f" [{n}]" if n else "")


def new_value(a, key):
    """(value, s.e., n, folded?) of C_eff or l_eff in a new analysis."""
    if a.get(key) is not None:
        return a[key], a.get(f"{key}_se"), a.get(f"{key}_n_sub"), False
    if a.get(f"{key}_folded") is not None:
        return a[f"{key}_folded"], a.get(f"{key}_folded_se"), a.get(f"{key}_folded_n_sub"), True
    return None, None, None, False


def dev_cell(old, new, sign):
    """Δθ±/θ̄ old → new with the new block-extreme spread (README "Uncertainties"), or "(no s.e.)"
    for an analysis made before it (no dtheta_rel_se_method)."""
    key = f"dtheta_{sign}_rel"
    o = "–" if old.get(key) is None else f"{old[key]:.3g}"
    if new.get(key) is None:
        return f"{o} → –"
    se = dev_se(new, key)
    return f"{o} → " + (pm(new[key], se, new.get("dtheta_rel_n_blocks")) if se is not None
                        else f"{new[key]:.3g} (no s.e.)")


def rows(study, commit):
    base = os.path.join("results", study)
    cases = sorted(c for c in os.listdir(os.path.join(ROOT, base))
                   if os.path.isfile(os.path.join(ROOT, base, c, "config.toml")))
    for case in cases:
        rel = os.path.join(base, case, "analysis.json")
        old, new = old_json(commit, rel), new_json(rel)
        yield case, old, new


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("studies", nargs="+", help="study names (folders of results/)")
    ap.add_argument("--old", default="51dec15", help="commit holding the first runs' analyses")
    ap.add_argument("--root", default=".", help="the checkout (default: the current folder)")
    args = ap.parse_args(argv)
    global ROOT
    ROOT = args.root
    print("| study | case | old window | old type | old C_eff ± fit s.e. | old ℓ_eff | new window | "
          "class | new C_eff ± s.e. [n] | new ℓ_eff ± s.e. [n] | Δ/σ | Δθ⁺/θ̄ old → new ± s.d. [blocks] | "
          "Δθ⁻/θ̄ old → new ± s.d. [blocks] | C_b trend | v_y | v_z |")
    print("|---" * 16 + "|")
    for study in args.studies:
        for case, old, new in rows(study, args.old):
            o = old or {}
            cells = [study, case, "–" if not old else f"{o['window'][0]:g}–{o['window'][1]:g}",
                     o.get("orbit_type") or o.get("orbit_class") or "–",
                     pm(o.get("C_eff"), o.get("C_eff_err")), pm(o.get("l_eff"), o.get("l_eff_err"))]
            if new is None or "orbit_class" not in new:
                cells += ["not rerun"] + ["–"] * 9
            else:
                c, cse, cn, cf = new_value(new, "C_eff")
                l, lse, ln, lf = new_value(new, "l_eff")
                d = ((c - o["C_eff"]) / cse) if (c is not None and cse and o.get("C_eff") is not None) else None
                tr = new.get("C_b_trend")
                cells += [f"{new['window'][0]:g}–{new['window'][1]:g}", new["orbit_class"],
                          pm(c, cse, cn) + (" (folded)" if cf else ""),
                          pm(l, lse, ln) + (" (folded)" if lf else ""),
                          "–" if d is None else f"{d:+.1f}",
                          dev_cell(o, new, "plus"), dev_cell(o, new, "minus"),
                          "–" if tr is None else (pm(tr, new.get("C_b_trend_se"), f=".2g")
                                                  + (" sig." if new.get("C_b_trend_significant") else "")),
                          pm(new.get("com_y_drift"), new.get("com_y_drift_se"), f=".2g")
                          + (" drift" if new.get("com_y_drift_significant") else ""),
                          pm(new.get("com_z_drift"), new.get("com_z_drift_se"), f=".2g")
                          + (" drift" if new.get("com_z_drift_significant") else "")]
            print("| " + " | ".join(cells) + " |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
