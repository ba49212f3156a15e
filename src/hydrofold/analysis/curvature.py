"""Curvature of a deformed strip by a least-squares circle fit.

The nodes of a line of the strip (its interface or mid-line) are taken in the deformed
configuration, projected onto the bending plane (the plane spanned by the length and thickness
directions: in 2D the plane itself, in 3D two chosen coordinate axes), stripped of a fraction of
the length at each end (clamps and free ends perturb the curvature over about one thickness),
and fitted with a circle in two stages:

1. Kasa's algebraic fit: minimize ``sum (x^2 + y^2 + D x + E y + F)^2`` (linear least squares;
   biased towards smaller circles when the points are noisy or cover a short arc);
2. Gauss-Newton on the geometric distances ``d_i = |p_i - c| - R`` starting from the Kasa
   circle (the maximum-likelihood circle for isotropic noise).

Both stages run in coordinates centred on the points and rotated to their principal axes and
scaled by their extent, so that a shallow arc stays well conditioned. A set of points straight
to within 1e-12 of its extent is reported as curvature 0 (radius inf).

Sign: the curvature is positive when the curve, followed in the direction of increasing
``parameter`` (the reference coordinate along the strip), turns counter-clockwise in the
plane ``(plane[0], plane[1])``, i.e. the centre lies on its left. For a strip along +x with
thickness along +y that is a strip that curls up (centre on the +y side).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ..errors import ConfigError, check_range

#: Relative straightness below which a point set is treated as a straight line.
STRAIGHT_TOLERANCE = 1e-12


@dataclass(frozen=True)
class CircleFit:
    """A circle fitted to a deformed line.

    Attributes
    ----------
    curvature : signed curvature 1/R (1/length; sign in the module docstring).
    radius : R = 1 / abs(curvature) (length; inf for a straight line).
    center : ``(2,)`` centre in the bending-plane coordinates ``(plane[0], plane[1])``
        (NaN for a straight line).
    residual : root-mean-square distance of the fitted points from the circle (length).
    n_points : number of points fitted (after trimming).
    turning_angle : signed angle (rad) the fitted points sweep around the centre; the arc
        length of the fitted part is about ``radius * |turning_angle|``.
    """

    curvature: float
    radius: float
    center: np.ndarray
    residual: float
    n_points: int
    turning_angle: float


def fit_circle(points: np.ndarray, max_iterations: int = 50, tol: float = 1e-14
               ) -> tuple[np.ndarray, float, float]:
    """Least-squares circle through ``points`` ``(n, 2)``: Kasa, then Gauss-Newton.

    Returns ``(center (2,), radius, rms distance)``; ``radius = inf`` and a NaN centre when
    the points are straight to within :data:`STRAIGHT_TOLERANCE` of their extent. Needs at
    least 3 points.
    """
    p = np.asarray(points, dtype=float)
    if p.ndim != 2 or p.shape[1] != 2:
        raise ConfigError("points", f"need shape (n, 2), got {p.shape}")
    if p.shape[0] < 3:
        raise ConfigError("points", f"need at least 3 points to fit a circle, got {p.shape[0]}")
    if not np.all(np.isfinite(p)):
        raise ConfigError("points", "coordinates must be finite")
    mean = p.mean(axis=0)
    q = p - mean
    _, sing, Vt = np.linalg.svd(q, full_matrices=False)
    scale = float(sing[0] / np.sqrt(p.shape[0])) or 1.0
    if sing[1] <= STRAIGHT_TOLERANCE * sing[0] or sing[0] == 0.0:
        rms = float(sing[1] / np.sqrt(p.shape[0]))
        return np.full(2, np.nan), np.inf, rms
    q = (q @ Vt.T) / scale  # principal axes, unit RMS extent along the first
    # 1. Kasa: x^2 + y^2 + D x + E y + F = 0
    A = np.column_stack([q, np.ones(q.shape[0])])
    D, E, F = np.linalg.lstsq(A, -np.sum(q * q, axis=1), rcond=None)[0]
    c = -0.5 * np.array([D, E])
    R = float(np.sqrt(max(c @ c - F, 0.0)))
    if not np.isfinite(R) or R > 1.0 / STRAIGHT_TOLERANCE:
        return np.full(2, np.nan), np.inf, float(sing[1] / np.sqrt(p.shape[0]))
    # 2. Gauss-Newton on the geometric distances
    for _ in range(max_iterations):
        diff = q - c
        dist = np.sqrt(np.sum(diff * diff, axis=1))
        r = dist - R
        J = np.column_stack([-diff / dist[:, None], -np.ones(q.shape[0])])
        step = np.linalg.lstsq(J, -r, rcond=None)[0]
        c = c + step[:2]
        R = R + float(step[2])
        if np.max(np.abs(step)) <= tol * max(1.0, R):
            break
    dist = np.sqrt(np.sum((q - c) ** 2, axis=1))
    rms = float(np.sqrt(np.mean((dist - R) ** 2))) * scale
    center = mean + scale * (c @ Vt)
    return center, abs(R) * scale, rms


def measure_curvature(points_deformed: np.ndarray, parameter: np.ndarray | None = None,
                      trim: float = 0.2, plane: Sequence[int] = (0, 1)) -> CircleFit:
    """Curvature of the line through ``points_deformed`` ``(n, 2 or 3)`` by a circle fit.

    Parameters
    ----------
    points_deformed : deformed coordinates of the line's nodes (length units).
    parameter : ``(n,)`` position of each point along the line (e.g. its reference x); it
        orders the points, defines the trimmed ends and the sign. Default: the row order.
    trim : fraction of the parameter range dropped at each end, in [0, 0.5).
    plane : the two coordinate axes of the bending plane (length direction, thickness
        direction); in 3D the points are projected onto it (the third coordinate dropped).

    Returns a :class:`CircleFit` (signed curvature; positive turning counter-clockwise in
    ``plane`` as the parameter grows).
    """
    x = np.asarray(points_deformed, dtype=float)
    if x.ndim != 2 or x.shape[1] not in (2, 3):
        raise ConfigError("points_deformed", f"need shape (n, 2) or (n, 3), got {x.shape}")
    trim = check_range("trim", trim, 0.0, 0.5, low_inclusive=True)
    axes = tuple(int(a) for a in plane)
    if len(axes) != 2 or axes[0] == axes[1] or not all(0 <= a < x.shape[1] for a in axes):
        raise ConfigError("plane", f"need two different axes in 0..{x.shape[1] - 1}, "
                          f"got {tuple(plane)}")
    s = np.arange(x.shape[0], dtype=float) if parameter is None else \
        np.asarray(parameter, dtype=float).reshape(-1)
    if s.shape[0] != x.shape[0]:
        raise ConfigError("parameter", f"need one value per point ({x.shape[0]}), got "
                          f"{s.shape[0]}")
    lo, hi = float(s.min()), float(s.max())
    span = hi - lo
    keep = (s >= lo + trim * span - 1e-12 * span) & (s <= hi - trim * span + 1e-12 * span)
    order = np.flatnonzero(keep)[np.argsort(s[keep], kind="stable")]
    p = x[order][:, axes]
    center, radius, rms = fit_circle(p)
    if not np.isfinite(radius):
        return CircleFit(0.0, np.inf, center, rms, int(p.shape[0]), 0.0)
    angle = np.unwrap(np.arctan2(p[:, 1] - center[1], p[:, 0] - center[0]))
    t = s[order]
    # sign of d(angle)/d(parameter): counter-clockwise travel around the centre
    slope = np.polyfit(t - t.mean(), angle, 1)[0] if np.ptp(t) > 0 else angle[-1] - angle[0]
    sign = 1.0 if slope >= 0 else -1.0
    return CircleFit(sign / radius, radius, center, rms, int(p.shape[0]),
                     float(angle[-1] - angle[0]))


def strip_curvature(mesh, displacement: np.ndarray, region: str | np.ndarray,
                    trim: float = 0.2, plane: Sequence[int] = (0, 1),
                    length_axis: int | None = None) -> CircleFit:
    """Curvature of the nodes of ``region`` of a deformed mesh.

    Parameters
    ----------
    mesh : the :class:`~hydrofold.mesh.Mesh`.
    displacement : ``(n_nodes, dim)`` (or flattened) nodal displacements.
    region : a node, facet or cell region name, or an array of node indices (e.g. the
        interface nodes y = a2, from ``mesh.with_node_region``).
    trim, plane : as in :func:`measure_curvature`.
    length_axis : reference coordinate that orders the nodes (default ``plane[0]``).
    """
    nodes = mesh.nodes_of(region) if isinstance(region, str) else \
        np.asarray(region, dtype=np.int64)
    u = np.asarray(displacement, dtype=float).reshape(mesh.n_nodes, mesh.dim)
    axis = int(plane[0]) if length_axis is None else int(length_axis)
    if not 0 <= axis < mesh.dim:
        raise ConfigError("length_axis", f"{axis} is outside the allowed range "
                          f"0..{mesh.dim - 1}")
    X = mesh.points[nodes]
    return measure_curvature(X + u[nodes], X[:, axis], trim, plane)


def result_curvature(result, region: str | np.ndarray, step: int = -1, trim: float = 0.2,
                     plane: Sequence[int] = (0, 1), length_axis: int | None = None
                     ) -> CircleFit:
    """:func:`strip_curvature` of step ``step`` (index into ``result.steps``) of a
    :class:`~hydrofold.solvers.SimulationResult`."""
    if not result.steps:
        raise ConfigError("result", "has no converged steps")
    state = result.steps[step]
    return strip_curvature(result.potential.mesh, state.displacement, region, trim, plane,
                           length_axis)


def curvature_history(result, region: str | np.ndarray, outputs_only: bool = True,
                      trim: float = 0.2, plane: Sequence[int] = (0, 1),
                      length_axis: int | None = None) -> tuple[np.ndarray, list[CircleFit]]:
    """``(temperatures (n,) K, fits)`` over the output steps (or every step) of a result."""
    states = result.outputs if outputs_only else result.steps
    mesh = result.potential.mesh
    fits = [strip_curvature(mesh, st.displacement, region, trim, plane, length_axis)
            for st in states]
    return np.array([st.temperature for st in states], dtype=float), fits
