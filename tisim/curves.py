"""Measures on a force-displacement curve (arrays of converged increments, d in m, F in N/m).

The contact stiffness of the study is a secant F(d_max) / d_max; a tangent
dF/dd at a given force is the alternative a designer may prefer (the feel of a
cell at a grip force). Both are plane-strain values in N/m^2.
"""

from __future__ import annotations

import numpy as np

STIFFNESS_KINDS = ("secant", "tangent")


def secant_stiffness(d: np.ndarray, F: np.ndarray) -> float:
    """F / d at the last converged increment."""
    if len(d) < 2 or d[-1] <= 0:
        return float("nan")
    return float(F[-1] / d[-1])


def force_bracket(F: np.ndarray, force: float) -> tuple[int, float] | None:
    """(k, t): the curve first reaches `force` at t in [0, 1] of the way from increment
    k - 1 to k (linear in the load); None if it never does."""
    above = np.flatnonzero(F >= force)
    if len(above) == 0 or above[0] == 0:
        return None
    k = int(above[0])
    return k, float((force - F[k - 1]) / (F[k] - F[k - 1]))


def displacement_at_force(d: np.ndarray, F: np.ndarray, force: float) -> float:
    """d where the piecewise-linear curve first reaches `force` (nan if it never does)."""
    b = force_bracket(F, force)
    if b is None:
        return float("nan")
    k, t = b
    return float(d[k - 1] + t * (d[k] - d[k - 1]))


def tangent_stiffness_at_force(d: np.ndarray, F: np.ndarray, force: float) -> float:
    """dF/dd at `force` on the parabola through the three increments around where the
    curve reaches it, evaluated where that parabola equals `force` (exact for a
    quadratic curve, second order in the increment size); nan if never reached."""
    x = displacement_at_force(d, F, force)
    if not np.isfinite(x) or len(d) < 3:
        return float("nan")
    k = int(np.clip(np.searchsorted(d, x), 1, len(d) - 2))
    c = np.polyfit(d[k - 1 : k + 2], F[k - 1 : k + 2], 2)
    roots = np.roots([c[0], c[1], c[2] - force])
    roots = roots[np.isreal(roots)].real
    if len(roots):
        x = float(roots[np.argmin(np.abs(roots - x))])
    return float(2.0 * c[0] * x + c[1])


def stiffness(d: np.ndarray, F: np.ndarray, kind: str = "secant", at_force: float | None = None) -> float:
    """Contact stiffness of a curve in N/m^2: `secant` F(d_max)/d_max, or `tangent` dF/dd at `at_force` (N/m)."""
    if kind == "secant":
        return secant_stiffness(d, F)
    if kind == "tangent":
        if at_force is None:
            raise ValueError("tangent stiffness needs a force (at_force)")
        return tangent_stiffness_at_force(d, F, at_force)
    raise ValueError(f"stiffness kind {kind!r}: expected one of {STIFFNESS_KINDS}")
