"""Cost of IPC self-contact per Newton iteration against the elastic assembly.

A 3D gel/polymer bilayer strip (length 20, width 1, gel 0.5 under passive 0.5, quadratic
hexahedra, clamped at x = 0) is cooled from 300 K until it rolls past a full turn and wraps
onto itself (contact starts near 288 K at the default size). During the run every Newton
iterate (state and direction) is recorded; afterwards, at the iterates where contact is
active, each part of an iteration is timed on its own:

- elastic assembly: ``ElasticEnergy.gradient_and_tangent`` (the contact term left out; projected);
- collisions: broad phase + building the active set (``NormalCollisions.build``);
- barrier: value, gradient and PSD-projected Hessian mapped to the dofs (collisions given);
- CCD: the collision-free step of the Newton direction (tight inclusion, explicit settings);
- linear solve: one factorization + solve of the tangent with the barrier Hessian.

Run ``python benchmarks/contact.py`` (default size under 2 minutes on 2 cores) or with
``--json`` for machine-readable output; ``--nx/--ny`` change the mesh.
"""

from __future__ import annotations

import argparse
import json
import time

import ipctk
import numpy as np

from hydrofold.assembly import ElasticEnergy
from hydrofold.solvers import TotalPotential, build_potential
from hydrofold.contact import contact_surface
from hydrofold.materials import NeoHookean
from hydrofold.materials.gel import PNIPAMGel
from hydrofold.mesh import Mesh, grid
from hydrofold.model import Clamp, ContactOptions, Model
from hydrofold.solvers import ContinuationOptions, EquilibriumSolver, Schedule, simulate


def bilayer_strip(nx: int, ny: int, cell_type: str) -> Model:
    mesh = grid([[0, 20.0], [0, 1.0], [0, 0.5, 1.0]], [nx, ny, [1, 1]], cell_type)
    return Model(mesh, {"z0": PNIPAMGel.pnipam(), "z1": NeoHookean(0.05, 0.3)},
                 [Clamp("left")], contact=ContactOptions())


def best_of(fn, repeat: int) -> float:
    best = np.inf
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - t0)
    return best


def run(nx: int, ny: int, cell_type: str, stop: float, samples: int, repeat: int) -> dict:
    model = bilayer_strip(nx, ny, cell_type)
    system = build_potential(model)
    term = system.term("contact")
    iterates: list[tuple[float, np.ndarray, np.ndarray]] = []
    current_T = {"T": 300.0}
    max_step = term.max_step

    def recording_max_step(u, du):
        iterates.append((current_T["T"], np.array(u), np.array(du)))
        return max_step(u, du)

    term.max_step = recording_max_step
    result = simulate(system, Schedule("temperature", 300.0, stop,
                                       steps=ContinuationOptions(initial_step=0.5,
                                                                 max_step=1.0)),
                      linear_solver="superlu",
                      on_attempt=lambda value, dt: current_T.update(T=value))
    term.max_step = max_step
    contact_iterates = [it for it in iterates if term.n_active(it[1]) > 0]
    picked = contact_iterates[-samples:]
    elastic = ElasticEnergy(model)  # the same model without the contact term
    solver = EquilibriumSolver(TotalPotential(elastic), linear_solver="superlu")
    free = elastic.free_dofs
    rows = {"elastic assembly": [], "collisions build": [], "barrier value+grad+hess": [],
            "CCD step": [], "linear solve": []}
    n_active = []
    for T, u, du in picked:
        rows["elastic assembly"].append(best_of(
            lambda: elastic.gradient_and_tangent(u, T, True, "full"), repeat))
        V = term.vertices(u)

        def build():
            c = ipctk.NormalCollisions()
            c.build(term.mesh, V, term.dhat)

        rows["collisions build"].append(best_of(build, repeat))
        term._state(u)

        def barrier():
            term.value(u)
            term.gradient(u)
            term.barrier_hessian(u, True)

        rows["barrier value+grad+hess"].append(best_of(barrier, repeat))
        rows["CCD step"].append(best_of(lambda: max_step(u, du), repeat))
        g, K = elastic.gradient_and_tangent(u, T, True, "full")
        K = K + term.barrier_hessian(u, True)[free][:, free]
        rhs = -(g + term.gradient(u))[free]
        rows["linear solve"].append(best_of(lambda: solver.linear.solve(K, rhs), repeat))
        n_active.append(term.n_active(u))
    mesh = model.mesh
    steps = result.steps
    final = steps[-1].displacement.ravel()
    out = {
        "mesh": {"cell_type": cell_type, "nx": nx, "ny": ny, "n_nodes": mesh.n_nodes,
                 "n_dofs": system.n_dofs, "surface_triangles": int(term.surface.faces.shape[0]),
                 "surface_vertices": int(term.mesh.num_vertices)},
        "contact": {"dhat": term.dhat, "stiffness": term.stiffness,
                    "ccd_tolerance": model.contact.ccd_tolerance,
                    "ccd_max_iterations": model.contact.ccd_max_iterations},
        "run": {"stop_K": stop, "steps": len(steps) - 1,
                "newton_iterations": int(sum(s.record.iterations for s in steps)),
                "iterations_with_contact": len(contact_iterates),
                "first_contact_K": next((s.temperature for s in steps
                                         if term.n_active(s.displacement.ravel()) > 0), None),
                "wall_time_s": result.wall_time_s,
                "min_distance_final": term.min_distance(final),
                "active_pairs_final": term.n_active(final)},
        "per_iteration_s": {k: float(np.median(v)) if v else None for k, v in rows.items()},
        "samples": len(picked), "median_active_pairs": float(np.median(n_active)) if n_active
        else 0.0,
    }
    return out


def stacked_sheets(nx: int, ny: int, cell_type: str) -> tuple[Model, float]:
    """Two 20 x 1 x 1 sheets, one above the other, half a barrier distance apart: every
    facing vertex is in contact (the nearly-parallel case that is hard for CCD)."""
    sheet = grid([[0, 20.0], [0, 1.0], [0, 1.0]], [nx, ny, 2], cell_type)
    dhat = ContactOptions().dhat_relative * contact_surface(sheet).mean_edge_length(
        sheet.points)
    gap = 0.5 * dhat
    top = grid([[0, 20.0], [0, 1.0], [1.0 + gap, 2.0 + gap]], [nx, ny, 2], cell_type)
    n = sheet.n_nodes
    mesh = Mesh(np.concatenate([sheet.points, top.points]),
                np.concatenate([sheet.cells, top.cells + n]), cell_type,
                node_regions={"bottom": sheet.nodes_of("bottom"),
                              "upper": np.arange(n, n + top.n_nodes)})
    model = Model(mesh, {"all": NeoHookean(0.05, 0.3)}, [Clamp("bottom")],
                  contact=ContactOptions(dhat=dhat, stiffness=1e3))
    return model, gap


def run_sheets(nx: int, ny: int, cell_type: str, repeat: int) -> dict:
    model, gap = stacked_sheets(nx, ny, cell_type)
    system = build_potential(model)
    term = system.term("contact")
    mesh = model.mesh
    upper = mesh.nodes_of("upper")
    u = np.zeros(system.n_dofs)
    rng = np.random.default_rng(0)
    approach = np.zeros((mesh.n_nodes, 3))
    approach[upper, 2] = -1.5 * gap  # would pass through the lower sheet
    approach += 0.05 * gap * rng.standard_normal(approach.shape)
    slide = np.zeros((mesh.n_nodes, 3))
    slide[upper, 0] = 0.1  # tangential: nearly parallel sheets sliding
    elastic = ElasticEnergy(model)
    V = term.vertices(u)

    def build():
        c = ipctk.NormalCollisions()
        c.build(term.mesh, V, term.dhat)

    term._state(u)

    def barrier():
        term.value(u)
        term.gradient(u)
        term.barrier_hessian(u, True)

    alpha = {}

    def ccd(move, key):
        def f():
            alpha[key] = term.max_step(u, move.ravel())
        return f

    elastic.gradient_and_tangent(u, 300.0, True, "full")  # compile outside the timing
    tight = term.ccd
    additive = ipctk.AdditiveCCD()

    def ccd_additive():
        term.ccd = additive
        try:
            alpha["approach, additive"] = term.max_step(u, approach.ravel())
        finally:
            term.ccd = tight

    rows = {"elastic assembly": best_of(
                lambda: elastic.gradient_and_tangent(u, 300.0, True, "full"), repeat),
            "collisions build": best_of(build, repeat),
            "barrier value+grad+hess": best_of(barrier, repeat),
            "CCD step (approach)": best_of(ccd(approach, "approach"), repeat),
            "CCD step (slide)": best_of(ccd(slide, "slide"), repeat),
            "CCD step (approach, additive)": best_of(ccd_additive, repeat)}
    return {"mesh": {"cell_type": cell_type, "nx": nx, "ny": ny, "n_dofs": system.n_dofs,
                     "surface_triangles": int(term.surface.faces.shape[0]),
                     "surface_vertices": int(term.mesh.num_vertices)},
            "active_pairs": term.n_active(u), "gap": gap, "dhat": term.dhat,
            "ccd_alpha": alpha, "per_iteration_s": rows}


def table(res: dict) -> str:
    per = res["per_iteration_s"]
    ref = per["elastic assembly"] or 1.0
    lines = [f"mesh {res['mesh']['cell_type']} {res['mesh']['nx']}x{res['mesh']['ny']}x2: "
             f"{res['mesh']['n_dofs']} dofs, {res['mesh']['surface_triangles']} surface "
             f"triangles, {res['mesh']['surface_vertices']} surface vertices",
             f"run 300 -> {res['run']['stop_K']} K: {res['run']['steps']} steps, "
             f"{res['run']['newton_iterations']} Newton iterations "
             f"({res['run']['iterations_with_contact']} iterates in contact; first converged "
             f"step in contact at {res['run']['first_contact_K']} K), "
             f"{res['run']['wall_time_s']:.1f} s; final: {res['run']['active_pairs_final']} "
             f"active pairs, min distance {res['run']['min_distance_final']:.3g}",
             f"median of {res['samples']} contact iterates "
             f"({res['median_active_pairs']:.0f} active pairs)",
             f"{'part':<32}{'ms / iteration':>16}{'x elastic':>12}"]
    for k, v in per.items():
        lines.append(f"{k:<32}{1e3 * v:>16.3f}{v / ref:>12.2f}" if v is not None
                     else f"{k:<32}{'-':>16}")
    sh = res.get("sheets")
    if sh:
        ref = sh["per_iteration_s"]["elastic assembly"] or 1.0
        lines += ["", f"two stacked sheets {sh['mesh']['nx']}x{sh['mesh']['ny']}x2 each, gap "
                  f"dhat/2: {sh['mesh']['n_dofs']} dofs, {sh['active_pairs']} active pairs; "
                  f"CCD steps: approach {sh['ccd_alpha']['approach']:.3g} (additive "
                  f"{sh['ccd_alpha']['approach, additive']:.3g}), slide "
                  f"{sh['ccd_alpha']['slide']:.3g}",
                  f"{'part':<32}{'ms / iteration':>16}{'x elastic':>12}"]
        for k, v in sh["per_iteration_s"].items():
            lines.append(f"{k:<32}{1e3 * v:>16.3f}{v / ref:>12.2f}")
    return "\n".join(lines)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--nx", type=int, default=40)
    p.add_argument("--ny", type=int, default=1)
    p.add_argument("--cell-type", default="hexahedron27")
    p.add_argument("--stop", type=float, default=286.0, help="final temperature (K)")
    p.add_argument("--samples", type=int, default=10, help="contact iterates to time")
    p.add_argument("--repeat", type=int, default=3)
    p.add_argument("--json", action="store_true", help="print JSON instead of the table")
    a = p.parse_args(argv)
    res = run(a.nx, a.ny, a.cell_type, a.stop, a.samples, a.repeat)
    res["sheets"] = run_sheets(a.nx, a.ny, a.cell_type, a.repeat)
    print(json.dumps(res, indent=2) if a.json else table(res))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
