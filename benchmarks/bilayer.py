"""The 2D gel bilayer cooled 300 -> 290 K: hydrofold's continuation, its predictors and step
controls side by side, in one run.

Problem (FIELD-NOTES, "Physics"): ``layered_beam`` of length 20, PNIPAM gel 0.5 under a
passive neo-Hookean polymer 0.5 (E = 0.05, nu = 0.3), plane strain, quad9 80 x 4 (2,880 free
unknowns), clamped at x = 0, no contact, cooled from 300 to 290 K (the strip rolls past a full
turn: ~481 deg at the tip). Each variant runs the whole path from the converged reference at
300 K with the same ``Solver`` (kernels compiled and MKL loaded by a warm-up path first), and
prints: converged steps, Newton iterations (the Dirichlet predictor counts none here), their
mean per step, cuts, factorizations and back substitutions of the linear solver, wall time
(warm) and the tip rotation ``end_rotation_deg``.

Variants (``--variants``; ``name=value`` pairs of ``ContinuationOptions`` and ``linear_method``):

- ``default``: hydrofold's defaults (Hermite predictor: the path tangent at the last state
  with the secant through the two last ones; steps scaled to 4 Newton iterations);
- ``legacy``: the rules before them (secant predictor, grow x1.5 after <= 5 iterations);
- the predictors and targets measured for docs/engine.md.

Usage::

    python benchmarks/bilayer.py [--cells 80] [--variants default legacy ...]

Exit status 1, with a ``FAILURE:`` line, when a variant's tip rotation differs from the
default's by more than 0.01 deg (the states are equal to the Newton tolerance).
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from hydrofold.analysis.shapes import shape_measures
from hydrofold.solvers import (ContinuationOptions, NewtonOptions, Schedule, Solver,
                               build_potential)
from hydrofold.solvers.driver import simulate
from hydrofold.structures import layered_beam

VARIANTS = {
    "default": {},
    "legacy": {"predictor": "extrapolate", "target_iterations": 0},
    "tangent": {"predictor": "tangent"},
    "secant-target4": {"predictor": "extrapolate"},
    "hermite-grow-after-easy": {"target_iterations": 0},
    "hermite-target3": {"target_iterations": 3},
    "hermite-target5": {"target_iterations": 5},
    "hermite-initial0.5": {"initial_step": 0.5},
    "krylov": {"linear_method": "krylov"},
}
DEFAULT_VARIANTS = ("default", "legacy", "tangent", "secant-target4", "hermite-grow-after-easy",
                    "hermite-target3", "hermite-target5", "hermite-initial0.5", "krylov")
ANGLE_AGREEMENT = 0.01  # deg


def run(potential, structure, variant: dict) -> dict:
    options = dict(variant)
    method = options.pop("linear_method", "auto")
    newton = NewtonOptions(linear_method=method)
    schedule = Schedule("temperature", 300.0, 290.0, steps=ContinuationOptions(**options))
    solver = Solver(potential, newton, "auto")
    stats = solver.linear.stats
    t0 = time.perf_counter()
    result = simulate(potential, schedule, newton, solver.linear)
    wall = time.perf_counter() - t0
    iterations = [st.record.iterations for st in result.steps[1:]]
    angle = shape_measures(structure.geometry, structure.model.mesh,
                           result.displacement)["end_rotation_deg"]
    return {"steps": len(iterations), "newton_iterations": int(sum(iterations)),
            "per_step": float(np.mean(iterations)),
            "cuts": int(sum(st.record.cuts for st in result.steps[1:])),
            "factorizations": stats.factorizations,
            "back_substitutions": stats.back_substitutions, "wall_s": wall,
            "tip_angle_deg": float(angle), "iterations": iterations,
            "linear_solver": solver.linear.name}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--cells", type=int, default=80, help="quad9 cells along (4 through)")
    parser.add_argument("--variants", nargs="+", default=list(DEFAULT_VARIANTS),
                        choices=sorted(VARIANTS))
    args = parser.parse_args(argv)
    structure = layered_beam(cells_along=args.cells, cells_per_layer=[2, 2], clamp="left")
    potential = build_potential(structure.model)
    print(f"bilayer 20 x 1, quad9 {args.cells} x 4, {potential.n_free} free unknowns, "
          "300 -> 290 K, no contact")
    simulate(potential, Schedule("temperature", 300.0, 299.5))  # compile, load MKL
    fmt = "{:<26}{:>6}{:>8}{:>10}{:>6}{:>8}{:>10}{:>9}{:>12}"
    print(fmt.format("variant", "steps", "Newton", "per step", "cuts", "factor", "back-sub",
                     "wall s", "tip deg"))
    results = {}
    for name in args.variants:
        r = results[name] = run(potential, structure, VARIANTS[name])
        print(fmt.format(name, r["steps"], r["newton_iterations"], f"{r['per_step']:.2f}",
                         r["cuts"], r["factorizations"], r["back_substitutions"],
                         f"{r['wall_s']:.2f}", f"{r['tip_angle_deg']:.4f}"), flush=True)
    print()
    for name, r in results.items():
        print(f"{name}: {r['linear_solver']}; iterations per step {r['iterations']}")
    failures = []
    ref = results.get("default") or next(iter(results.values()))
    for name, r in results.items():
        if abs(r["tip_angle_deg"] - ref["tip_angle_deg"]) > ANGLE_AGREEMENT:
            failures.append(f"{name}: tip angle {r['tip_angle_deg']:.4f} deg differs from "
                            f"{ref['tip_angle_deg']:.4f} by more than {ANGLE_AGREEMENT}")
    if "legacy" in results and "default" in results:
        d, leg = results["default"], results["legacy"]
        print(f"\ndefault / legacy: Newton iterations {d['newton_iterations'] / leg['newton_iterations']:.2f}, "
              f"wall {d['wall_s'] / leg['wall_s']:.2f}")
    for f in failures:
        print(f"FAILURE: {f}", file=sys.stderr)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
