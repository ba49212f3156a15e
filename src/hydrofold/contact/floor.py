"""A rigid floor plane: the IPC log barrier on the distance of each surface vertex to a plane.

For a vertex at ``x`` the signed distance to the plane through ``p`` with unit normal ``n``
is ``s = n . (x - p)`` (positive on the side the body starts on). The energy is the same
barrier ipctk puts on every other contact pair, written on squared distances as ipctk does::

    E_floor = kappa * sum_v b(s_v^2, dhat^2),   b(x, D) = -(x - D)^2 ln(x / D) for 0 < x < D

(zero for ``s >= dhat``; units: kappa times length^4, the same as ipctk's barrier potential).
With ``g(s) = b(s^2, D)``: ``dg/ds = 2 s b'(s^2)`` and ``d2g/ds2 = 2 b'(s^2) + 4 s^2 b''(s^2)``;
the Hessian of a vertex is ``kappa g''(s) n n^T`` (rank one), whose PSD projection is
``kappa max(g'', 0) n n^T``.

The collision-free step of a straight move ``x -> x + a dx`` is analytic: with ``s0`` and
``s1`` the distances at ``a = 0`` and ``1``, a vertex moving towards the plane keeps at least
a fraction ``1 - c`` of its distance for ``a <= c s0 / (s0 - s1)`` (``c = 0.8``, the same
conservative rescaling as ipctk's tight-inclusion CCD).

All functions are pure: positions ``(n_vertices, dim)`` in, arrays out.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Fraction of the time of impact a step may take (the same as ipctk's CCD default).
CONSERVATIVE_RESCALING = 0.8


@dataclass(frozen=True)
class FloorPlane:
    """A plane through ``point`` ``(dim,)`` with unit ``normal`` ``(dim,)`` pointing to the
    side the body may occupy."""

    point: np.ndarray
    normal: np.ndarray

    def signed_distance(self, x: np.ndarray) -> np.ndarray:
        """``(n_vertices,)`` distances of ``x`` ``(n_vertices, dim)`` (length units)."""
        return (np.asarray(x) - self.point) @ self.normal


def _barrier_derivatives(s: np.ndarray, dhat: float):
    """g(s), g'(s), g''(s) of ``g(s) = b(s^2, dhat^2)`` for ``0 < s < dhat`` (vectorized)."""
    D = dhat * dhat
    x = s * s
    log = np.log(x / D)
    b = -((x - D) ** 2) * log
    db = (D - x) * (2.0 * log - D / x + 1.0)
    d2b = -2.0 * log - 4.0 * (x - D) / x + ((x - D) / x) ** 2
    return b, 2.0 * s * db, 2.0 * db + 4.0 * x * d2b


def floor_value(floor: FloorPlane, x: np.ndarray, dhat: float, stiffness: float) -> float:
    """Barrier energy of the vertices ``x`` ``(n_vertices, dim)`` against the plane; ``inf``
    if a vertex is on or behind it."""
    s = floor.signed_distance(x)
    if np.any(s <= 0.0):
        return np.inf
    active = s < dhat
    if not np.any(active):
        return 0.0
    b, _, _ = _barrier_derivatives(s[active], dhat)
    return float(stiffness * np.sum(b))


def floor_gradient(floor: FloorPlane, x: np.ndarray, dhat: float,
                   stiffness: float) -> np.ndarray:
    """Gradient ``(n_vertices, dim)`` of :func:`floor_value` with respect to ``x``."""
    s = floor.signed_distance(x)
    out = np.zeros_like(np.asarray(x, dtype=float))
    active = (s < dhat) & (s > 0.0)
    if np.any(active):
        _, dg, _ = _barrier_derivatives(s[active], dhat)
        out[active] = stiffness * dg[:, None] * floor.normal[None, :]
    return out


def floor_hessian_blocks(floor: FloorPlane, x: np.ndarray, dhat: float, stiffness: float,
                         project: bool = True) -> tuple[np.ndarray, np.ndarray]:
    """(active vertex indices ``(n_active,)``, their Hessian blocks ``(n_active, dim, dim)``).

    ``project`` clamps the one possibly negative eigenvalue ``kappa g''`` to zero."""
    s = floor.signed_distance(x)
    active = np.flatnonzero((s < dhat) & (s > 0.0))
    _, _, d2g = _barrier_derivatives(s[active], dhat)
    if project:
        d2g = np.maximum(d2g, 0.0)
    nn = np.outer(floor.normal, floor.normal)
    return active, stiffness * d2g[:, None, None] * nn[None, :, :]


def floor_max_step(floor: FloorPlane, x0: np.ndarray, x1: np.ndarray) -> float:
    """Largest fraction in (0, 1] of the straight move ``x0 -> x1`` (both
    ``(n_vertices, dim)``) that keeps every vertex at least ``1 - c`` of its distance in front
    of the plane (``c`` = :data:`CONSERVATIVE_RESCALING`); 1 if no vertex approaches it."""
    s0 = floor.signed_distance(x0)
    s1 = floor.signed_distance(x1)
    approaching = s1 < s0
    if not np.any(approaching):
        return 1.0
    a = CONSERVATIVE_RESCALING * s0[approaching] / (s0[approaching] - s1[approaching])
    return float(min(1.0, np.min(a)))


def floor_min_distance(floor: FloorPlane, x: np.ndarray) -> float:
    """Smallest signed distance of ``x`` ``(n_vertices, dim)`` to the plane."""
    return float(np.min(floor.signed_distance(x)))
