"""The gradient check of a design: the adjoint gradient against finite differences of the
objective along random directions.

Each difference is of the objective at designs that keep the mesh of the checked design and
lie within the bounds (the scaled variables in [0, 1]): the central difference
``(J(z + h d) - J(z - h d)) / 2h`` where both sides do, else the one-sided difference of the
same order on the side that does, ``(-3 J(z) + 4 J(z + h d) - J(z + 2h d)) / 2h`` (or its
mirror). A mesh-moving variable whose step changes a cell count (a builder that spreads its
cells by length, at a rounding of its divisions) leaves the objective's discretisation: the
objective jumps there and no difference across it means anything, and the adjoint's ``dX/dv``
is one-sided there too (:meth:`~hydrofold.design.problem.DesignProblem.coordinate_map`).

A check that cannot be made (no step along a direction keeps the mesh on either side, or every
forward solve of a step fails) raises :class:`GradientCheckError` saying why; a check that is
made returns a :class:`GradientCheck`, finite in every number, whose ``passed`` says whether
the largest relative error is within the tolerance.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, Sequence

import numpy as np

from ..errors import ConvergenceError, HydrofoldError
from ..solvers import NewtonOptions
from .variables import StructureVariable

if TYPE_CHECKING:
    from .problem import DesignProblem, Evaluation, WarmStart

__all__ = ["DEFAULT_STEPS", "GradientCheck", "GradientCheckError", "TIGHT_NEWTON",
           "check_gradient"]

#: Newton settings of the gradient check: forward solves converged to round-off.
TIGHT_NEWTON = NewtonOptions(rtol=1e-12, atol=1e-14, xtol=1e-14, max_iterations=60)
#: the steps of the sweep (in the scaled variables), largest first
DEFAULT_STEPS = (1e-2, 3e-3, 1e-3, 3e-4, 1e-4, 3e-5, 1e-5, 3e-6, 1e-6)


class GradientCheckError(HydrofoldError):
    """The gradient check could not be made (the message says why)."""


@dataclass(frozen=True, eq=False)
class GradientCheck:
    """The result of :func:`check_gradient`: the number of directions, the chosen step and
    the sweep along the first direction (``(h, difference, scheme)``, scheme ``"central"``,
    ``"forward"`` or ``"backward"``; ``skipped``: ``(h, reason)`` of the steps that could not
    be differenced), the adjoint and finite-difference directional derivatives, their scheme
    and relative errors, the largest error against ``tolerance`` (``passed``), the gradient's
    norm, and ``base``: the evaluation at the checked design (its ``warm`` seeds what
    follows)."""

    directions: int
    step: float
    sweep: tuple[tuple[float, float, str], ...]
    skipped: tuple[tuple[float, str], ...]
    adjoint: tuple[float, ...]
    finite_difference: tuple[float, ...]
    schemes: tuple[str, ...]
    relative_errors: tuple[float, ...]
    max_relative_error: float
    tolerance: float
    passed: bool
    gradient_norm: float
    base: Evaluation

    def to_json(self) -> dict[str, Any]:
        """A JSON-ready dict (``design.json``'s ``gradient_check``)."""
        return {"directions": self.directions, "step": self.step,
                "sweep": [list(s) for s in self.sweep],
                "skipped": [list(s) for s in self.skipped], "adjoint": list(self.adjoint),
                "finite_difference": list(self.finite_difference),
                "schemes": list(self.schemes), "relative_errors": list(self.relative_errors),
                "max_relative_error": self.max_relative_error, "tolerance": self.tolerance,
                "passed": self.passed, "gradient_norm": self.gradient_norm,
                "objective": self.base.objective, "forward": self.base.forward}


class _Differencer:
    """Finite differences of one problem's objective around ``z`` (see the module
    docstring); every objective value cached by its design."""

    def __init__(self, problem: DesignProblem, z: np.ndarray, base: Evaluation,
                 newton: NewtonOptions):
        self.problem, self.z, self.base, self.newton = problem, z, base, newton
        self.moves_mesh = any(isinstance(v, StructureVariable) for v in problem.variables)
        self.cells = problem.structure(problem.values(z)).mesh.cells if self.moves_mesh \
            else None
        self._values: dict[bytes, float | str] = {}

    def _why_not(self, zz: np.ndarray) -> str | None:
        """Why the objective at ``zz`` cannot enter a difference (None: it can)."""
        if np.any(zz < 0.0) or np.any(zz > 1.0):
            return "outside the bounds"
        if self.moves_mesh:
            cells = self.problem.structure(self.problem.values(zz)).mesh.cells
            if cells.shape != self.cells.shape or not np.array_equal(cells, self.cells):
                return "the step changes the mesh's cells"
        return None

    def objective(self, zz: np.ndarray) -> float | str:
        """The objective at ``zz``, or why it cannot be had."""
        key = zz.tobytes()
        if key not in self._values:
            reason = self._why_not(zz)
            if reason is None:
                try:
                    value = self.problem.evaluate(zz, gradient=False, newton=self.newton,
                                                  warm=self.base.warm).objective
                    reason = None if np.isfinite(value) else f"objective {value}"
                except ConvergenceError as exc:
                    reason = f"the forward solve failed ({exc})"
            self._values[key] = reason if reason is not None else float(value)
        return self._values[key]

    def difference(self, d: np.ndarray, h: float) -> tuple[float, str] | str:
        """``(dJ/dz . d, scheme)`` by a difference of step ``h``, or why none can be made."""
        z = self.z
        plus, minus = self.objective(z + h * d), self.objective(z - h * d)
        if not isinstance(plus, str) and not isinstance(minus, str):
            return (plus - minus) / (2.0 * h), "central"
        j0 = self.base.objective
        for sign, near, scheme in ((1.0, plus, "forward"), (-1.0, minus, "backward")):
            if isinstance(near, str):
                continue
            far = self.objective(z + 2.0 * sign * h * d)
            if not isinstance(far, str):
                return sign * (-3.0 * j0 + 4.0 * near - far) / (2.0 * h), scheme
        return f"+h: {plus if isinstance(plus, str) else 'ok'}; " \
               f"-h: {minus if isinstance(minus, str) else 'ok'}"


def check_gradient(problem: DesignProblem, z: np.ndarray | None = None, directions: int = 10,
                   seed: int = 0, steps: Sequence[float] = DEFAULT_STEPS,
                   newton: NewtonOptions = TIGHT_NEWTON, tolerance: float = 1e-6,
                   warm: WarmStart | None = None) -> GradientCheck:
    """The adjoint gradient of ``problem`` at ``z`` (default its start) against finite
    differences along ``directions`` random unit directions (seeded), every forward solve
    converged with ``newton`` and warm-started from the solution at ``z`` (itself found from
    ``warm``, or by the path). The step is chosen by a sweep over ``steps`` along the first
    direction: the step whose difference agrees best with the next smaller one (the plateau
    between truncation and round-off; small steps matter where a contact pair sits at the
    barrier's activation distance, whose third derivative jumps there, so that the difference
    converges only linearly). Raises GradientCheckError where it cannot be made."""
    z = problem.z0 if z is None else np.asarray(z, dtype=float)
    base = problem.evaluate(z, gradient=True, newton=newton, warm=warm)
    if not np.isfinite(base.objective) or not np.all(np.isfinite(base.gradient)):
        raise GradientCheckError(f"the objective or its adjoint gradient at the checked "
                                 f"design is not finite ({base.objective})")
    rng = np.random.default_rng(seed)
    dirs = rng.standard_normal((directions, problem.n))
    dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
    fd = _Differencer(problem, z, base, newton)

    made: list[tuple[float, float, str]] = []
    skipped: list[tuple[float, str]] = []
    for h in steps:
        out = fd.difference(dirs[0], float(h))
        if isinstance(out, str):
            skipped.append((float(h), out))
        else:
            made.append((float(h), float(out[0]), out[1]))
    if not made:
        raise GradientCheckError(f"no step of {steps[0]:g} ... {steps[-1]:g} gives a finite "
                                 f"difference along the first direction: {skipped[-1][1]}")
    spread = [abs(made[i][1] - made[i + 1][1]) for i in range(len(made) - 1)] or [0.0]
    h_best = made[int(np.argmin(spread))][0]
    adjoint, finite, schemes, errors = [], [], [], []
    for k, d in enumerate(dirs):
        if k == 0:
            out = next((f, s) for h, f, s in made if h == h_best)
        else:
            out = fd.difference(d, h_best)
        if isinstance(out, str):
            raise GradientCheckError(f"direction {k}: no difference of step {h_best:g} "
                                     f"keeps the mesh within the bounds ({out})")
        a = float(base.gradient @ d)
        adjoint.append(a)
        finite.append(float(out[0]))
        schemes.append(out[1])
        errors.append(abs(a - out[0]) / max(abs(a), 1e-300))
    worst = float(max(errors))
    return GradientCheck(int(directions), h_best, tuple(made), tuple(skipped), tuple(adjoint),
                         tuple(finite), tuple(schemes), tuple(errors), worst, float(tolerance),
                         bool(worst <= tolerance), float(np.linalg.norm(base.gradient)), base)
