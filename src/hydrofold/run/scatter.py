"""The yield of a ``[scatter]`` study (:mod:`hydrofold.run.scatter_spec`), once its samples
have run as the cases of a sweep: every success criterion evaluated on every case's final
measures, the yield with its Wilson score interval, the Spearman rank correlations of the
scattered parameters with each criterion's margin and with success, ``yield.json`` and
``yield.png``."""

from __future__ import annotations

import json
import math
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from ..analysis.criteria import CriterionError
from ..analysis.yield_stats import leading_parameters, rank_correlations, wilson_interval
from ..io.atomic import write_json_atomic
from ..viz.yield_plot import plot_yield
from .folder import SUMMARY
from .scatter_spec import ScatterSpec, error

__all__ = ["PICTURE", "YIELD", "write_yield"]

YIELD = "yield.json"
PICTURE = "yield.png"


def _final(folder: Path) -> dict[str, Any] | None:
    """The final measures of a completed case and ``stable`` (the last step's stability,
    where it was computed)."""
    try:
        summary = json.loads((folder / SUMMARY).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    measures = dict(summary.get("final_measures") or {})
    steps = summary.get("steps") or []
    if steps and "stable" in steps[-1]:
        measures["stable"] = bool(steps[-1]["stable"])
    return measures


def _read_measures(spec: ScatterSpec, measures: Mapping[str, Any]) -> dict[str, float]:
    """The numeric measures the criteria read, a list as its mean (``mean(hinge_angles_deg)``),
    flags left out."""
    out = {}
    for name in sorted({n for c in spec.criteria for n in c.names}):
        value = measures.get(name)
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            out[name] = float(value)
        elif isinstance(value, list) and value and all(
                isinstance(v, (int, float)) and not isinstance(v, bool) for v in value):
            out[f"mean({name})"] = float(sum(value) / len(value))
    return out


def _json_number(value: float) -> float | None:
    return float(value) if math.isfinite(value) else None


def write_yield(out: Path, spec: ScatterSpec, cases: Sequence[Any],
                source: str = "<dict>") -> dict[str, Any]:
    """Evaluate the criteria on every case (rows of :class:`~hydrofold.run.sweep.SweepResult`:
    ``name``, ``inputs``, ``status``; the final measures read from ``out/cases/NAME``) and
    write ``yield.json`` and ``yield.png``. Returns the report (the content of
    ``yield.json``). A criterion that cannot be evaluated on a completed case (a measure the
    structure does not have) is a :class:`RunFileError` naming it."""
    rows, quantities = [], [[] for _ in spec.criteria]
    for case in cases:
        measures = _final(out / "cases" / case.name) if case.status == "completed" else None
        passed, margins = [False] * len(spec.criteria), [math.nan] * len(spec.criteria)
        if measures is not None:
            for k, criterion in enumerate(spec.criteria):
                try:
                    passed[k], margins[k] = criterion.evaluate(measures)
                    values, threshold, label = criterion.quantity(measures)
                except CriterionError as exc:
                    field, _, message = str(exc).partition(": ")
                    raise error(source, field, message) from None
                quantities[k].append((values, threshold, label))
        read = {} if measures is None else _read_measures(spec, measures)
        rows.append({"case": case.name, "measures": read,
                     "inputs": {p.key: case.inputs[p.column] for p in spec.parameters},
                     "status": case.status, "completed": measures is not None,
                     "passed": passed, "margins": margins,
                     "success": measures is not None and all(passed)})
    n = len(rows)
    k = sum(r["success"] for r in rows)
    low, high = wilson_interval(k, n, spec.confidence)
    done = [r for r in rows if r["completed"]]
    inputs = {p.key: [r["inputs"][p.key] for r in done] for p in spec.parameters}
    outputs = {"success": [float(r["success"]) for r in done]}
    for j, criterion in enumerate(spec.criteria):
        outputs[criterion.text] = [r["margins"][j] for r in done]
    # the measures themselves too: a two-sided criterion (|a - 90| < 5) has a margin that
    # rises and falls with a parameter, which a rank correlation cannot see; the angle does
    for name in sorted({n for r in done for n in r["measures"]}):
        outputs[name] = [r["measures"].get(name, math.nan) for r in done]
    correlations = rank_correlations(inputs, outputs)
    leading = leading_parameters(correlations)
    files = {"yield": YIELD}
    if done:
        plot_yield(out / PICTURE, [c.text for c in spec.criteria], quantities,
                   [r["success"] for r in done], inputs, outputs, leading,
                   f"yield {k}/{n} = {100 * k / n:.0f} % "
                   f"({100 * spec.confidence:g} % interval {100 * low:.0f}-{100 * high:.0f} %)")
        files["picture"] = PICTURE
    report = {
        "method": spec.method, "samples": n, "seed": spec.seed,
        "parameters": [p.as_dict() for p in spec.parameters],
        "criteria": [{"text": c.text, "field": c.field,
                      "passed": sum(r["passed"][j] for r in rows)}
                     for j, c in enumerate(spec.criteria)],
        "n_samples": n, "n_completed": len(done), "successes": k, "yield": k / n,
        "confidence": spec.confidence, "interval": [low, high],
        "interval_method": "Wilson score", "failed_runs_count_as": "failure",
        "correlations": correlations, "leading_parameters": leading,
        "rows": [{**r, "margins": [_json_number(m) for m in r["margins"]]} for r in rows],
        "files": files}
    write_json_atomic(out / YIELD, report)
    return report
