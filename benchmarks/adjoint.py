"""Cost of the adjoint gradient against the forward path it differentiates.

For each case a :class:`~hydrofold.design.DesignProblem` is evaluated at its
starting design, warm (compilation done, one evaluation before the timed ones), best of
``--repeat``:

- forward path: the temperature path from 300 K to the objective's temperatures
  (``hydrofold.solvers.simulate``, what a design's first evaluation and every refused warm
  start cost), with its Newton iterations and factorizations;
- forward warm: one Newton solve per objective temperature from a nearby design's solution
  (a step of 1e-3 in the scaled variables: what most optimiser iterations cost);
- adjoint: the objective's gradients, one exact tangent, factorization and solve per
  objective temperature (``solvers.adjoint``), the residual sensitivities by JAX and their
  chain to the design variables; split into tangent assembly, factorization + solve,
  sensitivities.

Cases (full size unless ``--smoke``): the heart's two moduli (no contact), a per-cell
stiffness field of a clamped bilayer strip (40 cells, contact on), the hinged square's hinge
width and depth (mesh moving, contact active at 284 K), the heart on its floor under gravity
(floor and self contact). Run ``python benchmarks/adjoint.py`` (a few minutes on 2 cores);
``--json`` prints one JSON object.
"""

from __future__ import annotations

import argparse
import json
import time

import numpy as np

from hydrofold.analysis.objectives import (ClosureGap, CurveDistance, FoldAngles, NodeDistance,
                                           spiral)
from hydrofold.design import CellField, DesignProblem, MaterialVariable, StructureVariable
from hydrofold.solvers import build_potential, simulate
from hydrofold.structures import BUILDERS


def heart(smoke: bool, builder: str = "heart") -> DesignProblem:
    s = BUILDERS[builder](smoke=smoke)
    result = simulate(s.model, s.schedule)
    target = s.mesh.points + result.outputs[-1].displacement
    return DesignProblem(lambda p: BUILDERS[builder](smoke=smoke, **p), {},
                         [MaterialVariable("E_centre", "centre", "E", 0.01, 10.0, True, 0.5),
                          MaterialVariable("E_ends", "ends", "E", 0.01, 10.0, True, 0.5)],
                         [NodeDistance(target * 1.02, 284.0)])


def field(smoke: bool) -> DesignProblem:
    params = dict(length=16.0, layers=[["gel", 0.5, "gel"], ["polymer", 0.5, 0.3]],
                  clamp="left", cells_along=32, contact=True)
    return DesignProblem(lambda p: BUILDERS["layered_beam"](smoke=smoke, **p), params,
                         [CellField("stiffness", "polymer", 0.05, 3.0, "ramp", 3.0, 2.0)],
                         [CurveDistance(spiral((0.22, 0.34), 17.3, (0.0, 0.5)), 288.0,
                                        (1, 0.5), match_ends=True)])


def hinges(smoke: bool) -> DesignProblem:
    return DesignProblem(lambda p: BUILDERS["hinged_square"](smoke=smoke, **p),
                         dict(hinge_width=2.9, hinge_depth=0.75),
                         [StructureVariable("width", "hinge_width", 2.0, 5.0),
                          StructureVariable("depth", "hinge_depth", 0.65, 0.85)],
                         [FoldAngles(90.0, 284.0), ClosureGap(284.0, 1e4)])


CASES = {"heart (2 moduli)": heart, "bilayer strip (cell field)": field,
         "hinged square (width, depth; contact)": hinges,
         "heart on its floor (moduli; gravity, contact)":
             lambda smoke: heart(smoke, "heart_gravity")}


def measure(problem: DesignProblem, repeat: int) -> dict:
    problem.evaluate(problem.z0)  # compile and warm
    z = problem.z0
    structure = problem.structure(problem.values(z))
    best: dict[str, float] = {}
    counts = {}
    for _ in range(repeat):
        potential = build_potential(structure.model)
        t0 = time.perf_counter()
        problem.forward(structure, potential, problem.newton, None)
        path_s = time.perf_counter() - t0
        stats = problem.linear_solver.stats
        before = stats.factorizations
        ev = problem.evaluate(z)  # path forward (no warm state) + adjoint
        counts["path_factorizations"] = stats.factorizations - before
        adjoint = ev.adjoint
        near = z + 1e-3 * (np.arange(problem.n) % 2 * 2 - 1)
        t1 = time.perf_counter()
        warm = problem.evaluate(near, gradient=False, warm=ev.warm)
        warm_s = time.perf_counter() - t1
        parts = {"forward_path_s": path_s, "forward_warm_s": warm_s,
                 "adjoint_s": ev.adjoint_s, "adjoint_tangent_s": adjoint.tangent_s,
                 "adjoint_solve_s": adjoint.solve_s,
                 "adjoint_sensitivity_s": adjoint.sensitivity_s}
        for k, v in parts.items():
            best[k] = min(best.get(k, np.inf), v)
        counts["warm_forward"] = warm.forward
    best["ratio_to_path"] = best["adjoint_s"] / best["forward_path_s"]
    best["ratio_to_warm"] = best["adjoint_s"] / best["forward_warm_s"]
    best["n_free"] = int(build_potential(structure.model).n_free)
    best["states"] = len(problem.temperatures)
    return {**best, **counts}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--smoke", action="store_true", help="the builders' smoke sizes")
    parser.add_argument("--repeat", type=int, default=2)
    parser.add_argument("--json", action="store_true")
    args = parser.parse_args()
    rows = {name: measure(make(args.smoke), args.repeat) for name, make in CASES.items()}
    if args.json:
        print(json.dumps(rows, indent=1))
        return
    print(f"{'case':46s} {'dofs':>6s} {'path s':>8s} {'warm s':>8s} {'adjoint s':>9s} "
          f"{'tangent':>8s} {'fact+solve':>10s} {'sens':>7s} {'adj/path':>8s} {'adj/warm':>8s}")
    for name, r in rows.items():
        print(f"{name:46s} {r['n_free']:6d} {r['forward_path_s']:8.3f} "
              f"{r['forward_warm_s']:8.3f} {r['adjoint_s']:9.4f} {r['adjoint_tangent_s']:8.4f} "
              f"{r['adjoint_solve_s']:10.4f} {r['adjoint_sensitivity_s']:7.4f} "
              f"{r['ratio_to_path']:8.3f} {r['ratio_to_warm']:8.3f}")


if __name__ == "__main__":
    main()
