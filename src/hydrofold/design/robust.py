"""Design for yield: the objective's mean and standard deviation over a fixed sample of the
fabrication scatter (sample average approximation).

A :class:`RobustProblem` holds the *nominal* problem (the design as drawn) and one evaluator
per sample of the scatter: sample ``i`` is the same design problem built with the scattered
run-file keys at their sampled values. A scattered key that is itself a design variable is
scattered about the design's value, not the file's: relative scatter multiplies it by the
sample's factor ``f_i``, absolute scatter adds the offset ``a_i``; the sample's problem has
that variable's bounds (and start) multiplied or shifted the same way, so that one scaled
design vector ``z`` gives every sample its own perturbed value, and the sample's adjoint
gradient in ``z`` already carries the chain factor (an affine map of the bounds maps the value
exactly, and on a log scale a factor does too). The robust objective is

    J(z) = mean_i J_i(z) + k * std_i J_i(z),   std with the 1/(N - 1) of a sample,

and its gradient ``mean_i g_i + k * sum_i (J_i - mean) g_i / ((N - 1) std)`` (the standard
deviation's term left out where every sample has the same objective). Each sample keeps its
own chain of warm starts (the evaluator holds it: the samples may run in other processes);
the robust evaluation is ``"warm"`` where every sample was, ``"path"`` otherwise. A sample's
failed forward path, or an unstable differentiated state, fails the robust evaluation
(:class:`~hydrofold.design.optimize.Optimization` steps back): the sample objective would not
be a smooth function of the design there.

The evaluators are objects with ``submit(z, gradient, newton) -> handle`` whose
``handle.result()`` gives a :class:`SampleResult`: :class:`LocalSample` evaluates in this
process when asked for the result; ``hydrofold design`` (:mod:`hydrofold.run.design.robust`)
puts them on Dask workers, so that the samples of one design are solved at once.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any, Mapping, Protocol, Sequence

import numpy as np

from ..errors import ConvergenceError, HydrofoldError
from ..solvers import NewtonOptions
from ..solvers.stability import Stability
from .check import DEFAULT_STEPS, TIGHT_NEWTON, GradientCheck, check_gradient
from .problem import DesignProblem, Evaluation, WarmStart

__all__ = ["LocalSample", "RobustProblem", "SampleResult", "robust_value"]


@dataclass(frozen=True, eq=False)
class SampleResult:
    """One sample's evaluation: objective, gradient in ``z`` (None without one), terms, how
    its equilibria were found, the stability of its differentiated states, and ``failure``
    (why it could not be evaluated; "" where it was)."""

    objective: float
    gradient: np.ndarray | None
    terms: dict[str, float] = field(default_factory=dict)
    forward: str = "path"
    stability: dict[float, Stability | None] = field(default_factory=dict)
    failure: str = ""


class SampleEvaluator(Protocol):
    def submit(self, z: np.ndarray, gradient: bool, newton: NewtonOptions | None) -> Any: ...


class _Done:
    def __init__(self, value: SampleResult):
        self.value = value

    def result(self) -> SampleResult:
        return self.value


class LocalSample:
    """A sample's design problem evaluated in this process; it keeps the sample's warm start
    (the last successful evaluation's)."""

    def __init__(self, problem: DesignProblem):
        self.problem = problem
        self.warm: WarmStart | None = None

    def evaluate(self, z: np.ndarray, gradient: bool = True,
                 newton: NewtonOptions | None = None) -> SampleResult:
        try:
            ev = self.problem.evaluate(np.asarray(z, dtype=float), gradient=gradient,
                                       newton=newton, warm=self.warm)
        except Exception as exc:  # noqa: BLE001 (one sample's failure fails the evaluation)
            reason = str(exc) if isinstance(exc, HydrofoldError) else \
                f"{type(exc).__name__}: {exc}".splitlines()[0]
            return SampleResult(float("nan"), None, failure=reason)
        if ev.warm is not None:
            self.warm = ev.warm
        return SampleResult(float(ev.objective), None if ev.gradient is None
                            else np.asarray(ev.gradient, dtype=float), dict(ev.terms),
                            ev.forward, dict(ev.stability))

    def submit(self, z: np.ndarray, gradient: bool = True,
               newton: NewtonOptions | None = None) -> _Done:
        return _Done(self.evaluate(z, gradient, newton))


def robust_value(values: np.ndarray, gradients: np.ndarray | None, k: float
                 ) -> tuple[float, float, float, np.ndarray | None]:
    """``(J, mean, std, dJ/dz)`` of the sample objectives ``values`` (N,) and their
    gradients (N, n): ``J = mean + k std`` (sample standard deviation)."""
    values = np.asarray(values, dtype=float)
    n = values.size
    mean = float(values.mean())
    std = float(values.std(ddof=1)) if n > 1 else 0.0
    grad = None
    if gradients is not None:
        gradients = np.asarray(gradients, dtype=float)
        grad = gradients.mean(axis=0)
        if k and std > 0.0:
            grad = grad + k * ((values - mean) @ gradients) / ((n - 1) * std)
    return mean + k * std, mean, std, grad


class RobustProblem:
    """Mean plus ``k`` standard deviations of a design objective over a fixed sample (see the
    module docstring).

    nominal : the design problem as drawn (its variables, bounds, start, structure).
    samples : one evaluator per sample (:class:`LocalSample` or any with its ``submit``).
    k : the multiple of the standard deviation (0: the mean alone).
    inputs : the sampled values of the scattered keys, one mapping per sample (a record).
    """

    def __init__(self, nominal: DesignProblem, samples: Sequence[SampleEvaluator],
                 k: float = 1.0, inputs: Sequence[Mapping[str, float]] = ()):
        if len(samples) < 2:
            raise HydrofoldError("a robust design needs at least 2 samples")
        if not k >= 0.0:
            raise HydrofoldError(f"k = {k!r}: the multiple of the standard deviation is >= 0")
        self.nominal = nominal
        self.samples = list(samples)
        self.k = float(k)
        self.inputs = [dict(i) for i in inputs]
        # what the optimiser and the design's record read, as of the drawn design
        self.variables = nominal.variables
        self.constraints = nominal.constraints
        self.objective = nominal.objective
        self.temperatures = nominal.temperatures
        self.schedule = nominal.schedule
        self.base = nominal.base
        self.n = nominal.n
        self.z0 = nominal.z0
        self.last: list[SampleResult] = []
        #: the worker processes the samples run on (1: this one; set by who placed them)
        self.workers = 1

    def values(self, z: np.ndarray) -> dict[str, Any]:
        return self.nominal.values(z)

    def structure(self, values: Mapping[str, Any], params: Mapping | None = None):
        return self.nominal.structure(values, params)

    def evaluate(self, z: np.ndarray, gradient: bool = True, newton: NewtonOptions | None = None,
                 warm: WarmStart | None = None) -> Evaluation:
        """The robust objective (and gradient) at ``z``. ``warm`` is not used: every sample
        keeps its own. Raises ConvergenceError naming the first sample that failed."""
        z = np.asarray(z, dtype=float)
        handles = [s.submit(z, gradient, newton) for s in self.samples]
        results = [h.result() for h in handles]
        self.last = results
        for i, r in enumerate(results):
            if r.failure:
                raise ConvergenceError(f"sample {i} of the scatter ({self._inputs(i)}): "
                                       f"{r.failure}")
        values = np.array([r.objective for r in results])
        grads = np.array([r.gradient for r in results]) if gradient else None
        total, mean, std, grad = robust_value(values, grads, self.k)
        terms = {"mean": mean, "std": std}
        terms.update({f"sample {i}": float(v) for i, v in enumerate(values)})
        for r in results:
            for key, value in r.terms.items():
                terms[f"{key} (mean)"] = terms.get(f"{key} (mean)", 0.0) + value / len(results)
        forward = "warm" if all(r.forward == "warm" for r in results) else "path"
        m = len(self.constraints)
        return Evaluation(z.copy(), total, grad, terms, np.zeros(m), np.zeros((m, self.n)),
                          forward, {}, stability=_worst(results))

    def _inputs(self, i: int) -> str:
        if i >= len(self.inputs):
            return f"sample {i}"
        return ", ".join(f"{k} = {v:.6g}" for k, v in self.inputs[i].items())

    def sample_objectives(self) -> list[float]:
        """The sample objectives of the last evaluation."""
        return [r.objective for r in self.last]

    def check_gradient(self, z: np.ndarray | None = None, directions: int = 3, seed: int = 0,
                       steps: Sequence[float] = DEFAULT_STEPS,
                       newton: NewtonOptions = TIGHT_NEWTON, tolerance: float = 1e-6,
                       warm: WarmStart | None = None) -> GradientCheck:
        """The robust gradient against finite differences of the robust objective
        (:func:`hydrofold.design.check.check_gradient`)."""
        return check_gradient(self, z, directions, seed, steps, newton, tolerance, warm)


def _worst(results: Sequence[SampleResult]) -> dict[float, Stability | None]:
    """Per temperature, the stability of the sample whose lowest eigenvalue is least (an
    unstable one first): what decides whether the robust gradient can be trusted."""
    out: dict[float, Stability | None] = {}
    for r in results:
        for T, st in r.stability.items():
            have = out.get(T)
            if st is None:
                out.setdefault(T, None)
                continue
            if have is None or _rank(st) < _rank(have):
                out[T] = st
    return out


def _rank(st: Stability) -> tuple[int, float]:
    return (0 if not st.stable else 1, st.eigenvalues[0] if st.eigenvalues else np.inf)
