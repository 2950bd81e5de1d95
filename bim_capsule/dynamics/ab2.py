"""Time integrators for dx/dt = u(x): the study's Adams–Bashforth scheme (and, later, a stiff one).

A stepper holds (t, x, u = u(x)) and advances by `step()`, which returns the interval it covered
as (t0, x0, u0, t1, x1, u1) so that the run loop can interpolate outputs inside it. `state()`
returns a dictionary of arrays from which `restore(state)` continues bit for bit.
"""
import numpy as np


def min_node_distance(x):
    """Smallest distance between any two nodes (units of c)."""
    from scipy.spatial import cKDTree
    d, _ = cKDTree(x).query(x, k=2)
    return float(d[:, 1].min())


def ab2_step_size(x, Ca, step_factor=0.02):
    """The study's step Δt = step_factor · Ca · l, l the minimum node-to-node distance (units 1/γ̇)."""
    return step_factor * Ca * min_node_distance(x)


#: AB2's stability interval on the negative real axis is Δt·|λ| ≤ 1 (the capsule's stiff modes, the
#: membrane's elastic and bending relaxation, are real and negative: benchmarks/bench_spectrum.py)
AB2_STABILITY = 1.0


def spectral_radius(velocity, x, iterations=30, eps=1e-7, seed=0):
    """Estimate |λ|max (units γ̇) of J = ∂u/∂x at x (N, 3) by power iteration on forward-difference
    products J v ≈ (u(x + εv) − u(x)) / ε (|v| = 1, ε in units of c): `iterations` + 1 evaluations
    of `velocity`. The estimate approaches |λ|max from below as the iteration converges (within
    10 % after 30 iterations on the ladder's capsules at levels 2–4, against ARPACK)."""
    u0 = velocity(x)
    v = np.random.default_rng(seed).standard_normal(x.shape)
    v /= np.linalg.norm(v)
    rate = 0.0
    for _ in range(iterations):
        Jv = (velocity(x + eps * v) - u0) / eps
        rate = float(np.linalg.norm(Jv))
        if not np.isfinite(rate) or rate == 0.0:
            break
        v = Jv / rate
    return rate


def check_ab2_step(velocity, x, dt, step_factor, level=None):
    """Raise ValueError naming run.step_factor if the AB2 step dt (1/γ̇) exceeds its stability limit
    1/|λ|max at x (spectral_radius): such a run blows up within a few hundred steps (the study's
    step rule Δt ∝ l_min meets a bending stiffness ∝ l_min⁻³, so it is unstable from level 3 on).
    Returns dt·|λ|max (≤ AB2_STABILITY) otherwise."""
    rate = spectral_radius(velocity, x)
    if dt * rate > AB2_STABILITY:
        at = f" at level {level}" if level is not None else ""
        raise ValueError(
            f"run.step_factor = {step_factor:g} gives the AB2 step Δt = {dt:.3g}, beyond its stability "
            f"limit 1/|λ|max ≈ {1.0 / rate:.3g}{at} (the membrane's stiffest mode relaxes at |λ|max ≈ "
            f"{rate:.3g} γ̇; AB2 is stable for Δt·|λ| ≤ {AB2_STABILITY:g}): use run.step_factor < "
            f"{step_factor * AB2_STABILITY / (dt * rate):.2g}, or run.scheme = \"implicit\"")
    return dt * rate


class AB2:
    """Second-order Adams–Bashforth with a fixed step (forward Euler for the first step).

        x_{n+1} = x_n + Δt (3/2 u_n − 1/2 u_{n−1})
    t_n = t_0 + n Δt is recomputed from n, so long runs accumulate no error in t.
    """
    name = "ab2"

    def __init__(self, velocity, dt):
        if not dt > 0:
            raise ValueError(f"AB2: the step dt must be > 0, got {dt!r}")
        self.velocity = velocity
        self.dt = float(dt)

    def start(self, t, x):
        """Start at time t from positions x (N, 3)."""
        self.t0, self.n = float(t), 0
        self.t, self.x = float(t), np.array(x, dtype=float)
        self.u = self.velocity(self.x)
        self.u_prev = None

    def step(self):
        """Advance one step; returns (t0, x0, u0, t1, x1, u1)."""
        t0, x0, u0 = self.t, self.x, self.u
        if self.u_prev is None:
            x1 = x0 + self.dt * u0                               # forward Euler, first step
        else:
            x1 = x0 + self.dt * (1.5 * u0 - 0.5 * self.u_prev)  # AB2
        self.n += 1
        t1 = self.t0 + self.n * self.dt
        u1 = self.velocity(x1)
        self.t, self.x, self.u, self.u_prev = t1, x1, u1, u0
        return t0, x0, u0, t1, x1, u1

    def stats(self):
        """Counters for reports: number of steps and the step size."""
        return {"steps": self.n, "dt": self.dt}

    def state(self):
        """Everything needed to continue exactly (arrays)."""
        s = {"t0": self.t0, "n": self.n, "t": self.t, "x": self.x, "u": self.u, "dt": self.dt,
             "has_prev": self.u_prev is not None}
        s["u_prev"] = self.u_prev if self.u_prev is not None else np.zeros_like(self.x)
        return s

    def restore(self, s):
        """Continue from a state() dictionary."""
        self.t0, self.n, self.t = float(s["t0"]), int(s["n"]), float(s["t"])
        self.dt = float(s["dt"])
        self.x, self.u = np.array(s["x"]), np.array(s["u"])
        self.u_prev = np.array(s["u_prev"]) if bool(s["has_prev"]) else None


def hermite(t0, x0, u0, t1, x1, u1, t):
    """Cubic Hermite interpolation of x at time t in [t0, t1] from end values and slopes."""
    h = t1 - t0
    s = (t - t0) / h
    h00 = 2 * s**3 - 3 * s**2 + 1
    h10 = s**3 - 2 * s**2 + s
    h01 = -2 * s**3 + 3 * s**2
    h11 = s**3 - s**2
    return h00 * x0 + h10 * h * u0 + h01 * x1 + h11 * h * u1
