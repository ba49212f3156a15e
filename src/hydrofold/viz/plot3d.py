"""Deformed 3D meshes: the boundary surface coloured by material (or by a cell field, with a
colour bar), with simple shading.

Two renderers draw the same surface (the boundary facets of :func:`hydrofold.mesh.boundary_facets`):

- pyvista, off screen, when it is importable (an optional extra; VTK falls back to EGL/Mesa
  without a display, and ``VTK_DEFAULT_OPENGL_WINDOW=vtkEGLRenderWindow`` is set before the
  import to skip the X attempt): quadratic facets are split into linear triangles through
  their nodes (:func:`~hydrofold.fem.elements.facet_linear_pieces`), facet outlines drawn.
- matplotlib (``Poly3DCollection`` on an Agg canvas) otherwise: one polygon per visible facet,
  its outline sampled through the facet's shape functions (curved quadratic edges), shaded by
  Lambert's law with the facet normal (the area-weighted normal of its linear pieces), back
  faces culled, painter-sorted by depth, orthographic, equal axis scaling, axes labelled
  with the length unit.

Given ``limits`` (the box of every frame of an animation), both keep one view for every frame:
matplotlib fixes its axes box, pyvista points its camera at the box instead of the shape.
"""

from __future__ import annotations

import logging
import os
from typing import Mapping, Sequence

import numpy as np

from ..errors import ConfigError
from ..fem.elements import facet_linear_pieces, get_element
from ..mesh.mesh import Mesh, boundary_facets
from .plot2d import (NO_VALUE_COLOR, _check_inputs, _check_limits, _colorbar, _field_colours,
                     axis_label, material_colors, new_figure, save_figure)

__all__ = ["facet_loops", "facet_normals", "plot_deformed_3d", "pyvista_available"]

log = logging.getLogger(__name__)

_EDGE_RGBA = (0.12, 0.12, 0.12, 0.5)


def pyvista_available() -> bool:
    """Whether pyvista can be imported (it is an optional extra)."""
    try:
        import importlib.util  # noqa: PLC0415

        return importlib.util.find_spec("pyvista") is not None
    except (ImportError, ValueError):
        return False


def _loop_weights(facet_type: str, samples_per_edge: int) -> np.ndarray:
    """Shape-function values ``(n_loop, n_facet_nodes)`` at points going once round the
    boundary of the reference facet (``samples_per_edge`` per quadratic edge)."""
    fe = get_element(facet_type)
    per_edge = samples_per_edge if fe.degree == 2 else 1
    t = np.linspace(0.0, 1.0, per_edge + 1)[:-1]
    points = []
    for edge in fe.facets:
        a, b = fe.nodes[edge[0]], fe.nodes[edge[1]]
        points.append(a[None, :] + t[:, None] * (b - a)[None, :])
    return fe.shape_functions(np.concatenate(points))


def facet_loops(mesh: Mesh, x: np.ndarray, facets: np.ndarray,
                samples_per_edge: int = 4) -> np.ndarray:
    """Outlines ``(n_facets, n_loop, 3)`` of facets ``(n_facets, 2)`` at node positions
    ``x`` ``(n_nodes, 3)``, curved through the facet shape functions."""
    W = _loop_weights(mesh.element.facet_type, samples_per_edge)
    return np.einsum("ln,fnk->flk", W, x[mesh.facet_nodes(facets)])


def facet_normals(mesh: Mesh, x: np.ndarray, facets: np.ndarray) -> np.ndarray:
    """Unit outward normals ``(n_facets, 3)``: the area-weighted normal of each facet's
    linear pieces (facets of hydrofold elements are outward oriented)."""
    nodes = x[mesh.facet_nodes(facets)]  # (n_facets, n_fn, 3)
    total = np.zeros((nodes.shape[0], 3))
    for piece in facet_linear_pieces(mesh.element.facet_type):
        a, b, c = (nodes[:, k] for k in piece)
        total += np.cross(b - a, c - a)
    norm = np.linalg.norm(total, axis=1, keepdims=True)
    return total / np.where(norm > 0, norm, 1.0)


def _view_vector(elev: float, azim: float) -> np.ndarray:
    """Unit vector from the scene towards the viewer (matplotlib's elev/azim, degrees)."""
    e, a = np.radians(elev), np.radians(azim)
    return np.array([np.cos(e) * np.cos(a), np.cos(e) * np.sin(a), np.sin(e)])


def _shade(rgb: np.ndarray, normals: np.ndarray, view: np.ndarray) -> np.ndarray:
    """Lambert shading with a light above and to the left of the viewer, plus ambient."""
    up = np.array([0.0, 0.0, 1.0])
    side = np.cross(up, view)
    side = side / (np.linalg.norm(side) or 1.0)
    light = view + 0.45 * up - 0.35 * side
    light = light / np.linalg.norm(light)
    diffuse = np.clip(normals @ light, 0.0, 1.0)
    factor = 0.42 + 0.58 * diffuse
    return np.clip(rgb * factor[:, None], 0.0, 1.0)


def plot_deformed_3d(mesh: Mesh, displacement: np.ndarray, material_ids: np.ndarray,
                     material_names: Sequence[str], path: str | os.PathLike | None,
                     title: str | None = None, view: tuple[float, float] = (25.0, -60.0), *,
                     material_kinds: Sequence[str] | None = None,
                     colors: Mapping[str, str] | None = None,
                     figsize: tuple[float, float] = (8.0, 6.0), dpi: float = 100,
                     backend: str = "auto", samples_per_edge: int = 4, limits=None,
                     values: np.ndarray | None = None,
                     value_range: tuple[float, float] | None = None, cmap: str = "viridis",
                     value_label: str = "", length_unit: str | None = None):
    """Draw the deformed boundary surface coloured by material (or a cell field) and write a
    PNG.

    Parameters
    ----------
    mesh : a 3D mesh.
    displacement : ``(n_nodes, 3)`` (or flattened) nodal displacement.
    material_ids : ``(n_cells,)`` index into ``material_names``.
    material_names : legend labels.
    path : PNG to write atomically (``figsize * dpi`` pixels); None to only draw (matplotlib).
    title : optional title.
    view : ``(elevation, azimuth)`` in degrees, as matplotlib's ``view_init``.
    material_kinds : the kind of each material (``"gel"`` is drawn green).
    colors : optional name -> colour overrides.
    backend : "auto" (pyvista if importable, else matplotlib), "matplotlib" or "pyvista".
    samples_per_edge : points per quadratic edge of the matplotlib facet outlines.
    limits : ``((xmin, xmax), (ymin, ymax), (zmin, zmax))`` of the view (the same for every
        frame of an animation); None: the shape's box.
    values : optional ``(n_cells,)`` cell field to colour the surface by (NaN: light grey),
        with a colour bar; value_range : its scale ``(low, high)`` (None: its range);
        cmap : a matplotlib colour map name; value_label : the colour bar's label.
    length_unit : the unit of the model's lengths, for the axis labels (matplotlib).

    Returns the matplotlib Figure (for pyvista: the rendered image with legend and title).
    """
    if mesh.dim != 3:
        raise ConfigError("mesh", f"plot_deformed_3d needs a 3D mesh, got {mesh.cell_type}")
    if backend not in ("auto", "matplotlib", "pyvista"):
        raise ConfigError("backend", f"{backend!r}: use 'auto', 'matplotlib' or 'pyvista'")
    u, ids = _check_inputs(mesh, displacement, material_ids, material_names, 3)
    x = mesh.points + u
    facets = boundary_facets(mesh)
    rgb = _rgb(material_colors(material_names, material_kinds, colors))
    field = _field_colours(values, mesh.n_cells, value_range, cmap)
    face_rgb = rgb[ids[facets[:, 0]]] if field is None else field.rgba[facets[:, 0], :3]
    lim = None if limits is None else _check_limits(limits, 3)
    legend = _Legend(ids, rgb, material_names, field, value_label)
    use_pyvista = backend == "pyvista" or (backend == "auto" and path is not None
                                           and pyvista_available())
    if use_pyvista:
        if path is None:
            raise ConfigError("path", "the pyvista backend needs a path to write")
        try:
            return _plot_pyvista(mesh, x, facets, face_rgb, legend, path, title, view,
                                 figsize, dpi, lim, length_unit)
        except (ImportError, RuntimeError, OSError) as exc:
            if backend == "pyvista":
                raise
            # an installed but unusable VTK (no OpenGL) must not cost the user the picture
            log.warning("pyvista rendering failed (%s); using matplotlib", exc)
    return _plot_matplotlib(mesh, x, facets, face_rgb, legend, path, title, view, figsize,
                            dpi, samples_per_edge, lim, length_unit)


def _rgb(colors: Sequence[str]) -> np.ndarray:
    from matplotlib.colors import to_rgb  # noqa: PLC0415

    return np.array([to_rgb(c) for c in colors]).reshape(-1, 3)


class _Legend:
    """What labels a 3D picture: material patches, or a field's colour bar."""

    def __init__(self, ids, rgb, names, field, value_label):
        self.ids, self.rgb, self.names = ids, rgb, names
        self.field, self.value_label = field, value_label

    def draw(self, fig, right: float) -> None:
        """Material legend at the lower right, or the colour bar in a strip at the right
        (``right``: the figure fraction the picture leaves free)."""
        from matplotlib.patches import Patch  # noqa: PLC0415

        if self.field is None:
            seen, handles = set(), []
            for i in sorted(set(self.ids.tolist())):
                if self.names[i] not in seen:
                    seen.add(self.names[i])
                    handles.append(Patch(facecolor=self.rgb[i], edgecolor="#2b2b2b",
                                         linewidth=0.6, label=self.names[i]))
            fig.legend(handles=handles, loc="lower right", fontsize=9, frameon=True,
                       framealpha=0.85)
            return
        cax = fig.add_axes((1.0 - 0.55 * right, 0.12, 0.025, 0.72))
        _colorbar(fig, self.field, self.value_label, cax=cax)
        missing = self.field.missing
        if np.any(missing):
            names = dict.fromkeys(self.names[i] for i in sorted(set(self.ids[missing].tolist())))
            fig.legend(handles=[Patch(facecolor=NO_VALUE_COLOR, edgecolor="#2b2b2b",
                                      linewidth=0.6,
                                      label="no value (" + ", ".join(names) + ")")],
                       loc="lower left", fontsize=9, frameon=False)

    @property
    def right(self) -> float:
        """The figure fraction kept free at the right for the colour bar."""
        return 0.0 if self.field is None else 0.16


def _plot_matplotlib(mesh, x, facets, face_rgb, legend, path, title, view, figsize, dpi,
                     samples_per_edge, limits, length_unit):
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection  # noqa: PLC0415

    elev, azim = view
    eye = _view_vector(elev, azim)
    normals = facet_normals(mesh, x, facets)
    visible = normals @ eye > -1e-9  # closed surface: back faces are hidden anyway
    loops = facet_loops(mesh, x, facets[visible], samples_per_edge)
    shaded = _shade(face_rgb[visible], normals[visible], eye)
    # painter's order, far to near (matplotlib re-sorts by its own projected depth too)
    order = np.argsort(loops.mean(axis=1) @ eye)
    loops, shaded = loops[order], shaded[order]

    fig = new_figure(figsize, dpi)
    ax = fig.add_axes((0.0, 0.0, 1.0 - legend.right, 0.93 if title else 1.0),
                      projection="3d")
    ax.set_proj_type("ortho")
    ax.view_init(elev=elev, azim=azim)
    n_visible = max(len(loops), 1)
    coll = Poly3DCollection(loops, facecolors=shaded, edgecolors=_EDGE_RGBA,
                            linewidths=0.4 if n_visible < 4000 else 0.2, zsort="average")
    ax.add_collection3d(coll)
    if limits is None:
        lo, hi = x.min(axis=0), x.max(axis=0)
    else:
        lo, hi = limits[:, 0], limits[:, 1]
    centre, half = 0.5 * (lo + hi), 0.5 * (hi - lo)
    half = np.maximum(half, 1e-3 * half.max() + 1e-12)
    ax.set_xlim(centre[0] - half[0], centre[0] + half[0])
    ax.set_ylim(centre[1] - half[1], centre[1] + half[1])
    ax.set_zlim(centre[2] - half[2], centre[2] + half[2])
    ax.set_box_aspect(tuple(half), zoom=1.0)
    if length_unit is None:
        ax.set_axis_off()
    else:
        _style_axes(ax, length_unit)
    legend.draw(fig, legend.right)
    if title:
        fig.suptitle(title, fontsize=11, y=0.97)
    if path is not None:
        save_figure(fig, path)
    return fig


def _style_axes(ax, length_unit: str) -> None:
    """Light panes, few ticks, axis names with the length unit."""
    from matplotlib.ticker import MaxNLocator  # noqa: PLC0415

    for axis, name in ((ax.xaxis, "x"), (ax.yaxis, "y"), (ax.zaxis, "z")):
        axis.set_pane_color((0.97, 0.97, 0.97, 1.0))
        axis.set_major_locator(MaxNLocator(4))
        axis.set_tick_params(labelsize=7, pad=0)
        axis.label.set_size(8)
        axis.labelpad = 0
    ax.set_xlabel(axis_label("x", length_unit))
    ax.set_ylabel(axis_label("y", length_unit))
    ax.set_zlabel(axis_label("z", length_unit))


def _plot_pyvista(mesh, x, facets, face_rgb, legend, path, title, view, figsize, dpi,
                  limits, length_unit):
    os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")
    import pyvista as pv  # noqa: PLC0415

    nodes = mesh.facet_nodes(facets)
    pieces = np.array(facet_linear_pieces(mesh.element.facet_type))  # (n_pieces, 3)
    tris = nodes[:, pieces].reshape(-1, 3)  # (n_facets * n_pieces, 3)
    tri_rgb = np.repeat((face_rgb * 255).astype(np.uint8), len(pieces), axis=0)
    faces = np.hstack([np.full((tris.shape[0], 1), 3), tris]).ravel()
    surface = pv.PolyData(np.asarray(x, dtype=float), faces)
    surface.cell_data["rgb"] = tri_rgb
    loops = mesh.facet_nodes(facets)[:, _outline_order(mesh.element.facet_type)]
    n_loop = loops.shape[1]
    lines = np.hstack([np.full((loops.shape[0], 1), n_loop + 1), loops,
                       loops[:, :1]]).ravel()
    outline = pv.PolyData(np.asarray(x, dtype=float), lines=lines)

    window = (int(round(figsize[0] * dpi)), int(round(figsize[1] * dpi)))
    plotter = pv.Plotter(off_screen=True, window_size=window)
    plotter.set_background("white")
    actor = plotter.add_mesh(surface, scalars="rgb", rgb=True, show_scalar_bar=False,
                             ambient=0.3, diffuse=0.7, specular=0.1)
    # push the faces back a little so that the outlines on them are not z-fighting
    actor.mapper.SetResolveCoincidentTopologyToPolygonOffset()
    actor.mapper.SetRelativeCoincidentTopologyPolygonOffsetParameters(1.0, 1.0)
    plotter.add_mesh(outline, color="#2b2b2b", line_width=1.0, opacity=0.6)
    if length_unit is not None:  # the box's edges with ticks, titled with the unit
        box = (limits if limits is not None else np.stack([x.min(axis=0), x.max(axis=0)], 1))
        plotter.show_bounds(bounds=box.ravel().tolist(), grid=False, location="outer",
                            xtitle=axis_label("x", length_unit),
                            ytitle=axis_label("y", length_unit),
                            ztitle=axis_label("z", length_unit), font_size=12, color="#444444",
                            n_xlabels=4, n_ylabels=4, n_zlabels=3, fmt="%.3g")
    plotter.enable_parallel_projection()
    plotter.view_vector(_view_vector(*view), viewup=(0.0, 0.0, 1.0))
    if limits is None:
        plotter.reset_camera()
    else:  # the animation's box, not this frame's shape: one camera for every frame
        plotter.reset_camera(bounds=limits.ravel().tolist())
    plotter.camera.zoom(0.9)  # room for the title and legend
    image = plotter.screenshot(return_img=True, window_size=window)
    plotter.close()
    # legend and title by matplotlib, so that both renderers label their pictures alike
    fig = new_figure(figsize, dpi)
    ax = fig.add_axes((0.0, 0.0, 1.0 - legend.right, 1.0))
    ax.imshow(image, interpolation="antialiased")
    ax.set_axis_off()
    legend.draw(fig, legend.right)
    if title:
        fig.suptitle(title, fontsize=11, y=0.97)
    save_figure(fig, path)
    return fig


def _outline_order(facet_type: str) -> list[int]:
    """Facet nodes in order round the facet boundary (corners and mid-edge nodes)."""
    fe = get_element(facet_type)
    order = []
    for edge in fe.facets:
        order.append(edge[0])
        if len(edge) == 3:
            order.append(edge[2])
    return order
