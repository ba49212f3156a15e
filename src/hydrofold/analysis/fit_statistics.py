"""The statistics of a least-squares fit (``docs/calibrate.md``): standard errors and
correlations from the Jacobian at the optimum, and the warnings where the data cannot identify
the parameters.

For residuals ``r`` (m of them) and their Jacobian ``J`` ``(m, n)`` in the fitted parameters,
the residual variance is ``s^2 = r.r / (m - n)`` and the covariance of the estimate
``s^2 (J^T J)^-1`` (Gauss-Newton; exact for a model linear in its parameters, the usual
first-order approximation otherwise). ``J^T J`` is judged on the Jacobian scaled by the
parameter values (relative sensitivities, so that parameters of different units compare): its
condition number, and the direction of its smallest eigenvalue, say which combination of
parameters the data leave undetermined.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np

from ..errors import ConfigError

__all__ = ["CONDITION_LIMIT", "FitStatistics", "RELATIVE_ERROR_LIMIT", "fit_statistics"]

#: Above this condition number of the scaled ``J^T J`` the set is reported as not identifiable
#: (a relative error of the data of 1e-4 allows a relative change of the parameters of
#: ``1e-4 sqrt(cond)``, of order one at 1e8).
CONDITION_LIMIT = 1e8
#: A parameter whose standard error exceeds this fraction of its value is reported as poorly
#: determined.
RELATIVE_ERROR_LIMIT = 0.5


@dataclass(frozen=True)
class FitStatistics:
    """``names``, ``values``, ``standard_errors`` (NaN where not estimable),
    ``correlations`` ``(n, n)``, ``residual_std`` s, ``condition`` (of the scaled ``J^T
    J``), ``dof`` (m - n) and ``warnings`` (sentences)."""

    names: tuple[str, ...]
    values: np.ndarray
    standard_errors: np.ndarray
    correlations: np.ndarray
    residual_std: float
    condition: float
    dof: int
    warnings: tuple[str, ...] = field(default_factory=tuple)

    def interval(self, name: str, z: float = 1.96) -> tuple[float, float]:
        """``value -+ z se`` (default 95 % for normally distributed errors)."""
        i = self.names.index(name)
        v, e = float(self.values[i]), float(self.standard_errors[i])
        return v - z * e, v + z * e

    def as_dict(self) -> dict:
        return {"parameters": {n: {"value": float(v), "standard_error": _num(e),
                                   "interval_95": [_num(v - 1.96 * e), _num(v + 1.96 * e)]}
                               for n, v, e in zip(self.names, self.values,
                                                  self.standard_errors)},
                "correlations": [[_num(c) for c in row] for row in self.correlations],
                "residual_std": _num(self.residual_std), "condition_number": _num(self.condition),
                "degrees_of_freedom": self.dof, "warnings": list(self.warnings)}


def _num(x) -> float | None:
    x = float(x)
    return x if math.isfinite(x) else None


def fit_statistics(names: Sequence[str], values: np.ndarray, residuals: np.ndarray,
                   jacobian: np.ndarray, at_bound: Sequence[bool] | None = None
                   ) -> FitStatistics:
    """The statistics of a fit (module docstring). ``at_bound``: per parameter, whether the
    optimum lies on its bound (its interval is then not a confidence interval). Raises
    ConfigError when there are no more residuals than parameters."""
    names = tuple(names)
    values = np.asarray(values, dtype=float)
    r = np.asarray(residuals, dtype=float)
    J = np.asarray(jacobian, dtype=float)
    m, n = J.shape
    if m <= n:
        raise ConfigError("data", f"{m} measurements for {n} fitted parameters: a fit with "
                          "errors needs more measurements than parameters")
    dof = m - n
    s2 = float(r @ r) / dof
    scale = np.where(values != 0.0, np.abs(values), 1.0)
    Js = J * scale
    A = Js.T @ Js
    eig, vec = np.linalg.eigh(A)
    condition = float(eig[-1] / eig[0]) if eig[0] > 0 else math.inf
    warnings: list[str] = []
    if not np.isfinite(condition) or condition > CONDITION_LIMIT:
        weak = vec[:, 0]
        order = np.argsort(-np.abs(weak))
        combo = [names[i] for i in order[:3] if abs(weak[i]) > 0.2] or [names[order[0]]]
        what = (f"{' and '.join(combo)} trade off against each other" if len(combo) > 1
                else f"{combo[0]} hardly changes the model")
        warnings.append(f"the data cannot identify these parameters together: J^T J has "
                        f"condition number {condition:.3g} (> {CONDITION_LIMIT:.0e}); {what} "
                        "(fit fewer at a time or add measurements that separate them)")
    try:
        cov_s = s2 * np.linalg.inv(A)
        se = np.sqrt(np.clip(np.diag(cov_s), 0.0, None)) * scale
        d = np.sqrt(np.clip(np.diag(cov_s), 1e-300, None))
        corr = cov_s / np.outer(d, d)
    except np.linalg.LinAlgError:
        se = np.full(n, np.nan)
        corr = np.full((n, n), np.nan)
    if not np.all(np.isfinite(se)):
        warnings.append("the standard errors cannot be estimated (J^T J is singular)")
    for i, name in enumerate(names):
        if at_bound is not None and at_bound[i]:
            warnings.append(f"{name} = {values[i]:.6g} lies on its bound: its interval is not "
                            "a confidence interval")
        elif np.isfinite(se[i]) and se[i] > RELATIVE_ERROR_LIMIT * abs(values[i]):
            warnings.append(f"{name} is poorly determined by the data: standard error "
                            f"{se[i]:.3g} for a value of {values[i]:.4g}")
    return FitStatistics(names, values, se, corr, math.sqrt(s2), condition, dof,
                         tuple(warnings))
