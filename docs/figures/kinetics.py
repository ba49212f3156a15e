"""The figures of docs/kinetics.md, and the numbers quoted there (printed).

    PYTHONPATH=src python3 docs/figures/kinetics.py [--only terzaghi,pairs,cube,heart,hinges]

Writes docs/img/kinetics-*.png: the constrained layer against Terzaghi's series, mu near the
immersed surface with the stable and the equal-order pair, the free cube's swelling against
t/L^2, the heart cooled at three rates against its equilibrium path, and the sequential
folding of the hinges (angles against time, and frames).
"""

from __future__ import annotations

import argparse
import logging
import time
from pathlib import Path

import numpy as np
from PIL import Image

from hydrofold.analysis.shapes import measure
from hydrofold.assembly.mixed import SolventBoundary
from hydrofold.materials.gel import PNIPAMGel
from hydrofold.mesh import grid
from hydrofold.model import Clamp, Model
from hydrofold.run import build_structure, examples, load_config, schedule
from hydrofold.solvers import (ContinuationOptions, History, Schedule, TimeSchedule, simulate,
                               simulate_kinetics)
from hydrofold.structures import BUILDERS
from hydrofold.viz.plot2d import new_figure, plot_deformed_2d, save_figure

IMG = Path(__file__).resolve().parents[1] / "img"
GEL = PNIPAMGel.pnipam()
E, NU, K, G = GEL.small_strain_moduli()
M = K + 4 * G / 3
D_STAR = (1 - GEL.lambda0 ** -3) * M
DMU = 1e-5


def terzaghi(tau):
    m = 2 * np.arange(400) + 1
    tau = np.atleast_1d(tau)[:, None]
    return 1 - np.sum(8 / (m * m * np.pi**2) * np.exp(-m * m * np.pi**2 * tau / 4), axis=1)


def layer(n, cell_type="quad9", width=0.1):
    mesh = grid([[0.0, width], [0.0, 1.0]], [1, n], cell_type)
    return Model(mesh, {"all": GEL}, [Clamp("bottom"), Clamp("left", (0,)),
                                      Clamp("right", (0,))])


def bath_step(stop, outputs=(), steps=None):
    return TimeSchedule(stop=stop, outputs=outputs, bath=History(((0.0, 0.0), (0.0, DMU))),
                        steps=steps or ContinuationOptions())


def fig_terzaghi():
    T = 1 / D_STAR
    model = layer(40)
    taus = np.geomspace(1e-3, 2.0, 25)
    sched = bath_step(2 * T, list(taus * T), ContinuationOptions(initial_step=1e-5 * T,
                                                                 grow=1.05, max_step=0.02 * T))
    result = simulate_kinetics(model, sched, boundary=SolventBoundary(immersed=("top",)))
    top = model.mesh.nodes_of("top")
    tau = np.array([st.time / T for st in result.outputs[1:]])
    U = np.array([st.displacement[top, 1].mean() / (DMU / M) for st in result.outputs[1:]])
    fig = new_figure((7.5, 3.4), 110)
    ax = fig.add_subplot(1, 2, 1)
    t_fine = np.geomspace(1e-3, 2, 200)
    ax.semilogx(t_fine, terzaghi(t_fine), "k-", label="Terzaghi series")
    ax.semilogx(t_fine, 2 * np.sqrt(t_fine / np.pi), "k:", label=r"$2\sqrt{D^*t/\pi H^2}$")
    ax.semilogx(tau, U, "o", color="#5fb85a", markersize=4, label="hydrofold (quad9/quad4)")
    ax.set_ylim(0, 1.05)
    ax.set_xlabel(r"$D^* t / H^2$")
    ax.set_ylabel(r"$(h - h_0)/(h_\infty - h_0)$")
    ax.legend(fontsize=7)
    ax.grid(True, alpha=0.3)
    ax2 = fig.add_subplot(1, 2, 2)
    ax2.semilogx(tau, 100 * (U / terzaghi(tau) - 1), "o-", color="#5fb85a", markersize=4)
    ax2.axhspan(-1, 1, color="0.9")
    ax2.set_xlabel(r"$D^* t / H^2$")
    ax2.set_ylabel("relative error (%)")
    ax2.grid(True, alpha=0.3)
    fig.tight_layout()
    save_figure(fig, IMG / "kinetics-terzaghi.png")
    for t in (0.01, 0.1, 1.0):
        k = int(np.argmin(np.abs(tau - t)))
        print(f"terzaghi: tau = {tau[k]:.4g}: U = {U[k]:.5f}, series {terzaghi(tau[k])[0]:.5f}, "
              f"error {100 * (U[k] / terzaghi(tau[k])[0] - 1):+.2f} %")
    print(f"terzaghi: D* = {D_STAR:.5f} D (M = K + 4G/3 = {M:.5f}, 1 - lambda0^-3 = "
          f"{1 - GEL.lambda0 ** -3:.4f}); {len(result.steps) - 1} steps")


def fig_pairs():
    n = 20
    fig = new_figure((7.5, 3.2), 110)
    for j, f in enumerate((1e-3, 1.0)):
        ax = fig.add_subplot(1, 2, j + 1)
        dt = f * (1 / n) ** 2 / D_STAR
        for cell_type, label, color in (("quad", "quad4 / quad4 (equal order)", "#e0643c"),
                                        ("quad9", "quad9 / quad4 (stable)", "#5fb85a")):
            model = layer(n, cell_type, width=1 / n)
            result = simulate_kinetics(model, bath_step(dt, steps=ContinuationOptions(
                initial_step=dt)), boundary=SolventBoundary(immersed=("top",)))
            gel = result.problem.gel
            nodes = gel.mu_nodes[np.abs(model.mesh.points[gel.mu_nodes, 0]) < 1e-12]
            y = model.mesh.points[nodes, 1]
            order = np.argsort(y)
            mu = (result.steps[-1].chemical_potential[nodes] - GEL.chemical_potential) / DMU
            ax.plot(y[order], mu[order], "o-", color=color, markersize=3, label=label)
        ax.set_xlim(0.5, 1.0)
        ax.set_title(f"one step, dt = {f:g} h²/D*", fontsize=9)
        ax.set_xlabel("height y (top immersed)")
        ax.set_ylabel(r"$(\mu - \mu_0)/\Delta\mu$")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=7)
    fig.tight_layout()
    save_figure(fig, IMG / "kinetics-pairs.png")


def fig_cube():
    fig = new_figure((4.5, 3.4), 110)
    ax = fig.add_subplot(1, 1, 1)
    stretch = min(GEL.free_swelling(296.0).stable_stretches, key=lambda s: abs(s - 1.5))
    v_inf = (stretch / GEL.lambda0) ** 3
    halves = []
    for L, color in ((1.0, "#5fb85a"), (2.0, "#4f86c6"), (4.0, "#e0643c")):
        mesh = grid([[0.0, L / 2]] * 3, [2] * 3, "hexahedron27")
        planes = ("xmin", "ymin", "zmin")
        model = Model(mesh, {"all": GEL}, [Clamp(p, (k,)) for k, p in enumerate(planes)])
        sched = TimeSchedule(stop=0.6 * L**2, temperature=History(((0, 300.0), (0, 296.0))),
                             steps=ContinuationOptions(initial_step=1e-4, grow=1.3,
                                                       max_step=0.01 * L**2))
        result = simulate_kinetics(model, sched, boundary=SolventBoundary(sealed=planes))
        t = np.array([s.time for s in result.steps])
        frac = (np.array([s.gel_volume_ratio for s in result.steps]) - 1) / (v_inf - 1)
        k = int(np.flatnonzero(frac >= 0.5)[0])
        halves.append(t[k - 1] + (0.5 - frac[k - 1]) * (t[k] - t[k - 1])
                      / (frac[k] - frac[k - 1]))
        ax.plot(t / L**2, frac, color=color, label=f"L = {L:g}: t½ = {halves[-1]:.4f}")
    ax.axhline(0.5, color="0.7", lw=0.8)
    ax.set_xlabel("t / L²  (D = 1)")
    ax.set_ylabel("volume change / final")
    ax.set_title("free cube, 300 → 296 K (hex27 / hex8)", fontsize=9)
    ax.legend(fontsize=7)
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    save_figure(fig, IMG / "kinetics-cube.png")
    print("cube: half times", [f"{h:.5f}" for h in halves], "ratios",
          [f"{b / a:.4f}" for a, b in zip(halves, halves[1:])])


def fig_heart():
    cfg = load_config(examples()["heart-kinetics"])
    built = build_structure(cfg)
    base = schedule(cfg, built)
    rates = {"slow (0.2 K/unit)": 0.2, "comparable (2 K/unit)": 2.0, "fast (20 K/unit)": 20.0}
    fig = new_figure((7.5, 3.4), 110)
    ax_T, ax_t = fig.add_subplot(1, 2, 1), fig.add_subplot(1, 2, 2)
    eq = simulate(built.model, Schedule("temperature", 300.0, 284.0, tuple(
        np.arange(299.0, 284.0, -1.0))), linear_solver="auto")
    T_eq = [st.temperature for st in eq.outputs]
    rot_eq = [measure(built, st.displacement, False)["end_rotation_deg"] for st in eq.outputs]
    ax_T.plot(T_eq, rot_eq, "k--", label="equilibrium")
    for (label, rate), color in zip(rates.items(), ("#4f86c6", "#5fb85a", "#e0643c")):
        duration = 16.0 / rate
        stop = duration + 40.0
        outputs = tuple(np.unique(np.round(np.concatenate([
            np.linspace(duration / 16, duration, 16), duration + np.geomspace(0.5, 40, 10)]),
            6)))
        sched = TimeSchedule(stop=stop, outputs=outputs,
                             temperature=History.ramp(300.0, 284.0, rate),
                             steps=ContinuationOptions(initial_step=0.005 * min(duration, 6),
                                                       grow=1.3, max_step=min(2.0, duration / 8)))
        t0 = time.perf_counter()
        result = simulate_kinetics(built.model, sched)
        wall = time.perf_counter() - t0
        T = [st.temperature for st in result.outputs]
        t = [st.time for st in result.outputs]
        rot = [measure(built, st.displacement, False)["end_rotation_deg"]
               for st in result.outputs]
        ax_T.plot(T, rot, "o-", markersize=2.5, color=color, label=label)
        ax_t.plot(np.array(t) / duration, rot, "-", color=color, label=label)
        k = int(np.argmin(np.abs(np.array(t) - duration)))
        at_end = rot[k]
        print(f"heart {label}: ramp {duration:g} units, end rotation at the end of the ramp "
              f"{at_end:.1f} deg (equilibrium {rot_eq[-1]:.1f}), final {rot[-1]:.1f} deg; "
              f"{len(result.steps) - 1} steps, {wall:.0f} s")
    ax_T.invert_xaxis()
    ax_T.set_xlabel("temperature (K)")
    ax_T.set_ylabel("end rotation (deg)")
    ax_T.legend(fontsize=7)
    ax_T.grid(True, alpha=0.3)
    ax_t.set_xscale("log")
    ax_t.set_xlabel("t / ramp duration")
    ax_t.axvline(1.0, color="0.7", lw=0.8)
    ax_t.grid(True, alpha=0.3)
    fig.tight_layout()
    save_figure(fig, IMG / "kinetics-heart.png")


def fig_hinges():
    built = BUILDERS["sequential_folding"]()
    t0 = time.perf_counter()
    result = simulate_kinetics(built.model, built.schedule)
    wall = time.perf_counter() - t0
    t = np.array([st.time for st in result.outputs])
    angles = np.array([measure(built, st.displacement, False)["hinge_angles_deg"]
                       for st in result.outputs])
    fig = new_figure((5.0, 3.4), 110)
    ax = fig.add_subplot(1, 1, 1)
    for k, (name, color) in enumerate((("hinge 0 (thin)", "#5fb85a"),
                                       ("hinge 1 (thick)", "#4f86c6"),
                                       ("hinge 2 (thin)", "#9a6fc4"))):
        ax.semilogx(t[1:], angles[1:, k], "o-", markersize=3, color=color, label=name)
    ax.set_xlabel("time t (units l²/D)")
    ax.set_ylabel("fold angle (deg)")
    ax.set_title("sequential folding: 300 → 284 K within t = 0.5", fontsize=9)
    ax.legend(fontsize=7)
    ax.grid(True, alpha=0.3)
    fig.tight_layout()
    save_figure(fig, IMG / "kinetics-hinges.png")
    final = measure(built, result.outputs[-1].displacement)
    for frac in (0.5, 0.8, 0.95):
        times = []
        for k in range(3):
            f = angles[:, k] / angles[-1, k]
            j = int(np.flatnonzero(f >= frac)[0])
            times.append(t[j - 1] + (frac - f[j - 1]) * (t[j] - t[j - 1]) / (f[j] - f[j - 1]))
        print(f"hinges: time to {frac:.0%} of the final angle: " + ", ".join(
            f"{x:.3f}" for x in times))
    print(f"hinges: final angles {np.round(final['hinge_angles_deg'], 2)}, end gap "
          f"{final['end_gap_relative']:.4f}, {len(result.steps) - 1} steps, "
          f"{np.mean([s.record.iterations for s in result.steps[1:]]):.2f} Newton per step, "
          f"{wall:.0f} s")
    mesh = built.mesh
    ids = built.model.material_of_cell()
    labels = [built.label(r) for r in built.model.materials]
    kinds = [m.kind for m in built.model.materials.values()]
    panels = []
    for when in (0.5, 1.6, 5.4, 40.0):
        st = result.outputs[int(np.argmin(np.abs(t - when)))]
        path = IMG / f"_frame_{when:g}.png"
        plot_deformed_2d(mesh, st.displacement, ids, labels, path,
                         f"t = {st.time:.3g}, T = {st.temperature:.0f} K", figsize=(3.2, 3.4),
                         material_kinds=kinds)
        panels.append(Image.open(path).convert("RGB"))
        path.unlink()
    strip = Image.new("RGB", (sum(p.width for p in panels), max(p.height for p in panels)),
                      "white")
    x = 0
    for p in panels:
        strip.paste(p, (x, 0))
        x += p.width
    strip.save(IMG / "kinetics-hinges-frames.png")


FIGURES = {"terzaghi": fig_terzaghi, "pairs": fig_pairs, "cube": fig_cube, "heart": fig_heart,
           "hinges": fig_hinges}


if __name__ == "__main__":
    logging.basicConfig(level=logging.ERROR)
    ap = argparse.ArgumentParser()
    ap.add_argument("--only", default=",".join(FIGURES))
    for name in ap.parse_args().only.split(","):
        FIGURES[name]()
