"""The pictures of a run folder: the frames ``frames/frame_###_T=xxx.png`` (``t=xxx`` for a
time schedule), ``folding.gif`` between the converged steps kept in ``animation.npz``
(:data:`PATH_FILE`, :class:`AnimationSteps`) and, for a time schedule, ``measures.png``
(:data:`MEASURES_PLOT`). :class:`RunPictures` draws them while a run is followed, each frame on
the box and colour scale of the frames so far, and redraws them all on those of the whole run
at its end."""

from __future__ import annotations

from pathlib import Path
from typing import Any, Callable

import numpy as np

from ..errors import ConfigError
from ..io.atomic import atomic_path
from ..io.xdmf import read_xdmf_series
from ..model import Clamp
from ..solvers import Schedule, StepState, TimeSchedule
from ..structures import Structure
from ..viz import (RESULT_FILES, FrameStyle, Scene, draw_frame, extent, frame_geometry,
                   make_gif, plot_measures, plottable_measures, value_range,
                   write_animation)
from .config import RunConfig

__all__ = ["MEASURES_PLOT", "PATH_FILE", "PICTURE_FILES", "AnimationSteps", "RunPictures",
           "equilibrium_at_times", "length_unit"]

PATH_FILE = "animation.npz"
MEASURES_PLOT = "measures.png"
#: hydrofold.viz redraws a run folder from these files (its RESULT_FILES names them too)
PICTURE_FILES = RESULT_FILES


def length_unit(cfg: RunConfig) -> str:
    """The axis unit of the pictures: ``[output] length_unit``, else the model's length of
    ``[units]`` (``"1 mm"`` -> ``mm``; ``"50 um"`` stays: lengths are in units of 50 um), else
    ``h``, the layer thickness the builders measure lengths in (docs/structures.md)."""
    if cfg.output.length_unit is not None:
        return cfg.output.length_unit
    text = cfg.unit_system.length_text
    if text:
        number, _, unit = text.strip().partition(" ")
        return unit.strip() if unit and number in ("1", "1.0") else text.strip()
    return "h"


def equilibrium_at_times(entries, equilibrium) -> list[dict] | None:
    """The equilibrium measures at each kinetic output's temperature, with its time: the
    reference path of the measures plot (None without an equilibrium path)."""
    if not equilibrium:
        return None
    by_temperature = {round(float(e["temperature"]), 9): e for e in equilibrium}
    out = []
    for e in entries:
        ref = by_temperature.get(round(float(e["temperature"]), 9))
        if ref is not None:
            out.append({**ref, "time": e["time"]})
    return out


class AnimationSteps:
    """Converged steps kept for the GIF: step index, series time, parameter value,
    displacement ``(n_nodes, dim)`` and the frame field ``(n_cells,)`` (or None)."""

    def __init__(self):
        self.indices, self.times, self.values = [], [], []
        self.displacements, self.fields = [], []

    def add(self, index, time_, value, displacement, field) -> None:
        self.indices.append(int(index))
        self.times.append(float(time_))
        self.values.append(float(value))
        self.displacements.append(np.array(displacement, dtype=float))
        self.fields.append(None if field is None else np.array(field, dtype=float))

    def save(self, path: Path) -> None:
        arrays = {"index": np.array(self.indices), "time": np.array(self.times),
                  "value": np.array(self.values),
                  "displacement": np.array(self.displacements)}
        if self.fields and self.fields[0] is not None:
            arrays["field"] = np.array(self.fields)
        with atomic_path(path) as tmp, open(tmp, "wb") as f:
            np.savez(f, **arrays)

    @classmethod
    def load(cls, path: Path, last_index: int) -> AnimationSteps:
        """The steps saved in ``path`` up to step ``last_index`` (empty if none)."""
        out = cls()
        if not path.is_file():
            return out
        with np.load(path, allow_pickle=False) as f:
            field = f["field"] if "field" in f.files else None
            for k, index in enumerate(f["index"]):
                if index <= last_index:
                    out.add(index, f["time"][k], f["value"][k], f["displacement"][k],
                            None if field is None else field[k])
        return out


class RunPictures:
    """The pictures of one run in ``out`` while it is followed: the ``scene`` and frame
    ``style`` of ``[output]``, the cell fields of the output steps not yet drawn (``fields``),
    the displacements and field values of the frames drawn so far (``shown``) and the converged
    steps the GIF interpolates between (``steps``)."""

    def __init__(self, out: Path, cfg: RunConfig, structure: Structure,
                 schedule: Schedule | TimeSchedule):
        self.out, self.cfg, self.structure, self.schedule = out, cfg, structure, schedule
        self.model = structure.model
        self.mesh = self.model.mesh
        out_cfg = cfg.output
        self.scene = Scene(self.mesh, self.model.material_of_cell(),
                           tuple(structure.label(region) for region in self.model.materials),
                           tuple(m.kind for m in self.model.materials.values()),
                           structure.name, schedule.parameter, self._floor(),
                           self._clamped_nodes(), tuple(out_cfg.view), length_unit(cfg),
                           tuple(schedule.temperature.points)
                           if isinstance(schedule, TimeSchedule) else ())
        self.style = FrameStyle(field=out_cfg.field, cmap=out_cfg.colormap, dpi=out_cfg.dpi)
        self.fields: dict[int, dict] = {}  # cell fields of the output steps being written
        self.shown: list = []  # displacements and field values of the frames drawn so far
        self.steps = AnimationSteps()  # the converged steps the GIF interpolates between

    def _floor(self):
        contact = self.model.contact
        return contact.floor if contact is not None and contact.enabled else None

    def _clamped_nodes(self):
        """Nodes with every component fixed (drawn as supports)."""
        regions = [c.region for c in self.model.constraints
                   if isinstance(c, Clamp) and c.components is None]
        if not regions:
            return None
        return np.unique(np.concatenate([self.mesh.nodes_of(r) for r in regions]))

    def frame(self, st: StepState, k: int) -> str:
        """Draw the frame of output ``k`` on the view box and colour scale of the frames so
        far (:meth:`redraw_frames` draws them all again on those of the whole run)."""
        value = st.record.value
        label = {"temperature": f"T={value:.3f}", "time": f"t={value:.4g}"}.get(
            self.schedule.parameter, f"load={value:.4f}")
        name = f"frames/frame_{k:03d}_{label}.png"
        path = self.out / name
        path.parent.mkdir(exist_ok=True)
        values = self.values(st.record.index)
        self.shown.append((st.displacement, values))
        draw_frame(self.scene, st.displacement, path, self.scene.title(value), values,
                   self.style_for([u for u, _ in self.shown], [v for _, v in self.shown]))
        return name

    def values(self, index: int):
        """The frame field of output step ``index`` (None when coloured by material)."""
        if self.style.field == "material":
            return None
        fields = self.fields.pop(index, {})
        if self.style.field not in fields:
            raise ConfigError("output.field", f"no {self.style.field} at step {index}")
        return fields[self.style.field]

    def style_for(self, displacements, values) -> FrameStyle:
        """The frame style on the box of ``displacements`` and the scale of ``values``."""
        scale = None if self.style.field == "material" else value_range(values)
        return self.style.with_box(extent(self.scene, displacements), scale)

    def redraw_frames(self, summary: dict[str, Any], series: Path) -> FrameStyle | None:
        """Draw every frame again on the view box and the colour scale of all the written
        steps, read back from the series (and of the GIF's steps between them), so that the
        frames on disk and the GIF share one set of axes and one scale. Returns that style
        (None when there is no frame)."""
        frames = summary["frames"]
        if not frames:
            return None
        _, _, _, steps = read_xdmf_series(series)
        dim = self.mesh.dim
        shown = [np.asarray(p["displacement"])[:, :dim] for _, p, _ in steps]
        colour = self.style.field != "material"
        values = [np.asarray(c[self.style.field]).reshape(-1) if colour else None
                  for _, _, c in steps]
        by_index = {int(o["index"]): k for k, o in enumerate(summary["outputs"])}
        style = self.style_for(shown + list(self.steps.displacements), values)
        entries = [o for o in summary["outputs"] if "frame" in o]
        fig = None
        for entry in entries:
            k = by_index[int(entry["index"])]
            if k >= len(shown):
                continue
            fig = draw_frame(self.scene, shown[k], self.out / entry["frame"],
                             self.scene.title(entry["value"]), values[k], style)
        summary["picture"] = {
            "scene": self.scene.to_json(), "field": style.field, "colormap": style.cmap,
            "limits": [list(r) for r in style.limits], "dpi": style.dpi,
            "value_range": None if style.value_range is None else list(style.value_range),
            **(frame_geometry(fig) if fig is not None else {})}
        return style

    def gif(self, path: Path, frames: list[Path], style: FrameStyle | None) -> None:
        """``folding.gif``: ``[output] gif_duration`` seconds of frames interpolated between
        the converged steps (``interpolate``), or the frames on disk shown in turn."""
        out = self.cfg.output
        p = self.steps
        if out.interpolate and style is not None and len(p.times) >= 2:
            write_animation(self.scene, np.array(p.times), np.array(p.values),
                            p.displacements, path, style,
                            None if style.field == "material" else p.fields,
                            out.gif_duration, out.fps, interpolate=True)
        else:
            make_gif(frames, path, duration_s=out.gif_duration / len(frames))

    def measures_plot(self, summary: dict[str, Any], warn: Callable[[str], None]) -> None:
        """``measures.png``: the chosen measures (``[output] measures``, default all that are
        numbers, the gel's volume ratio first) against time, the equilibrium path dashed."""
        entries = summary["measures"]
        names = self.cfg.output.measures or plottable_measures(entries)
        unknown = [n for n in names if n not in plottable_measures(entries)]
        if unknown:
            warn(f"output.measures: {', '.join(map(repr, unknown))} not among the "
                 f"measures of this structure: {', '.join(plottable_measures(entries))}")
            names = [n for n in names if n not in unknown]
        reference = equilibrium_at_times(entries, summary.get("equilibrium_measures"))
        plot_measures(entries, names, self.out / MEASURES_PLOT,
                      f"{self.structure.name}: measures against time", reference)
