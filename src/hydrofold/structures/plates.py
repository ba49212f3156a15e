"""3D membrane builders: the star-fish bilayer and the box net.

Both are thin plates in the xy plane, layered through z (z = 0 is the bottom face), meshed with
hexahedra (``hexahedron`` or ``hexahedron27``). The star is a block-structured mesh (a regular
polygon split into kites, a trapezoid per arm) extruded through its layers, so that it has the
n-fold symmetry of the star exactly; the box net is a structured grid with the cells outside
the cross removed (:meth:`~hydrofold.mesh.Mesh.submesh`).
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

from ..errors import ConfigError
from ..fem.elements import get_element
from ..mesh.generators import grid, with_box_boundary_regions
from ..mesh.mesh import Mesh
from ..model import Clamp, ContactOptions, Model
from ..solvers import Schedule
from ._common import (
    check_cell_type,
    contact_options,
    label_of,
    make_material,
    nearest_node,
    positive,
    positive_int,
)
from .structure import BoxNetGeometry, StarGeometry, Structure, default_schedule

PLATE_CELL_TYPES = ("hexahedron", "hexahedron27")


# ----------------------------------------------------------------------------- meshing
def block_mesh_2d(blocks: Sequence[tuple[np.ndarray, int, int]], degree: int
                  ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A conforming quadrilateral mesh from bilinear blocks.

    ``blocks``: ``(corners (4, 2), n_i, n_j)`` with corners c0, c1, c2, c3 counter-clockwise
    (i runs c0 -> c1, j runs c0 -> c3). Nodes on shared block edges are merged by position,
    so neighbouring blocks must divide a shared edge alike.

    Returns ``points (n_nodes, 2)``, ``quads (n_quads, degree + 1, degree + 1)`` (node ids on
    each quad's local lattice, index [i, j]) and ``block (n_quads,)``."""
    coords, quads, owner, offset = [], [], [], 0
    for b, (corners, n_i, n_j) in enumerate(blocks):
        c = np.asarray(corners, dtype=float)
        e_i, e_j = c[1] - c[0], c[3] - c[0]
        if e_i[0] * e_j[1] - e_i[1] * e_j[0] <= 0:
            raise ValueError(f"block {b} is not counter-clockwise")
        s = np.linspace(0.0, 1.0, degree * n_i + 1)
        t = np.linspace(0.0, 1.0, degree * n_j + 1)
        S, T = np.meshgrid(s, t, indexing="ij")
        xy = (((1 - S) * (1 - T))[..., None] * c[0] + (S * (1 - T))[..., None] * c[1]
              + (S * T)[..., None] * c[2] + ((1 - S) * T)[..., None] * c[3])
        ids = offset + np.arange(S.size).reshape(S.shape)
        offset += S.size
        coords.append(xy.reshape(-1, 2))
        for i in range(n_i):
            for j in range(n_j):
                quads.append(ids[degree * i: degree * i + degree + 1,
                                 degree * j: degree * j + degree + 1])
                owner.append(b)
    raw = np.concatenate(coords)
    scale = max(1.0, float(np.ptp(raw)))
    keys = np.round(raw / (1e-9 * scale)).astype(np.int64)
    _, first, inverse = np.unique(keys, axis=0, return_index=True, return_inverse=True)
    return raw[first], inverse.ravel()[np.array(quads)], np.array(owner)


def extrude(points2d: np.ndarray, quads: np.ndarray, z_breaks: Sequence[float],
            z_divisions: Sequence[int], cell_type: str) -> tuple[Mesh, np.ndarray, np.ndarray]:
    """Extrude a 2D lattice mesh (from :func:`block_mesh_2d`) through the layers bounded by
    ``z_breaks`` into hexahedra. Returns (mesh without regions, quad index per cell, layer
    index per cell); node ``q`` of the plane at level ``k`` is ``k * n_2d + q``."""
    el = get_element(cell_type)
    p = el.degree
    if quads.shape[1] != p + 1:
        raise ValueError("the 2D lattice degree does not match the cell type")
    levels = [np.array([z_breaks[0]])]
    layer_of_cell_level = []
    for k in range(len(z_breaks) - 1):
        levels.append(np.linspace(z_breaks[k], z_breaks[k + 1], p * z_divisions[k] + 1)[1:])
        layer_of_cell_level += [k] * z_divisions[k]
    z = np.concatenate(levels)
    n2d = points2d.shape[0]
    points = np.concatenate([np.column_stack([points2d, np.full(n2d, zk)]) for zk in z])
    local = np.rint((el.nodes + 1.0) * 0.5 * p).astype(np.int64)  # (npe, 3) lattice index
    cells, quad_of, layer_of = [], [], []
    for m, layer in enumerate(layer_of_cell_level):
        base = p * m
        conn = quads[:, local[:, 0], local[:, 1]] + n2d * (base + local[None, :, 2])
        cells.append(conn)
        quad_of.append(np.arange(quads.shape[0]))
        layer_of.append(np.full(quads.shape[0], layer))
    mesh = Mesh(points, np.concatenate(cells), cell_type)
    return mesh, np.concatenate(quad_of), np.concatenate(layer_of)


# ----------------------------------------------------------------------------- starfish
def _star_blocks(n_arms: int, arm_length: float, arm_width: float, tip_width: float,
                 tip_fraction: float, n_half: int, n_inner: int, n_outer: int):
    """Blocks of the star: n kites of the central polygon (kind 0), the inner (1) and outer
    (2) trapezoid of every arm. Returns (blocks, kind per block, arm per block, r_in)."""
    half = np.pi / n_arms
    r_c = 0.5 * arm_width / np.sin(half)  # circumradius of the central polygon
    r_in = r_c * np.cos(half)
    blocks, kind, arm = [], [], []

    def at(r, ang):
        return np.array([r * np.cos(ang), r * np.sin(ang)])

    for k in range(n_arms):
        phi = 2 * half * k
        # kite between the axes of arm k and arm k + 1
        blocks.append((np.array([[0.0, 0.0], at(r_in, phi), at(r_c, phi + half),
                                 at(r_in, phi + 2 * half)]), n_half, n_half))
        kind.append(0)
        arm.append(k)
    for k in range(n_arms):
        phi = 2 * half * k
        axis, across = at(1.0, phi), at(1.0, phi + np.pi / 2)
        r_split = r_in + (1.0 - tip_fraction) * arm_length
        w_split = arm_width + (tip_width - arm_width) * (1.0 - tip_fraction)

        def corner(r, w, sign, axis=axis, across=across):
            return r * axis + sign * 0.5 * w * across

        for r0, w0, r1, w1, n, kd in ((r_in, arm_width, r_split, w_split, n_inner, 1),
                                      (r_split, w_split, r_in + arm_length, tip_width,
                                       n_outer, 2)):
            blocks.append((np.array([corner(r0, w0, 1), corner(r0, w0, -1),
                                     corner(r1, w1, -1), corner(r1, w1, 1)]), 2 * n_half, n))
            kind.append(kd)
            arm.append(k)
    return blocks, np.array(kind), np.array(arm), r_in


def starfish(n_arms: int = 5, arm_length: float = 6.0, arm_width: float = 2.0,
             tip_width: float = 1.0, gel_thickness: float = 0.5,
             polymer_thickness: float = 0.5, tip_fraction: float = 0.4,
             E_centre: float = 0.05, E_tips: float = 1.0, gel: Any = "gel",
             cells_across: int = 4, cells_inner: int = 6, cells_outer: int = 4,
             cells_per_layer: int = 1, cell_type: str = "hexahedron27",
             contact: bool | ContactOptions | Mapping | None = None, smoke: bool = False
             ) -> Structure:
    """The star-fish bilayer membrane of the paper's Fig. 2 (3D).

    A regular ``n_arms``-gon (side ``arm_width``) with a trapezoidal arm on each side (length
    ``arm_length`` from the polygon edge, narrowing to ``tip_width``); a gel layer (bottom,
    ``gel_thickness``) under a patterned polymer layer (``polymer_thickness``): soft
    (``E_centre``) over the centre and the inner arms, stiff (``E_tips``) over the outer
    ``tip_fraction`` of every arm. Cooling swells the gel and curls the arms up.

    Mesh: ``cells_across`` cells across an arm (even), ``cells_inner`` / ``cells_outer``
    along its soft / stiff part, ``cells_per_layer`` through each layer. Supports remove the
    rigid modes only, at the centre (node regions ``support_pin``, ``support_top``,
    ``support_roller``). Cell regions: ``gel``, ``centre``, ``tips`` (the materials),
    ``arm0`` ... (each arm, both layers); node regions ``tip0`` ... (each arm's end face),
    ``tip_base0`` ... (the section where its stiff tip begins), ``centre_axis``. ``smoke``: 2
    cells across, 3 + 2 along (a coarse check).
    """
    n_arms = positive_int("n_arms", n_arms, 3)
    arm_length, arm_width = positive("arm_length", arm_length), positive("arm_width", arm_width)
    tip_width = positive("tip_width", tip_width)
    a_gel, a_pol = positive("gel_thickness", gel_thickness), positive("polymer_thickness",
                                                                      polymer_thickness)
    if not 0.0 < float(tip_fraction) < 1.0:
        raise ConfigError("tip_fraction", f"{tip_fraction} is outside the allowed range (0, 1)")
    check_cell_type(cell_type, PLATE_CELL_TYPES)
    if smoke:
        cells_across, cells_inner, cells_outer, cells_per_layer = 2, 3, 2, 1
    across = positive_int("cells_across", cells_across, 2)
    if across % 2:
        raise ConfigError("cells_across", f"{across} must be even (the arm axis is a mesh line)")
    blocks, kind, arm, r_in = _star_blocks(
        n_arms, arm_length, arm_width, tip_width, float(tip_fraction), across // 2,
        positive_int("cells_inner", cells_inner), positive_int("cells_outer", cells_outer))
    el = get_element(cell_type)
    pts2d, quads, block_of = block_mesh_2d(blocks, el.degree)
    nl = positive_int("cells_per_layer", cells_per_layer)
    mesh, quad_of, layer_of = extrude(pts2d, quads, [0.0, a_gel, a_gel + a_pol], [nl, nl],
                                      cell_type)
    kind_of = kind[block_of[quad_of]]
    arm_of = arm[block_of[quad_of]]
    regions = {"gel": np.flatnonzero(layer_of == 0),
               "centre": np.flatnonzero((layer_of == 1) & (kind_of < 2)),
               "tips": np.flatnonzero((layer_of == 1) & (kind_of == 2))}
    for k in range(n_arms):
        regions[f"arm{k}"] = np.flatnonzero((arm_of == k) & (kind_of > 0))
    # tip faces: nodes at the arm's end (radius r_in + arm_length along its axis)
    nodes = {}
    P = mesh.points
    for k in range(n_arms):
        phi = 2 * np.pi * k / n_arms
        radial = P[:, 0] * np.cos(phi) + P[:, 1] * np.sin(phi)
        arm_nodes = np.unique(mesh.cells[regions[f"arm{k}"]])
        nodes[f"tip{k}"] = arm_nodes[np.abs(radial[arm_nodes] - r_in - arm_length)
                                     < 1e-9 * arm_length]
        r_split = r_in + (1.0 - float(tip_fraction)) * arm_length
        nodes[f"tip_base{k}"] = arm_nodes[np.abs(radial[arm_nodes] - r_split)
                                          < 1e-9 * arm_length]
    top = a_gel + a_pol
    nodes["centre_axis"] = np.flatnonzero(np.hypot(P[:, 0], P[:, 1]) < 1e-9 * arm_length)
    nodes["support_pin"] = [nearest_node(mesh, (0.0, 0.0, 0.0))]
    nodes["support_top"] = [nearest_node(mesh, (0.0, 0.0, top))]
    nodes["support_roller"] = [nearest_node(mesh, (r_in, 0.0, 0.0))]
    mesh = with_box_boundary_regions(mesh.with_regions(cell_regions=regions,
                                                       node_regions=nodes))
    materials = {"gel": make_material(gel, "gel", "gel"),
                 "centre": make_material(E_centre, "centre", "E_centre"),
                 "tips": make_material(E_tips, "tips", "E_tips")}
    constraints = [Clamp("support_pin"), Clamp("support_top", (0, 1)),
                   Clamp("support_roller", (1,))]
    geometry = StarGeometry(n_arms, arm_length, arm_width, tip_width, top, float(r_in))
    model = Model(mesh, materials, constraints, contact=contact_options(contact, None))
    return Structure("starfish", model, default_schedule(284.0, (295.0, 290.0)), geometry,
                     {r: label_of(m) for r, m in materials.items()},
                     f"{n_arms}-arm star-fish bilayer (Guo et al. 2013, Fig. 2)")


# ----------------------------------------------------------------------------- box net
def _divisions(breaks: Sequence[float], size: float, minimum: Mapping[int, int]) -> list[int]:
    """Cells per interval: about ``size`` long, at least ``minimum.get(k, 1)``."""
    return [max(minimum.get(k, 1), round((b - a) / size))
            for k, (a, b) in enumerate(itertools.pairwise(breaks))]


def box_net(side: float = 10.0, thickness: float = 1.0, hinge_width: float = 2.3,
            hinge_depth: float = 0.75, lid_hinge_width: float = 2.3,
            lid_hinge_depth: float = 0.75, wall_overhang: float = 1.3, lid_offset: float = 1.0,
            lid_length: float | None = None, polymer: Any = 1.0, gel: Any = "gel",
            cell_size: float = 2.0, cells_per_hinge: int = 4, cells_through: int = 2,
            cell_type: str = "hexahedron27",
            contact: bool | ContactOptions | Mapping | None = True,
            name: str = "box_net", schedule: Schedule | None = None, smoke: bool = False
            ) -> Structure:
    """A box net (the paper's Fig. 4, 3D): six polymer squares in a cross (front wall, base,
    back wall and lid in a column along y; left and right walls beside the base) joined by gel
    fold lines, cooled until the walls stand up and the lid closes.

    The four wall fold lines are a gel membrane of depth ``hinge_depth`` under the polymer
    (a bilayer strip of width ``hinge_width``); the lid's fold line is a gel hinge of depth
    ``lid_hinge_depth`` and width ``lid_hinge_width``. The gel is on the bottom (outside the
    box), so every fold turns the panels up. The walls and the lid are wider than the base by
    ``wall_overhang`` on each side (the folds move the walls outward by about their bend radius,
    and the overhang lets the vertical edges meet); ``lid_length`` (default ``side + 2 *
    wall_overhang``) spans the folded box. The back wall is ``lid_offset`` shorter than the
    others: the lid's own fold lifts it by about its bend radius minus half the thickness,
    so that it comes down onto the tops of the other walls.

    Mesh: hexahedra of about ``cell_size``, ``cells_per_hinge`` across each fold line,
    ``cells_through`` through the thickness. The base's bottom face is clamped. Regions:
    ``polymer``, ``gel`` (materials), panels ``base``, ``front``, ``back``, ``left``,
    ``right``, ``lid``, the fold lines ``membrane_front`` ... ``lid_hinge``; node regions
    ``<panel>_top`` (top face of each panel) and the edges that meet when the box is closed.
    ``smoke``: cells of size 5 and two across each fold line.
    """
    cell_size = positive("cell_size", cell_size)
    if smoke:
        cell_size, cells_per_hinge = 5.0, 2
    s, t = positive("side", side), positive("thickness", thickness)
    w, wl = positive("hinge_width", hinge_width), positive("lid_hinge_width", lid_hinge_width)
    d, dl = positive("hinge_depth", hinge_depth), positive("lid_hinge_depth", lid_hinge_depth)
    for key, v in (("hinge_depth", d), ("lid_hinge_depth", dl)):
        if v >= t:
            raise ConfigError(key, f"{v:g} is outside the allowed range (0, {t:g}) "
                              "(below the thickness)")
    e = float(wall_overhang)
    if not 0.0 <= e < w:
        raise ConfigError("wall_overhang", f"{e:g} is outside the allowed range [0, {w:g}) "
                          "(less than the hinge width, so that walls do not touch in the net)")
    check_cell_type(cell_type, PLATE_CELL_TYPES)
    lid = positive("lid_length", lid_length) if lid_length is not None else s + 2 * e
    delta = float(lid_offset)
    if not 0.0 <= delta < s / 2:
        raise ConfigError("lid_offset", f"{delta:g} is outside the allowed range [0, {s / 2:g})")
    y_back = 2 * s + w - delta  # top of the back wall
    x_br = sorted({-(w + s), -w, -e, 0.0, s, s + e, s + w, 2 * s + w})
    y_lid0 = y_back + wl
    y_br = sorted({-(w + s), -w, -e, 0.0, s, s + e, s + w, y_back, y_lid0, y_lid0 + lid})
    z_br = sorted({0.0, d, dl, t})
    hinge_x = {k for k, (a, b) in enumerate(itertools.pairwise(x_br))
               if (a, b) in ((-w, -e), (-e, 0.0), (s, s + e), (s + e, s + w))}
    hinge_y = {k for k, (a, b) in enumerate(itertools.pairwise(y_br))
               if (a, b) in ((-w, -e), (-e, 0.0), (s, s + e), (s + e, s + w),
                             (y_back, y_lid0))}
    n_min = max(1, positive_int("cells_per_hinge", cells_per_hinge) // 2)
    divs = [_divisions(x_br, cell_size, {k: n_min for k in hinge_x}),
            _divisions(y_br, cell_size, {k: n_min for k in hinge_y}),
            _divisions(z_br, t / positive_int("cells_through", cells_through), {})]
    base = grid([x_br, y_br, z_br], divs, cell_type)
    c = base.cell_centroids()
    X, Y, Z = c[:, 0], c[:, 1], c[:, 2]

    def inside(v, a, b):
        return (v > a) & (v < b)

    col = inside(X, 0.0, s)
    wide = inside(X, -e, s + e)
    row = inside(Y, 0.0, s)
    tall = inside(Y, -e, s + e)
    pieces = {
        "base": col & row,
        "front": wide & inside(Y, -(w + s), -w), "back": wide & inside(Y, s + w, y_back),
        "left": tall & inside(X, -(w + s), -w), "right": tall & inside(X, s + w, 2 * s + w),
        "lid": wide & inside(Y, y_lid0, y_lid0 + lid),
        "membrane_front": col & inside(Y, -w, 0.0), "membrane_back": col & inside(Y, s, s + w),
        "membrane_left": row & inside(X, -w, 0.0), "membrane_right": row & inside(X, s, s + w),
        "lid_hinge": wide & inside(Y, y_back, y_lid0),
    }
    keep = np.zeros(base.n_cells, bool)
    for mask in pieces.values():
        keep |= mask
    gel_mask = np.zeros(base.n_cells, bool)
    regions = {}
    for piece, mask in pieces.items():
        if piece.startswith("membrane"):
            gel_mask |= mask & (Z < d)
        elif piece == "lid_hinge":
            gel_mask |= mask & (Z < dl)
        regions[piece] = np.flatnonzero(mask)
    regions["gel"] = np.flatnonzero(gel_mask)
    regions["polymer"] = np.flatnonzero(keep & ~gel_mask)
    mesh = Mesh(base.points, base.cells, cell_type, regions).submesh(keep)
    P = mesh.points
    tol = 1e-9 * s
    nodes = {}
    panels = ("base", "front", "back", "left", "right", "lid")
    for panel in panels:
        pn = np.unique(mesh.cells[mesh.cells_of(panel)])
        nodes[f"{panel}_top"] = pn[np.abs(P[pn, 2] - t) < tol]
        if panel == "base":
            nodes["base_bottom"] = pn[np.abs(P[pn, 2]) < tol]
        nodes[f"{panel}_nodes"] = pn
    def face(panel, axis, value):
        pn = nodes[f"{panel}_nodes"]
        return pn[np.abs(P[pn, axis] - value) < tol]

    edges = {"front_left_edge": face("front", 0, -e), "left_front_edge": face("left", 1, -e),
             "front_right_edge": face("front", 0, s + e), "right_front_edge": face("right", 1, -e),
             "back_left_edge": face("back", 0, -e), "left_back_edge": face("left", 1, s + e),
             "back_right_edge": face("back", 0, s + e), "right_back_edge": face("right", 1, s + e),
             "lid_free_edge": face("lid", 1, y_lid0 + lid),
             "front_top_edge": face("front", 1, -(w + s))}
    for k in [k for k in nodes if k.endswith("_nodes")]:
        del nodes[k]
    nodes.update(edges)
    mesh = with_box_boundary_regions(mesh.with_regions(node_regions=nodes))
    materials = {"polymer": make_material(polymer, "polymer", "polymer"),
                 "gel": make_material(gel, "gel", "gel")}
    pairs = [("front_left_edge", "left_front_edge"), ("front_right_edge", "right_front_edge"),
             ("back_left_edge", "left_back_edge"), ("back_right_edge", "right_back_edge"),
             ("lid_free_edge", "front_top_edge")]
    geometry = BoxNetGeometry(s, t, tuple(panels), tuple(pairs))
    model = Model(mesh, materials, [Clamp("base_bottom")],
                  contact=contact_options(contact, ContactOptions()))
    return Structure(name, model, schedule or default_schedule(273.0, (290.0, 280.0)),
                     geometry, {r: label_of(m) for r, m in materials.items()},
                     "box net: six squares in a cross with gel fold lines (Fig. 4)")
