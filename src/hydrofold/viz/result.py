"""Pictures of a finished result, without recomputing: a run folder or a simulation result.

:func:`plot_result` draws one written step of a result coloured by material or by a field of
:func:`hydrofold.assembly.cell_fields`, on the view box and colour scale of the whole result
(the same as the run's own frames). A result is a :class:`ResultFrames`: read from a run
folder by :func:`read_run_folder` (its ``summary.json``, a plain JSON file whose ``picture``
entry holds the scene and the style of the run's frames, and its XDMF series ``result.xdmf``,
read with :mod:`hydrofold.io.xdmf`), or made from a
:class:`~hydrofold.solvers.SimulationResult` by :func:`frames_of_simulation`.

>>> from hydrofold import viz
>>> viz.plot_result("out/heart", field="von_mises", step=-1, path="heart_stress.png")
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from .. import assembly, solvers  # lazy packages: a run folder needs neither's code
from ..errors import ConfigError, check_range
from ..io.xdmf import read_series_info, read_xdmf_series
from ..mesh.mesh import Mesh
from .frames import (COLOUR_FIELDS, FrameStyle, Scene, check_field, draw_frame, extent,
                     value_range, write_animation)

__all__ = ["RESULT_FILES", "ResultFrames", "animate_result", "frames_of_simulation",
           "plot_result", "read_run_folder"]

#: the files of a run folder that pictures are redrawn from (``hydrofold.run.folder`` writes
#: them under these names)
RESULT_FILES = ("summary.json", "result.xdmf")


@dataclass(frozen=True)
class ResultFrames:
    """The written steps of a result, ready to draw.

    scene : the :class:`~hydrofold.viz.frames.Scene`; style : the run's frame style (field,
        colour map, view box and scale as the run drew them; None entries: computed here).
    times : ``(n_steps,)`` increasing series time (distance of the parameter from its start).
    values : ``(n_steps,)`` the parameter (temperature, K, or load factor) of each step.
    displacements : ``n_steps`` arrays ``(n_nodes, dim)``.
    fields : ``n_steps`` dicts ``name -> (n_cells,)`` of the scalar cell fields.
    """

    scene: Scene
    style: FrameStyle
    times: np.ndarray
    values: np.ndarray
    displacements: tuple[np.ndarray, ...]
    fields: tuple[Mapping[str, np.ndarray], ...]

    @property
    def n_steps(self) -> int:
        return len(self.displacements)

    def field_values(self, name: str) -> list[np.ndarray] | None:
        """The field ``name`` at every step (None for ``"material"``)."""
        if name == "material":
            return None
        missing = [k for k, f in enumerate(self.fields) if name not in f]
        if missing:
            raise ConfigError("field", f"the result has no field {name!r} at step "
                              f"{missing[0]}; it has: {', '.join(sorted(self.fields[0]))}")
        return [np.asarray(f[name], dtype=float) for f in self.fields]

    def style_for(self, field: str | None = None, cmap: str | None = None,
                  dpi: float | None = None) -> FrameStyle:
        """The style of a picture of ``field`` (default: the run's) on the view box and colour
        scale of the whole result (``dpi``: pixels per inch, default the run's)."""
        name = check_field(self.style.field if field is None else field)
        if dpi is not None:
            dpi = check_range("dpi", dpi, 20.0, 600.0, low_inclusive=True, high_inclusive=True)
        style = replace(self.style, field=name, cmap=cmap or self.style.cmap,
                        dpi=self.style.dpi if dpi is None else dpi)
        limits = style.limits if style.limits is not None else \
            extent(self.scene, self.displacements)
        same = name == self.style.field and self.style.value_range is not None
        scale = self.style.value_range if same else (
            None if name == "material" else value_range(self.field_values(name)))
        return style.with_box(limits, scale)

    def step_index(self, step: int) -> int:
        """The position of ``step`` (negative: from the end), or a ConfigError naming
        ``step`` and the allowed range."""
        n = self.n_steps
        if isinstance(step, bool) or not isinstance(step, (int, np.integer)) or \
                not -n <= step < n:
            raise ConfigError("step", f"{step!r} is outside the allowed range {-n}..{n - 1} "
                              f"({n} written step{'s' if n != 1 else ''})")
        return int(step) % n


def read_run_folder(folder: str | os.PathLike) -> ResultFrames:
    """The written steps of the run in ``folder`` (:data:`RESULT_FILES`). ConfigError
    (field ``folder``) when it is missing or is not a run folder."""
    root = Path(folder)
    if not root.is_dir():
        raise ConfigError("folder", f"no such folder: {str(root)!r}")
    summary_path, series_path = (root / name for name in RESULT_FILES)
    for p in (summary_path, series_path):
        if not p.is_file():
            raise ConfigError("folder", f"{str(root)!r} is not a run folder: no {p.name}")
    try:
        summary = json.loads(summary_path.read_text(encoding="utf-8"))
        points, cells, cell_type, steps = read_xdmf_series(series_path)
        info = read_series_info(series_path)
    except (OSError, ValueError, KeyError) as exc:
        raise ConfigError("folder", f"cannot read the run in {str(root)!r}: {exc}") from None
    if not steps:
        raise ConfigError("folder", f"the run in {str(root)!r} has no written step yet")
    dim = int(summary.get("dim", 3 if np.ptp(points[:, 2]) > 0 else 2))
    mesh = Mesh(np.ascontiguousarray(points[:, :dim]), np.asarray(cells), cell_type)
    material_ids = np.asarray(steps[0][2]["material"]).reshape(-1)
    picture = summary.get("picture") or {}
    scene = Scene.from_json(mesh, material_ids, picture.get("scene") or _scene_json(summary))
    style = _style_json(picture)
    start = float(summary.get("schedule", {}).get("start", 0.0))
    stop = float(summary.get("schedule", {}).get("stop", start))
    sign = 1.0 if stop >= start else -1.0
    times = np.array([t for t, _, _ in steps], dtype=float)
    values = np.array([float(e["temperature"]) if scene.parameter == "temperature" and
                       "temperature" in e else start + sign * e["time"] for e in info])
    displacements = tuple(np.asarray(p["displacement"], dtype=float)[:, :dim]
                          for _, p, _ in steps)
    fields = tuple({k: np.asarray(v, dtype=float).reshape(-1) for k, v in c.items()
                    if k in COLOUR_FIELDS} for _, _, c in steps)
    return ResultFrames(scene, style, times, values, displacements, fields)


def _scene_json(summary: Mapping[str, Any]) -> dict[str, Any]:
    """A scene from an older summary without a ``picture`` entry."""
    materials = summary.get("materials", {})
    ids = sorted(materials, key=int)
    return {"name": summary.get("structure", ""),
            "parameter": summary.get("schedule", {}).get("parameter", "temperature"),
            "material_names": [materials[i]["name"] for i in ids],
            "material_kinds": [materials[i].get("kind", "") for i in ids]}


def _style_json(picture: Mapping[str, Any]) -> FrameStyle:
    limits, scale = picture.get("limits"), picture.get("value_range")
    return FrameStyle(field=picture.get("field", "material"),
                      cmap=picture.get("colormap", "viridis"),
                      limits=None if limits is None else tuple(map(tuple, limits)),
                      value_range=None if scale is None else tuple(scale),
                      dpi=float(picture.get("dpi", 100)))


def frames_of_simulation(result: solvers.SimulationResult | solvers.KineticResult, name: str = "",
                         length_unit: str | None = "h",
                         labels: Mapping[str, str] | None = None,
                         steps: str = "outputs") -> ResultFrames:
    """A :class:`ResultFrames` of a simulation result (or of swelling kinetics, whose frames
    can also be coloured by ``mu`` and ``solvent_concentration``): its output steps (``steps
    = "outputs"``) or every converged step (``"all"``), with the cell fields computed from
    the model. ``labels``: region -> legend label (default: the region names)."""
    if steps not in ("outputs", "all"):
        raise ConfigError("steps", f"{steps!r} is not one of 'outputs', 'all'")
    chosen = result.outputs if steps == "outputs" and result.outputs else result.steps
    if not chosen:
        raise ConfigError("result", "the simulation result has no converged step")
    kinetic = isinstance(result, solvers.KineticResult)
    model = result.problem.model if kinetic else result.potential.model
    regions = list(model.materials)
    labels = dict(labels or {})
    scene = Scene(model.mesh, model.material_of_cell(),
                  tuple(str(labels.get(r, r)) for r in regions),
                  tuple(m.kind for m in model.materials.values()), name,
                  result.schedule.parameter, length_unit=length_unit,
                  temperature_history=tuple(result.schedule.temperature.points) if kinetic
                  else ())
    if kinetic:
        computed = [result.problem.cell_fields(st) for st in chosen]
    else:
        computed = [assembly.cell_fields(model, st.displacement, st.temperature,
                                result.potential.geometry) for st in chosen]
    fields = tuple({k: v for k, v in f.items() if k in COLOUR_FIELDS} for f in computed)
    values = np.array([st.record.value for st in chosen], dtype=float)
    return ResultFrames(scene, FrameStyle(), np.abs(values - result.schedule.start), values,
                        tuple(np.asarray(st.displacement) for st in chosen), fields)


def _frames(source) -> ResultFrames:
    if isinstance(source, ResultFrames):
        return source
    if isinstance(source, (str, os.PathLike)):
        return read_run_folder(source)
    if isinstance(source, (solvers.SimulationResult, solvers.KineticResult)):
        return frames_of_simulation(source)
    raise ConfigError("source", f"expected a run folder, a SimulationResult or ResultFrames, "
                      f"got {type(source).__name__}")


def plot_result(source: str | os.PathLike | solvers.SimulationResult | ResultFrames,
                field: str | None = None, step: int = -1,
                path: str | os.PathLike | None = None, *, cmap: str | None = None,
                title: str | None = None, dpi: float | None = None):
    """Draw written step ``step`` (negative: from the end) of a result coloured by ``field``.

    source : a run folder (``hydrofold run ... --out DIR``), a
        :class:`~hydrofold.solvers.SimulationResult` (or ``KineticResult``) or a
        :class:`ResultFrames`.
    field : ``"material"`` or a scalar field of :func:`hydrofold.assembly.cell_fields`
        (``von_mises``, ``swelling_ratio``, ``polymer_fraction``, ``volume_ratio``) or, of a
        time schedule, ``mu`` and ``solvent_concentration``; None: the field the run's frames
        were coloured by.
    path : PNG (or any matplotlib format, by its suffix: ``.pdf``, ``.svg``) to write
        atomically; None: only draw.
    cmap : a matplotlib colour map (default: the run's).
    dpi : pixels per inch of a raster picture (default: the run's frames', 100).

    The view box and the colour scale are those of the whole result, so pictures of
    different steps compare directly. Returns the matplotlib Figure. Raises ConfigError
    (fields ``folder``, ``field``, ``step``, ``colormap``) for bad input.
    """
    frames = _frames(source)
    style = frames.style_for(field, cmap, dpi)
    k = frames.step_index(step)
    values = frames.field_values(style.field)
    return draw_frame(frames.scene, frames.displacements[k], path,
                      title if title is not None else frames.scene.title(frames.values[k]),
                      None if values is None else values[k], style)


def animate_result(source: str | os.PathLike | solvers.SimulationResult | ResultFrames,
                   path: str | os.PathLike, field: str | None = None, *,
                   cmap: str | None = None, duration_s: float = 3.0, fps: float = 10.0,
                   interpolate: bool = True) -> Path:
    """A looping GIF of a result's written steps (see
    :func:`~hydrofold.viz.frames.write_animation`: ``fps = 0`` shows the steps in turn, else
    ``duration_s * fps`` frames interpolated between them), on the whole result's view box
    and colour scale."""
    frames = _frames(source)
    style = frames.style_for(field, cmap)
    return write_animation(frames.scene, frames.times, frames.values, frames.displacements,
                           path, style, frames.field_values(style.field), duration_s, fps,
                           interpolate)

