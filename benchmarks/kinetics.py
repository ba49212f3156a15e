"""Swelling kinetics speed: a plane-strain gel/polymer bilayer of about 3,000 displacement
unknowns cooled by a temperature ramp, through a fixed number of backward-Euler steps.

Prints the wall time of the time stepping (the start-up: kernel compilation and the initial
equilibrium, reported apart), Newton iterations per step, and the shares of the monolithic
assembly (the mixed gel element, the passive polymer's strain energy), the symmetric-indefinite
factorization and solve, the inner mu solves of the line search and the rest. Run:

    python benchmarks/kinetics.py [--steps 200] [--cells 80] [--ramp 4.0]
"""

from __future__ import annotations

import argparse
import time
from collections import defaultdict

import numpy as np

from hydrofold.assembly.mixed import MixedGel
from hydrofold.materials import NeoHookean
from hydrofold.materials.gel import PNIPAMGel
from hydrofold.mesh import grid
from hydrofold.model import Clamp, Model
from hydrofold.solvers import ContinuationOptions
from hydrofold.solvers.kinetics import KineticProblem, simulate_kinetics
from hydrofold.solvers.saddle import SymmetricIndefiniteSolver
from hydrofold.solvers.schedules import History, TimeSchedule

TIMERS: dict[str, float] = defaultdict(float)
COUNTS: dict[str, int] = defaultdict(int)


def timed(name, fn):
    def wrapper(*args, **kwargs):
        t0 = time.perf_counter()
        try:
            return fn(*args, **kwargs)
        finally:
            TIMERS[name] += time.perf_counter() - t0
            COUNTS[name] += 1
    return wrapper


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--steps", type=int, default=200)
    ap.add_argument("--cells", type=int, default=80, help="quad9 cells along (4 through)")
    ap.add_argument("--ramp", type=float, default=4.0, help="duration of the 300 -> 296 K ramp")
    args = ap.parse_args()

    mesh = grid([[0.0, 20.0], [0.0, 0.5, 1.0]], [args.cells, [2, 2]], "quad9")
    model = Model(mesh, {"y0": PNIPAMGel.pnipam(), "y1": NeoHookean(E=0.05, nu=0.3)},
                  [Clamp("left")])
    stop = 2.0 * args.ramp
    dt = stop / args.steps
    schedule = TimeSchedule(stop=stop, temperature=History(((0.0, 300.0), (args.ramp, 296.0))),
                            steps=ContinuationOptions(initial_step=dt, max_step=dt, grow=1.0))
    problem = KineticProblem(model)
    print(f"bilayer 20 x 1, quad9 {args.cells} x 4: {model.dofs.n_free} displacement and "
          f"{problem.n_free - problem.n_free_u} mu unknowns ({problem.gel.cells.size} gel "
          f"cells, mu on their corners); {args.steps} steps of dt = {dt:g}, ramp 300 -> 296 K "
          f"over t = {args.ramp:g}; linear solver {problem.solver.name} (symmetric indefinite)")

    MixedGel.gradient_and_hessian = timed("gel assembly", MixedGel.gradient_and_hessian)
    MixedGel.value = timed("gel energy", MixedGel.value)
    KineticProblem.inner = timed("inner mu solves", KineticProblem.inner)
    KineticProblem.begin_step = timed("step set-up (M_n, H factorization)",
                                      KineticProblem.begin_step)
    elastic = problem.terms[0]
    elastic.gradient_and_tangent = timed("polymer assembly", elastic.gradient_and_tangent)
    SymmetricIndefiniteSolver.solve = timed("factorize + solve", SymmetricIndefiniteSolver.solve)

    first = {}

    def on_step(st):
        if st.record.index == 0:
            first["t"] = time.perf_counter()
            TIMERS.clear()
            COUNTS.clear()

    t0 = time.perf_counter()
    result = simulate_kinetics(problem, schedule, on_step=on_step)
    t1 = time.perf_counter()
    stepping = t1 - first["t"]
    iters = np.array([s.record.iterations for s in result.steps[1:]])
    print(f"start-up (compilation, initial equilibrium): {first['t'] - t0:.1f} s")
    print(f"time stepping: {len(iters)} steps in {stepping:.1f} s ({stepping / len(iters) * 1e3:.0f}"
          f" ms per step), Newton iterations per step: mean {iters.mean():.2f}, max "
          f"{iters.max()}, total {iters.sum()}")
    accounted = 0.0
    for name, t in sorted(TIMERS.items(), key=lambda kv: -kv[1]):
        if name == "gel energy":
            continue  # inside the inner loop below and the line search
        accounted += t if name != "inner mu solves" else 0.0
        print(f"  {name:38s} {t:6.2f} s  {100 * t / stepping:5.1f} %  ({COUNTS[name]} calls, "
              f"{1e3 * t / max(COUNTS[name], 1):.1f} ms each)")
    print(f"  {'gel energy (line search)':38s} {TIMERS['gel energy']:6.2f} s  "
          f"{100 * TIMERS['gel energy'] / stepping:5.1f} %  ({COUNTS['gel energy']} calls)")
    rest = stepping - accounted - TIMERS["gel energy"] - TIMERS["inner mu solves"]
    print(f"  {'rest (Python, output states)':38s} {rest:6.2f} s  {100 * rest / stepping:5.1f} %")
    tip = result.steps[-1].displacement[mesh.nodes_of("right")].mean(axis=0)
    print(f"tip displacement at t = {stop:g}: ({tip[0]:.4f}, {tip[1]:.4f}); gel volume ratio "
          f"{result.steps[-1].gel_volume_ratio:.4f}")


if __name__ == "__main__":
    main()
