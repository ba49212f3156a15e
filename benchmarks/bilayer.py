"""The 2D gel bilayer cooled 300 -> 290 K: hydrofold's continuation, its predictors and step
controls side by side, in one run.

Problem (FIELD-NOTES, "Physics"): ``layered_beam`` of length 20, PNIPAM gel 0.5 under a
passive neo-Hookean polymer 0.5 (E = 0.05, nu = 0.3), plane strain, quad9 80 x 4 (2,880 free
unknowns), clamped at x = 0, no contact, cooled from 300 to 290 K (the strip rolls past a full
turn: ~481 deg at the tip). Each variant runs the whole path from the converged reference at
300 K with the same ``EquilibriumSolver`` (kernels compiled and MKL loaded by a warm-up path
first), and prints: converged steps, Newton iterations (the Dirichlet predictor counts none here), their
mean per step, cuts, factorizations and back substitutions of the linear solver, wall time
(warm) and the tip rotation ``end_rotation_deg``.

Variants (``--variants``; ``name=value`` pairs of ``ContinuationOptions`` and ``linear_method``):

- ``default``: hydrofold's defaults (Hermite predictor: the path tangent at the last state
  with the secant through the two last ones; steps scaled to 4 Newton iterations);
- ``legacy``: the rules before them (secant predictor, grow x1.5 after <= 5 iterations);
- the predictors and targets measured for docs/engine.md.

FElupe 11 (``--felupe``, on by default) runs the same mesh (hydrofold's, handed over as
arrays), the same energies (the gel's W from hydrofold's ``materials.gel`` written in
C = F^T F for FElupe's JAX ``Hyperelastic``; FElupe's own ``NeoHookeCompressible`` for the
polymer) and the same clamp, through its documented adaptive stepping: a ``Job`` of one
``Step`` ramping the temperature (8 substeps of 1.25 K, the continuation's first step) with
``CutbackPlugin()`` (halve a failed increment, x2 after a converged one) and
``LinesearchPlugin()`` (backtracking on the residual norm, admissible det F), solver
``pypardiso.spsolve`` (FElupe's documented PARDISO), its convergence test at ``tol=1e-8``.

Usage::

    python benchmarks/bilayer.py [--cells 80] [--variants default legacy ...] [--no-felupe]

Exit status 1, with a ``FAILURE:`` line, when a variant's tip rotation differs from the
default's by more than 0.01 deg (the states are equal to the Newton tolerance).
"""

from __future__ import annotations

import argparse
import sys
import time

import numpy as np

from hydrofold.analysis.shapes import shape_measures
from hydrofold.solvers import (ContinuationOptions, EquilibriumSolver, NewtonOptions, Schedule,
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
    solver = EquilibriumSolver(potential, newton, "auto")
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


def felupe_run(structure, warm: bool = True) -> dict:
    """The path in FElupe with its cutback and line-search plugins (see the module text)."""
    import felupe as fem
    import jax.numpy as jnp
    import pypardiso
    from felupe.constitution.jax._hyperelastic import Hyperelastic

    from hydrofold.materials.gel import PNIPAMGel, _gel

    mesh = structure.model.mesh
    points = np.asarray(mesh.points, float)
    gel_params = {k: float(v) for k, v in PNIPAMGel.pnipam().parameters().items()}

    def gel_energy(C, T):
        I1 = jnp.trace(C)
        J = jnp.sqrt(jnp.linalg.det(C))
        return _gel(I1, None, J, T, gel_params)

    E, nu = 0.05, 0.3
    mu, lmbda = E / (2 * (1 + nu)), E * nu / ((1 + nu) * (1 - 2 * nu))

    class HeatedSolidBody(fem.SolidBody):
        """A solid whose ramp value is the temperature of its material."""

        def update(self, temperature):
            self.umat.kwargs["T"] = float(temperature)

    whole = fem.Mesh(points, np.asarray(mesh.cells, np.int64), "quad9")
    field = fem.FieldContainer([fem.FieldPlaneStrain(fem.RegionBiQuadraticQuad(whole), dim=2)])
    bodies = []
    for region, umat in (("gel", Hyperelastic(gel_energy, T=300.0)),
                         ("polymer", fem.NeoHookeCompressible(mu=mu, lmbda=lmbda))):
        sub = fem.Mesh(points, np.asarray(mesh.cells[mesh.cells_of(region)], np.int64),
                       "quad9")
        sub_field = fem.FieldContainer([fem.FieldPlaneStrain(fem.RegionBiQuadraticQuad(sub),
                                                             dim=2)])
        sub_field.link(field)
        bodies.append((HeatedSolidBody if region == "gel" else fem.SolidBody)(umat, sub_field))
    boundaries = {"clamp": fem.Boundary(field[0], fx=0.0)}
    solves = {"n": 0}

    def solver(A, b):
        solves["n"] += 1
        return pypardiso.spsolve(A, b)

    def job_for(temperatures):
        step = fem.Step(items=bodies, ramp={bodies[0]: temperatures}, boundaries=boundaries)
        cutback = fem.CutbackPlugin()
        return fem.Job(steps=[step], plugins=[cutback, fem.LinesearchPlugin()]), cutback

    if warm:  # compile the JAX material, load MKL
        job, _ = job_for(np.array([300.0, 299.9]))
        job.evaluate(x0=field, solver=solver, tol=1e-8, verbose=0)
        bodies[0].update(300.0)
        field[0].values[:] = 0.0
    solves["n"] = 0
    job, cutback = job_for(np.linspace(300.0, 290.0, 9))  # 300: the start
    t0 = time.perf_counter()
    job.evaluate(x0=field, solver=solver, tol=1e-8, verbose=0)
    wall = time.perf_counter() - t0
    # every linear solve is a Newton iteration, those of failed (cut back) increments
    # included, as hydrofold's counts include its failed attempts' none: hydrofold's
    # StepRecord counts the converged attempt only, so its failed attempts show as cuts
    increments = sum(len(lf) for lf in cutback.load_factors[1:])
    u = field[0].values.reshape(-1, 2)
    angle = shape_measures(structure.geometry, mesh, u)["end_rotation_deg"]
    iterations = [len(f) for f in job.fnorms][1:]
    return {"steps": increments, "newton_iterations": solves["n"],
            "per_step": solves["n"] / max(increments, 1), "cuts": int(sum(cutback.cutbacks)),
            "factorizations": solves["n"], "back_substitutions": solves["n"], "wall_s": wall,
            "tip_angle_deg": float(angle), "iterations": iterations,
            "linear_solver": "felupe Job + CutbackPlugin + LinesearchPlugin, pypardiso.spsolve"}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--cells", type=int, default=80, help="quad9 cells along (4 through)")
    parser.add_argument("--variants", nargs="+", default=list(DEFAULT_VARIANTS),
                        choices=sorted(VARIANTS))
    parser.add_argument("--no-felupe", action="store_true", help="hydrofold only")
    parser.add_argument("--felupe-cells", type=int, default=None,
                        help="FElupe's mesh (default: --cells; its cutbacks make it slow)")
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
    if not args.no_felupe:
        fe_structure = structure if args.felupe_cells in (None, args.cells) else layered_beam(
            cells_along=args.felupe_cells, cells_per_layer=[2, 2], clamp="left")
        r = results["felupe"] = felupe_run(fe_structure)
        if fe_structure is not structure:
            print(f"(FElupe on quad9 {args.felupe_cells} x 4; hydrofold's default there:)")
            pot = build_potential(fe_structure.model)
            simulate(pot, Schedule("temperature", 300.0, 299.5))
            results["default-felupe-mesh"] = d = run(pot, fe_structure, {})
            print(fmt.format("default (FElupe's mesh)", d["steps"], d["newton_iterations"],
                             f"{d['per_step']:.2f}", d["cuts"], d["factorizations"],
                             d["back_substitutions"], f"{d['wall_s']:.2f}",
                             f"{d['tip_angle_deg']:.4f}"), flush=True)
        print(fmt.format("felupe", r["steps"], r["newton_iterations"], f"{r['per_step']:.2f}",
                         r["cuts"], r["factorizations"], r["back_substitutions"],
                         f"{r['wall_s']:.2f}", f"{r['tip_angle_deg']:.4f}"), flush=True)
    print()
    for name, r in results.items():
        print(f"{name}: {r['linear_solver']}; iterations per step {r['iterations']}")
    failures = []
    ref = results.get("default") or next(iter(results.values()))
    for name, r in results.items():
        if name == "felupe" and "default-felupe-mesh" in results:
            if abs(r["tip_angle_deg"] - results["default-felupe-mesh"]["tip_angle_deg"]) > \
                    ANGLE_AGREEMENT:
                failures.append(f"felupe: tip angle {r['tip_angle_deg']:.4f} deg differs from "
                                "hydrofold's on the same mesh")
            continue
        if name == "default-felupe-mesh":
            continue
        if abs(r["tip_angle_deg"] - ref["tip_angle_deg"]) > ANGLE_AGREEMENT:
            failures.append(f"{name}: tip angle {r['tip_angle_deg']:.4f} deg differs from "
                            f"{ref['tip_angle_deg']:.4f} by more than {ANGLE_AGREEMENT}")
    if "felupe" in results and "default" in results:
        d, f = results.get("default-felupe-mesh", results["default"]), results["felupe"]
        print(f"felupe / default: Newton iterations "
              f"{f['newton_iterations'] / d['newton_iterations']:.2f}, wall "
              f"{f['wall_s'] / d['wall_s']:.2f}")
    if "legacy" in results and "default" in results:
        d, leg = results["default"], results["legacy"]
        print(f"\ndefault / legacy: Newton iterations {d['newton_iterations'] / leg['newton_iterations']:.2f}, "
              f"wall {d['wall_s'] / leg['wall_s']:.2f}")
    for f in failures:
        print(f"FAILURE: {f}", file=sys.stderr)
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
