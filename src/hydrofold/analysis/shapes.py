"""Shape measures of the paper's self-folding structures.

:func:`measure` dispatches on the type of the structure's geometry
(:mod:`hydrofold.structures.structure`) and returns a dict of plain floats (JSON
serialisable). Angles are in degrees, counter-clockwise positive (2D) or between
plane normals (3D); distances are in the geometry's units unless the key says ``relative``.

Beam rotations are measured from the cross-sections: at every station x along a beam the
section vector (top node - bottom node, which is the +y axis in the reference) rotates by
theta(x); theta is unwrapped along the beam so that rolls beyond 180 deg are counted in full.
"""

from __future__ import annotations

import itertools
from functools import singledispatch
from typing import Any

import ipctk
import numpy as np
from scipy.spatial import cKDTree

from ..fem.elements import facet_linear_pieces
from ..mesh.mesh import Mesh, boundary_facets
from ..structures.structure import (BeamGeometry, BoxNetGeometry, HingedBeamGeometry,
                                    ParallelBeamsGeometry, RollGeometry, StarGeometry,
                                    Structure)
from .measure_units import MEASURE_UNITS

__all__ = [
    "MEASURE_UNITS",
    "boundary_primitives",
    "measure",
    "min_surface_distance",
    "mirror_symmetry_error",
    "plane_frame",
    "roll_measures",
    "section_rotations",
]


# ------------------------------------------------------------------------------ 2D beams
def _stations(points: np.ndarray, nodes: np.ndarray, y_bottom: float, y_top: float,
              x_range: tuple[float, float] | None = None) -> tuple[np.ndarray, np.ndarray,
                                                                   np.ndarray]:
    """(x, bottom node, top node) of every station of a beam: reference nodes on the faces
    y = y_bottom and y = y_top with equal x, sorted by x."""
    scale = max(1.0, float(np.ptp(points[:, 0])))
    tol = 1e-9 * scale
    sub = points[nodes]
    bottom = nodes[np.abs(sub[:, 1] - y_bottom) < tol]
    top = nodes[np.abs(sub[:, 1] - y_top) < tol]
    if x_range is not None:
        bottom = bottom[(points[bottom, 0] >= x_range[0] - tol) &
                        (points[bottom, 0] <= x_range[1] + tol)]
    xb = points[bottom, 0]
    order = np.argsort(xb)
    bottom, xb = bottom[order], xb[order]
    top_by_x = {round(float(points[n, 0]) / tol): n for n in top}
    pairs = [(x, b, top_by_x.get(round(float(x) / tol))) for x, b in zip(xb, bottom)]
    pairs = [(x, b, t) for x, b, t in pairs if t is not None]
    if not pairs:
        raise ValueError("no beam stations found (check the layer coordinates)")
    x, b, t = (np.array(v) for v in zip(*pairs))
    return x.astype(float), b.astype(np.int64), t.astype(np.int64)


def section_rotations(points: np.ndarray, displacement: np.ndarray, bottom: np.ndarray,
                      top: np.ndarray, origin: int = 0) -> np.ndarray:
    """Rotation (rad, CCW positive) of each section ``bottom[k] -> top[k]`` (node indices,
    ordered along the beam), unwrapped along the beam from station ``origin``.

    ``points`` ``(n_nodes, 2)`` reference, ``displacement`` ``(n_nodes, 2)``."""
    x = points + displacement
    ref = points[top] - points[bottom]
    cur = x[top] - x[bottom]
    ang = np.arctan2(cur[:, 1], cur[:, 0]) - np.arctan2(ref[:, 1], ref[:, 0])
    ang = np.unwrap(ang)
    return ang - 2.0 * np.pi * np.round(ang[origin] / (2.0 * np.pi))


def mirror_symmetry_error(points: np.ndarray, displacement: np.ndarray, x_mid: float,
                          axis_nodes: np.ndarray) -> float:
    """Max distance between the deformed shape and its mirror image about the deformed
    mid-span axis (the line through the deformed ``axis_nodes``), for a body symmetric about
    x = ``x_mid`` in the reference. Raises if a node has no mirror partner."""
    x = points + displacement
    mirrored_ref = points.copy()
    mirrored_ref[:, 0] = 2.0 * x_mid - points[:, 0]
    dist, partner = cKDTree(points).query(mirrored_ref)
    if np.max(dist) > 1e-8 * max(1.0, float(np.ptp(points))):
        raise ValueError("the reference mesh is not mirror symmetric")
    axis = x[axis_nodes]
    centre = axis.mean(axis=0)
    _, _, vt = np.linalg.svd(axis - centre)
    d = vt[0]
    rel = x - centre
    reflected = centre + 2.0 * (rel @ d)[:, None] * d - rel
    return float(np.max(np.linalg.norm(reflected - x[partner], axis=1)))


@singledispatch
def shape_measures(geometry, mesh: Mesh, u: np.ndarray) -> dict[str, Any]:
    """The measures of a structure of ``geometry``'s kind (none for a kind without its own)
    at the nodal displacement ``u`` ``(n_nodes, dim)``."""
    return {}


@shape_measures.register
def _beam_measures(geometry: BeamGeometry, mesh: Mesh, u: np.ndarray) -> dict[str, Any]:
    L = float(geometry.length)
    x_st, bot, top = _stations(mesh.points, np.arange(mesh.n_nodes), 0.0,
                               float(geometry.thickness))
    mid = int(np.argmin(np.abs(x_st - 0.5 * L)))
    clamp = geometry.clamp
    # rotations are counted from the support: the clamped end, or the mid-span of a free beam
    origin = {"left": 0, "right": len(x_st) - 1}.get(clamp, mid)
    theta = np.degrees(section_rotations(mesh.points, u, bot, top, origin=origin))
    out: dict[str, Any] = {"end_rotations_deg": [float(theta[0]), float(theta[-1])]}
    if clamp in ("left", "right"):
        out["end_rotation_deg"] = float(theta[-1] if clamp == "left" else -theta[0])
    else:
        out["end_rotation_deg"] = float(0.5 * (abs(theta[0]) + abs(theta[-1])))
    segs = geometry.segments
    if segs and len(segs) > 2:
        # rotation accumulated within each segment (its mean curvature times its length)
        out["segment_turn_deg"] = [
            float(np.interp(b, x_st, theta) - np.interp(a, x_st, theta))
            for a, b in itertools.pairwise(segs)]
    if clamp in (None, "", "mid"):
        axis = np.flatnonzero(np.abs(mesh.points[:, 0] - x_st[mid]) < 1e-9 * max(1.0, L))
        out["symmetry_error_relative"] = mirror_symmetry_error(
            mesh.points, u, float(x_st[mid]), axis) / L
    x = mesh.points + u
    out["tip_distance_relative"] = float(np.linalg.norm(
        0.5 * (x[bot[0]] + x[top[0]]) - 0.5 * (x[bot[-1]] + x[top[-1]])) / L)
    out["height"] = float(np.ptp(x[:, 1]))
    out["width"] = float(np.ptp(x[:, 0]))
    return out


def roll_measures(mid: np.ndarray, theta: np.ndarray, thickness: np.ndarray
                  ) -> dict[str, Any]:
    """Measures of a strip rolled into a tube, from its deformed mid-line.

    mid : ``(n_stations, 2)`` deformed mid points of the sections, in order along the strip;
    theta : ``(n_stations,)`` unwrapped section rotations (rad; the tangent's rotation);
    thickness : ``(n_stations,)`` deformed section lengths.

    - ``turns``: ``|theta_end - theta_start| / 2 pi``;
    - ``inner_radius``: the radius of the tube's hollow, ``s_1 / (2 pi) - h / 2`` with ``s_1``
      the arc length of the innermost full turn (the first 2 pi of rotation from the end
      whose first turn is shorter; the whole strip, scaled to a turn, below one turn) and
      ``h`` its mean thickness: exact for a circle, and for the involute of a circle (the
      shape of a strip of constant thickness wound with a constant gap) it is the mean
      radius of curvature of that turn less half the thickness;
    - ``layer_gaps``: at every station with a station one turn further out (theta + 2 pi,
      interpolated along the strip), the distance between the two mid points less half of
      each thickness: the clear gap between successive turns (the involute's pitch
      ``2 pi a`` less ``h``, exactly); ``layer_gap`` is their mean and ``layer_gap_min``
      their minimum (both absent below one turn).
    """
    mid = np.asarray(mid, dtype=float)
    theta = np.asarray(theta, dtype=float)
    h = np.asarray(thickness, dtype=float)
    if theta[-1] < theta[0]:  # roll counter-clockwise from station 0
        theta = -theta
    total = float(theta[-1] - theta[0])
    turn = 2.0 * np.pi
    seg = np.linalg.norm(np.diff(mid, axis=0), axis=1)
    s = np.concatenate([[0.0], np.cumsum(seg)])
    out: dict[str, Any] = {"turns": total / turn}
    if total < turn:
        out["inner_radius"] = float(s[-1] / total - 0.5 * np.mean(h)) if total > 0 else \
            float("inf")
        return out

    def first_turn(order):
        """(arc length, mean thickness) of the first turn from one end."""
        th, ss = theta[order] - theta[order][0], s[order] - s[order][0]
        th, ss = np.abs(th), np.abs(ss)
        return float(np.interp(turn, th, ss)), float(np.mean(h[order][th <= turn]))

    ends = [first_turn(np.arange(len(theta))), first_turn(np.arange(len(theta))[::-1])]
    s_1, h_1 = min(ends)
    out["inner_radius"] = s_1 / turn - 0.5 * h_1
    # the station one turn further along the rotation, wherever it exists
    reach = theta <= theta[-1] - turn
    target = theta[reach] + turn
    far = np.column_stack([np.interp(target, theta, mid[:, k]) for k in range(2)])
    h_far = np.interp(target, theta, h)
    gaps = np.linalg.norm(far - mid[reach], axis=1) - 0.5 * (h[reach] + h_far)
    out["layer_gap"] = float(np.mean(gaps))
    out["layer_gap_min"] = float(np.min(gaps))
    return out


@shape_measures.register
def _roll_shape_measures(geometry: RollGeometry, mesh: Mesh, u: np.ndarray
                         ) -> dict[str, Any]:
    out = _beam_measures(geometry, mesh, u)
    x_st, bot, top = _stations(mesh.points, np.arange(mesh.n_nodes), 0.0,
                               float(geometry.thickness))
    x = mesh.points + u
    theta = section_rotations(mesh.points, u, bot, top)
    out.update(roll_measures(0.5 * (x[bot] + x[top]), theta,
                             np.linalg.norm(x[top] - x[bot], axis=1)))
    return out


@shape_measures.register
def _parallel_measures(geometry: ParallelBeamsGeometry, mesh: Mesh, u: np.ndarray
                       ) -> dict[str, Any]:
    a, L = float(geometry.joint_length), float(geometry.length)
    x = mesh.points + u
    out: dict[str, Any] = {}
    tips = {}
    for beam, y0, y1 in geometry.beams:
        nodes = np.unique(np.concatenate([mesh.nodes_of(beam), mesh.nodes_of("joint")]))
        _x_st, bot, top = _stations(mesh.points, nodes, y0, y1, (a, a + L))
        theta = np.degrees(section_rotations(mesh.points, u, bot, top, origin=0))
        root = 0.5 * (x[bot[0]] + x[top[0]])
        tip = x[mesh.nodes_of(f"{beam}_tip")].mean(axis=0)
        tips[beam] = tip
        out[f"{beam}_tip_rotation_deg"] = float(theta[-1] - theta[0])
        out[f"{beam}_closure_relative"] = float(np.linalg.norm(tip - root) / L)
    out["opposite_senses"] = bool(out["lower_tip_rotation_deg"] *
                                  out["upper_tip_rotation_deg"] < 0)
    out["tip_separation_relative"] = float(np.linalg.norm(tips["upper"] - tips["lower"]) / L)
    return out


@shape_measures.register
def _hinged_measures(geometry: HingedBeamGeometry, mesh: Mesh, u: np.ndarray
                     ) -> dict[str, Any]:
    length = float(geometry.length)
    x_st, bot, top = _stations(mesh.points, np.arange(mesh.n_nodes), 0.0,
                               float(geometry.thickness))
    theta = np.degrees(section_rotations(mesh.points, u, bot, top, origin=0))
    hinges = geometry.hinges
    edges = [0.0] + [v for p, w, _ in hinges for v in (p - w / 2, p + w / 2)] + [length]
    panel_mid = [0.5 * (edges[2 * k] + edges[2 * k + 1]) for k in range(len(hinges) + 1)]
    rot = [float(np.interp(xm, x_st, theta)) for xm in panel_mid]
    out: dict[str, Any] = {"hinge_angles_deg": [b - a for a, b in itertools.pairwise(rot)],
                           "panel_rotations_deg": rot,
                           # the angle between the first and the last panel
                           "fold_angle_deg": rot[-1] - rot[0]}
    positions = [p for p, _, _ in hinges]
    side = float(np.mean(np.diff(positions))) if len(positions) > 1 else length
    out["side"] = side
    if geometry.clamp_portion is not None:
        x = mesh.points + u
        end = np.flatnonzero(np.abs(mesh.points[:, 0] - length) < 1e-9 * length)
        segs = _region_boundary_segments(mesh, "clamped")
        gap = _point_segment_min_distance(x[end], x[segs[:, 0]], x[segs[:, 1]])
        out["end_gap"] = gap
        out["end_gap_relative"] = gap / side
    return out


def _region_boundary_segments(mesh: Mesh, region: str) -> np.ndarray:
    """Linear pieces ``(n, 2)`` (node pairs) of the boundary facets of a 2D cell region."""
    facets = boundary_facets(mesh)
    facets = facets[np.isin(facets[:, 0], mesh.cells_of(region))]
    nodes = mesh.facet_nodes(facets)
    pieces = np.array(facet_linear_pieces(mesh.element.facet_type))
    return nodes[:, pieces].reshape(-1, 2)


def _point_segment_min_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> float:
    ab = b - a  # (m, dim)
    ap = p[:, None, :] - a[None, :, :]
    t = np.clip(np.einsum("nmd,md->nm", ap, ab) / np.maximum(np.sum(ab * ab, axis=1), 1e-300),
                0.0, 1.0)
    closest = a[None] + t[..., None] * ab[None]
    return float(np.min(np.linalg.norm(p[:, None, :] - closest, axis=2)))


# ------------------------------------------------------------------------------ 3D plates
def plane_frame(points: np.ndarray, deformed: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(centre, unit normal) of the deformed image of a flat set of reference points: the
    least-squares affine map of the reference in-plane coordinates (x, y), so that the normal
    ``a_x x a_y`` keeps the reference orientation (+z for a net lying in the xy plane)."""
    A = np.column_stack([points[:, 0], points[:, 1], np.ones(len(points))])
    coef, *_ = np.linalg.lstsq(A, deformed, rcond=None)
    n = np.cross(coef[0], coef[1])
    return deformed.mean(axis=0), n / np.linalg.norm(n)


def _angle(n1: np.ndarray, n2: np.ndarray) -> float:
    return float(np.degrees(np.arccos(np.clip(np.dot(n1, n2), -1.0, 1.0))))


@shape_measures.register
def _starfish_measures(geometry: StarGeometry, mesh: Mesh, u: np.ndarray) -> dict[str, Any]:
    x = mesh.points + u
    centre = x[mesh.nodes_of("centre_axis")][:, 2].min()
    n_arms = int(geometry.n_arms)
    heights, angles = [], []
    for k in range(n_arms):
        tip = x[mesh.nodes_of(f"tip{k}")].mean(axis=0)
        base = x[mesh.nodes_of(f"tip_base{k}")].mean(axis=0)
        heights.append(float(tip[2] - centre))
        phi = 2.0 * np.pi * k / n_arms
        d = tip - base
        radial = d[0] * np.cos(phi) + d[1] * np.sin(phi)
        angles.append(float(np.degrees(np.arctan2(d[2], radial))))
    mean = float(np.mean(heights))
    return {"tip_heights": heights, "tip_height_mean": mean, "tip_angles_deg": angles,
            "tip_height_spread_relative": float(np.ptp(heights) / max(abs(mean), 1e-12)),
            "tip_height_relative": mean / float(geometry.arm_length)}


@shape_measures.register
def _box_measures(geometry: BoxNetGeometry, mesh: Mesh, u: np.ndarray) -> dict[str, Any]:
    x = mesh.points + u
    frames = {}
    for name in geometry.panels:
        nodes = mesh.nodes_of(f"{name}_top")
        frames[name] = plane_frame(mesh.points[nodes], x[nodes])
    nb = frames["base"][1]
    angles = {name: _angle(nb, n) for name, (_, n) in frames.items() if name != "base"}
    side = float(geometry.side)
    gaps = {}
    for a, b in geometry.closure_pairs:
        pa, pb = x[mesh.nodes_of(a)], x[mesh.nodes_of(b)]
        d = np.linalg.norm(pa[:, None, :] - pb[None, :, :], axis=2)
        gaps[f"{a}/{b}"] = float(d.min() / side)
    walls = [v for k, v in angles.items() if k != "lid"]
    return {"panel_angles_deg": angles,
            "wall_angle_error_deg": float(max(abs(v - 90.0) for v in walls)),
            "lid_tilt_deg": float(min(angles["lid"], 180.0 - angles["lid"])),
            "closure_gaps_relative": gaps,
            "closure_relative": float(max(gaps.values())) if gaps else 0.0}


# ------------------------------------------------------------------------------ distance
def boundary_primitives(mesh: Mesh) -> tuple[np.ndarray, np.ndarray]:
    """(boundary node indices, linear pieces ``(n, 2 or 3)`` indexed into that list): the
    boundary facets split into segments (2D) or triangles (3D) through their nodes."""
    facets = boundary_facets(mesh)
    nodes = mesh.facet_nodes(facets)
    pieces = np.array(facet_linear_pieces(mesh.element.facet_type))
    prims = nodes[:, pieces].reshape(-1, pieces.shape[1])
    used, inverse = np.unique(prims, return_inverse=True)
    return used, inverse.reshape(prims.shape).astype(np.int32)


def min_surface_distance(mesh: Mesh, displacement: np.ndarray) -> dict[str, Any]:
    """Minimum distance between non-adjacent boundary primitives (segments in 2D, triangles
    in 3D; primitives sharing a vertex are adjacent) of the deformed mesh, from ipctk, and
    whether the deformed boundary intersects itself.

    On a smooth surface, neighbouring-but-not-adjacent primitives are about one boundary edge
    apart, so the value is at most of the order of the boundary edge length; it drops below
    that where two parts of the surface approach (contact)."""
    used, prims = boundary_primitives(mesh)
    rest = np.asfortranarray(mesh.points[used], dtype=float)
    V = np.asfortranarray((mesh.points + displacement)[used], dtype=float)
    if mesh.dim == 2:
        cmesh = ipctk.CollisionMesh(rest, np.asfortranarray(prims))
    else:
        faces = np.asfortranarray(prims)
        cmesh = ipctk.CollisionMesh(rest, np.asfortranarray(ipctk.edges(faces)), faces)
    edges = V[prims[:, 1]] - V[prims[:, 0]]
    # the search radius starts at 1/8 of an edge and grows 4x until some pair is within it:
    # the closest pair is then among those found, whatever the start. A start of two edges
    # took 6.3 s on the folded box (532,355 pairs within it) against 0.06 s (5,300)
    dhat = 0.125 * float(np.median(np.linalg.norm(edges, axis=1)))
    diag = float(np.linalg.norm(np.ptp(V, axis=0)))
    distance = np.inf
    while not np.isfinite(distance):
        collisions = ipctk.NormalCollisions()
        collisions.build(cmesh, V, dhat)
        if len(collisions) > 0:
            distance = float(np.sqrt(collisions.compute_minimum_distance(cmesh, V)))
        elif dhat > diag:
            break
        dhat *= 4.0
    return {"min_surface_distance": distance,
            "intersecting": bool(ipctk.has_intersections(cmesh, V))}


# ------------------------------------------------------------------------------ dispatch
def measure(structure: Structure, displacement: np.ndarray,
            surface_distance: bool = True) -> dict[str, Any]:
    """Shape measures of ``structure`` (a :class:`~hydrofold.structures.structure.Structure`)
    at the nodal ``displacement`` ``(n_nodes, dim)``: those of its geometry's kind
    (:func:`shape_measures`) after ``structure`` (its name), then ``min_surface_distance`` and
    ``intersecting`` unless ``surface_distance`` is false."""
    mesh = structure.model.mesh
    u = np.asarray(displacement, dtype=float).reshape(mesh.n_nodes, mesh.dim)
    out: dict[str, Any] = {"structure": structure.name}
    out.update(shape_measures(structure.geometry, mesh, u))
    if surface_distance:
        out.update(min_surface_distance(mesh, u))
    return out
