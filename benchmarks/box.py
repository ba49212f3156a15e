"""The `box` example (Guo, Li & Zhou 2013, Fig. 4): where the time of a full run goes.

Runs the bundled `box` run file (1,044 hex27 cells, 31,788 unknowns, contact on; ``--smoke``:
the builder's smoke size; ``--example starfish``: another bundled example, the star-fish of
Fig. 2 with 440 hex27 and no contact) through :func:`hydrofold.run.runner.run` into a temporary folder,
timing the parts of the work by wrapping the functions that do them, and prints the wall time,
the Newton iterations and steps, and a table of the parts (seconds, share of the run, calls).
The numba kernels are loaded from their on-disk cache (a first run after an edit of
``assembly/cpu.py`` compiles them: run twice). Run:

    python benchmarks/box.py [--example NAME] [--smoke] [--assembly N] [--json] [--out DIR]

``--out DIR`` keeps the run folder (to compare its ``summary.json`` with another checkout's).

``--assembly N`` also times N tangent assemblies at the run's last state with the material
groups stacked into one kernel call and with one call per group (the same process, so the
ratio holds on a shared machine), and checks that the two agree to round-off.
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from collections import defaultdict

import numpy as np

import hydrofold.run.folder as folder
import hydrofold.run.pictures as pictures
import hydrofold.run.resume as resume
from hydrofold.assembly import cpu
from hydrofold.assembly.elastic import ElasticEnergy
from hydrofold.contact.barrier import ContactTerm
from hydrofold.run.build import build_structure
from hydrofold.run.bundled import resolve_run_file
from hydrofold.run.config import load_config
from hydrofold.run.runner import run
from hydrofold.solvers.driver import EquilibriumSolver
from hydrofold.solvers.linear import PardisoSolver

TIMERS: dict[str, float] = defaultdict(float)
COUNTS: dict[str, int] = defaultdict(int)
ACTIVE: list[str] = []  # the timers running now: a nested one is not counted twice


def timed(name, fn):
    def wrapper(*args, **kwargs):
        if name in ACTIVE:
            return fn(*args, **kwargs)
        ACTIVE.append(name)
        t0 = time.perf_counter()
        try:
            return fn(*args, **kwargs)
        finally:
            TIMERS[name] += time.perf_counter() - t0
            COUNTS[name] += 1
            ACTIVE.remove(name)
    return wrapper


#: (row of the table, owner, attribute): the functions timed. The first two rows split the
#: tangent assembly (F and the JAX derivatives of each group, then the numba contraction and
#: scatter of each stack); "elastic energy" is the line search's strain-energy evaluations.
PARTS = [
    ("quadrature-point data (F, JAX derivatives)", ElasticEnergy, "_stack_tangents"),
    ("tangent kernel (numba contraction + scatter)", cpu, "isotropic_tangent_into"),
    ("tangent kernel (numba contraction + scatter)", cpu, "tangent_into"),
    ("elastic energy (line search)", ElasticEnergy, "strain_energy"),
    ("elastic residual alone", ElasticEnergy, "internal_force"),
    ("PARDISO factorize + solve", PardisoSolver, "solve"),
    ("contact: collision build (ipctk)", ContactTerm, "_state"),
    ("contact: CCD step bound (ipctk)", ContactTerm, "max_step"),
    ("contact: barrier Hessian (ipctk)", ContactTerm, "barrier_hessian"),
    ("stability analysis at outputs", EquilibriumSolver, "stability"),
    ("shape measures", folder, "shape_measures"),  # as the folder calls it
    ("output series (XDMF, cell fields)", folder.RunFolder, "write_series_step"),
    ("checkpoint", folder.RunFolder, "checkpoint"),
    ("summary.json", folder.RunFolder, "write_summary"),
    ("GIF's steps (animation.npz)", folder.RunFolder, "record_step"),
    ("frames during the run", pictures.RunPictures, "frame"),
    ("frames during the run", pictures.RunPictures, "wait"),  # (drawn off the path)
    ("frames redrawn at the end", pictures.RunPictures, "redraw_frames"),
    ("interpolated GIF", pictures.RunPictures, "gif"),
    ("final.vtu and the rest of the end", folder.RunFolder, "finish"),
]


def instrument() -> None:
    for name, owner, attr in PARTS:
        if hasattr(owner, attr):  # (an older checkout, for a before/after comparison)
            setattr(owner, attr, timed(name, getattr(owner, attr)))


def assembly_ratio(example: str, x_free: np.ndarray, smoke: bool, repeats: int) -> dict:
    """Median seconds of one exact tangent assembly, stacked and per group, at the free dofs
    ``x_free``."""
    model = build_structure(load_config(resolve_run_file(example)), smoke=smoke).model
    u = model.dofs.full(x_free)
    out = {}
    results = {}
    for label, stacked in (("stacked", True), ("per_group", False)):
        energy = ElasticEnergy(model, stacked=stacked)
        energy.gradient_and_tangent(u, 280.0)  # warm-up (JAX, patterns)
        times = []
        for k in range(repeats):
            energy._last_tangent = energy._last_qp_tangents = None  # not the cached answer
            t0 = time.perf_counter()
            r, K = energy.gradient_and_tangent(u, 280.0 - 1e-3 * k)
            times.append(time.perf_counter() - t0)
        out[label] = float(np.median(times))
        out[f"{label}_calls"] = len(energy.stacks)
        results[label] = (r, K)
    (r1, K1), (r2, K2) = results["stacked"], results["per_group"]
    out["max_difference_relative"] = float(max(np.abs(r1 - r2).max() / np.abs(r2).max(),
                                               abs(K1 - K2).max() / abs(K2).max()))
    return out


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--example", default="box", help="the bundled example (default box)")
    ap.add_argument("--smoke", action="store_true", help="the builder's smoke size")
    ap.add_argument("--out", default=None, help="keep the run folder here")
    ap.add_argument("--assembly", type=int, default=0, metavar="N",
                    help="also time N assemblies stacked and per group at the last state")
    ap.add_argument("--json", action="store_true", help="one JSON object instead of a table")
    args = ap.parse_args()
    instrument()
    with tempfile.TemporaryDirectory() as scratch:
        tmp = args.out or scratch
        t0 = time.perf_counter()
        summary = run(resolve_run_file(args.example), tmp, smoke=args.smoke)
        wall = time.perf_counter() - t0
        with open(f"{tmp}/summary.json") as f:
            steps = json.load(f)["steps"]
        with np.load(f"{tmp}/{resume.CHECKPOINT}") as ck:
            x_last = np.array(ck["x"])  # the free dofs of the last converged step
    # finish() draws the frames again and the GIF: its row is the rest of it
    end = "final.vtu and the rest of the end"
    if end in TIMERS:
        TIMERS[end] -= (TIMERS.get("frames redrawn at the end", 0.0)
                        + TIMERS.get("interpolated GIF", 0.0))
    iterations = sum(s["newton_iterations"] or 0 for s in steps)
    result = {"example": args.example, "smoke": args.smoke, "status": summary.status, "wall_s": wall,
              "steps": len(steps), "newton_iterations": iterations,
              "parts": {k: {"s": TIMERS[k], "calls": COUNTS[k]} for k in TIMERS}}
    if args.assembly:
        result["assembly"] = assembly_ratio(args.example, x_last, args.smoke, args.assembly)
    if args.json:
        print(json.dumps(result, indent=1))
        return
    print(f"{args.example}{' (smoke)' if args.smoke else ''}: {summary.status} in {wall:.1f} s; "
          f"{result['steps']} steps, {iterations} Newton iterations")
    accounted = 0.0
    for name, t in sorted(TIMERS.items(), key=lambda kv: -kv[1]):
        accounted += t if name != "elastic residual alone" else 0.0
        print(f"  {name:46s} {t:7.2f} s  {100 * t / wall:5.1f} %  ({COUNTS[name]} calls, "
              f"{1e3 * t / max(COUNTS[name], 1):.1f} ms each)")
    print(f"  {'rest (start-up, Newton, Python)':46s} {wall - accounted:7.2f} s  "
          f"{100 * (wall - accounted) / wall:5.1f} %")
    if "assembly" in result:
        a = result["assembly"]
        print(f"tangent assembly at the last state (median of {args.assembly}): stacked "
              f"{a['stacked'] * 1e3:.0f} ms ({a['stacked_calls']} kernel call(s)), per group "
              f"{a['per_group'] * 1e3:.0f} ms ({a['per_group_calls']} calls): "
              f"{a['per_group'] / a['stacked']:.2f}x; largest difference "
              f"{a['max_difference_relative']:.1e} (relative)")


if __name__ == "__main__":
    main()
