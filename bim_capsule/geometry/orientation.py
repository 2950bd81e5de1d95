"""Body orientation of the capsule (physics.md, "Observables"): p, n, initial orientation (α, β).

p is the unit end-to-end vector (right tip − left tip); n the unit body normal, the component
perpendicular to p of (marker − midpoint of the tips). At rest p = x̂ and n = ŷ.
"""
import numpy as np


def end_to_end(x, tips):
    """Unit end-to-end vector p = (x_right − x_left)/|…| for tips = (left, right) node indices."""
    d = x[tips[1]] - x[tips[0]]
    return d / np.linalg.norm(d)


def body_normal(x, tips, marker):
    """Unit body normal n: the part of (x_marker − tip midpoint) perpendicular to p, normalised."""
    p = end_to_end(x, tips)
    v = x[marker] - 0.5 * (x[tips[0]] + x[tips[1]])
    v = v - np.dot(v, p) * p
    return v / np.linalg.norm(v)


def orientation_frame(alpha: float, beta: float):
    """Rotation R (3×3) taking the rest frame (x̂, ŷ, ẑ) to (p, n, p × n) for the angles (α, β).

    p = (cos α, 0, sin α); n' = (−sin α, 0, cos α); n = cos β n' + sin β ŷ (radians).
    (α, β) = (0, π/2) is the identity (p = x̂, n = ŷ); (0, 0) gives p = x̂, n = ẑ.
    """
    p = np.array([np.cos(alpha), 0.0, np.sin(alpha)])
    n_prime = np.array([-np.sin(alpha), 0.0, np.cos(alpha)])
    n = np.cos(beta) * n_prime + np.sin(beta) * np.array([0.0, 1.0, 0.0])
    return np.column_stack([p, n, np.cross(p, n)])


def place(x_rest, tips, marker, alpha: float, beta: float):
    """Initial node positions: the rest mesh turned to orientation (α, β), tip midpoint at the origin.

    The rest mesh's own p and n (x̂ and ŷ for the shapes of physics.md) are mapped to the p and n of
    `orientation_frame(alpha, beta)`. Lengths in units of c, angles in radians.
    """
    p0 = end_to_end(x_rest, tips)
    n0 = body_normal(x_rest, tips, marker)
    R0 = np.column_stack([p0, n0, np.cross(p0, n0)])
    R = orientation_frame(alpha, beta) @ R0.T
    mid = 0.5 * (x_rest[tips[0]] + x_rest[tips[1]])
    return (x_rest - mid) @ R.T
