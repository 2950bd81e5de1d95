"""Dense output: node positions at the output times inside an accepted step [t0, t1].

    hermite    cubic Hermite from the end states and velocities (ab2.hermite): 4th order for a
               smooth solution, but the velocities u = f(x) carry the stiff membrane modes that an
               L-stable step damps and the states do not: with h·λ ≫ 1 the cubic overshoots
               by ~ h·|u − (x1 − x0)/h| (at level 4 up to 20-30 % of the shortest edge between
               steps, which shows as spikes in the energies, p and n of the recorded samples;
               at level 3 |Δp| up to 4e-3 against 4e-4 with states, README "Time integration")
    states     the quadratic through the last three accepted states (t_m, x_m), (t0, x0), (t1, x1)
               (Lagrange): 3rd order, the integrator's own, and uses no velocity; the first step
               of a run (no earlier state) falls back to hermite

    resolve_dense_output(setting, n_nodes)   run.dense_output → "hermite" | "states" (the default;
                                             "auto": states from STATES_OUTPUT_NODES nodes on, i.e.
                                             level 4, the default of 2026-12-15 … 21)
    interpolate(kind, prev, interval, t)      x(t) for t in [t0, t1]; prev = (t_m, x_m) or None

Times in 1/γ̇, positions in c.
"""
from .ab2 import hermite

STATES_OUTPUT_NODES = 2000      # "auto": states from here on (level 4 has 2562 nodes, level 3 642)


def resolve_dense_output(setting, n_nodes):
    """The dense output ("hermite" or "states") of run.dense_output for a mesh of n_nodes nodes
    ("auto": states from STATES_OUTPUT_NODES on; RunParams has checked the setting)."""
    if setting == "auto":
        return "states" if n_nodes >= STATES_OUTPUT_NODES else "hermite"
    return setting


def quadratic(tm, xm, t0, x0, t1, x1, t):
    """The quadratic through (tm, xm), (t0, x0), (t1, x1) at t (Lagrange form; distinct times)."""
    lm = (t - t0) * (t - t1) / ((tm - t0) * (tm - t1))
    l0 = (t - tm) * (t - t1) / ((t0 - tm) * (t0 - t1))
    l1 = (t - tm) * (t - t0) / ((t1 - tm) * (t1 - t0))
    return lm * xm + l0 * x0 + l1 * x1


def interpolate(kind, prev, interval, t):
    """x(t) inside interval (t0, x0, u0, t1, x1, u1) by `kind` ("hermite" | "states"); prev is the
    accepted state before x0, (t_m, x_m), or None (then, and for a zero-length interval, hermite)."""
    t0, x0, u0, t1, x1, u1 = interval
    if kind == "states" and prev is not None and prev[0] < t0 < t1:
        return quadratic(prev[0], prev[1], t0, x0, t1, x1, t)
    return hermite(t0, x0, u0, t1, x1, u1, t)
