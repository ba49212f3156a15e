"""``[design.robust]``: a design for yield (``hydrofold design``), its samples on Dask.

::

    [scatter]                      # the fabrication scatter (as for hydrofold sweep)
    samples = 32                   # the sample the yield is measured on, after the design
    seed = 1
    success = ["all(abs(a - 90) < 5 for a in hinge_angles_deg)", "end_gap_relative < 0.02"]
    parameters = [{ key = "materials.gel.lambda0", distribution = "normal", relative = 0.1 }]

    [design.robust]
    samples = 8                    # the fixed sample the design's objective averages over
    seed = 7                       # its own: the yield is measured on a sample it did not see
    method = "latin_hypercube"     # or "sobol"
    k = 1.0                        # objective: mean + k std over the sample
    workers = 2                    # Dask worker processes (default: one per core, at most
                                   # one per sample; 1: in this process)

The design's objective terms are evaluated for every sample of the ``[scatter]`` table's
distributions drawn with ``[design.robust]``'s own seed and size
(:class:`~hydrofold.design.robust.RobustProblem`): each sample is the run file with the
scattered keys at their sampled values; a scattered key that is a design variable scatters
about the design's value (its bounds scaled or shifted per sample). With more than one worker
each sample's problem lives in an actor on a ``LocalCluster`` worker process (its compiled
kernels, its factorization handle and its warm starts stay there between the optimiser's
calls), and the samples of one design are solved at once.

After the optimisation the design measures what it was for: the yield of the starting design
and of the best design on the ``[scatter]`` table's own sample (``hydrofold sweep`` of
``start.toml`` and ``best.toml`` into ``start-yield/`` and ``best-yield/``), which the design
never saw; ``design.json``'s ``yield`` has both.
"""

from __future__ import annotations

import logging
from contextlib import contextmanager
from typing import Any, Iterator, Mapping

import numpy as np

from ..._threads import available_cores
from ...analysis.yield_stats import unit_sample
from ...design import DesignProblem, KineticDesignProblem
from ...design.robust import LocalSample, RobustProblem, SampleResult
from ...design.variables import CellField
from ...solvers import NewtonOptions
from ..config import RunConfig, config_from_dict
from ..scatter_spec import ScatterSpec, parse_scatter
from ..sweep import _client, _close, require_distributed
from .build import design_problem
from .config import DesignSection

log = logging.getLogger(__name__)

__all__ = ["SMOKE_SAMPLES", "robust_problem", "scatter_of"]

#: a smoke-size robust design averages over this many samples
SMOKE_SAMPLES = 2


def scatter_of(cfg: RunConfig, section: DesignSection) -> ScatterSpec:
    """The run file's validated ``[scatter]`` for its ``[design.robust]`` (a RunFileError
    naming the field where they do not fit)."""
    robust = section.robust
    if cfg.scatter is None:
        raise cfg.error("design.robust", "a robust design samples the run file's [scatter] "
                        "table: add one (its parameters and distributions: docs/runfiles.md, "
                        "'Yield under scatter')")
    spec = parse_scatter(cfg.scatter, cfg.raw, cfg.source, cfg.overrides,
                         bool(cfg.schedule.stability))
    if robust.seed == spec.seed and robust.method == spec.method:
        raise cfg.error("design.robust.seed", f"{robust.seed} is the [scatter] seed: the "
                        "yield is measured on the [scatter] sample, which the design must not "
                        "see; give the design another seed")
    if robust.method == "sobol" and robust.samples & (robust.samples - 1):
        raise cfg.error("design.robust.samples", f"{robust.samples} is not a power of 2, "
                        "which a Sobol sample needs")
    return spec


def _shifts(cfg: RunConfig, section: DesignSection, nominal: DesignProblem,
            spec: ScatterSpec, values: np.ndarray) -> tuple[dict, dict]:
    """One sample's overrides (scattered keys that are not design variables) and the
    ``(lower, upper, initial)`` of the design variables it scatters."""
    by_key = {v.parameter: (i, v) for i, v in enumerate(section.variables)}
    start = nominal.values(nominal.z0)
    overrides: dict[str, Any] = {}
    shifts: dict[str, tuple[float, float, float]] = {}
    for j, p in enumerate(spec.parameters):
        value = float(values[j])
        if p.key not in by_key:
            overrides[p.key] = f"{value:.12g} {p.unit}" if p.unit else value
            continue
        i, v = by_key[p.key]
        var = nominal.variables[i]
        where = f"scatter.parameters[{j}]"
        if isinstance(var, CellField):
            raise cfg.error(where, f"{p.key!r} is a per-cell design field; scatter a "
                            "scalar design variable or another key")
        initial = float(start[var.name])
        if p.relative is not None:
            f = value / p.nominal
            if not f > 0:
                raise cfg.error(where, f"a sample of {p.key!r} has the factor {f:.3g}: a "
                                "relative scatter of a design variable keeps its sign (a "
                                "smaller relative spread)")
            shifts[var.name] = (var.lower * f, var.upper * f, initial * f)
        else:
            if p.unit:
                raise cfg.error(where, f"{p.key!r} is a design variable given in "
                                f"{p.unit!r}: scatter it by a relative spread")
            if var.log:
                raise cfg.error(where, f"{p.key!r} is a design variable on a log scale: "
                                "scatter it by a relative spread")
            a = value - p.nominal
            shifts[var.name] = (var.lower + a, var.upper + a, initial + a)
    return overrides, shifts


def _sample_problem(cfg: RunConfig, section: DesignSection, smoke: bool,
                    overrides: Mapping[str, Any], shifts: Mapping[str, tuple],
                    z0: np.ndarray) -> LocalSample:
    """One sample's design problem (the scaled start of the drawn design's, exactly)."""
    sample_cfg = config_from_dict(cfg.raw, cfg.source, cfg.base_dir,
                                  {**cfg.overrides, **overrides})
    problem = design_problem(sample_cfg, section, smoke, shifts=shifts)
    problem.z0 = np.array(z0, dtype=float)
    return LocalSample(problem)


class _SampleActor:
    """One sample's design problem in a Dask worker (an actor: it stays there, with its
    kernels and warm starts, between the optimiser's calls)."""

    def __init__(self, cfg: RunConfig, section: DesignSection, smoke: bool,
                 overrides: Mapping[str, Any], shifts: Mapping[str, tuple], z0: np.ndarray):
        self.sample = _sample_problem(cfg, section, smoke, overrides, shifts, z0)

    def evaluate(self, z: np.ndarray, gradient: bool, newton: NewtonOptions | None
                 ) -> SampleResult:
        return self.sample.evaluate(z, gradient, newton)


class _DaskSample:
    def __init__(self, actor):
        self.actor = actor

    def submit(self, z: np.ndarray, gradient: bool = True,
               newton: NewtonOptions | None = None):
        return self.actor.evaluate(z, gradient, newton)


@contextmanager
def robust_problem(cfg: RunConfig, section: DesignSection, nominal: DesignProblem,
                   smoke: bool = False) -> Iterator[RobustProblem]:
    """The :class:`RobustProblem` of a run file with ``[design.robust]`` (see the module
    docstring) while the block runs; its Dask cluster (more than one worker) is closed after
    it."""
    robust = section.robust
    if isinstance(nominal, KineticDesignProblem):
        raise cfg.error("design.robust", "a design through time ([schedule] parameter = "
                        "'time') takes no [design.robust] yet: design it at its nominal "
                        "values and measure its yield with hydrofold sweep")
    spec = scatter_of(cfg, section)
    n = min(robust.samples, SMOKE_SAMPLES) if smoke else robust.samples
    u = unit_sample(robust.method, n, len(spec.parameters), robust.seed)
    columns = np.column_stack([p.values(u[:, j]) for j, p in enumerate(spec.parameters)])
    plans = [_shifts(cfg, section, nominal, spec, columns[i]) for i in range(n)]
    inputs = [{p.key: float(columns[i, j]) for j, p in enumerate(spec.parameters)}
              for i in range(n)]
    require_distributed("design.robust")  # the yields are sweeps, whatever the workers
    workers = min(n, robust.workers or available_cores())
    if workers <= 1:
        samples = [_sample_problem(cfg, section, smoke, o, s, nominal.z0) for o, s in plans]
        problem = RobustProblem(nominal, samples, robust.k, inputs)
        problem.workers = 1
        yield problem
        return
    client, cluster = _client(None, workers)
    try:
        futures = [client.submit(_SampleActor, cfg, section, smoke, o, s, nominal.z0,
                                 actor=True, pure=False) for o, s in plans]
        actors = [f.result() for f in futures]
        problem = RobustProblem(nominal, [_DaskSample(a) for a in actors], robust.k, inputs)
        problem.workers = workers
        yield problem
    finally:
        _close(client, cluster)
