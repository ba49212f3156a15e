"""The IPC contact term: barrier energy, gradient, PSD Hessian and CCD step in dof space.

Energy (Li et al. 2020, "Incremental Potential Contact"; ipctk 1.6 conventions)::

    E_c(u) = kappa * sum_{pairs k with d_k < dhat} b(d_k^2, dhat^2)
             + kappa * sum_{surface vertices v with s_v < dhat} b(s_v^2, dhat^2)   (floor)
    b(x, D) = -(x - D)^2 ln(x / D)

``d_k`` is the distance of a point-edge pair (2D) or point-triangle / edge-edge pair (3D) of
the piecewise-linear boundary at the current positions ``x = X + u``; primitives that share a
node are excluded (ipctk). ``s_v`` is the signed distance of a surface vertex to the optional
rigid floor. Units: kappa * length^4 must be an energy (kT/v * length^dim), so kappa carries
kT/v / length^(4 - dim). The energy is C2, zero beyond ``dhat`` and infinite at contact.

Within one Newton solve the term is a fixed function of ``u``. Only :meth:`ContactTerm.
begin_solve` (called by the driver before every solve) may change the barrier stiffness.

The term answers the energy-term protocol of the total potential
(:mod:`hydrofold.solvers.potential`): ``value``, ``gradient``, ``hessian`` (exact or PSD
projected, over the free dofs), ``max_step`` (the CCD bound) and ``begin_solve``. It does not
depend on the load (temperature, load factor), which its methods accept and ignore.
"""

from __future__ import annotations

import logging

import ipctk
import numpy as np
import scipy.sparse as sp

from ..errors import ConvergenceError
from ..model import LoadState
from .floor import (FloorPlane, _barrier_derivatives, floor_gradient, floor_hessian_blocks,
                    floor_max_step, floor_min_distance, floor_value)
from .surface import ContactSurface

log = logging.getLogger(__name__)

#: Threads of ipctk's collision build and CCD. With more than one its parallel reductions sum
#: in a varying order: the same solve gave different iterates from run to run (a path through
#: a contact event could converge in one run and stall in the next), so contact paths are
#: reproducible only with one thread. The term costs a few percent of an iteration
#: (docs/contact.md), so nothing measurable is lost.
IPC_THREADS = 1


class ContactTerm:
    """IPC barrier self-contact (and optional floor) as an energy term of the total potential.

    Parameters
    ----------
    points : ``(n_nodes, dim)`` reference coordinates of the full mesh.
    surface : the linear contact primitives (full-mesh node numbers).
    dhat : barrier activation distance (length).
    ccd_tolerance, ccd_max_iterations : tight-inclusion CCD settings.
    ccd_method : "tight_inclusion" (``ipctk.TightInclusionCCD(ccd_tolerance,
        ccd_max_iterations)``) or "additive" (``ipctk.AdditiveCCD()``: about 50x faster on
        nearly parallel sheets, slightly more conservative steps).
    stiffness : fixed barrier stiffness kappa, or None for the adaptive choice (see
        :meth:`begin_solve`).
    floor : optional rigid plane.
    stiffness_scale : the elastic stiffness of the surface nodes the adaptive kappa is
        matched to (:meth:`_minimum_stiffness`): an estimate of the mean diagonal entry of
        the elastic stiffness matrix (kT/v length^(dim-2)); only used when ``stiffness`` is
        None.
    free_dofs : ``(n_free,)`` unconstrained dofs.

    Attributes
    ----------
    name : ``"contact"`` (its name among the energy terms).
    stiffness : the kappa in use.
    max_stiffness : upper bound of the adaptive kappa (100 times its starting value).
    """

    name = "contact"

    def __init__(self, points: np.ndarray, surface: ContactSurface, dhat: float,
                 ccd_tolerance: float, ccd_max_iterations: int,
                 stiffness: float | None = None, floor: FloorPlane | None = None,
                 stiffness_scale: float = 1.0, free_dofs: np.ndarray | None = None,
                 ccd_method: str = "tight_inclusion"):
        if ipctk.get_num_threads() != IPC_THREADS:
            ipctk.set_num_threads(IPC_THREADS)
        self.points = np.ascontiguousarray(points, dtype=float)
        self.surface = surface
        self.dim = surface.dim
        self.n_dofs = self.points.size
        self.dhat = float(dhat)
        self.floor = floor
        self.fixed_stiffness = stiffness is not None
        self.stiffness_scale = float(stiffness_scale)
        self.free_dofs = (np.arange(self.n_dofs) if free_dofs is None
                          else np.asarray(free_dofs, dtype=np.int64))
        self.mesh = ipctk.CollisionMesh.build_from_full_mesh(
            self.points, surface.edges, surface.faces if self.dim == 3 else
            np.zeros((0, 3), dtype=np.int32))
        # collision vertex -> full node, and collision dof -> full dof (node-major)
        self.vertex_nodes = np.array([self.mesh.to_full_vertex_id(i)
                                      for i in range(self.mesh.num_vertices)], dtype=np.int64)
        self.vertex_dofs = (self.vertex_nodes[:, None] * self.dim
                            + np.arange(self.dim)).ravel()
        self.ccd = (ipctk.AdditiveCCD() if ccd_method == "additive" else
                    ipctk.TightInclusionCCD(float(ccd_tolerance), int(ccd_max_iterations)))
        self.potential = ipctk.BarrierPotential(self.dhat, 1.0)  # kappa applied here
        self.bbox_diagonal = float(ipctk.world_bbox_diagonal_length(self.rest_vertices))
        self.stiffness = float(stiffness) if stiffness is not None else self._minimum_stiffness()
        self.max_stiffness = 100.0 * self.stiffness if stiffness is None else self.stiffness
        self._previous_min_distance: float | None = None
        self._cache_u: np.ndarray | None = None
        self._cache: tuple | None = None

    # ------------------------------------------------------------------ geometry
    @property
    def rest_vertices(self) -> np.ndarray:
        """``(n_vertices, dim)`` reference positions of the collision vertices."""
        return self.points[self.vertex_nodes]

    def vertices(self, u: np.ndarray) -> np.ndarray:
        """``(n_vertices, dim)`` current positions ``X + u`` of the collision vertices from
        the full dof vector ``u`` ``(n_dofs,)``."""
        return self.rest_vertices + np.asarray(u).reshape(-1, self.dim)[self.vertex_nodes]

    def _state(self, u: np.ndarray):
        """(vertices, collisions within dhat) at ``u``; cached for the last ``u``."""
        if self._cache_u is not None and np.array_equal(u, self._cache_u):
            return self._cache
        V = self.vertices(u)
        collisions = ipctk.NormalCollisions()
        collisions.build(self.mesh, V, self.dhat)
        self._cache_u = np.array(u, dtype=float, copy=True)
        self._cache = (V, collisions)
        return self._cache

    def n_active(self, u: np.ndarray) -> int:
        """Number of active barrier pairs (within dhat), floor vertices included."""
        V, collisions = self._state(u)
        n = len(collisions)
        if self.floor is not None:
            s = self.floor.signed_distance(V)
            n += int(np.sum(s < self.dhat))
        return n

    def min_distance(self, u: np.ndarray, within: float | None = None) -> float:
        """Smallest distance (length) between non-adjacent primitives and to the floor at
        ``u``, among pairs closer than ``within`` (default dhat); ``inf`` if none."""
        V = self.vertices(u)
        collisions = ipctk.NormalCollisions()
        collisions.build(self.mesh, V, self.dhat if within is None else float(within))
        d = np.sqrt(collisions.compute_minimum_distance(self.mesh, V)) if len(collisions) \
            else np.inf
        if self.floor is not None:
            d = min(d, floor_min_distance(self.floor, V))
        return float(d)

    def has_intersections(self, u: np.ndarray) -> bool:
        """Whether the surface intersects itself (or the floor) at ``u``."""
        V = self.vertices(u)
        if self.floor is not None and floor_min_distance(self.floor, V) <= 0.0:
            return True
        return bool(ipctk.has_intersections(self.mesh, V))

    # ------------------------------------------------------------- the protocol
    def value(self, u: np.ndarray, load: LoadState | None = None) -> float:
        """Barrier energy at ``u`` ``(n_dofs,)`` (kT/v length^dim); see the module docstring."""
        V, collisions = self._state(u)
        e = 0.0
        if self.floor is not None:
            e = floor_value(self.floor, V, self.dhat, self.stiffness)
            if not np.isfinite(e):
                return np.inf
        if len(collisions):
            e += self.stiffness * float(self.potential(collisions, self.mesh, V))
        return e

    def gradient(self, u: np.ndarray, load: LoadState | None = None) -> np.ndarray:
        """Gradient ``(n_dofs,)`` of :meth:`value` (node-major dofs)."""
        return self._gradient(u, self.stiffness)

    def _gradient(self, u: np.ndarray, kappa: float) -> np.ndarray:
        V, collisions = self._state(u)
        g = np.zeros(V.shape)
        if len(collisions):
            g += np.asarray(self.potential.gradient(collisions, self.mesh, V)).reshape(V.shape)
        if self.floor is not None:
            g += floor_gradient(self.floor, V, self.dhat, 1.0)
        out = np.zeros(self.n_dofs)
        out[self.vertex_dofs] = kappa * g.ravel()
        return out

    def hessian(self, u: np.ndarray, load: LoadState | None = None, projected: bool = False,
                storage: str = "upper") -> sp.csr_matrix | None:
        """The Hessian of :meth:`value` over the free dofs in CSR ``storage`` ("upper": its
        upper triangle; "full"), exact or (``projected``) PSD projected pair by pair; None
        while no pair is active. The exact Hessian is what Newton needs near convergence:
        with only the projection a sliding contact converges linearly."""
        H = self.barrier_hessian(u, project=projected)
        if not H.nnz:
            return None
        f = self.free_dofs
        H = sp.csr_matrix(H)[f][:, f]
        return sp.triu(H, format="csr") if storage == "upper" else H

    def barrier_hessian(self, u: np.ndarray, project: bool = True) -> sp.csr_matrix:
        """Hessian ``(n_dofs, n_dofs)`` of :meth:`value` over all dofs; ``project`` clamps
        the negative eigenvalues of every pair's local Hessian to zero
        (``ipctk.PSDProjectionMethod.CLAMP``), so the matrix is positive semi-definite."""
        V, collisions = self._state(u)
        n = self.n_dofs
        rows, cols, vals = [], [], []
        if len(collisions):
            method = ipctk.PSDProjectionMethod.CLAMP if project else \
                ipctk.PSDProjectionMethod.NONE
            H = self.potential.hessian(collisions, self.mesh, V, project_hessian_to_psd=method)
            H = sp.coo_matrix(H)
            rows.append(self.vertex_dofs[H.row])
            cols.append(self.vertex_dofs[H.col])
            vals.append(H.data)
        if self.floor is not None:
            active, blocks = floor_hessian_blocks(self.floor, V, self.dhat, 1.0, project)
            if active.size:
                d = self.vertex_dofs.reshape(-1, self.dim)[active]  # (n_active, dim)
                rows.append(np.repeat(d, self.dim, axis=1).ravel())
                cols.append(np.tile(d, (1, self.dim)).ravel())
                vals.append(blocks.ravel())
        if not rows:
            return sp.csr_matrix((n, n))
        return sp.csr_matrix((self.stiffness * np.concatenate(vals),
                              (np.concatenate(rows), np.concatenate(cols))), shape=(n, n))

    def max_step(self, u: np.ndarray, du: np.ndarray) -> float:
        """Largest fraction in [0, 1] of the straight move ``u -> u + du`` that keeps the
        surface intersection free: the CCD of ``ccd_method`` (ipctk's 0.8 conservative
        rescaling) combined with the analytic floor step."""
        V0 = self.vertices(u)
        V1 = self.vertices(np.asarray(u) + np.asarray(du))
        alpha = float(ipctk.compute_collision_free_stepsize(
            self.mesh, V0, V1, 0.0, None, self.ccd))
        if self.floor is not None:
            alpha = min(alpha, floor_max_step(self.floor, V0, V1))
        return alpha

    def smooth(self, u: np.ndarray) -> bool:
        """Whether no pair (or floor vertex) is within the barrier's reach ``dhat`` at ``u``
        ``(n_dofs,)``: with one, the energy is only piecewise smooth (the point-edge and
        edge-edge distances of ipctk change their formula where the closest point crosses a
        vertex of the linear surface), and a sliding contact crosses such a kink at every
        surface vertex it passes."""
        return self.n_active(u) == 0

    # ------------------------------------------------------- adaptive stiffness
    def _minimum_stiffness(self) -> float:
        """The starting adaptive kappa: the barrier's stiffness halfway into its zone equals
        the elastic stiffness of the surface nodes,
        ``kappa g''(dhat / 2) = stiffness_scale`` with ``g(d) = b(d^2, dhat^2)``.

        Why (docs/contact.md, "Contact events"): a contact then settles well inside the
        barrier zone, where the barrier's curvature is smooth on the scale of a Newton step.
        ipctk's rule (the minimum stiffness of IPC, built for dynamics with
        ``min_barrier_stiffness_scale = 1e11``) was 58 times stiffer on the free strip of
        length 30: its contact sat at 0.987 dhat, a wall at dhat whose curvature vanishes
        there, and the snap past the ends' corners took 126 Newton iterations (62 with this
        rule); the clamped strip of docs/runfiles.md (kappa 4640 instead of 46.4) stalled
        where its tip reaches the root."""
        _, _, d2g = _barrier_derivatives(np.array([0.5 * self.dhat]), self.dhat)
        return self.stiffness_scale / float(d2g[0])

    def begin_solve(self, u: np.ndarray, load: LoadState | None, force) -> None:
        """Called once before every Newton solve, at its starting state ``u`` ``(n_dofs,)``;
        ``force()`` (the gradient of the rest of the potential there) is not needed: the
        stiffness does not balance forces.

        1. Refuses a start whose surfaces intersect (a predictor that overshot through a
           contact): ConvergenceError, so that the continuation
           tries its next guess or cuts the step.
        2. With an adaptive stiffness: kappa starts at :meth:`_minimum_stiffness` and
           ``ipctk.update_barrier_stiffness`` doubles it (up to 100 times that) when the
           minimum distance was and still is below ``1e-9`` of the bounding-box diagonal
           and keeps shrinking.

        ipctk's balance of the elastic and barrier forces on the first solve
        (``initial_barrier_stiffness``) is not used: it made kappa depend on where a path
        was started, so a run resumed in contact went on with another kappa than the
        uninterrupted one; and at a contact that has just appeared (``d ~ dhat``, where the
        barrier gradient vanishes) it clamps kappa at its maximum.
        """
        if self.has_intersections(u):
            raise ConvergenceError("the starting state of the solve has surfaces passing "
                                   "through each other (predictor overshoot)")
        if self.fixed_stiffness:
            return
        d_min = self.min_distance(u)
        d2 = d_min * d_min if np.isfinite(d_min) else np.inf
        old = self.stiffness
        if self._previous_min_distance is not None and np.isfinite(d2):
            self.stiffness = float(ipctk.update_barrier_stiffness(
                self._previous_min_distance, d2, self.max_stiffness, self.stiffness,
                self.bbox_diagonal))
        self._previous_min_distance = d2 if np.isfinite(d2) else None
        if self.stiffness != old:
            log.debug("barrier stiffness %.4g -> %.4g (min distance %.3g)", old,
                      self.stiffness, d_min)
