"""Two runs of the same cases, both analysed with the issue-15 errors: do the errors hold?

    .venv/bin/python tools/rerun_pairs.py --old a7903f5 sweep curved-fit

For each case whose analysis.json at --old and in the working tree were both made with the
sub-window standard errors (C_eff_n_sub present), and whose configuration is the same: C_eff (the
folded value where the orbit crosses the plane) and ℓ_eff of each run, and
z = (new − old)/√(σ_old² + σ_new²). If the runs are independent realisations of the same orbit
statistics and the errors are honest, z is about standard normal: the summary gives the RMS of z
and the share with |z| > 2 over the cases whose runs differ and stay in one orbit class (a rerun
that reproduces C_eff to 1e-3 relative follows nearly the same trajectory and says nothing about
the error; a rerun that lands in another class is another orbit: both are counted apart).
Δθ±/θ̄: the new block-extreme spread σ_b only (the old analyses may lack it): z = Δ/(√2 σ_b).
σ_b is a standard deviation of a few block extremes (3: 2 degrees of freedom), so z follows
Student's t with n_blocks − 1 degrees of freedom, not the normal law; the summary therefore gives,
for every quantity, the share of pairs with a two-sided p < 0.05 under the law z should follow
(normal for C_eff and ℓ_eff, t for Δθ±), which is 5 % when the errors are honest. Cases of
identical configuration in two studies (curved-fit/fit is sweep/Ca0.12-K0.36) are counted once.
Reads only; writes nothing.
"""
import argparse
import json
import math
import os
import subprocess
import sys

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
import rerun_table as T          # noqa: E402  (old_json, new_json, new_value, rows)

SAME_REL = 1e-3


def z_of(a, sa, b, sb):
    if None in (a, b) or not sa or not sb:
        return None
    return (b - a) / math.hypot(sa, sb)


def p_two_sided(z, dof=None):
    from scipy import stats
    return float(2 * (stats.norm.sf(abs(z)) if dof is None else stats.t.sf(abs(z), dof)))


def summary(name, zs, law="normal"):
    """zs: [(z, dof or None)]."""
    if not zs:
        return f"{name}: no pair with errors"
    rms = math.sqrt(sum(z * z for z, _ in zs) / len(zs))
    low = sum(p_two_sided(z, d) < 0.05 for z, d in zs)
    return (f"{name}: {len(zs)} differing pairs, RMS z = {rms:.2f}, |z| > 2 in {sum(abs(z) > 2 for z, _ in zs)}; "
            f"p < 0.05 under the {law} law in {low} ({100 * low / len(zs):.0f} %; honest errors: 5 %)")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("studies", nargs="+", help="study names (folders of results/)")
    ap.add_argument("--old", required=True, help="commit holding the earlier runs' analyses")
    ap.add_argument("--root", default=".", help="the checkout (default: the current folder)")
    args = ap.parse_args(argv)
    T.ROOT = args.root
    print("| study | case | class old → new | C_eff old | C_eff new | z | ℓ_eff old | ℓ_eff new | z | "
          "Δθ⁺/θ̄ old → new ± σ_b | z | Δθ⁻/θ̄ old → new ± σ_b | z |")
    print("|---" * 13 + "|")
    zc, zl, zd, same, moved, seen = [], [], [], [], [], []
    for study in args.studies:
        for case, old, new in T.rows(study, args.old):
            if not old or not new or "C_eff_n_sub" not in old or "dtheta_rel_se_method" not in new:
                continue
            if old.get("run") != new.get("run"):
                continue                                   # another configuration: not a rerun
            if new.get("run") in seen:
                continue                                   # the same configuration in another study
            seen.append(new.get("run"))
            c0, s0, _, f0 = T.new_value(old, "C_eff")
            c1, s1, _, f1 = T.new_value(new, "C_eff")
            l0, t0, _, _ = T.new_value(old, "l_eff")
            l1, t1, _, _ = T.new_value(new, "l_eff")
            if c0 is not None and c1 is not None and abs(c1 - c0) <= SAME_REL * abs(c0):
                same.append(f"{study}/{case}")
                tag = " (same run)"
            elif old.get("orbit_class") != new.get("orbit_class"):
                moved.append(f"{study}/{case}")
                tag = " (another orbit)"
            else:
                tag = ""
            z1, z2 = z_of(c0, s0, c1, s1), z_of(l0, t0, l1, t1)
            cells = [study, case, f"{old.get('orbit_class')} → {new.get('orbit_class')}{tag}",
                     T.pm(c0, s0) + (" (folded)" if f0 else ""), T.pm(c1, s1) + (" (folded)" if f1 else ""),
                     "–" if z1 is None else f"{z1:+.1f}", T.pm(l0, t0), T.pm(l1, t1),
                     "–" if z2 is None else f"{z2:+.1f}"]
            for sign in ("plus", "minus"):
                k = f"dtheta_{sign}_rel"
                a, b, sb = old.get(k), new.get(k), T.dev_se(new, k)
                z = None if None in (a, b) or not sb else (b - a) / (math.sqrt(2) * sb)
                cells += [f"{'–' if a is None else f'{a:.3g}'} → {T.pm(b, sb)}", "–" if z is None else f"{z:+.1f}"]
                if z is not None and not tag:
                    zd.append((z, max(1, int(new.get("dtheta_rel_n_blocks") or 3) - 1)))
            if not tag:
                zc += [(z1, None)] if z1 is not None else []
                zl += [(z2, None)] if z2 is not None else []
            print("| " + " | ".join(cells) + " |")
    print()
    print(summary("C_eff", zc))
    print(summary("ℓ_eff", zl))
    print(summary("Δθ±/θ̄", zd, law="Student t (n_blocks − 1 dof)"))
    print(f"reproduced C_eff to {SAME_REL:g} (left out): {len(same)}" + (f" ({', '.join(same)})" if same else ""))
    print(f"another orbit class (left out): {len(moved)}" + (f" ({', '.join(moved)})" if moved else ""))
    return 0


if __name__ == "__main__":
    sys.exit(main())
