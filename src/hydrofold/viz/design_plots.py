"""Pictures of a design: the objective's history, and the target drawn beside the result."""

from __future__ import annotations

from pathlib import Path
from typing import Sequence

import numpy as np

from .plot2d import new_figure, plot_deformed_2d, save_figure

__all__ = ["plot_design_history", "plot_target_and_result"]


def plot_design_history(objective: Sequence[float], gradient_norm: Sequence[float],
                        path: str | Path, title: str = "") -> Path:
    """The objective (log scale) and the gradient norm against the iteration; PNG at
    ``path`` (written atomically)."""
    fig = new_figure((7.0, 4.0), 100)
    ax = fig.add_subplot(1, 1, 1)
    it = np.arange(len(objective))
    ax.semilogy(it, np.maximum(np.asarray(objective, float), 1e-300), "o-", color="C0",
                label="objective")
    ax.set_xlabel("iteration")
    ax.set_ylabel("objective", color="C0")
    if len(gradient_norm):
        twin = ax.twinx()
        twin.semilogy(it[:len(gradient_norm)], np.maximum(np.asarray(gradient_norm, float),
                                                          1e-300), "s--", color="C1",
                      markersize=3, label="|gradient|")
        twin.set_ylabel("|gradient|", color="C1")
    ax.grid(True, which="both", alpha=0.3)
    if title:
        ax.set_title(title)
    fig.tight_layout()
    return save_figure(fig, path)


def plot_target_and_result(mesh, displacement, material_ids, material_names, material_kinds,
                           path: str | Path, target_points: np.ndarray | None = None,
                           target_displacement: np.ndarray | None = None,
                           result_title: str = "designed", target_title: str = "target",
                           floor=None, target_mesh=None, target_material_ids=None,
                           overlay: bool = True) -> Path:
    """Two panels: the target and the designed shape with the target drawn over it (dashed,
    or dots; not with ``overlay=False``). The target is a shape, ``target_displacement`` of
    ``target_mesh`` (default ``mesh``) with ``target_material_ids`` (default
    ``material_ids``), or a curve / point set ``target_points`` ``(m, 2)``. 2D meshes; PNG
    at ``path``."""
    target_mesh = mesh if target_mesh is None else target_mesh
    x = mesh.points + np.asarray(displacement).reshape(mesh.points.shape)
    shapes = [x]
    if target_displacement is not None:
        shapes.append(target_mesh.points + np.asarray(target_displacement).reshape(
            target_mesh.points.shape))
    if target_points is not None:
        shapes.append(np.asarray(target_points, float))
    pts = np.concatenate(shapes)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    pad = 0.06 * float(np.max(hi - lo))
    limits = ((lo[0] - pad, hi[0] + pad), (lo[1] - pad, hi[1] + pad))
    aspect = (limits[1][1] - limits[1][0]) / (limits[0][1] - limits[0][0])
    fig = new_figure((11.0, max(3.0, min(6.0, 5.0 * aspect))), 100)
    left, right = fig.add_subplot(1, 2, 1), fig.add_subplot(1, 2, 2)
    if target_displacement is not None:
        ids = material_ids if target_material_ids is None else target_material_ids
        plot_deformed_2d(target_mesh, target_displacement, ids, material_names, None,
                         target_title, ax=left, material_kinds=material_kinds, limits=limits,
                         floor=floor)
    else:
        left.set_title(target_title)
        left.set_aspect("equal")
        left.set_xlim(*limits[0])
        left.set_ylim(*limits[1])
    plot_deformed_2d(mesh, displacement, material_ids, material_names, None, result_title,
                     ax=right, material_kinds=material_kinds, limits=limits, floor=floor)
    # the target over the result (a curve dashed, target nodes as dots): legends stay the
    # materials'
    if target_points is not None:
        for ax in (left, right):
            ax.plot(target_points[:, 0], target_points[:, 1], "k--", linewidth=1.4, zorder=4)
    elif target_displacement is not None and overlay:
        outline = mesh.points + np.asarray(target_displacement).reshape(x.shape)
        right.plot(outline[:, 0], outline[:, 1], ".", color="k", markersize=2.0, zorder=4)
    fig.tight_layout()
    return save_figure(fig, path)

