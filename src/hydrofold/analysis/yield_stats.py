"""Statistics of a fabrication scatter: seeded quasi-random samples of the scattered parameters,
the yield's confidence interval and the rank correlations that say which parameter matters.

- :func:`unit_sample`: ``n`` points in the unit cube ``[0, 1)^d``, a Latin hypercube or a
  scrambled Sobol sequence (``scipy.stats.qmc``, seeded: the same seed gives the same points);
- :func:`to_normal` / :func:`to_uniform`: a coordinate of that cube mapped to a distribution
  (normal: the inverse of its CDF, ``scipy.stats.norm.ppf``, so a Latin hypercube stays
  stratified in probability);
- :func:`wilson_interval`: the Wilson score interval of a binomial proportion (Wilson 1927),
  which stays inside [0, 1] and keeps its coverage near a yield of 0 or 1, where the normal
  approximation ``p +- z sqrt(p (1 - p) / n)`` collapses to a point;
- :func:`rank_correlations`: Spearman's rho (``scipy.stats.spearmanr``) of each input column
  with each output column, and :func:`leading_parameters`, the inputs ordered by the largest
  ``|rho|``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import numpy as np
import scipy  # scipy.stats (0.5 s to import) is loaded when a sample is drawn

__all__ = ["SAMPLERS", "leading_parameters", "rank_correlations", "to_normal", "to_uniform",
           "unit_sample", "wilson_interval"]

SAMPLERS = ("latin_hypercube", "sobol")

#: how close to 0 or 1 a coordinate may come before the normal's inverse CDF: a scrambled
#: sample never lands on 0 in practice, but ppf(0) = -inf would make a value no run accepts
_EDGE = 1e-12


def unit_sample(method: str, n: int, d: int, seed: int) -> np.ndarray:
    """``n`` x ``d`` points in ``[0, 1)``: ``"latin_hypercube"`` (each coordinate hits each of
    the ``n`` strata once) or ``"sobol"`` (scrambled, ``n`` a power of 2 for its balance)."""
    if method == "latin_hypercube":
        return scipy.stats.qmc.LatinHypercube(d=d, seed=seed).random(n)
    if method == "sobol":
        m = int(round(math.log2(n))) if n >= 1 else -1
        if n < 1 or 2 ** m != n:
            raise ValueError(f"a Sobol sample needs a power of 2 points, got {n}")
        return scipy.stats.qmc.Sobol(d=d, scramble=True, seed=seed).random_base2(m)
    raise ValueError(f"unknown sampler {method!r}; allowed: {', '.join(SAMPLERS)}")


def to_normal(u: np.ndarray, mean: float, std: float) -> np.ndarray:
    """Unit-cube coordinates as samples of a normal distribution (inverse CDF)."""
    return mean + std * scipy.stats.norm.ppf(np.clip(u, _EDGE, 1.0 - _EDGE))


def to_uniform(u: np.ndarray, low: float, high: float) -> np.ndarray:
    """Unit-cube coordinates as samples of the uniform distribution on [low, high]."""
    return low + (high - low) * np.asarray(u)


def wilson_interval(successes: int, n: int, confidence: float = 0.95) -> tuple[float, float]:
    """The Wilson score interval of ``successes`` out of ``n`` at ``confidence``:
    ``(p + z^2/2n -+ z sqrt(p (1 - p)/n + z^2/4n^2)) / (1 + z^2/n)``, ``p = successes / n``."""
    if n < 1 or not 0 <= successes <= n:
        raise ValueError(f"need 0 <= successes <= n, n >= 1; got {successes} of {n}")
    z = float(scipy.stats.norm.ppf(0.5 + 0.5 * confidence))
    p = successes / n
    denominator = 1.0 + z * z / n
    centre = (p + z * z / (2 * n)) / denominator
    half = z * math.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / denominator
    # at p = 0 or 1 the bound is 0 or 1 exactly (the formula's, up to rounding)
    low = 0.0 if successes == 0 else max(0.0, centre - half)
    high = 1.0 if successes == n else min(1.0, centre + half)
    return low, high


def rank_correlations(inputs: Mapping[str, Sequence[float]],
                      outputs: Mapping[str, Sequence[float]]) -> dict[str, dict[str, dict]]:
    """Spearman's rho and its p-value of every input with every output, over the rows where
    both are finite: ``{input: {output: {"rho", "p_value", "n"}}}``. A column that is
    constant on those rows (or has fewer than 3 of them) has no correlation: ``rho`` None."""
    table: dict[str, dict[str, dict]] = {}
    for name, x in inputs.items():
        x = np.asarray(x, dtype=float)
        row = {}
        for target, y in outputs.items():
            y = np.asarray(y, dtype=float)
            ok = np.isfinite(x) & np.isfinite(y)
            n = int(ok.sum())
            if n < 3 or np.ptp(x[ok]) == 0 or np.ptp(y[ok]) == 0:
                row[target] = {"rho": None, "p_value": None, "n": n}
                continue
            result = scipy.stats.spearmanr(x[ok], y[ok])
            row[target] = {"rho": float(result.statistic), "p_value": float(result.pvalue),
                           "n": n}
        table[name] = row
    return table


def leading_parameters(correlations: Mapping[str, Mapping[str, Mapping]]) -> list[dict]:
    """The inputs ordered by their largest ``|rho|`` over the outputs: ``[{"parameter",
    "rho", "with", "p_value"}]`` (``with``: the output of that rho; inputs without any
    correlation last, rho None)."""
    ranked = []
    for name, row in correlations.items():
        best = max(((abs(c["rho"]), target, c) for target, c in row.items()
                    if c["rho"] is not None), default=None, key=lambda t: t[0])
        if best is None:
            ranked.append({"parameter": name, "rho": None, "with": None, "p_value": None})
        else:
            ranked.append({"parameter": name, "rho": best[2]["rho"], "with": best[1],
                           "p_value": best[2]["p_value"]})
    return sorted(ranked, key=lambda r: 1.0 if r["rho"] is None else -abs(r["rho"]))
