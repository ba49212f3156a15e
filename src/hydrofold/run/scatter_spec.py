"""The ``[scatter]`` table of a run file: the yield of a design under fabrication scatter.

.. code-block:: toml

    [scatter]
    samples = 32                     # how many prints are simulated
    seed = 1                         # the same seed draws the same sample
    method = "latin_hypercube"       # or "sobol" (scrambled; samples a power of 2)
    success = ["all(abs(a - 90) < 5 for a in hinge_angles_deg)", "end_gap_relative < 0.02"]
    parameters = [
      { key = "structure.hinge_depth", distribution = "normal", relative = 0.05 },
      { key = "materials.gel.lambda0", distribution = "normal", relative = 0.10 },
      # { key = "schedule.stop", distribution = "uniform", half_width = "0.5 K" },
    ]

Each parameter is a run-file key (as ``hydrofold run --set``) scattered about its
``nominal`` value (default: the file's own value at that key, after ``--set``):
``distribution = "normal"`` with a standard deviation ``std`` or ``relative`` (``std /
|nominal|``), or ``"uniform"`` on ``nominal +- half_width`` (or ``relative``: ``half_width /
|nominal|``). ``std`` and ``half_width`` are numbers in the nominal's unit or quantity
strings of its dimension (``"0.5 K"`` is a difference). The sampler draws a Latin hypercube or
a scrambled Sobol sequence in the unit cube (:func:`hydrofold.analysis.yield_stats.unit_sample`,
seeded) and maps each coordinate through the inverse CDF of its distribution, so the sample
is stratified in probability. ``hydrofold sweep`` runs every sample as a case of a sweep
(:mod:`hydrofold.run.sweep`: Dask, one folder per case, a re-run skips finished cases).

``success`` lists criteria on the final measures (:mod:`hydrofold.analysis.criteria`: checked
expressions, no ``eval``), every one of which must hold; ``stable`` (the final state's
stability) needs ``schedule.stability = true``. The yield is the fraction of samples that
succeed, with its Wilson score interval at ``confidence`` (default 0.95); a sample whose run
failed counts as a failure. :func:`hydrofold.run.scatter.write_yield` writes ``yield.json``
and ``yield.png``. This module reads the table and draws the sample; it imports neither
scipy.stats (until a sample is drawn) nor matplotlib, so an input error is reported at once.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass
from typing import Any

import numpy as np

from ..analysis.criteria import Criterion, parse_criterion
from ..analysis.measure_units import MEASURE_UNITS
from ..analysis.yield_stats import SAMPLERS, to_normal, to_uniform, unit_sample
from ..errors import ConfigError
from ..units import is_quantity_text, parse_quantity, registry, unit_text
from .config import RunFileError
from .overrides import apply_overrides, split_key
from .schema import did_you_mean, listing
from .sweep_spec import Case, Parameter, SweepSpec, make_cases, parse_sweep

__all__ = ["CRITERION_NAMES", "SMOKE_SAMPLES", "ScatterSpec", "Scattered", "parse_scatter",
           "scatter_cases", "summary_line", "sweep_study"]

_KEYS = ("parameters", "samples", "seed", "method", "success", "confidence")
_PARAMETER_KEYS = ("key", "distribution", "nominal", "relative", "std", "half_width")
_DISTRIBUTIONS = ("normal", "uniform")
#: ``--smoke`` runs this many samples at most (enough for a rank correlation)
SMOKE_SAMPLES = 4
#: the names a criterion may read: the shape measures and the final state's stability
CRITERION_NAMES = tuple(sorted(set(MEASURE_UNITS) - {"structure"} | {"stable"}))


@dataclass(frozen=True)
class Scattered:
    """One scattered run-file key: ``distribution`` about ``nominal`` with ``spread`` (the
    normal's standard deviation, the uniform's half width), both in ``unit`` (``""``: the
    model's unit, as a bare number in the file); ``relative`` as given (or None)."""

    key: str
    distribution: str
    nominal: float
    spread: float
    unit: str = ""
    relative: float | None = None

    @property
    def column(self) -> str:
        return f"{self.key} [{self.unit}]" if self.unit else self.key

    def values(self, u: np.ndarray) -> np.ndarray:
        """The values at unit-cube coordinates ``u``."""
        if self.distribution == "normal":
            return to_normal(u, self.nominal, self.spread)
        return to_uniform(u, self.nominal - self.spread, self.nominal + self.spread)

    def as_dict(self) -> dict[str, Any]:
        spread = "std" if self.distribution == "normal" else "half_width"
        return {"key": self.key, "distribution": self.distribution, "nominal": self.nominal,
                spread: self.spread, "unit": self.unit, "relative": self.relative}


@dataclass(frozen=True)
class ScatterSpec:
    """A validated ``[scatter]`` table (see the module docstring)."""

    parameters: tuple[Scattered, ...]
    samples: int
    seed: int
    method: str
    criteria: tuple[Criterion, ...]
    confidence: float = 0.95

    def n_samples(self, smoke: bool = False) -> int:
        if not smoke:
            return self.samples
        # a Sobol sample stays a power of 2
        return min(self.samples, SMOKE_SAMPLES)

    def unit_sample(self, smoke: bool = False) -> np.ndarray:
        return unit_sample(self.method, self.n_samples(smoke), len(self.parameters), self.seed)

    def sweep_spec(self, smoke: bool = False) -> SweepSpec:
        """The sweep that runs the sample: one column per scattered key (its range: the
        sample's smallest and largest value), every measure tabulated, no map."""
        u = self.unit_sample(smoke)
        params = []
        for j, p in enumerate(self.parameters):
            v = p.values(u[:, j])
            params.append(Parameter(p.key, p.unit, None, float(v.min()), float(v.max())))
        return SweepSpec(tuple(params), self.method, self.n_samples(smoke), self.seed, (),
                         None, (), None)


def error(source: str, field: str, message: str) -> RunFileError:
    return RunFileError(source, field, message)


def _number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and \
        math.isfinite(value)


def _integer(value: Any, low: int) -> bool:
    return isinstance(value, int) and not isinstance(value, bool) and value >= low


def _lookup(data: Mapping[str, Any], key: str) -> Any:
    node: Any = data
    for part in split_key(key):
        if isinstance(part, int):
            if not isinstance(node, list) or not -len(node) <= part < len(node):
                return None
            node = node[part]
        else:
            if not isinstance(node, Mapping) or part not in node:
                return None
            node = node[part]
    return node


def _difference(value: Any, unit: str, source: str, field: str) -> float:
    """A spread (a number in ``unit``, or a quantity string) as a positive number in ``unit``:
    converted as a difference, so that ``"0.5 K"`` is 0.5 in degC."""
    if _number(value) and not is_quantity_text(value):
        number = float(value)
    elif is_quantity_text(value):
        if not unit:
            raise error(source, field, f"{value!r}: the nominal value is a bare number; "
                         "write the spread as a bare number too")
        try:
            q = parse_quantity(value, None, field)
            reg = registry()
            zero = reg.Quantity(0.0, unit).to(q.units).magnitude
            number = float(reg.Quantity(zero + q.magnitude, q.units).to(unit).magnitude)
        except ConfigError as exc:
            raise error(source, field, exc.message) from None
        except Exception as exc:  # noqa: BLE001 (pint's dimension errors: an input error)
            raise error(source, field, f"{value!r} cannot be written in {unit!r}: "
                         f"{exc}") from None
    else:
        raise error(source, field, f"expected a number > 0 or a quantity string, got "
                     f"{value!r}")
    if not number > 0:
        raise error(source, field, f"{value!r} is outside the allowed range: > 0")
    return number


def _parameter(index: int, spec: Any, data: Mapping[str, Any], source: str) -> Scattered:
    field = f"scatter.parameters[{index}]"
    if not isinstance(spec, dict):
        raise error(source, field, "expected a table {key, distribution, relative | std | "
                     f"half_width}}, got {spec!r}")
    for k in spec:
        if k not in _PARAMETER_KEYS:
            raise error(source, f"{field}.{k}", f"unknown key{did_you_mean(k, _PARAMETER_KEYS)}"
                         f"; allowed: {listing(_PARAMETER_KEYS)}")
    key = spec.get("key")
    if not isinstance(key, str):
        raise error(source, f"{field}.key", "required: the run-file key to scatter, e.g. "
                     '"structure.hinge_depth"')
    try:
        split_key(key, f"{field}.key")
    except ConfigError as exc:
        raise error(source, exc.field, exc.message) from None
    if key.split(".")[0].split("[")[0] in ("sweep", "scatter", "units", "design"):
        raise error(source, f"{field}.key", f"{key!r}: scatter run-file keys of the model, "
                     "such as structure.hinge_depth or materials.gel.lambda0")
    distribution = spec.get("distribution")
    if distribution not in _DISTRIBUTIONS:
        raise error(source, f"{field}.distribution", f"{distribution!r} is not one of "
                     f"{listing(_DISTRIBUTIONS)}")
    nominal = spec["nominal"] if "nominal" in spec else _lookup(data, key)
    if nominal is None:
        raise error(source, f"{field}.nominal", f"{key!r} is not set in the run file: give "
                     "its value there or as nominal")
    unit = unit_text(nominal) if is_quantity_text(nominal) else ""
    if unit:
        try:
            centre = float(parse_quantity(nominal, None, f"{field}.nominal").magnitude)
        except ConfigError as exc:
            raise error(source, f"{field}.nominal", exc.message) from None
    elif _number(nominal):
        centre = float(nominal)
    else:
        raise error(source, f"{field}.nominal", f"{key!r} is {nominal!r}: only a number or a "
                     "quantity can scatter")
    absolute = "std" if distribution == "normal" else "half_width"
    other = "half_width" if distribution == "normal" else "std"
    if other in spec:
        raise error(source, f"{field}.{other}", f"a {distribution} distribution takes "
                     f"{absolute} or relative, not {other}")
    if ("relative" in spec) == (absolute in spec):
        raise error(source, field, f"give exactly one of relative (a fraction of the "
                     f"nominal) and {absolute} (in the nominal's unit)")
    relative = None
    if "relative" in spec:
        relative = spec["relative"]
        if not _number(relative) or not relative > 0:
            raise error(source, f"{field}.relative", f"{relative!r} is outside the allowed "
                         "range: numbers > 0")
        if unit and not registry().Quantity(1.0, unit)._is_multiplicative:
            raise error(source, f"{field}.relative", f"a fraction of {nominal!r} depends on "
                         f"where {unit} has its zero: give {absolute} instead")
        if centre == 0:
            raise error(source, f"{field}.relative", f"the nominal of {key!r} is 0: give "
                         f"{absolute} instead")
        spread = float(relative) * abs(centre)
    else:
        spread = _difference(spec[absolute], unit, source, f"{field}.{absolute}")
    return Scattered(key, distribution, centre, spread, unit,
                     None if relative is None else float(relative))


def parse_scatter(table: Any, data: Mapping[str, Any], source: str = "<dict>",
                  overrides: Mapping[str, Any] | None = None,
                  stability: bool = False) -> ScatterSpec:
    """The :class:`ScatterSpec` of a ``[scatter]`` table; ``data`` is the run file's dict
    (the nominal values are read from it, after ``overrides``); ``stability``: the run
    computes the final state's stability (a criterion may read ``stable``). Raises
    :class:`RunFileError` (one line naming ``scatter.KEY``)."""
    if not isinstance(table, dict):
        raise error(source, "scatter", f"expected a table, got {table!r}")
    for key in table:
        if key not in _KEYS:
            raise error(source, f"scatter.{key}", f"unknown key{did_you_mean(key, _KEYS)}; "
                         f"allowed: {listing(_KEYS)}")
    method = table.get("method", "latin_hypercube")
    if method not in SAMPLERS:
        raise error(source, "scatter.method", f"{method!r} is not one of "
                     f"{listing(SAMPLERS)}")
    samples = table.get("samples")
    if not _integer(samples, 1):
        raise error(source, "scatter.samples", f"{samples!r} is outside the allowed range: "
                     "integers >= 1 (the number of samples)")
    if method == "sobol" and samples & (samples - 1):
        raise error(source, "scatter.samples", f"{samples} is not a power of 2, which a "
                     "Sobol sample needs for its balance (e.g. 16, 32, 64)")
    seed = table.get("seed", 0)
    if not _integer(seed, 0):
        raise error(source, "scatter.seed", f"{seed!r} is outside the allowed range: "
                     "integers >= 0")
    confidence = table.get("confidence", 0.95)
    if not _number(confidence) or not 0 < confidence < 1:
        raise error(source, "scatter.confidence", f"{confidence!r} is outside the allowed "
                     "range (0, 1)")
    params = table.get("parameters")
    if not isinstance(params, list) or not params:
        raise error(source, "scatter.parameters", "required: an array of {key, "
                     "distribution, relative | std | half_width} tables")
    try:
        resolved = apply_overrides(dict(data), dict(overrides or {}))
    except ConfigError as exc:
        raise error(source, exc.field, exc.message) from None
    parameters = tuple(_parameter(i, p, resolved, source) for i, p in enumerate(params))
    keys = [p.key for p in parameters]
    for i, key in enumerate(keys):
        if key in keys[:i]:
            raise error(source, f"scatter.parameters[{i}].key", f"{key!r} is scattered twice")
    success = table.get("success")
    if isinstance(success, str):
        success = [success]
    if not isinstance(success, list) or not success:
        raise error(source, "scatter.success", "required: an array of criteria on the final "
                     "measures, e.g. [\"end_gap_relative < 0.02\"]")
    criteria = []
    for i, text in enumerate(success):
        try:
            criterion = parse_criterion(text, f"scatter.success[{i}]", CRITERION_NAMES)
        except ConfigError as exc:
            raise error(source, exc.field, exc.message) from None
        if "stable" in criterion.names and not stability:
            raise error(source, f"scatter.success[{i}]", "'stable' is the final state's "
                         "stability: set schedule.stability = true")
        criteria.append(criterion)
    return ScatterSpec(parameters, samples, seed, method, tuple(criteria), float(confidence))


def _slug(value: float, unit: str) -> str:
    return re.sub(r"[^A-Za-z0-9._+-]", "", f"{value:.6g}{unit}".replace("/", "_per_")) or "x"


def scatter_cases(spec: ScatterSpec, smoke: bool = False) -> list[Case]:
    """The samples as cases of a sweep (``NNN-hinge_depth=0.7512-lambda0=1.482``), their
    values as overrides in the nominal's unit. ``smoke``: :data:`SMOKE_SAMPLES` at most."""
    u = spec.unit_sample(smoke)
    columns = [p.values(u[:, j]) for j, p in enumerate(spec.parameters)]
    cases = []
    for i in range(u.shape[0]):
        values = [float(c[i]) for c in columns]
        name = "-".join([f"{i:03d}"] + [f"{p.key.split('.')[-1]}={_slug(v, p.unit)}"
                                        for p, v in zip(spec.parameters, values)])
        overrides = {p.key: f"{v:.12g} {p.unit}" if p.unit else v
                     for p, v in zip(spec.parameters, values)}
        cases.append(Case(i, name, overrides,
                          {p.column: v for p, v in zip(spec.parameters, values)}))
    return cases


def sweep_study(base: Any, smoke: bool = False
                ) -> tuple[SweepSpec, list[Case], ScatterSpec | None]:
    """What ``hydrofold sweep`` runs for a validated run file ``base``: the sweep's spec and
    cases, from its ``[scatter]`` table (then also its :class:`ScatterSpec`) or its
    ``[sweep]`` table."""
    if base.scatter is None:
        spec = parse_sweep(base.sweep, base.source)
        return spec, make_cases(spec, smoke), None
    if base.sweep is not None:
        raise error(base.source, "scatter", "give a [sweep] or a [scatter] table, not both "
                     "(a scatter is a sweep of its own)")
    scatter = parse_scatter(base.scatter, base.raw, base.source, base.overrides,
                            bool(base.schedule.stability))
    return scatter.sweep_spec(smoke), scatter_cases(scatter, smoke), scatter


def summary_line(report: Mapping[str, Any]) -> str:
    """``yield 19/32 = 59 % (95 % interval 42-75 %); leading: KEY (rho -0.81 with ...)``."""
    low, high = report["interval"]
    text = (f"yield {report['successes']}/{report['n_samples']} = "
            f"{100 * report['yield']:.0f} % ({100 * report['confidence']:g} % interval "
            f"{100 * low:.0f}-{100 * high:.0f} %)")
    if report["n_completed"] < report["n_samples"]:
        text += f", {report['n_samples'] - report['n_completed']} runs failed"
    lead = [r for r in report["leading_parameters"] if r["rho"] is not None]
    if lead:
        text += "; leading: " + ", ".join(
            f"{r['parameter']} (rho {r['rho']:+.2f} with {r['with']})" for r in lead)
    return text
