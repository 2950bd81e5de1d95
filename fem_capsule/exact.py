"""Exact resistance functions of a rigid prolate spheroid (references.md; Kim & Karrila).

Semi-axes a (polar) ≥ b = a/r, e = √(1 − 1/r²), L = ln((1 + e)/(1 − e)); normalised by 6πμa
(forces) and 8πμa³ (torques), so that a sphere has X = Y = 1 and YH = 0. Dimensionless.
"""
import numpy as np


def prolate_resistance_functions(r: float) -> dict:
    """XA, YA, XC, YC, YH, B = YH/YC and ℓ = √((1 + B)/(1 − B)) of a prolate spheroid of aspect ratio r ≥ 1."""
    r = float(r)
    if r < 1.0:
        raise ValueError(f"aspect ratio must be ≥ 1, got {r}")
    if r - 1.0 < 1e-6:
        return {"XA": 1.0, "YA": 1.0, "XC": 1.0, "YC": 1.0, "YH": 0.0, "B": 0.0, "ell": 1.0}
    e = np.sqrt(1.0 - 1.0 / r ** 2)
    L = np.log((1.0 + e) / (1.0 - e))
    out = {
        "XA": 8.0 / 3.0 * e ** 3 / (-2.0 * e + (1.0 + e ** 2) * L),
        "YA": 16.0 / 3.0 * e ** 3 / (2.0 * e + (3.0 * e ** 2 - 1.0) * L),
        "XC": 4.0 / 3.0 * e ** 3 * (1.0 - e ** 2) / (2.0 * e - (1.0 - e ** 2) * L),
        "YC": 4.0 / 3.0 * e ** 3 * (2.0 - e ** 2) / (-2.0 * e + (1.0 + e ** 2) * L),
        "YH": 4.0 / 3.0 * e ** 5 / (-2.0 * e + (1.0 + e ** 2) * L),
    }
    out["B"] = out["YH"] / out["YC"]
    out["ell"] = np.sqrt((1.0 + out["B"]) / (1.0 - out["B"]))
    return {k: float(v) for k, v in out.items()}
