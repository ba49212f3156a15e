"""Snaps that plain continuation steps over: a limit point between two converged states, seen
in the energy.

Along one smooth branch of equilibria ``x(lam)`` the total energy ``E(lam) = Pi(x(lam), lam)``
changes at the rate ``dE/dlam = dPi/dlam`` at fixed free values (the gradient in x vanishes
at an equilibrium), so over a step from ``a`` to ``b``

    E_b = E_a + (lam_b - lam_a) (s_a + s_b) / 2 + O(h^3),      s = dPi/dlam at fixed x

(the trapezoid rule). Where Newton jumps from the end of a branch (a fold) to another one, the
state leaves its branch and dissipates energy: ``released = E_a + h (s_a + s_b)/2 - E_b`` is
then the energy lost in the snap, while along one branch it is the trapezoid's error,
``-h^3 E'''/12``, small against the second-order part of the change, ``h (s_b - s_a) / 2 =
h^2 E''/2``. A step is a snap (:func:`is_snap`) where its release exceeds
:data:`RELEASE_FRACTION` of that part and the state moved :data:`JUMP_FACTOR` times faster
than on the step before: the path stepped over a limit point between its two states.
Detection costs one energy evaluation per converged step (the slope, a one-sided difference
from the converged energy); at a snap a few Newton solves between the two states bisect the
step to the fold (:func:`locate_fold`).

Minimizers may snap: the state after a snap is an equilibrium (stable, usually), but the path
between is not the equilibrium path, and the parameter of the fold is what a designer needs
to know (``docs/engine.md``, "Limit points the plain path steps over").
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

__all__ = ["FOLD_BISECTIONS", "JUMP_FACTOR", "RELEASE_FRACTION", "TrendPoint", "is_snap",
           "locate_fold", "released", "trend_point"]

#: a step is a snap where it released more than this fraction of the second-order part of
#: its energy change (``|h (s_b - s_a) / 2|``, what the slope's change explains) ...
RELEASE_FRACTION = 0.5
#: ... and moved the state this many times faster (displacement per unit of the parameter)
#: than the step before it. Measured (docs/engine.md, "Limit points the plain path steps
#: over"): along smooth branches (the bilayer, heart, heart-gravity, hinged-square, box
#: paths) the release stays below 0.07 of that part; the snaps measured release 0.5-25 times
#: it and jump 3-90 times faster than the step before.
JUMP_FACTOR = 2.0
#: halvings of the step that locate the fold (:func:`locate_fold`): 1/64 of the step
FOLD_BISECTIONS = 6


@dataclass(frozen=True)
class TrendPoint:
    """A converged state as the energy trend sees it: the parameter, the total energy,
    ``dPi/dlam`` at fixed free values there and the rate at which the step that led to it
    moved the state (``|x - x_before| / |lam - lam_before|``; None at a path's start)."""

    value: float
    energy: float
    slope: float
    rate: float | None = None


def trend_point(energy_at: Callable[[float], float], value: float, energy: float,
                rate: float | None = None) -> TrendPoint | None:
    """The trend point of the converged state with ``energy`` at ``value``; ``energy_at(v)``
    is the total energy of its free values at the parameter ``v``. The slope is a one-sided
    difference with the step ``1e-4 max(1, |value|)`` (its error, that step times
    ``d2Pi/dlam2 / 2``, is far below a snap's release). None where it is not finite."""
    if not math.isfinite(energy):
        return None
    h = 1e-4 * max(1.0, abs(value))
    slope = (energy_at(value + h) - energy) / h
    return (TrendPoint(float(value), float(energy), float(slope), rate)
            if math.isfinite(slope) else None)


def released(a: TrendPoint, b: TrendPoint) -> float:
    """The energy the step from ``a`` to ``b`` lost against its branch's trend (module
    docstring): positive at a snap, the trapezoid's error (either sign) along a branch."""
    return a.energy + 0.5 * (b.value - a.value) * (a.slope + b.slope) - b.energy


def is_snap(a: TrendPoint, b: TrendPoint, reference_rate: float | None = None) -> bool:
    """Whether the step from ``a`` to ``b`` snapped: it released energy against the trend,
    more than :data:`RELEASE_FRACTION` of the part of its change the slopes' change
    explains and more than round-off (1e-9 of the energy), and it moved the state more than
    :data:`JUMP_FACTOR` times faster than ``reference_rate`` (default ``a.rate``, the step
    before; no such test without one)."""
    rel = released(a, b)
    curvature = abs(0.5 * (b.value - a.value) * (b.slope - a.slope))
    if not (rel > RELEASE_FRACTION * curvature and rel > 1e-9 * max(abs(a.energy),
                                                                     abs(b.energy))):
        return False
    reference = a.rate if reference_rate is None else reference_rate
    return reference is None or b.rate is None or b.rate > JUMP_FACTOR * reference


def locate_fold(a: TrendPoint, value_b: float,
                solve: Callable[[float, TrendPoint], "tuple[TrendPoint, object] | None"],
                bisections: int = FOLD_BISECTIONS) -> tuple[float, object | None]:
    """Where the branch through ``a`` ends before ``value_b`` (a snap between them): bisect
    the step, solving at its middle from the last point known on the branch; a solve that
    fails or snaps (:func:`is_snap` against ``a``'s rate) is past the fold. ``solve(value,
    from_point)`` returns (the trend point reached, its state) or None where it fails.
    Returns (the middle of the last bracket, the state of the last point on the branch, or
    None if no solve stayed on it)."""
    lo, hi, last, state = a, value_b, a, None
    for _ in range(bisections):
        mid = 0.5 * (lo.value + hi)
        got = solve(mid, last)
        if got is not None and not is_snap(last, got[0], a.rate):
            lo, last, state = got[0], got[0], got[1]
        else:
            hi = mid
    return 0.5 * (lo.value + hi), state
