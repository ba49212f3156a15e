"""Frames of an animation on one set of axes and one colour scale, and the GIF of a run.

A :class:`Scene` is what every frame of one result shares (mesh, materials, supports, view,
length unit); a :class:`FrameStyle` fixes how they are drawn (the field coloured by, the colour
map, the view box ``limits`` and the colour scale ``value_range``). Frames drawn with one style
have the same pixel size, the same data limits and the same colours for the same values, so
that an animation never zooms or re-scales between frames: :func:`extent` and
:func:`value_range` compute the style's box and scale over all the frames of a run.

:func:`write_animation` draws a looping GIF of a given length: its frames sit at even steps of
the continuation parameter, each interpolated (linearly, in displacement and field) between
the two converged steps around it, or the last converged step before it.
"""

from __future__ import annotations

import difflib
import io
import os
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np

from ..assembly import FIELD_UNITS, KINETIC_FIELDS, SCALAR_FIELDS
from .. import solvers  # a lazy package: History is imported for a kinetics title only
from ..errors import ConfigError
from ..mesh.mesh import Mesh
from .animate import make_gif
from .plot2d import axes_box, plot_deformed_2d, save_figure
from .plot3d import plot_deformed_3d

__all__ = ["COLOUR_FIELDS", "FrameStyle", "Scene", "check_field", "draw_frame", "extent",
           "field_label", "frame_geometry", "save_frame", "value_range", "write_animation"]

#: what a frame can be coloured by: ``"material"``, a scalar field of
#: :func:`hydrofold.assembly.cell_fields` or, of a time schedule, the gel's chemical
#: potential and solvent content (:data:`hydrofold.assembly.KINETIC_FIELDS`)
COLOUR_FIELDS = ("material", *SCALAR_FIELDS, *KINETIC_FIELDS)

_LABELS = {"von_mises": "von Mises stress", "swelling_ratio": "swelling ratio V/V_dry",
           "polymer_fraction": "polymer fraction \u03c6", "volume_ratio": "volume ratio J = V/V0",
           "mu": "chemical potential \u03bc", "solvent_concentration": "solvent content v C"}


def field_label(name: str) -> str:
    """The colour bar label of a field: its name and unit (``"von Mises stress (kT/v)"``)."""
    unit = FIELD_UNITS.get(name, "")
    return _LABELS.get(name, name) + (f" ({unit})" if unit else "")


def check_field(name: str, field_name: str = "field") -> str:
    """``name`` if it is one of :data:`COLOUR_FIELDS`; else a ConfigError with a
    did-you-mean naming ``field_name``."""
    if name in COLOUR_FIELDS:
        return name
    close = difflib.get_close_matches(str(name), COLOUR_FIELDS, n=1, cutoff=0.5)
    hint = f" (did you mean {close[0]!r}?)" if close else ""
    raise ConfigError(field_name, f"unknown field {name!r}{hint}; allowed: "
                      + ", ".join(COLOUR_FIELDS))


@dataclass(frozen=True)
class Scene:
    """What every frame of one result shares.

    mesh : the reference mesh; material_ids : ``(n_cells,)`` index into ``material_names``.
    material_names, material_kinds : legend label and kind (``"gel"`` is green) per id.
    name : the structure's name (frame titles); parameter : ``"temperature"``, ``"load"`` or
        ``"time"`` (swelling kinetics).
    floor : a rigid plane ``(point, normal)`` or None; clamped_nodes : node indices drawn as
        supports (2D) or None.
    view : ``(elevation, azimuth)`` of 3D frames (degrees).
    length_unit : the unit of the model's lengths, for the axis labels (None: no labels).
    temperature_history : of a time schedule, the (time, K) pairs of its temperature (frame
        titles give T(t)); empty otherwise.
    """

    mesh: Mesh
    material_ids: np.ndarray
    material_names: tuple[str, ...]
    material_kinds: tuple[str, ...]
    name: str = ""
    parameter: str = "temperature"
    floor: Any = None
    clamped_nodes: tuple[int, ...] | None = None
    view: tuple[float, float] = (25.0, -60.0)
    length_unit: str | None = "h"
    temperature_history: tuple[tuple[float, float], ...] = ()

    def title(self, value: float) -> str:
        """``"heart  T = 288 K"`` for a frame at parameter ``value`` (a time schedule's:
        ``"heart  t = 2.5, T = 292 K"``)."""
        if self.parameter == "time":
            where = f"t = {value:.4g}"
            if self.temperature_history:
                history = solvers.History(self.temperature_history)
                # the state's temperature: before a jump at its time (TimeSchedule.load)
                T = history.initial if value <= history.points[0][0] else \
                    history.before(value)
                where += f", T = {T:.4g} K"
        else:
            where = (f"T = {value:.4g} K" if self.parameter == "temperature"
                     else f"load = {value:.4g}")
        # builder names (hinged_square) read as words in a title
        name = self.name.replace("_", " ")
        return f"{name}  {where}" if name else where

    def to_json(self) -> dict[str, Any]:
        """The scene without its mesh and material ids (a run's series has those)."""
        floor = None if self.floor is None else [list(map(float, v)) for v in self.floor]
        return {"name": self.name, "parameter": self.parameter,
                "material_names": list(self.material_names),
                "material_kinds": list(self.material_kinds), "floor": floor,
                "clamped_nodes": None if self.clamped_nodes is None
                else [int(i) for i in self.clamped_nodes],
                "view": [float(v) for v in self.view], "length_unit": self.length_unit,
                "temperature_history": [list(p) for p in self.temperature_history]}

    @classmethod
    def from_json(cls, mesh: Mesh, material_ids: np.ndarray,
                  data: Mapping[str, Any]) -> Scene:
        floor = data.get("floor")
        nodes = data.get("clamped_nodes")
        return cls(mesh, np.asarray(material_ids, dtype=np.int64),
                   tuple(data["material_names"]), tuple(data["material_kinds"]),
                   str(data.get("name", "")), str(data.get("parameter", "temperature")),
                   None if floor is None else (tuple(floor[0]), tuple(floor[1])),
                   None if nodes is None else tuple(int(i) for i in nodes),
                   tuple(data.get("view", (25.0, -60.0))), data.get("length_unit", "h"),
                   tuple(tuple(p) for p in data.get("temperature_history", ())))


@dataclass(frozen=True)
class FrameStyle:
    """How the frames of one animation are drawn.

    field : one of :data:`COLOUR_FIELDS`; cmap : a matplotlib colour map name.
    limits : the view box ``(dim, 2)`` of every frame (:func:`extent`); None: each frame's.
    value_range : ``(low, high)`` of the colour scale of every frame (:func:`value_range`);
        None: each frame's.
    dpi : pixels per inch; figsize : inches (None: from the box's aspect in 2D, 8 x 6 in 3D).
    backend : the 3D renderer (``"auto"``, ``"matplotlib"``, ``"pyvista"``).
    """

    field: str = "material"
    cmap: str = "viridis"
    limits: tuple | None = None
    value_range: tuple[float, float] | None = None
    dpi: float = 100
    figsize: tuple[float, float] | None = None
    backend: str = "auto"

    def with_box(self, limits, value_range) -> FrameStyle:
        return replace(self, limits=None if limits is None else
                       tuple(tuple(map(float, r)) for r in np.asarray(limits)),
                       value_range=None if value_range is None else
                       (float(value_range[0]), float(value_range[1])))


def extent(scene: Scene, displacements: Sequence[np.ndarray], margin: float = 0.04
           ) -> np.ndarray:
    """The view box ``(dim, 2)`` holding the reference shape and every deformed shape of
    ``displacements`` (each ``(n_nodes, dim)``), plus ``margin`` of the largest side on every
    side (2D; the 3D renderers pad their own)."""
    points = scene.mesh.points
    lo, hi = points.min(axis=0), points.max(axis=0)
    for u in displacements:
        x = points + np.asarray(u, dtype=float).reshape(points.shape)
        lo, hi = np.minimum(lo, x.min(axis=0)), np.maximum(hi, x.max(axis=0))
    pad = (margin if scene.mesh.dim == 2 else 0.0) * max(float(np.max(hi - lo)), 1e-12)
    return np.stack([lo - pad, hi + pad], axis=1)


def value_range(values: Sequence[np.ndarray | None]) -> tuple[float, float] | None:
    """``(min, max)`` of the finite entries of every array in ``values`` (None entries are
    skipped); None if there is none."""
    finite = [v[np.isfinite(v)] for v in (np.asarray(a, dtype=float) for a in values
                                          if a is not None)]
    finite = [v for v in finite if v.size]
    if not finite:
        return None
    return float(min(v.min() for v in finite)), float(max(v.max() for v in finite))


def draw_frame(scene: Scene, displacement: np.ndarray, path: str | os.PathLike | None,
               title: str | None = None, values: np.ndarray | None = None,
               style: FrameStyle = FrameStyle()):
    """Draw one frame of ``scene`` at ``displacement`` ``(n_nodes, dim)`` in ``style``
    (coloured by ``values`` ``(n_cells,)`` unless the style's field is ``"material"``) and
    write it to ``path`` (PNG) unless None. Returns the matplotlib Figure."""
    mesh = scene.mesh
    colour = style.field != "material"
    if colour and values is None:
        raise ConfigError("values", f"a frame coloured by {style.field!r} needs its values")
    common = dict(material_kinds=scene.material_kinds, dpi=style.dpi,
                  values=values if colour else None,
                  value_range=style.value_range if colour else None, cmap=style.cmap,
                  value_label=field_label(style.field) if colour else "",
                  length_unit=scene.length_unit, limits=style.limits)
    if mesh.dim == 2:
        nodes = None if scene.clamped_nodes is None else np.asarray(scene.clamped_nodes)
        return plot_deformed_2d(mesh, displacement, scene.material_ids, scene.material_names,
                                path, title, figsize=style.figsize, floor=scene.floor,
                                clamped_nodes=nodes, **common)
    return plot_deformed_3d(mesh, displacement, scene.material_ids, scene.material_names,
                            path, title, view=tuple(scene.view),
                            figsize=style.figsize or (8.0, 6.0), backend=style.backend,
                            **common)


def frame_geometry(fig) -> dict[str, Any]:
    """Pixel size and data-axes box of a drawn frame (2D): ``{"size": [w, h], "axes":
    [left, top, width, height]}`` (pixels from the top-left corner, :func:`axes_box`)."""
    w, h = fig.canvas.get_width_height()  # what the PNG has (Agg truncates the inches)
    out: dict[str, Any] = {"size": [int(w), int(h)]}
    if fig.axes and fig.axes[0].name != "3d":
        out["axes"] = list(axes_box(fig))
    return out


def _png(fig) -> bytes:
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png", dpi=fig.dpi, facecolor=fig.get_facecolor())
    return buffer.getvalue()


def write_animation(scene: Scene, times: np.ndarray, parameter_values: np.ndarray,
                    displacements: Sequence[np.ndarray], path: str | os.PathLike,
                    style: FrameStyle, values: Sequence[np.ndarray] | None = None,
                    duration_s: float = 3.0, fps: float = 10.0, interpolate: bool = True,
                    hold_last_s: float = 1.0) -> Path:
    """A looping GIF of ``duration_s`` seconds (plus ``hold_last_s`` on the last frame).

    times : ``(n,)`` increasing time of each given state (the distance of the parameter from
        its start); parameter_values : ``(n,)`` the parameter (frame titles).
    displacements : ``n`` arrays ``(n_nodes, dim)``; values : ``n`` arrays ``(n_cells,)`` of
        the style's field (None for ``"material"``).
    fps : frames per second; the GIF has ``round(duration_s * fps)`` frames (at least 2) at
        even steps of time from the first state to the last, each interpolated between the two
        states around it (``interpolate``) or the last state at or before it.
    With one state, or ``fps = 0``, the GIF shows the given states themselves, each for
    ``duration_s / n`` seconds.
    """
    t = np.asarray(times, dtype=float)
    p = np.asarray(parameter_values, dtype=float)
    if t.ndim != 1 or t.size == 0 or t.size != len(displacements) or p.shape != t.shape:
        raise ConfigError("times", "need one time, parameter value and displacement per "
                          "state")
    if np.any(np.diff(t) < 0):
        raise ConfigError("times", "must not decrease")
    colour = style.field != "material"
    if colour and (values is None or len(values) != t.size):
        raise ConfigError("values", "need one array of field values per state")
    us = np.asarray([np.asarray(u, dtype=float) for u in displacements])
    vs = np.asarray(values, dtype=float) if colour else None
    if fps <= 0 or t.size == 1 or t[-1] == t[0]:
        samples, per_frame = t, duration_s / t.size
    else:
        n = max(2, int(round(duration_s * fps)))
        samples, per_frame = np.linspace(t[0], t[-1], n), 1.0 / fps
    images = []
    for s in samples:
        k = int(np.clip(np.searchsorted(t, s, side="right") - 1, 0, t.size - 1))
        if interpolate and k + 1 < t.size and t[k + 1] > t[k]:
            w = (s - t[k]) / (t[k + 1] - t[k])
            u = (1 - w) * us[k] + w * us[k + 1]
            v = None if vs is None else (1 - w) * vs[k] + w * vs[k + 1]
            value = (1 - w) * p[k] + w * p[k + 1]
        else:
            u, v, value = us[k], None if vs is None else vs[k], p[k]
        images.append(_png(draw_frame(scene, u, None, scene.title(value), v, style)))
    return make_gif(images, path, duration_s=per_frame, hold_last_s=hold_last_s)


def save_frame(fig, path: str | os.PathLike) -> Path:
    """Write a drawn frame as PNG (atomically)."""
    return save_figure(fig, path)
