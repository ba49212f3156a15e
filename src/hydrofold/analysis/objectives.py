"""Differentiable objectives of deformed shapes, for inverse design by adjoint gradients.

An objective term is a frozen dataclass that names the output temperature it is evaluated at
and a weight; :meth:`prepare` turns it, for one structure, into a :class:`PreparedTerm`: a
``jax.numpy`` function ``fn(x, X, data) -> scalar`` of the deformed positions ``x = X + u``
``(n_nodes, dim)`` and the reference coordinates ``X`` (both enter: a design that moves the mesh
moves ``X``), with its constant data (node indices, targets) as an argument, so that one
compilation serves every design. :func:`evaluate` returns the value and both gradients.

Shipped terms (``docs/design.md``): :class:`NodeDistance` (chosen nodes to target positions),
:class:`CurveDistance` (a line of nodes to a target curve, correspondence free: a symmetric
soft-min point-to-polyline distance), :class:`TipPosition`, :class:`TipRotation`,
:class:`FoldAngles` (the hinge angles of :func:`hydrofold.analysis.shapes.measure`, made
differentiable), :class:`FoldFraction` (the fraction of their fold chosen hinges have reached,
for designs through time) and :class:`ClosureGap` (the hinged beam's end gap). Lengths are
normalised by the reference bounding-box diagonal ``L`` (distance terms are dimensionless mean
squares), angles are in degrees.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Any, Callable, Union

import numpy as np

from .._jax import jax, jnp
from ..errors import ConfigError
from ..structures.structure import BeamGeometry, HingedBeamGeometry, Structure
from .shapes import _region_boundary_segments, _stations

__all__ = ["FRACTION_MODES", "ClosureGap", "CurveDistance", "FoldAngles", "FoldFraction",
           "NodeDistance", "ObjectiveTerm",
           "PreparedTerm", "TipPosition", "TipRotation", "beam_rotations", "evaluate",
           "line_nodes", "spiral"]


@dataclass(frozen=True)
class PreparedTerm:
    """An objective term bound to one structure: ``weight * fn(x, X, data)`` at
    ``temperature``."""

    name: str
    fn: Callable
    data: dict
    temperature: float
    weight: float


@lru_cache(maxsize=None)
def _value_and_grad(fn: Callable):
    return jax.jit(jax.value_and_grad(fn, argnums=(0, 1)))


def evaluate(term: PreparedTerm, x: np.ndarray, X: np.ndarray
             ) -> tuple[float, np.ndarray, np.ndarray]:
    """(value, d/dx, d/dX) of ``term`` at positions ``x`` and reference ``X``, weight
    included."""
    value, (gx, gX) = _value_and_grad(term.fn)(jnp.asarray(x), jnp.asarray(X), term.data)
    w = term.weight
    return w * float(value), w * np.asarray(gx), w * np.asarray(gX)


def _scale(X: np.ndarray) -> float:
    return float(np.linalg.norm(np.ptp(X, axis=0)))


def _softmin(d2, softness):
    """A smooth minimum of ``d2`` (squared distances) along the last axis:
    ``-s^2 log sum exp(-d2 / s^2)`` (within ``s^2 log n`` of the minimum)."""
    s2 = softness * softness
    return -s2 * jax.nn.logsumexp(-d2 / s2, axis=-1)


def _point_segment_d2(p, a, b):
    """Squared distances ``(n, m)`` of points ``p`` ``(n, dim)`` to segments ``a -> b``
    ``(m, dim)``."""
    ab = b - a
    ap = p[:, None, :] - a[None, :, :]
    t = jnp.clip(jnp.sum(ap * ab[None], -1) / jnp.maximum(jnp.sum(ab * ab, -1), 1e-300),
                 0.0, 1.0)
    closest = a[None] + t[..., None] * ab[None]
    return jnp.sum((p[:, None, :] - closest) ** 2, -1)


# ------------------------------------------------------------------------ node selections
def line_nodes(structure: Structure, axis: int, value: float) -> np.ndarray:
    """Nodes whose reference coordinate ``axis`` equals ``value`` (to 1e-9 of the size),
    ordered along the first other axis: a line of nodes such as a strip's centre line."""
    X = structure.mesh.points
    tol = 1e-9 * max(1.0, _scale(X))
    nodes = np.flatnonzero(np.abs(X[:, axis] - value) < tol)
    if nodes.size < 2:
        raise ConfigError("line", f"fewer than two nodes at coordinate {axis} = {value:g}")
    along = [k for k in range(X.shape[1]) if k != axis][0]
    return nodes[np.argsort(X[nodes, along], kind="stable")]


def _nodes(structure: Structure, region: str | None) -> np.ndarray:
    return (np.arange(structure.mesh.n_nodes) if region is None
            else structure.mesh.nodes_of(region))


# ------------------------------------------------------------------------ distance terms
def _node_distance(x, X, d):
    diff = x[d["nodes"]] - d["target"]
    return jnp.mean(jnp.sum(diff * diff, -1)) / d["scale"] ** 2


@dataclass(frozen=True)
class NodeDistance:
    """``mean_i |x_i - target_i|^2 / L^2`` over ``nodes`` (a region; None: every node):
    chosen nodes to target positions ``target`` ``(n_selected, dim)``."""

    target: Any
    temperature: float
    nodes: str | None = None
    weight: float = 1.0

    def prepare(self, structure: Structure) -> PreparedTerm:
        nodes = _nodes(structure, self.nodes)
        target = np.asarray(self.target, dtype=float)
        if target.shape != (nodes.size, structure.mesh.dim):
            raise ConfigError("objective.target", f"{target.shape} target points for "
                              f"{nodes.size} nodes in {structure.mesh.dim}D")
        data = {"nodes": jnp.asarray(nodes), "target": jnp.asarray(target),
                "scale": _scale(structure.mesh.points)}
        return PreparedTerm("nodes", _node_distance, data, self.temperature, self.weight)


def _curve_distance(x, X, d):
    p = x[d["nodes"]]
    t = d["target"]
    to_target = _softmin(_point_segment_d2(p, t[:-1], t[1:]), d["softness"])
    to_curve = _softmin(_point_segment_d2(t, p[:-1], p[1:]), d["softness"])
    ends = jnp.sum((p[0] - t[0]) ** 2) + jnp.sum((p[-1] - t[-1]) ** 2)
    return (jnp.mean(to_target) + jnp.mean(to_curve) + d["ends"] * ends) / d["scale"] ** 2


@dataclass(frozen=True)
class CurveDistance:
    """A line of nodes (``line = (axis, value)``: the nodes at that reference coordinate, in
    order; e.g. a strip's centre line) against a target polyline ``target`` ``(m, dim)``,
    without correspondence: the mean soft-min squared distance of the nodes to the target's
    segments plus that of the target's points to the deformed line's segments, over ``L^2``.
    ``softness`` (length; default a tenth of the mean target segment) sets the soft-min.
    ``match_ends`` adds the squared distances of the line's first and last nodes to the
    target's ends: a correspondence-free distance alone lets a curve that rolls too far lay
    its end on the target's beginning (the chamfer distance's local minimum)."""

    target: Any
    temperature: float
    line: tuple[int, float]
    softness: float | None = None
    weight: float = 1.0
    match_ends: bool = False

    def prepare(self, structure: Structure) -> PreparedTerm:
        nodes = line_nodes(structure, int(self.line[0]), float(self.line[1]))
        target = np.asarray(self.target, dtype=float)
        if target.ndim != 2 or target.shape[1] != structure.mesh.dim or len(target) < 2:
            raise ConfigError("objective.target", f"a polyline of points in "
                              f"{structure.mesh.dim}D needs shape (m >= 2, "
                              f"{structure.mesh.dim}), got {target.shape}")
        soft = self.softness or 0.1 * float(np.mean(np.linalg.norm(np.diff(target, axis=0),
                                                                   axis=1)))
        data = {"nodes": jnp.asarray(nodes), "target": jnp.asarray(target),
                "softness": float(soft), "scale": _scale(structure.mesh.points),
                "ends": 1.0 if self.match_ends else 0.0}
        return PreparedTerm("curve", _curve_distance, data, self.temperature, self.weight)

    def max_distance(self, structure: Structure, x: np.ndarray) -> float:
        """The largest distance (length) of the line's deformed nodes to the target
        polyline: the check that the shape follows the target."""
        nodes = line_nodes(structure, int(self.line[0]), float(self.line[1]))
        t = jnp.asarray(np.asarray(self.target, dtype=float))
        d2 = _point_segment_d2(jnp.asarray(x[nodes]), t[:-1], t[1:])
        return float(np.sqrt(np.max(np.min(np.asarray(d2), axis=1))))


def spiral(curvature: tuple[float, float], length: float, start=(0.0, 0.0),
           heading_deg: float = 0.0, samples: int = 201) -> np.ndarray:
    """A planar curve ``(samples, 2)`` of arc length ``length`` whose curvature grows
    linearly from ``curvature[0]`` to ``curvature[1]`` (1/length; an Euler spiral), from
    ``start`` in the direction ``heading_deg``: ``theta(s) = theta0 + k0 s + (k1 - k0)
    s^2 / (2 L)``, integrated by the trapezoidal rule on a fine grid."""
    k0, k1 = (float(k) for k in curvature)
    fine = np.linspace(0.0, float(length), 20 * (int(samples) - 1) + 1)
    theta = np.radians(heading_deg) + k0 * fine + (k1 - k0) * fine**2 / (2.0 * length)
    ds = np.diff(fine)
    xy = np.zeros((fine.size, 2))
    xy[1:, 0] = np.cumsum(0.5 * (np.cos(theta[1:]) + np.cos(theta[:-1])) * ds)
    xy[1:, 1] = np.cumsum(0.5 * (np.sin(theta[1:]) + np.sin(theta[:-1])) * ds)
    return xy[::20] + np.asarray(start, dtype=float)


def _tip_position(x, X, d):
    diff = jnp.mean(x[d["nodes"]], axis=0) - d["target"]
    return jnp.sum(diff * diff) / d["scale"] ** 2


@dataclass(frozen=True)
class TipPosition:
    """``|mean position of nodes - target|^2 / L^2``: the tip (a node region) at a point."""

    nodes: str
    target: Any
    temperature: float
    weight: float = 1.0

    def prepare(self, structure: Structure) -> PreparedTerm:
        target = np.asarray(self.target, dtype=float)
        if target.shape != (structure.mesh.dim,):
            raise ConfigError("objective.target", f"a point needs {structure.mesh.dim} "
                              f"coordinates, got {target.shape}")
        data = {"nodes": jnp.asarray(structure.mesh.nodes_of(self.nodes)),
                "target": jnp.asarray(target), "scale": _scale(structure.mesh.points)}
        return PreparedTerm("tip_position", _tip_position, data, self.temperature,
                            self.weight)


# ------------------------------------------------------------------------ beam rotations
def beam_rotations(x, X, bottom, top, origin: int):
    """Rotations (rad, CCW positive) of the sections ``bottom[k] -> top[k]`` of a 2D beam,
    unwrapped along it from station ``origin`` (whose angle is taken in (-pi, pi]): the
    angles of :func:`hydrofold.analysis.shapes.section_rotations`, written with ``jnp`` so
    that they are differentiable (the increments between neighbouring sections replace
    ``numpy.unwrap``)."""
    cur = x[top] - x[bottom]
    ref = X[top] - X[bottom]

    def angle(a, b):  # signed angle from a to b, in (-pi, pi]
        return jnp.arctan2(a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0],
                           jnp.sum(a * b, -1))

    rel = angle(ref, cur)
    steps = angle(cur[:-1], cur[1:]) - angle(ref[:-1], ref[1:])
    theta = jnp.concatenate([jnp.zeros(1), jnp.cumsum(steps)])
    return theta - theta[origin] + rel[origin]


def _beam_stations(structure: Structure):
    geometry = structure.geometry
    if not isinstance(geometry, (BeamGeometry, HingedBeamGeometry)):
        raise ConfigError("objective", f"{type(geometry).__name__} has no beam sections; "
                          "this objective needs a beam (layered or hinged)")
    return _stations(structure.mesh.points, np.arange(structure.mesh.n_nodes), 0.0,
                     float(geometry.thickness))


def _interpolated(values, stations_x, at, index):
    """Linear interpolation of ``values`` over ``stations_x`` at ``at``, in the bracket
    ``index`` (fixed: the station below ``at``)."""
    x0, x1 = stations_x[index], stations_x[index + 1]
    t = (at - x0) / (x1 - x0)
    return values[index] + t * (values[index + 1] - values[index])


def _hinge_angles(x, X, d):
    """The hinge angles (deg) of a prepared hinged beam (``FoldAngles``' data)."""
    theta = jnp.degrees(beam_rotations(x, X, d["bottom"], d["top"], 0))
    xs = X[d["bottom"], 0]
    mids = 0.5 * (xs[d["edge_a"]] + xs[d["edge_b"]])
    rot = _interpolated(theta, xs, mids, d["bracket"])
    return rot[1:] - rot[:-1]


def _fold_angles(x, X, d):
    return jnp.mean((_hinge_angles(x, X, d) - d["target"]) ** 2)


def _fold_angles_window(x, X, d):
    """``w^2 (1 - exp(-e / w^2))`` of the mean squared error ``e``: ``e`` where it is small
    against ``w^2``, ``w^2`` where the hinges are far off, whatever how far."""
    w2 = d["window"] ** 2
    return w2 * -jnp.expm1(-_fold_angles(x, X, d) / w2)


def _softplus(v, s):
    """``s log(1 + exp(v / s))``: a smooth ``max(v, 0)`` (within ``s log 2``)."""
    return s * jnp.logaddexp(0.0, v / s)


def _fraction_short(x, X, d):
    """``fraction - f_k`` of the chosen hinges, ``f_k = angle_k / target_k`` the fraction of
    its fold hinge k has reached."""
    f = _hinge_angles(x, X, d)[d["hinges"]] / d["target"][d["hinges"]]
    return d["fraction"] - f


def _fraction_at(x, X, d):
    return jnp.mean(_fraction_short(x, X, d) ** 2)


def _fraction_by(x, X, d):
    return jnp.mean(_softplus(_fraction_short(x, X, d), d["softness"]) ** 2)


def _fraction_until(x, X, d):
    return jnp.mean(_softplus(-_fraction_short(x, X, d), d["softness"]) ** 2)


@dataclass(frozen=True)
class FoldAngles:
    """``e = mean_i (angle_i - target_i)^2`` (deg^2) of the hinge angles of a hinged beam
    (the rotation between neighbouring panels at their mid-points, as ``measure`` reports
    them); ``target`` one angle for all hinges or one per hinge. With a ``window`` ``w``
    (deg) the term is ``w^2 (1 - exp(-e / w^2))``: ``e`` for hinges well within ``w`` of
    their targets, ``w^2`` for hinges far off, so that a structure that folds wrong counts
    once, not by how wrong (the mean over a scatter sample is then a smooth count of the
    prints that miss, :mod:`hydrofold.design.robust`)."""

    target: Any
    temperature: float
    weight: float = 1.0
    window: float | None = None

    def prepare(self, structure: Structure) -> PreparedTerm:
        geometry = structure.geometry
        if not isinstance(geometry, HingedBeamGeometry):
            raise ConfigError("objective.type", "fold_angles needs a hinged beam "
                              "(hinged_beam, hinged_square)")
        x_st, bottom, top = _beam_stations(structure)
        hinges = geometry.hinges
        edges = [0.0] + [v for p, w, _ in hinges for v in (p - w / 2, p + w / 2)] + \
            [float(geometry.length)]
        tol = 1e-9 * float(geometry.length)

        def station(v):
            k = int(np.argmin(np.abs(x_st - v)))
            if abs(x_st[k] - v) > tol:
                raise ConfigError("objective", f"no beam station at x = {v:g}")
            return k
        edge_a = [station(edges[2 * k]) for k in range(len(hinges) + 1)]
        edge_b = [station(edges[2 * k + 1]) for k in range(len(hinges) + 1)]
        mids = 0.5 * (x_st[edge_a] + x_st[edge_b])
        bracket = np.clip(np.searchsorted(x_st, mids, side="right") - 1, 0, x_st.size - 2)
        target = np.broadcast_to(np.asarray(self.target, dtype=float), (len(hinges),))
        data = {"bottom": jnp.asarray(bottom), "top": jnp.asarray(top),
                "edge_a": jnp.asarray(edge_a), "edge_b": jnp.asarray(edge_b),
                "bracket": jnp.asarray(bracket), "target": jnp.asarray(target)}
        if self.window is None:
            return PreparedTerm("fold_angles", _fold_angles, data, self.temperature,
                                self.weight)
        if not self.window > 0:
            raise ConfigError("objective.window", f"{self.window!r} is outside the allowed "
                              "range: > 0 (deg)")
        data["window"] = float(self.window)
        return PreparedTerm("fold_angles", _fold_angles_window, data, self.temperature,
                            self.weight)

    @staticmethod
    def angles(prepared: PreparedTerm, x: np.ndarray, X: np.ndarray) -> np.ndarray:
        """The hinge angles (deg) the prepared term sees at ``x``."""
        d = prepared.data
        theta = np.degrees(np.asarray(beam_rotations(jnp.asarray(x), jnp.asarray(X),
                                                     d["bottom"], d["top"], 0)))
        xs = X[np.asarray(d["bottom"]), 0]
        mids = 0.5 * (xs[np.asarray(d["edge_a"])] + xs[np.asarray(d["edge_b"])])
        rot = np.asarray(_interpolated(theta, xs, mids, np.asarray(d["bracket"])))
        return np.diff(rot)


#: the modes of :class:`FoldFraction` and their functions (one compiled function each: the
#: mode is not data)
FRACTION_MODES = {"at": _fraction_at, "by": _fraction_by, "until": _fraction_until}


@dataclass(frozen=True)
class FoldFraction:
    """How far the chosen hinges of a hinged beam have folded at a state, as fractions of
    their target angle: ``f_k = angle_k / target_k``; with ``mode``

    - ``"at"``: ``mean_k (f_k - fraction)^2`` (hinge k at ``fraction`` of its fold then);
    - ``"by"``: ``mean_k softplus(fraction - f_k)^2``: at least ``fraction`` reached (a
      smooth one-sided square, ``softplus(v) = s log(1 + e^(v/s))`` with ``s`` the
      ``softness``, a fraction, default 0.02: about zero once reached, quadratic in the
      shortfall);
    - ``"until"``: ``mean_k softplus(f_k - fraction)^2``: not beyond ``fraction`` yet (an
      order: this hinge waits).

    ``temperature`` is the key of the state the term reads (on a time schedule, the time:
    :class:`hydrofold.design.KineticDesignProblem`); ``hinges`` indices along the beam from
    the clamp (default all); ``target`` (deg) one for all hinges or one per hinge."""

    fraction: float
    temperature: float
    hinges: tuple[int, ...] | None = None
    target: Any = 90.0
    mode: str = "at"
    softness: float = 0.02
    weight: float = 1.0

    def prepare(self, structure: Structure) -> PreparedTerm:
        base = FoldAngles(self.target, self.temperature).prepare(structure)
        n = int(base.data["target"].shape[0])
        hinges = tuple(range(n)) if self.hinges is None else tuple(int(k) for k in self.hinges)
        if not hinges or any(not 0 <= k < n for k in hinges):
            raise ConfigError("objective.hinges", f"hinge indices lie in 0 ... {n - 1}, got "
                              f"{list(hinges)}")
        if self.mode not in FRACTION_MODES:
            raise ConfigError("objective.mode", f"{self.mode!r} is not one of "
                              f"{', '.join(FRACTION_MODES)}")
        if not np.all(np.abs(np.asarray(base.data["target"])) > 0.0):
            raise ConfigError("objective.target", "a fold fraction needs nonzero targets")
        data = {**base.data, "hinges": jnp.asarray(hinges), "fraction": float(self.fraction),
                "softness": float(self.softness)}
        return PreparedTerm("fold_fraction", FRACTION_MODES[self.mode], data,
                            self.temperature, self.weight)


def _tip_rotation(x, X, d):
    theta = jnp.degrees(beam_rotations(x, X, d["bottom"], d["top"], d["origin"]))
    return (d["sign"] * theta[d["tip"]] - d["target"]) ** 2


@dataclass(frozen=True)
class TipRotation:
    """``(rotation of the free end - target)^2`` (deg^2) of a beam clamped at ``left`` or
    ``right`` (the end rotation of ``measure``)."""

    target: float
    temperature: float
    weight: float = 1.0

    def prepare(self, structure: Structure) -> PreparedTerm:
        geometry = structure.geometry
        clamp = geometry.clamp if isinstance(geometry, BeamGeometry) else None
        if clamp not in ("left", "right"):
            raise ConfigError("objective.type", "tip_rotation needs a beam clamped at "
                              "'left' or 'right'")
        x_st, bottom, top = _beam_stations(structure)
        last = x_st.size - 1
        origin, tip, sign = (0, last, 1.0) if clamp == "left" else (last, 0, -1.0)
        data = {"bottom": jnp.asarray(bottom), "top": jnp.asarray(top), "origin": origin,
                "tip": tip, "sign": sign, "target": float(self.target)}
        return PreparedTerm("tip_rotation", _tip_rotation, data, self.temperature,
                            self.weight)


def _closure_gap(x, X, d):
    d2 = _point_segment_d2(x[d["end"]], x[d["seg_a"]], x[d["seg_b"]])
    gap2 = _softmin(d2.reshape(-1), d["softness"])
    return gap2 / d["side"] ** 2


@dataclass(frozen=True)
class ClosureGap:
    """``(gap / side)^2`` of a hinged beam with a clamped portion: the soft-min distance of
    its free end face to the clamped portion's boundary (the ``end_gap`` of ``measure``),
    ``softness`` a length (default 1e-3 of the side)."""

    temperature: float
    weight: float = 1.0
    softness: float | None = None

    def prepare(self, structure: Structure) -> PreparedTerm:
        geometry = structure.geometry
        if not isinstance(geometry, HingedBeamGeometry) or geometry.clamp_portion is None:
            raise ConfigError("objective.type", "closure_gap needs a hinged beam with a "
                              "clamped portion (hinged_square)")
        mesh = structure.mesh
        length = float(geometry.length)
        end = np.flatnonzero(np.abs(mesh.points[:, 0] - length) < 1e-9 * length)
        segs = _region_boundary_segments(mesh, "clamped")
        positions = [p for p, _, _ in geometry.hinges]
        side = float(np.mean(np.diff(positions))) if len(positions) > 1 else length
        data = {"end": jnp.asarray(end), "seg_a": jnp.asarray(segs[:, 0]),
                "seg_b": jnp.asarray(segs[:, 1]), "side": side,
                "softness": float(self.softness or 1e-3 * side)}
        return PreparedTerm("closure_gap", _closure_gap, data, self.temperature, self.weight)


ObjectiveTerm = Union[NodeDistance, CurveDistance, TipPosition, TipRotation, FoldAngles,
                      ClosureGap, FoldFraction]
