"""Plane-strain beam builders: layered (patterned) beams, parallel beams, hinged beams.

Every builder returns a :class:`~hydrofold.structures.structure.Structure`: the model (a
structured mesh, x along the beam and y through the thickness, whose pieces carry meaningful
cell-region names, a material per region, supports and contact options), its default
schedule, material labels and a geometry value (:class:`BeamGeometry`,
:class:`ParallelBeamsGeometry`, :class:`HingedBeamGeometry`) that the shape measures dispatch
on. Lengths are in the geometry's units (the paper gives none); moduli in kT/v.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np

from ..errors import ConfigError
from ..mesh.generators import grid, with_box_boundary_regions
from ..mesh.mesh import Mesh
from ..model import Clamp, ContactOptions, Gravity, Model
from ..solvers import Schedule
from ._common import (
    check_cell_type,
    contact_options,
    divisions_by_length,
    keyword_fields,
    label_of,
    make_material,
    nearest_node,
    positive,
    positive_int,
)
from .structure import (BeamGeometry, HingedBeamGeometry, ParallelBeamsGeometry, Structure,
                        default_schedule)

BEAM_CELL_TYPES = ("quad", "quad8", "quad9", "triangle", "triangle6")


# ----------------------------------------------------------------------------- meshing
def piece_mesh(x_breaks: Sequence[float], y_breaks: Sequence[float],
               x_divisions: Sequence[int], y_divisions: Sequence[int], cell_type: str,
               region_of: Callable[[int, int], Sequence[str] | None]) -> Mesh:
    """A structured 2D mesh whose piece (segment ``j`` along x, layer ``i`` along y) gets the
    cell regions ``region_of(j, i)`` (a list of names; None removes the piece).

    The grid's own names (``x0``, ``x0y1``, ...) are dropped; facet regions ``left``,
    ``right``, ``bottom``, ``top``, ``boundary`` are recomputed on the remaining cells."""
    base = grid([list(x_breaks), list(y_breaks)], [list(x_divisions), list(y_divisions)],
                cell_type)
    keep = np.zeros(base.n_cells, bool)
    regions: dict[str, list[np.ndarray]] = {}
    for j in range(len(x_breaks) - 1):
        for i in range(len(y_breaks) - 1):
            cells = base.cells_of(f"x{j}y{i}")
            names = region_of(j, i)
            if names is None:
                continue
            keep[cells] = True
            for name in names:
                regions.setdefault(name, []).append(cells)
    mesh = Mesh(base.points, base.cells, cell_type,
                {k: np.concatenate(v) for k, v in regions.items()})
    return with_box_boundary_regions(mesh.submesh(keep))


def _layer_list(layers: Any, field: str) -> list[tuple[str, float, Any]]:
    """Normalize ``[(name, thickness, material), ...]`` or ``[{name, thickness, material}]``."""
    out = []
    if not isinstance(layers, Sequence) or isinstance(layers, str) or not layers:
        raise ConfigError(field, "need a list of layers (name, thickness, material), "
                          "bottom to top")
    for k, layer in enumerate(layers):
        if isinstance(layer, Mapping):
            try:
                name, thick, mat = layer["name"], layer["thickness"], layer["material"]
            except KeyError as exc:
                raise ConfigError(f"{field}[{k}]", f"missing key {exc}; a layer needs name, "
                                  "thickness and material") from None
        else:
            if len(layer) != 3:
                raise ConfigError(f"{field}[{k}]", "a layer is (name, thickness, material)")
            name, thick, mat = layer
        out.append((str(name), positive(f"{field}[{k}].thickness", thick), mat))
    names = [n for n, _, _ in out]
    if len(set(names)) != len(names):
        raise ConfigError(field, f"layer names must be distinct, got {names}")
    return out


def _segment_regions(layer_name: str, spec: Any, n_segments: int, field: str
                     ) -> list[tuple[str, Any]]:
    """(region name, material spec) of each segment of one layer."""
    if not isinstance(spec, (list, tuple)):
        return [(layer_name, spec)] * n_segments
    if len(spec) != n_segments:
        raise ConfigError(field, f"{len(spec)} per-segment materials given for "
                          f"{n_segments} segments")
    out = []
    for j, item in enumerate(spec):
        if isinstance(item, Mapping) and "region" in item:
            out.append((str(item["region"]), item["material"]))
        elif isinstance(item, (list, tuple)) and len(item) == 2 and isinstance(item[0], str):
            out.append((item[0], item[1]))
        else:
            out.append((f"{layer_name}_{j}", item))
    return out


def _materials(region_specs: Mapping[str, list[Any]], field: str) -> dict:
    """One material per region name; a name used several times needs equal specs."""
    materials = {}
    for name, specs in region_specs.items():
        first = specs[0]
        for other in specs[1:]:
            if other is not first and repr(other) != repr(first):
                raise ConfigError(field, f"region {name!r} is given two different materials "
                                  f"({first!r} and {other!r})")
        materials[name] = make_material(first, name, f"{field}.{name}")
    return materials


def _supports(mesh: Mesh, clamp: str | None, mid_x: float, y_bottom: float, y_top: float
              ) -> tuple[Mesh, list[Clamp]]:
    """Clamp a region, or (``clamp=None``) remove the rigid modes minimally at mid-span: both
    components of the bottom node and the x component of the top node at ``x = mid_x``."""
    if clamp not in (None, "", "mid", "none"):
        mesh.nodes_of(clamp)  # validates the name
        return mesh, [Clamp(clamp)]
    if clamp == "none":
        return mesh, []
    pin = nearest_node(mesh, (mid_x, y_bottom))
    roller = nearest_node(mesh, (mesh.points[pin, 0], y_top))
    mesh = mesh.with_regions(node_regions={"support_pin": [pin], "support_roller": [roller]})
    return mesh, [Clamp("support_pin"), Clamp("support_roller", (0,))]


def _gravity(gravity: Any) -> Gravity | None:
    if gravity is None or isinstance(gravity, Gravity):
        return gravity
    if isinstance(gravity, Mapping):
        return Gravity(tuple(float(a) for a in gravity["acceleration"]),
                       gravity.get("density"))
    return Gravity(tuple(float(a) for a in gravity))


def _layer_divisions(thicknesses: Sequence[float], cells_per_layer: Any) -> list[int]:
    if isinstance(cells_per_layer, (list, tuple)):
        if len(cells_per_layer) != len(thicknesses):
            raise ConfigError("cells_per_layer", "need one entry per layer")
        return [positive_int("cells_per_layer", n) for n in cells_per_layer]
    return [positive_int("cells_per_layer", cells_per_layer)] * len(thicknesses)


def _along_divisions(lengths: Sequence[float], cells_along: Any) -> list[int]:
    if isinstance(cells_along, (list, tuple)):
        if len(cells_along) != len(lengths):
            raise ConfigError("cells_along", "need one entry per segment")
        return [positive_int("cells_along", n) for n in cells_along]
    return divisions_by_length(lengths, positive_int("cells_along", cells_along))


def _labels(materials: Mapping[str, Any]) -> dict[str, str]:
    """Legend label per region (regions of equal materials share a label, a colour and a
    legend entry)."""
    return {name: label_of(m) for name, m in materials.items()}


# ----------------------------------------------------------------------------- builders
DEFAULT_BILAYER = (("gel", 0.5, "gel"), ("polymer", 0.5, 0.05))


def layered_beam(length: float = 20.0, layers: Sequence = DEFAULT_BILAYER,
                 segments: Sequence[float] | None = None, cells_along: int | Sequence[int] = 40,
                 cells_per_layer: int | Sequence[int] = 1, cell_type: str = "quad9",
                 clamp: str | None = None, gravity: Any = None,
                 contact: bool | ContactOptions | Mapping | None = None,
                 name: str = "layered_beam", schedule: Schedule | None = None,
                 description: str = "a layered (bilayer) beam", smoke: bool = False
                 ) -> Structure:
    """A straight plane-strain beam of any number of layers, each split into segments of
    their own material.

    Parameters
    ----------
    length : beam length (x from 0 to ``length``).
    layers : bottom to top, ``(name, thickness, material)`` (or dicts with those keys).
        ``material`` is one spec for the whole layer (cell region ``name``) or a list with one
        spec per segment; a per-segment entry may be ``(region, spec)`` to name the segment's
        region (equal names share one region, e.g. both ends of a layer), else it is named
        ``name_j``. A spec is a Material, a Young's modulus (neo-Hookean, nu = 0.3), ``"gel"``
        (the PNIPAM preset) or a dict (``{"type": "gel", "lambda0": 1.4}``).
    segments : x breaks of the segments along the length (interior values, or including 0
        and ``length``); None: one segment.
    cells_along : cells along the length (total, spread by segment length; or per segment).
    cells_per_layer : cells through each layer (one int or one per layer).
    cell_type : a 2D cell type (quadratic quads recommended: 40 x 2 quad9 cells are within
        0.3% of converged for a 20 x 1 bilayer).
    clamp : a region to clamp (``"left"``, ``"right"``, ...); None removes the rigid modes at
        mid-span only (a free, mirror-symmetric beam); ``"none"`` adds no support.
    gravity : a Gravity, an acceleration vector, or None.
    contact : contact options (True, False, ContactOptions or a dict of its fields).
    name, schedule, description : the structure's name, default schedule (cooling 300 ->
        284 K through 296, 292, 288 K) and description.
    smoke : a coarse version (about one cell per unit length, one per layer).

    Each layer is also a cell region under its own name; the geometry
    (:class:`BeamGeometry`) lists ``(name, y_bottom, y_top)`` per layer.
    """
    length = positive("length", length)
    check_cell_type(cell_type, BEAM_CELL_TYPES)
    if smoke:
        cells_along, cells_per_layer = max(4, round(length)), 1
    layer_list = _layer_list(layers, "layers")
    interior = sorted(float(x) for x in (segments or ()) if 0.0 < float(x) < length)
    for x in segments or ():
        if not 0.0 <= float(x) <= length:
            raise ConfigError("segments", f"break {x} is outside the allowed range "
                              f"[0, {length:g}]")
    x_breaks = [0.0, *interior, length]
    if len(set(x_breaks)) != len(x_breaks):
        raise ConfigError("segments", "breaks must be distinct")
    n_seg = len(x_breaks) - 1
    y_breaks = np.concatenate([[0.0], np.cumsum([t for _, t, _ in layer_list])]).tolist()

    piece_names: dict[tuple[int, int], list[str]] = {}
    region_specs: dict[str, list[Any]] = {}
    layer_names = {n for n, _, _ in layer_list}
    for i, (layer, _, spec) in enumerate(layer_list):
        field = f"layers[{i}].material"
        for j, (region, seg_spec) in enumerate(_segment_regions(layer, spec, n_seg, field)):
            if isinstance(spec, (list, tuple)) and region in layer_names:
                raise ConfigError(field, f"segment region {region!r} reuses a layer name")
            piece_names[(j, i)] = [region] if region == layer else [region, layer]
            region_specs.setdefault(region, []).append(seg_spec)
    materials = _materials(region_specs, "layers")
    mesh = piece_mesh(x_breaks, y_breaks, _along_divisions(np.diff(x_breaks), cells_along),
                      _layer_divisions([t for _, t, _ in layer_list], cells_per_layer),
                      cell_type, lambda j, i: piece_names[(j, i)])
    mesh, constraints = _supports(mesh, clamp, 0.5 * length, y_breaks[0], y_breaks[-1])
    geometry = BeamGeometry(
        length, float(y_breaks[-1]),
        tuple((n, float(y_breaks[i]), float(y_breaks[i + 1]))
              for i, (n, _, _) in enumerate(layer_list)),
        tuple(float(x) for x in x_breaks), clamp)
    model = Model(mesh, materials, constraints, gravity=_gravity(gravity),
                  contact=contact_options(contact, None))
    return Structure(name, model, schedule or default_schedule(), geometry,
                     _labels(materials), description)


DEFAULT_LOWER = (("lower_polymer", 0.5, 0.05), ("lower_gel", 0.5, "gel"))
DEFAULT_UPPER = (("upper_gel", 0.5, "gel"), ("upper_polymer", 0.5, 0.02))


@keyword_fields({"materials.joint": "joint"})
def parallel_beams(length: float = 20.0, lower: Sequence = DEFAULT_LOWER,
                   upper: Sequence = DEFAULT_UPPER, gap: float = 0.5,
                   joint_length: float = 1.0, joint: Any = 1.0, cells_along: int = 40,
                   cells_per_layer: int = 1, cell_type: str = "quad9",
                   contact: bool | ContactOptions | Mapping | None = None,
                   name: str = "parallel_beams", schedule: Schedule | None = None,
                   description: str = "two parallel bilayer beams joined at the left end",
                   smoke: bool = False) -> Structure:
    """Two layered beams, one above the other with a ``gap``, joined by a block
    (x in [0, ``joint_length``], cell region ``"joint"``, material ``joint``) whose left face
    is clamped; the beams run from ``joint_length`` to ``joint_length + length``.

    ``lower`` and ``upper`` are layer lists as in :func:`layered_beam` (bottom to top, one
    material per layer). The defaults put both gels next to the gap, so that the upper beam
    curls up and the lower one down: opposite senses. Regions: each layer's name, ``joint``,
    ``lower`` and ``upper`` (all layers of one beam); node regions ``lower_tip``,
    ``upper_tip`` (the free end faces). ``smoke``: about one cell per unit length."""
    length = positive("length", length)
    if smoke:
        cells_along, cells_per_layer = max(4, round(length)), 1
    gap = positive("gap", gap)
    a = positive("joint_length", joint_length)
    check_cell_type(cell_type, BEAM_CELL_TYPES)
    low = _layer_list(lower, "lower")
    up = _layer_list(upper, "upper")
    if {n for n, _, _ in low} & {n for n, _, _ in up}:
        raise ConfigError("upper", "layer names of the two beams must differ")
    thick = [t for _, t, _ in low] + [gap] + [t for _, t, _ in up]
    y_breaks = np.concatenate([[0.0], np.cumsum(thick)]).tolist()
    n_low = len(low)
    layer_of_piece: dict[int, tuple[str, str] | None] = {}
    for i, (n, _, _) in enumerate(low):
        layer_of_piece[i] = (n, "lower")
    layer_of_piece[n_low] = None
    for i, (n, _, _) in enumerate(up):
        layer_of_piece[n_low + 1 + i] = (n, "upper")

    def region_of(j, i):
        if j == 0:
            return ["joint"]
        return None if layer_of_piece[i] is None else list(layer_of_piece[i])

    y_div = [positive_int("cells_per_layer", cells_per_layer)] * len(thick)
    x_div = [max(1, round(positive_int("cells_along", cells_along) * a / length)),
             int(cells_along)]
    mesh = piece_mesh([0.0, a, a + length], y_breaks, x_div, y_div, cell_type, region_of)
    x_tip = a + length
    for beam in ("lower", "upper"):
        nodes = mesh.nodes_of(beam)
        tip = nodes[np.abs(mesh.points[nodes, 0] - x_tip) < 1e-9 * x_tip]
        mesh = mesh.with_regions(node_regions={f"{beam}_tip": tip})
    specs = {n: [s] for n, _, s in low + up}
    specs["joint"] = [joint]
    materials = _materials(specs, "materials")
    geometry = ParallelBeamsGeometry(length, a, gap, (
        ("lower", float(y_breaks[0]), float(y_breaks[n_low])),
        ("upper", float(y_breaks[n_low + 1]), float(y_breaks[-1]))))
    model = Model(mesh, materials, [Clamp("left")], contact=contact_options(contact, None))
    return Structure(name, model, schedule or default_schedule(), geometry,
                     _labels(materials), description)


def _hinge_list(hinges: Any, length: float, thickness: float) -> list[tuple[float, float, float]]:
    if not isinstance(hinges, Sequence) or not hinges:
        raise ConfigError("hinges", "need a list of (position, width, depth)")
    out = []
    for k, h in enumerate(hinges):
        if isinstance(h, Mapping):
            h = (h.get("position"), h.get("width"), h.get("depth"))
        if len(h) != 3:
            raise ConfigError(f"hinges[{k}]", "a hinge is (position, width, depth)")
        pos, width, depth = (positive(f"hinges[{k}].{f}", v)
                             for f, v in zip(("position", "width", "depth"), h))
        if depth > thickness:
            raise ConfigError(f"hinges[{k}].depth", f"{depth:g} is outside the allowed range "
                              f"(0, {thickness:g}] (the thickness)")
        if pos - width / 2 <= 0 or pos + width / 2 >= length:
            raise ConfigError(f"hinges[{k}].position", f"the hinge must lie inside (0, "
                              f"{length:g}) with its width")
        out.append((pos, width, depth))
    out.sort()
    for (p0, w0, _), (p1, w1, _) in itertools.pairwise(out):
        if p0 + w0 / 2 >= p1 - w1 / 2:
            raise ConfigError("hinges", f"hinges at {p0:g} and {p1:g} overlap")
    return out


def hinged_beam(length: float = 42.0, thickness: float = 1.0,
                hinges: Sequence = ((12.0, 2.0, 0.75), (22.0, 2.0, 0.75), (32.0, 2.0, 0.75)),
                polymer: Any = 1.0, gel: Any = "gel", gel_side: str = "bottom",
                clamp_portion: float | Sequence[float] | None = 4.0,
                cells_along: int = 84, cells_through: int = 2, cell_type: str = "quad9",
                contact: bool | ContactOptions | Mapping | None = None,
                name: str = "hinged_beam", schedule: Schedule | None = None,
                description: str = "a polymer beam with gel hinges", smoke: bool = False
                ) -> Structure:
    """A passive polymer beam with inserted gel hinges.

    Parameters
    ----------
    length, thickness : beam size (x along, y through).
    hinges : ``(position, width, depth)`` per hinge: centre x, width along x, and depth of the
        gel insert from the ``gel_side`` face (``depth = thickness``: a gel plug through the
        whole thickness, which swells without bending).
    polymer, gel : material specs of the beam and of the hinges.
    gel_side : ``"bottom"`` (hinges fold the beam upward on cooling) or ``"top"``.
    clamp_portion : the clamped portion, ``(x0, x1)`` or a length from x = 0; None: free
        beam supported at mid-span.
    cells_along : cells along the length (spread over the pieces by length).
    cells_through : cells through the thickness (spread over the depth breaks, >= 1 each).

    Regions: ``gel`` (all hinge inserts), ``hinge0``, ``hinge1``, ... (each insert),
    ``polymer``, ``panel0`` ... (the full-thickness polymer between hinges), ``clamped``.
    ``smoke``: 2 cells per unit length and 2 through the thickness.
    """
    length = positive("length", length)
    if smoke:
        cells_along, cells_through = max(4, round(2 * length)), 2
    thickness = positive("thickness", thickness)
    check_cell_type(cell_type, BEAM_CELL_TYPES)
    if gel_side not in ("bottom", "top"):
        raise ConfigError("gel_side", f"{gel_side!r} is not one of 'bottom', 'top'")
    hinge_list = _hinge_list(hinges, length, thickness)
    if clamp_portion is None:
        clamp_range = None
    elif isinstance(clamp_portion, (int, float)):
        clamp_range = (0.0, positive("clamp_portion", clamp_portion))
    else:
        clamp_range = tuple(float(v) for v in clamp_portion)
    x_set = {0.0, length}
    for pos, width, _ in hinge_list:
        x_set |= {pos - width / 2, pos + width / 2}
    if clamp_range is not None:
        x0, x1 = clamp_range
        if not 0.0 <= x0 < x1 <= length:
            raise ConfigError("clamp_portion", f"({x0:g}, {x1:g}) must be increasing inside "
                              f"[0, {length:g}]")
        if any(x0 < p + w / 2 and p - w / 2 < x1 for p, w, _ in hinge_list):
            raise ConfigError("clamp_portion", "the clamped portion overlaps a hinge")
        x_set |= {x0, x1}
    x_breaks = sorted(x_set)
    depths = sorted({d for _, _, d in hinge_list} | {thickness})
    y_breaks = [0.0, *depths] if gel_side == "bottom" else \
        sorted({0.0} | {thickness - d for d in depths})
    y_mid = 0.5 * (np.array(y_breaks[:-1]) + np.array(y_breaks[1:]))
    x_mid = 0.5 * (np.array(x_breaks[:-1]) + np.array(x_breaks[1:]))

    def region_of(j, i):
        x, y = x_mid[j], y_mid[i]
        names = []
        for k, (pos, width, depth) in enumerate(hinge_list):
            if abs(x - pos) < width / 2:
                names.append(f"hinge_strip{k}")
                inside = y < depth if gel_side == "bottom" else y > thickness - depth
                if inside:
                    return [*names, "gel", f"hinge{k}"]
                return [*names, "polymer"]
        panel = sum(1 for pos, width, _ in hinge_list if x > pos)
        names = ["polymer", f"panel{panel}"]
        if clamp_range is not None and clamp_range[0] <= x <= clamp_range[1]:
            names.append("clamped")
        return names

    total_y = positive_int("cells_through", cells_through)
    y_div = divisions_by_length(np.diff(y_breaks), total_y)
    mesh = piece_mesh(x_breaks, y_breaks, _along_divisions(np.diff(x_breaks), cells_along),
                      y_div, cell_type, region_of)
    materials = {"polymer": make_material(polymer, "polymer", "polymer"),
                 "gel": make_material(gel, "gel", "gel")}
    if clamp_range is None:
        mesh, constraints = _supports(mesh, None, 0.5 * length, 0.0, thickness)
    else:
        constraints = [Clamp("clamped")]
    geometry = HingedBeamGeometry(
        length, thickness, tuple((float(p), float(w), float(d)) for p, w, d in hinge_list),
        gel_side, None if clamp_range is None else (float(clamp_range[0]),
                                                    float(clamp_range[1])))
    model = Model(mesh, materials, constraints, contact=contact_options(contact, None))
    return Structure(name, model, schedule or default_schedule(), geometry,
                     _labels(materials), description)
