"""Deformed 2D meshes filled by material (like the figures of Guo et al. 2013) or coloured by a
cell field with a colour bar.

Materials of kind ``"gel"`` are green, the others take fixed colours in turn
(:func:`material_colors`). Coloured by a field (``values``), cells take the colour map's colour
of their value on a given ``value_range`` (one scale for every frame of an animation) and
cells without a value (NaN: e.g. the swelling ratio of a passive polymer) are light grey.
Quadratic cells are drawn with curved edges: each edge is sampled through its own
shape functions (the trace of the element map on the edge), so a coarse quad9 mesh bent into
an arc looks like an arc. Rendering uses matplotlib's Agg canvas directly (no pyplot state),
one :class:`~matplotlib.collections.PolyCollection` for all cells: about 0.1-0.2 s for 2000
cells.
"""

from __future__ import annotations

import difflib
import io
import os
from pathlib import Path
from typing import Mapping, Sequence

import numpy as np

from ..errors import ConfigError
from ..fem.elements import get_element
from ..io.atomic import write_bytes_atomic
from ..mesh.mesh import Mesh, boundary_facets

__all__ = ["GEL_COLOR", "NO_VALUE_COLOR", "PASSIVE_COLORS", "FieldColours", "axes_box",
           "axis_label", "cell_outlines", "colormap", "facet_curves", "material_colors",
           "new_figure", "plot_deformed_2d", "save_figure"]

#: the gel's colour (green, as in the paper)
GEL_COLOR = "#5fb85a"
#: passive polymers, in the order they are listed (never green)
PASSIVE_COLORS = ("#f2b134", "#4f86c6", "#e0643c", "#9a6fc4", "#8c8c8c", "#3fb5b0",
                  "#c9a27e", "#d9709e")
#: cells without a value of the field drawn (NaN)
NO_VALUE_COLOR = "#d9d9d9"
_EDGE_COLOR = "#2b2b2b"
_REFERENCE_COLOR = "#b5b5b5"


def material_colors(material_names: Sequence[str], material_kinds: Sequence[str] | None = None,
                    colors: Mapping[str, str] | None = None) -> list[str]:
    """One colour per material name: ``colors[name]`` if given, else green for a material of
    kind ``"gel"`` (``material_kinds``, one per name; None: no gels) and the passive palette,
    in order, for the others (regions with equal names share a colour)."""
    colors = dict(colors or {})
    kinds = list(material_kinds) if material_kinds is not None else [""] * len(material_names)
    if len(kinds) != len(material_names):
        raise ConfigError("material_kinds", f"needs one kind per material name "
                          f"({len(material_names)}), got {len(kinds)}")
    out, k = [], 0
    for name, kind in zip(material_names, kinds):
        if name in colors:
            out.append(colors[name])
        elif kind == "gel":
            out.append(GEL_COLOR)
        else:
            colors[name] = PASSIVE_COLORS[k % len(PASSIVE_COLORS)]  # equal names, one colour
            out.append(colors[name])
            k += 1
    return out


def colormap(name: str):
    """The matplotlib colour map ``name``; ConfigError (field ``colormap``, with a
    did-you-mean) for an unknown one."""
    from matplotlib import colormaps  # noqa: PLC0415 (matplotlib is loaded when drawing)

    if name in colormaps:
        return colormaps[name]
    close = difflib.get_close_matches(str(name), list(colormaps), n=1, cutoff=0.6)
    hint = f" (did you mean {close[0]!r}?)" if close else ""
    raise ConfigError("colormap", f"unknown colour map {name!r}{hint}; e.g. viridis, "
                      "magma, plasma, cividis, coolwarm (any of matplotlib's)")


def axis_label(axis: str, length_unit: str | None) -> str:
    """``"x (h)"``: an axis name with the length unit of the model (none: the bare name)."""
    return f"{axis} ({length_unit})" if length_unit else axis


def _edge_samples(facet_type: str, samples_per_edge: int) -> np.ndarray:
    """Shape-function values ``(n_samples, n_facet_nodes)`` at points along an edge from its
    first corner towards (not including) its second: 1 sample for linear edges."""
    n = samples_per_edge if facet_type == "line3" else 1
    xi = np.linspace(-1.0, 1.0, n + 1)[:-1]
    return get_element(facet_type).shape_functions(xi[:, None])


def cell_outlines(mesh: Mesh, x: np.ndarray, samples_per_edge: int = 8) -> np.ndarray:
    """Closed outline of every cell at node positions ``x`` ``(n_nodes, 2)``:
    ``(n_cells, n_edges * s, 2)`` with ``s`` = ``samples_per_edge`` points per quadratic edge
    (1 per linear edge), counter-clockwise for positively oriented cells."""
    el = mesh.element
    if el.dim != 2:
        raise ConfigError("mesh", f"2D plotting needs a 2D mesh, got {mesh.cell_type}")
    edges = np.array(el.facets)  # (n_edges, n_edge_nodes): corners first
    N = _edge_samples(el.facet_type, samples_per_edge)
    pts = x[mesh.cells[:, edges]]  # (n_cells, n_edges, n_edge_nodes, 2)
    curve = np.einsum("sn,cenk->cesk", N, pts)
    return curve.reshape(mesh.n_cells, -1, 2)


def facet_curves(mesh: Mesh, x: np.ndarray, facets: np.ndarray,
                 samples_per_edge: int = 8) -> np.ndarray:
    """Polylines ``(n_facets, s + 1, 2)`` through facets ``(n_facets, 2)`` (cell, local
    facet) at node positions ``x``, curved for quadratic facets."""
    el = mesh.element
    n = samples_per_edge if el.facet_type == "line3" else 1
    xi = np.linspace(-1.0, 1.0, n + 1)
    N = get_element(el.facet_type).shape_functions(xi[:, None])
    nodes = mesh.facet_nodes(facets)  # (n_facets, n_facet_nodes)
    return np.einsum("sn,fnk->fsk", N, x[nodes])


def new_figure(figsize: tuple[float, float], dpi: float):
    """A matplotlib Figure on its own Agg canvas (no pyplot, no global state)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg  # noqa: PLC0415
    from matplotlib.figure import Figure  # noqa: PLC0415

    fig = Figure(figsize=figsize, dpi=dpi)
    FigureCanvasAgg(fig)
    return fig


def save_figure(fig, path: str | os.PathLike, dpi: float | None = None) -> Path:
    """Render ``fig`` in the format its file name says (``.png``, ``.pdf``, ``.svg``, ...;
    PNG without a suffix) and write it atomically (exact figure size, no tight crop)."""
    fmt = Path(path).suffix.lstrip(".").lower() or "png"
    buffer = io.BytesIO()
    fig.savefig(buffer, format=fmt, dpi=dpi or fig.dpi, facecolor=fig.get_facecolor())
    return write_bytes_atomic(path, buffer.getvalue())


def _draw_floor(ax, floor, xlim, ylim) -> None:
    """A rigid plane (point, normal) as a line with hatching on its far side."""
    from matplotlib.patches import Polygon  # noqa: PLC0415

    p = np.asarray(floor[0], float)[:2]
    n = np.asarray(floor[1], float)[:2]
    n = n / np.linalg.norm(n)
    t = np.array([-n[1], n[0]])
    span = 2.0 * max(xlim[1] - xlim[0], ylim[1] - ylim[0])
    depth = 0.03 * span
    a, b = p - span * t, p + span * t
    ax.add_patch(Polygon([a, b, b - depth * n, a - depth * n], closed=True, facecolor="none",
                         edgecolor=(0.35, 0.35, 0.35), hatch="////", linewidth=0.0, zorder=0))
    ax.plot([a[0], b[0]], [a[1], b[1]], color=(0.25, 0.25, 0.25), linewidth=1.2, zorder=1)


#: How clamped boundary nodes are drawn (and shown in the legend).
_SUPPORT_STYLE = dict(marker="^", color=(0.25, 0.25, 0.25), markersize=3.5, alpha=0.8)


def _draw_support(ax, points: np.ndarray, width: float) -> None:
    """Small marks at the clamped nodes of the boundary (as the paper's Fig. 3 marks the
    clamped portion; interior nodes of a clamped block would only blacken it)."""
    ax.plot(points[:, 0], points[:, 1], linestyle="none", zorder=4, **_SUPPORT_STYLE)


def _check_inputs(mesh: Mesh, displacement, material_ids, material_names, dim: int):
    u = np.asarray(displacement, dtype=float)
    if u.size == mesh.n_nodes * mesh.dim:
        u = u.reshape(mesh.n_nodes, mesh.dim)
    if u.shape != (mesh.n_nodes, dim):
        raise ConfigError("displacement", f"needs shape ({mesh.n_nodes}, {dim}), got "
                          f"{np.shape(displacement)}")
    ids = np.asarray(material_ids)
    if ids.shape != (mesh.n_cells,):
        raise ConfigError("material_ids", f"needs shape ({mesh.n_cells},), got {ids.shape}")
    ids = ids.astype(np.int64)
    if ids.size and (ids.min() < 0 or ids.max() >= len(material_names)):
        raise ConfigError("material_ids", f"ids must lie in 0..{len(material_names) - 1} "
                          "(one name per id)")
    return u, ids


def _areas(polygons: np.ndarray) -> np.ndarray:
    """Signed areas ``(n,)`` of closed polygons ``(n, n_vertices, 2)`` (shoelace)."""
    x, y = polygons[..., 0], polygons[..., 1]
    return 0.5 * np.sum(x * np.roll(y, -1, axis=1) - np.roll(x, -1, axis=1) * y, axis=1)


def _limits(points: np.ndarray, margin: float = 0.04) -> np.ndarray:
    """``((xmin, xmax), (ymin, ymax))`` around ``points`` ``(n, 2)`` plus ``margin`` of the
    larger extent on every side."""
    lo, hi = points.min(axis=0), points.max(axis=0)
    pad = margin * max(float(np.max(hi - lo)), 1e-12)
    return np.stack([lo - pad, hi + pad], axis=1)


def _emptiest_corner(ax, points: np.ndarray) -> str:
    """The axes corner whose 35% x 25% box holds the fewest of ``points`` (data units):
    matplotlib's ``loc="best"`` tests every drawn path and takes seconds on big meshes."""
    (x0, x1), (y0, y1) = ax.get_xlim(), ax.get_ylim()
    fx = (points[:, 0] - x0) / (x1 - x0)
    fy = (points[:, 1] - y0) / (y1 - y0)
    left, right, low, high = fx < 0.35, fx > 0.65, fy < 0.25, fy > 0.75
    counts = {"upper right": np.sum(right & high), "upper left": np.sum(left & high),
              "lower right": np.sum(right & low), "lower left": np.sum(left & low)}
    return min(counts, key=counts.get)  # ties: the order above


def plot_deformed_2d(mesh: Mesh, displacement: np.ndarray, material_ids: np.ndarray,
                     material_names: Sequence[str], path: str | os.PathLike | None,
                     title: str | None = None, show_undeformed: bool = False, ax=None, *,
                     material_kinds: Sequence[str] | None = None,
                     colors: Mapping[str, str] | None = None,
                     figsize: tuple[float, float] | None = None, dpi: float = 100,
                     limits=None, samples_per_edge: int = 8, cell_edges: bool = True,
                     floor=None, clamped_nodes=None, values: np.ndarray | None = None,
                     value_range: tuple[float, float] | None = None, cmap: str = "viridis",
                     value_label: str = "", length_unit: str | None = None):
    """Draw the deformed mesh filled by material colour (or by a cell field) and write a PNG.

    Parameters
    ----------
    mesh : a 2D mesh (any 2D cell type; quadratic edges are drawn curved).
    displacement : ``(n_nodes, 2)`` (or flattened) nodal displacement, length units.
    material_ids : ``(n_cells,)`` index into ``material_names`` per cell.
    material_names : legend labels.
    path : PNG to write (atomically); None to only draw.
    title : optional axes title.
    show_undeformed : draw the reference outline in light grey behind.
    ax : draw into this matplotlib Axes instead of a new figure.
    material_kinds : the kind of each material (``"gel"`` is drawn green).
    colors : optional name -> colour overrides.
    figsize : figure size in inches (the PNG has ``figsize * dpi`` pixels); None: 8 inches
        wide and as tall as the shape's aspect needs (2.4 to 7 inches).
    dpi : pixels per inch.
    limits : ``((xmin, xmax), (ymin, ymax))`` of the view; None: the shape plus 4%. Give
        the same limits and figsize to every frame of an animation (the axes box then sits
        at the same pixels in every frame: :func:`axes_box`).
    samples_per_edge : points per quadratic edge of the drawn outlines.
    floor : optional rigid plane ``(point, normal)`` drawn as hatched ground.
    clamped_nodes : optional node indices held fixed, drawn as a hatched support.
    cell_edges : draw thin cell outlines (fainter, or none, where cells are only a few
        pixels wide; the body outline is always drawn).
    values : optional ``(n_cells,)`` cell field to colour by (NaN: no value, light grey)
        instead of the material; a colour bar is drawn beside the picture.
    value_range : ``(low, high)`` of the colour scale; None: the range of ``values``.
    cmap : a matplotlib colour map name.
    value_label : the colour bar's label (name and unit of the field).
    length_unit : the unit of the model's lengths, for the axis labels (``"x (h)"``).

    Returns the matplotlib Figure.
    """
    from matplotlib.collections import LineCollection, PolyCollection  # noqa: PLC0415
    from matplotlib.patches import Patch  # noqa: PLC0415

    from matplotlib.lines import Line2D  # noqa: PLC0415

    if mesh.dim != 2:
        raise ConfigError("mesh", f"plot_deformed_2d needs a 2D mesh, got {mesh.cell_type}")
    u, ids = _check_inputs(mesh, displacement, material_ids, material_names, 2)
    x = mesh.points + u
    field = _field_colours(values, mesh.n_cells, value_range, cmap)
    palette = material_colors(material_names, material_kinds, colors)
    boundary = boundary_facets(mesh)
    outlines = cell_outlines(mesh, x, samples_per_edge)
    pts = outlines.reshape(-1, 2)
    if show_undeformed:
        pts = np.concatenate([pts, mesh.points], axis=0)
    (x0, x1), (y0, y1) = _limits(pts) if limits is None else _check_limits(limits, 2)

    handles = [] if field is not None else _material_handles(ids, material_names, palette)
    if field is not None and np.any(field.missing):
        handles.append(Patch(facecolor=NO_VALUE_COLOR, edgecolor=_EDGE_COLOR, linewidth=0.6,
                             label="no value (" + ", ".join(
                                 dict.fromkeys(material_names[i] for i in
                                               sorted(set(ids[field.missing].tolist()))))
                             + ")"))
    if show_undeformed:
        handles.append(Line2D([], [], color=_REFERENCE_COLOR, linestyle="--",
                              label="reference"))
    supports = None
    if clamped_nodes is not None and len(clamped_nodes):
        supports = np.intersect1d(np.asarray(clamped_nodes),
                                  np.unique(mesh.facet_nodes(boundary)))
        handles.append(Line2D([], [], linestyle="none", label="clamped", **_SUPPORT_STYLE))
    own_figure = ax is None
    cax = None
    if own_figure:
        ncol = max(1, min(len(handles), 4))
        rows = -(-len(handles) // ncol)
        # margins in inches: tick and axis labels left and below, title above, legend rows
        # below, the colour bar right
        left = 0.7 if length_unit is not None else 0.55
        right = 1.25 if field is not None else 0.2
        top = 0.45 if title else 0.15
        bottom = (0.58 if length_unit is not None else 0.4) + (
            0.25 * rows if handles else 0.0)
        if figsize is None:
            width = 8.0
            height = (width - left - right) * (y1 - y0) / (x1 - x0) + top + bottom
            figsize = (width, float(np.clip(height, 2.4, 7.0)))
        fig = new_figure(figsize, dpi)
        w, h = figsize
        ax = fig.add_axes((left / w, bottom / h, 1 - (left + right) / w, 1 - (top + bottom) / h))
        if field is not None:
            cax = fig.add_axes((1 - (right - 0.25) / w, bottom / h, 0.16 / w,
                                1 - (top + bottom) / h))
        if handles:
            # legend entries in a row under the picture: they never cover the shape
            fig.legend(handles=handles, loc="lower center", ncol=ncol, fontsize=8.5,
                       frameon=False, handlelength=1.6, columnspacing=1.8,
                       bbox_to_anchor=(0.5, 0.02 / h))
    else:
        fig = ax.figure

    if show_undeformed:
        ref = facet_curves(mesh, mesh.points, boundary, samples_per_edge)
        ax.add_collection(LineCollection(ref, colors=_REFERENCE_COLOR, linewidths=0.8,
                                         linestyles="--", zorder=1))
    faces = [palette[i] for i in ids] if field is None else field.rgba
    # cell lines: thin and half transparent, fainter for cells only a few pixels wide (they
    # would darken the colours); with no lines, edges in the face colour close the hairline
    # gaps that antialiasing leaves between neighbours
    ax.set_xlim(x0, x1)
    ax.set_ylim(y0, y1)
    ax.set_aspect("equal", adjustable="box")
    ax.apply_aspect()
    px_per_unit = fig.get_size_inches()[0] * fig.dpi * ax.get_position().width / (x1 - x0)
    perimeter = np.sum(np.linalg.norm(outlines - np.roll(outlines, -1, axis=1), axis=2), axis=1)
    # 4 area / perimeter: the side of a square cell, the short side of a sliver
    cell_px = np.median(4.0 * np.abs(_areas(outlines)) / np.maximum(perimeter, 1e-300)
                        ) * px_per_unit
    alpha = 0.0 if not cell_edges or cell_px < 2.5 else (0.45 if cell_px > 8 else 0.25)
    ax.add_collection(PolyCollection(
        outlines, facecolors=faces,
        edgecolors=(0.17, 0.17, 0.17, alpha) if alpha > 0 else faces,
        linewidths=0.35 if alpha > 0 else 0.3, zorder=2))
    ax.add_collection(LineCollection(facet_curves(mesh, x, boundary, samples_per_edge),
                                     colors=_EDGE_COLOR, linewidths=1.1, zorder=3,
                                     capstyle="round", joinstyle="round"))
    if floor is not None:
        _draw_floor(ax, floor, (x0, x1), (y0, y1))
    if supports is not None and supports.size:
        _draw_support(ax, x[supports], (x1 - x0))
    ax.tick_params(labelsize=8)
    if length_unit is not None:
        ax.set_xlabel(axis_label("x", length_unit), fontsize=9, labelpad=2)
        ax.set_ylabel(axis_label("y", length_unit), fontsize=9, labelpad=2)
    for side in ("top", "right"):
        ax.spines[side].set_visible(False)
    if title:
        ax.set_title(title, fontsize=10)
    if field is not None:
        _colorbar(fig, field, value_label, cax=cax, ax=None if own_figure else ax)
    if not own_figure and handles:
        ax.legend(handles=handles, loc=_emptiest_corner(ax, pts), fontsize=8,
                  framealpha=0.85)
    if path is not None:
        save_figure(fig, path)
    return fig


def _check_limits(limits, dim: int) -> np.ndarray:
    lim = np.asarray(limits, dtype=float)
    if lim.shape != (dim, 2) or not np.all(np.isfinite(lim)) or \
            not np.all(lim[:, 1] > lim[:, 0]):
        names = ("(xmin, xmax), (ymin, ymax)" + (", (zmin, zmax)" if dim == 3 else ""))
        raise ConfigError("limits", f"need ({names}) with min < max, got {limits!r}")
    return lim


def _material_handles(ids: np.ndarray, names: Sequence[str], palette: Sequence[str]):
    """One legend patch per material label used (regions of one label share it)."""
    from matplotlib.patches import Patch  # noqa: PLC0415

    handles, seen = [], set()
    for i in sorted(set(ids.tolist())):
        if names[i] in seen:
            continue
        seen.add(names[i])
        handles.append(Patch(facecolor=palette[i], edgecolor=_EDGE_COLOR, linewidth=0.6,
                             label=names[i]))
    return handles


class FieldColours:
    """The colours of a cell field on one scale: ``rgba`` ``(n_cells, 4)``, ``missing``
    ``(n_cells,)`` (NaN cells, drawn :data:`NO_VALUE_COLOR`), ``norm`` and ``cmap``."""

    def __init__(self, values: np.ndarray, value_range, cmap_name: str):
        from matplotlib.colors import Normalize, to_rgba  # noqa: PLC0415

        self.cmap = colormap(cmap_name)
        self.missing = ~np.isfinite(values)
        if value_range is None:
            finite = values[~self.missing]
            value_range = (float(finite.min()), float(finite.max())) if finite.size else (0, 1)
        low, high = (float(v) for v in value_range)
        if not (np.isfinite(low) and np.isfinite(high) and high >= low):
            raise ConfigError("value_range", f"need (low, high) with low <= high, got "
                              f"{value_range!r}")
        if high == low:  # a uniform field: one colour in the middle of the scale
            pad = 1e-9 * max(1.0, abs(low))
            low, high = low - pad, high + pad
        self.norm = Normalize(low, high, clip=True)
        rgba = self.cmap(self.norm(np.where(self.missing, low, values)))
        rgba[self.missing] = to_rgba(NO_VALUE_COLOR)
        self.rgba = rgba


def _field_colours(values, n_cells: int, value_range, cmap: str) -> FieldColours | None:
    if values is None:
        return None
    v = np.asarray(values, dtype=float)
    if v.shape != (n_cells,):
        raise ConfigError("values", f"needs one value per cell, shape ({n_cells},), got "
                          f"{v.shape}")
    return FieldColours(v, value_range, cmap)


def _colorbar(fig, field: FieldColours, label: str, cax=None, ax=None):
    """A colour bar of ``field``'s scale, in ``cax`` (or beside ``ax``)."""
    from matplotlib.cm import ScalarMappable  # noqa: PLC0415

    mappable = ScalarMappable(norm=field.norm, cmap=field.cmap)
    bar = fig.colorbar(mappable, cax=cax, ax=ax)
    bar.ax.tick_params(labelsize=8)
    if label:
        bar.set_label(label, fontsize=9)
    return bar


def axes_box(fig, ax=None) -> tuple[float, float, float, float]:
    """``(left, top, width, height)`` in pixels of the picture's data axes (the first axes of
    ``fig`` if ``ax`` is None), measured from the image's top-left corner: a data point
    ``(x, y)`` inside ``limits`` lies at pixel ``(left + width (x - xmin) / (xmax - xmin),
    top + height (ymax - y) / (ymax - ymin))``."""
    ax = ax or fig.axes[0]
    ax.apply_aspect()
    box = ax.get_position()
    w, h = fig.get_size_inches() * fig.dpi  # figure fractions scale the unrounded size
    return (float(box.x0 * w), float((1 - box.y1) * h), float(box.width * w),
            float(box.height * h))
