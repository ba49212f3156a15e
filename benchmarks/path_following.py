"""Path following: the cost of arc-length continuation and of the stability analysis.

Cases (``python benchmarks/path_following.py [--heart]``):

- the free gel cube at mu = 0 (one hex8, symmetry planes) heated 300 -> 310 K through its
  volume phase transition by arc length: points, corrector iterations, factorizations, wall;
  the turning points against ``hydrofold swell``'s bistable range;
- the same cube heated 300 -> 304 K (below the transition) by plain continuation, with and
  without the stability analysis at the outputs, and by arc length: what each costs;
- ``--heart``: heart-gravity at smoke size with four times the gravity, 300 -> 280.5 K
  (auto: plain to the fold, then arc length).

Prints one table; ``benchmarks/README.md`` keeps a run.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from hydrofold.materials import PNIPAMGel
from hydrofold.materials.swelling_equilibria import bistable_range
from hydrofold.mesh import box
from hydrofold.model import Clamp, Model
from hydrofold.run import build_structure, load_config, newton_options, resolve_run_file
from hydrofold.run import schedule as run_schedule
from hydrofold.solvers import ContinuationOptions, NewtonOptions, Schedule, simulate
from hydrofold.solvers import stability as stability_module


def _cube() -> Model:
    mesh = box(1.0, 1.0, 1.0, 1, 1, 1, "hexahedron")
    return Model(mesh, {"all": PNIPAMGel.pnipam(mu=0.0)},
                 [Clamp("left", (0,)), Clamp("front", (1,)), Clamp("bottom", (2,))])


class _Counter:
    """Counts indefinite factorizations (arc-length corrector, tangents, Lanczos)."""

    def __init__(self):
        self.n = 0
        self._factor = stability_module.IndefiniteFactorization.factor
        counter = self

        def factor(fac, K):
            counter.n += 1
            return counter._factor(fac, K)

        stability_module.IndefiniteFactorization.factor = factor

    def close(self):
        stability_module.IndefiniteFactorization.factor = self._factor


def _row(name, res, wall, factorizations):
    its = [st.record.iterations for st in res.steps[1:]]
    print(f"{name:44s} {len(res.steps) - 1:6d} {np.mean(its):6.2f} {sum(its):6d} "
          f"{factorizations:6d} {wall:8.2f}")


def _run(name, model, sched, newton):
    counter = _Counter()
    try:
        simulate(model, sched, newton)  # warm: kernels compiled
        counter.n = 0
        t0 = time.perf_counter()
        res = simulate(model, sched, newton)
        wall = time.perf_counter() - t0
    finally:
        counter.close()
    _row(name, res, wall, counter.n)
    return res


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--heart", action="store_true", help="also heart-gravity (4x g)")
    args = parser.parse_args()
    tight = NewtonOptions(rtol=1e-10, atol=1e-12)
    steps = ContinuationOptions(initial_step=0.5, max_step=0.5)
    print(f"{'case':44s} {'steps':>6s} {'it/st':>6s} {'its':>6s} {'indef':>6s} {'wall s':>8s}")
    res = _run("cube 300 -> 310 K, arclength", _cube(),
               Schedule("temperature", 300.0, 310.0, outputs=(305.0,), path="arclength",
                        steps=steps), tight)
    lo, hi = bistable_range(0.0)
    for lp, ref in zip(res.limit_points, (hi, lo)):
        print(f"    limit point {lp.value:.5f} K (swell: {ref:.5f} K, relative "
              f"{abs(lp.value - ref) / ref:.1e})")
    for name, path, stab in (("cube 300 -> 304 K, plain, no stability", "plain", False),
                             ("cube 300 -> 304 K, plain, stability at outputs", "plain", True),
                             ("cube 300 -> 304 K, arclength", "arclength", True)):
        _run(name, _cube(), Schedule("temperature", 300.0, 304.0, outputs=(301.0, 302.0, 303.0),
                                     path=path, stability=stab, steps=steps), tight)
    if args.heart:
        cfg = load_config(resolve_run_file("heart-gravity"),
                          {"structure.gravity": 2e-4, "schedule.stop": 280.5})
        structure = build_structure(cfg, smoke=True)
        res = _run("heart-gravity smoke, 4x g, 300 -> 280.5 K, auto", structure.model,
                   run_schedule(cfg, structure), newton_options(cfg))
        print("    limit points: " + ", ".join(f"{e.value:.3f} K" for e in res.limit_points)
              + "; bifurcations: " + ", ".join(f"{e.value:.3f} K" for e in res.bifurcations))


if __name__ == "__main__":
    main()
