"""The mixed (u, mu) element of the swelling gel: the incremental functional of one
backward-Euler step of solvent diffusion coupled with large deformation, over the gel cells.

Fields: the displacement ``u`` on every node, with the cell's own interpolation (quadratic on
quad9, triangle6, hexahedron27, tetra10), and the solvent's chemical potential ``mu`` (kT) on the
corner nodes of the gel cells, interpolated with the linear element of the same shape (quad,
triangle, hexahedron, tetra): quadratic u with linear mu, the Taylor-Hood-like pair that is
LBB stable (Bouklas, Landis & Huang, JMPS 2015). On a mesh of linear cells the two share one
interpolation (equal order), which shows spurious early-time oscillations of mu near immersed
surfaces; it is allowed for that comparison. Passive polymers carry no mu: mu lives only on
the corner nodes of gel cells, so a gel-polymer interface carries zero flux by the weak form.

At each quadrature point of a gel cell the variables are ``z = (F, mu, Grad mu)`` (``dim^2 + 1
+ dim`` numbers) and the density is :func:`hydrofold.materials.solvent_transport.step_density`. Its
gradient and Hessian in ``z`` come from JAX; the element residual ``sum_q B^T dpi/dz dV`` and
tangent ``sum_q B^T d2pi/dz2 B dV`` are contracted by XLA (einsum over all cells at once) and
scattered into CSR through a map computed once (:func:`hydrofold.assembly.sparse.build_pattern`
over the monolithic numbering: displacement dofs, then mu nodes).

Boundaries (:class:`SolventBoundary`): immersed facets hold mu at the bath's value (Dirichlet);
all other gel facets are sealed (zero flux, natural).

Gels of different bath mu (two ``lambda0``, or a ``lambda0`` per cell: each gel's ``mu`` is
the one at which its own reference is stress free). mu is one continuous field, on the scale
of the first gel cell's bath (:attr:`MixedGel.reference_mu`); each cell's energy takes the
field plus its own bath's offset, ``mu_cell = mu + (mu_bath,cell - reference_mu)``, and the
immersed nodes hold the field at the reference (plus the schedule's shift), so every gel's
immersed surface is at its own bath's mu. A node shared by gels of different bath mu needs
no rule of its own: the solvent crossing it sees one potential (the chemical potential is
continuous across an interface, the condition of diffusion between two phases in contact),
and the offset is a constant of each material (an affinity for the solvent: it adds
``-s offset (v C)`` to the energy, which the step's functional shifts by a constant). At rest
the field is uniform and every gel is at its own bath's mu: the equilibrium solver's state.
Reporting (:meth:`MixedGel.nodal_mu`): a shared corner node shows the field plus the mean of
its gels' offsets, weighted by the volume each brings. With one bath mu for all gels the
offset is zero and the field is the mu itself.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from functools import lru_cache, partial
from typing import Callable

import numpy as np
import scipy.sparse as sp
from scipy.sparse.csgraph import connected_components

from .._jax import jax, jnp
from ..errors import ConfigError
from ..fem.elements import LINEAR_OF, get_element
from ..materials.base import broadcast_parameters
from ..materials.gel import PNIPAMGel, gel_admissible, gel_energy
from ..materials.solvent_transport import entropic_scale, mobility, solvent_content, step_density
from ..mesh.mesh import Mesh, boundary_facets
from ..model import Model
from .elastic import padded_size
from .qp import embed
from .sensitivity import det_inverse
from .sparse import SparsePattern, build_pattern

log = logging.getLogger(__name__)

__all__ = ["MixedGel", "SolventAtStepStart", "SolventBoundary", "kinetic_regions"]


@dataclass(frozen=True)
class SolventBoundary:
    """Which free surfaces of the gel touch the bath.

    immersed : regions (facet, node or cell regions of the mesh) whose free gel facets are
        immersed (mu = the bath's); None: every free gel facet (the default).
    sealed : regions whose free gel facets are sealed (zero flux), taken out of the immersed.

    A free gel facet is a facet of a gel cell on the mesh boundary; facets between gel and a
    passive polymer are internal and carry no flux. A region that is not a facet region
    selects the facets whose corner nodes all belong to it.
    """

    immersed: tuple[str, ...] | None = None
    sealed: tuple[str, ...] = ()

    def __post_init__(self):
        if self.immersed is not None:
            object.__setattr__(self, "immersed", tuple(self.immersed))
        object.__setattr__(self, "sealed", tuple(self.sealed))


@dataclass(frozen=True, eq=False)
class SolventAtStepStart:
    """The state at the start of a step that the step's functional needs: the solvent content
    ``content`` ``(n_cells_padded, n_qp)`` and the mobility ``mobility``
    ``(n_cells_padded, n_qp, dim, dim)`` at every quadrature point of the gel cells."""

    content: jnp.ndarray
    mobility: jnp.ndarray


@dataclass(frozen=True)
class MixedKernels:
    """The jitted kernels of the mixed (u, mu) gel element (:func:`_kernels`): the step's
    energy per cell, its residual and packed tangent, the solvent state at the start of a
    step and the solvent content; a plain value, not a JAX pytree, so that it is never
    traced."""

    energy: Callable
    assemble: Callable
    start: Callable
    content: Callable


def kinetic_regions(model: Model) -> list[str]:
    """The regions of ``model`` whose material is a PNIPAM gel (they carry mu)."""
    return [r for r, m in model.materials.items() if isinstance(m, PNIPAMGel)]


def _facet_selection(mesh: Mesh, facets: np.ndarray, names, field: str) -> np.ndarray:
    """Mask over ``facets`` ``(n, 2)`` of those in the regions ``names``."""
    n_fc = mesh.element.dim if mesh.element.shape == "simplex" else 2 ** (mesh.dim - 1)
    corners = mesh.facet_nodes(facets)[:, :n_fc]
    mask = np.zeros(len(facets), bool)
    for name in names:
        if name in mesh.facet_regions:
            region = mesh.facet_regions[name]
            keys = set(map(tuple, np.asarray(region).tolist()))
            mask |= np.array([tuple(f) in keys for f in facets.tolist()], bool)
        else:
            try:
                nodes = mesh.nodes_of(name)
            except ConfigError as exc:
                raise ConfigError(field, exc.message) from None
            mask |= np.all(np.isin(corners, nodes), axis=1)
    return mask


def _point_functions(dim: int, gel_w):
    """(density, state) at one quadrature point: the step's functional ``pi(z, T, p, C_n,
    M_n, dt)`` of ``z = (F, mu, Grad mu)``, and the (content, mobility) at the in-plane
    deformation gradient ``Fq`` (what a step takes from the state at its start)."""
    d2 = dim * dim

    def density(z, T, p, content_n, mobility_n, dt):
        F = embed(z[:d2].reshape(dim, dim), dim)
        return step_density(F, z[d2], z[d2 + 1:], T, p, content_n, mobility_n, dt, gel_w)

    def state(Fq, p, diffusivity):
        F = embed(Fq, dim)
        T = p["t_ref"]  # the content does not depend on T (T_ref: s = 1 exactly)
        return (solvent_content(F, T, p, gel_w),
                mobility(F, T, p, diffusivity, dim, gel_w))

    return density, state


@lru_cache(maxsize=None)
def _kernels(dim: int, gel_w=gel_energy):
    """Jitted functions of the mixed element in ``dim`` dimensions with the gel energy
    ``gel_w`` (one per chi law; shared by every mesh)."""
    d2 = dim * dim
    density, state = _point_functions(dim, gel_w)

    def ok(z, T, p):
        return gel_admissible(embed(z[:d2].reshape(dim, dim), dim), T, p)

    def cells(f, per_qp_axes, per_cell_axes):
        return jax.vmap(jax.vmap(f, in_axes=per_qp_axes), in_axes=per_cell_axes)

    qp_axes = (0, None, None, 0, 0, None)
    cell_axes = (0, None, 0, 0, 0, None)
    v_density = cells(density, qp_axes, cell_axes)
    v_grad = cells(jax.grad(density), qp_axes, cell_axes)
    v_hess = cells(jax.hessian(density), qp_axes, cell_axes)
    v_ok = cells(ok, (0, None, None), (0, None, 0))
    v_state = cells(state, (0, None, None), (0, 0, 0))
    v_content = cells(lambda Fq, p: state(Fq, p, 1.0)[0], (0, None), (0, 0))

    def variables(u_e, mu_e, dN, Bm):
        """z at every quadrature point ``(c, q, d2 + 1 + dim)``."""
        F = jnp.eye(dim) + jnp.einsum("cai,cqaJ->cqiJ", u_e, dN)
        y = jnp.einsum("cqyb,cb->cqy", Bm, mu_e)
        return jnp.concatenate([F.reshape(F.shape[:2] + (d2,)), y], axis=-1)

    @jax.jit
    def energy(u_e, mu_e, dN, Bm, dV, T, p, content_n, mobility_n, dt):
        z = variables(u_e, mu_e, dN, Bm)
        good = v_ok(z, T, p)
        w = jnp.where(good, v_density(z, T, p, content_n, mobility_n, dt), 0.0)
        return jnp.sum(w * dV, axis=1), jnp.all(good, axis=1)

    @partial(jax.jit, static_argnames="project")
    def assemble(u_e, mu_e, dN, Bm, dV, T, p, content_n, mobility_n, dt, project):
        z = variables(u_e, mu_e, dN, Bm)
        G = v_grad(z, T, p, content_n, mobility_n, dt) * dV[..., None]
        H = v_hess(z, T, p, content_n, mobility_n, dt)
        c, q, npe = dN.shape[:3]
        HFF = H[..., :d2, :d2]
        if project:  # the displacement block made positive semi-definite per point
            w, V = jnp.linalg.eigh(0.5 * (HFF + jnp.swapaxes(HFF, -1, -2)))
            HFF = jnp.einsum("cqij,cqj,cqkj->cqik", V, jnp.maximum(w, 0.0), V)
        HFF = (HFF * dV[..., None, None]).reshape(c, q, dim, dim, dim, dim)
        HFm = (H[..., :d2, d2:] * dV[..., None, None]).reshape(c, q, dim, dim, 1 + dim)
        Hmm = H[..., d2:, d2:] * dV[..., None, None]
        r_u = jnp.einsum("cqiJ,cqaJ->cai", G[..., :d2].reshape(c, q, dim, dim), dN)
        r_m = jnp.einsum("cqy,cqyb->cb", G[..., d2:], Bm)
        Kuu = jnp.einsum("cqaJ,cqiJkL,cqbL->caibk", dN, HFF, dN).reshape(c, npe * dim,
                                                                           npe * dim)
        Kum = jnp.einsum("cqaJ,cqiJy,cqyb->caib", dN, HFm, Bm).reshape(c, npe * dim, -1)
        Kmm = jnp.einsum("cqyb,cqyz,cqzd->cbd", Bm, Hmm, Bm)
        K = jnp.concatenate([jnp.concatenate([Kuu, Kum], axis=2),
                             jnp.concatenate([jnp.swapaxes(Kum, 1, 2), Kmm], axis=2)], axis=1)
        rows, cols = np.triu_indices(K.shape[1])  # the pairs of the scatter map
        return jnp.concatenate([r_u.reshape(c, -1), r_m], axis=1), K[:, rows, cols]

    @jax.jit
    def start(u_e, dN, p, diffusivity):
        F = jnp.eye(dim) + jnp.einsum("cai,cqaJ->cqiJ", u_e, dN)
        return v_state(F, p, diffusivity)

    @jax.jit
    def content(u_e, dN, p):
        F = jnp.eye(dim) + jnp.einsum("cai,cqaJ->cqiJ", u_e, dN)
        return v_content(F, p)

    return MixedKernels(energy, assemble, start, content)


def _step_work(dim: int, gel_w):
    """``work(u_e, mu_e, lu_e, lmu_e, un_e, dN, Bm, dV, T, p, diffusivity, dt)``: the work
    ``lambda . r_e`` of one cell's residual of one step, ``sum_q dV dpi/dz . dz(lambda)`` (z
    is affine in (u, mu), so ``dz(lambda)`` is z of the adjoint without the identity), with
    the start's content and mobility computed inside from ``un_e``."""
    d2 = dim * dim
    density, state = _point_functions(dim, gel_w)
    at_points = jax.vmap(jax.grad(density), in_axes=(0, None, None, 0, 0, None))
    states = jax.vmap(state, in_axes=(0, None, None))

    def work(u_e, mu_e, lu_e, lmu_e, un_e, dN, Bm, dV, T, p, diffusivity, dt):
        q = dN.shape[0]
        F = jnp.eye(dim) + jnp.einsum("ai,qaJ->qiJ", u_e, dN)
        z = jnp.concatenate([F.reshape(q, d2), jnp.einsum("qyb,b->qy", Bm, mu_e)], axis=-1)
        dz = jnp.concatenate([jnp.einsum("ai,qaJ->qiJ", lu_e, dN).reshape(q, d2),
                              jnp.einsum("qyb,b->qy", Bm, lmu_e)], axis=-1)
        content_n, mobility_n = states(jnp.eye(dim) + jnp.einsum("ai,qaJ->qiJ", un_e, dN),
                                       p, diffusivity)
        G = at_points(z, T, p, content_n, mobility_n, dt)
        return jnp.sum(dV * jnp.sum(G * dz, axis=-1))

    return work


@lru_cache(maxsize=None)
def _work_kernel(dim: int, gel_w=gel_energy):
    """Per cell, the gradient of the residual's work ``lambda . r_e`` of one step
    (:func:`_step_work`) with respect to (the cell's mu at its corners, its displacements at
    the step's start, its parameters, its diffusivity); vmapped over cells and jitted: what
    the kinetic adjoint (:mod:`hydrofold.solvers.kinetics_adjoint`) needs."""
    grad = jax.grad(_step_work(dim, gel_w), argnums=(1, 4, 9, 10))
    return jax.jit(jax.vmap(grad, in_axes=(0, 0, 0, 0, 0, 0, 0, 0, None, 0, 0, None)))


@lru_cache(maxsize=None)
def _coordinate_work_kernel(dim: int, gel_w=gel_energy):
    """Per cell, the gradient of the step's residual work (:func:`_step_work`) with respect
    to the cell's reference coordinates ``Xe`` ``(npe, dim)``: the u element's Jacobian
    ``dX/dxi`` gives ``dN/dX`` of both interpolations (the linear mu element shares the
    cell's geometry) and ``dV = det(dX/dxi) w_q``, so every X dependence of a step's
    residual, the start's content and mobility included, moves with ``Xe``. Vmapped over
    cells and jitted; for designs that move the mesh along a kinetic path."""
    work = _step_work(dim, gel_w)

    def moved(Xe, u_e, mu_e, lu_e, lmu_e, un_e, dN_ref, Nm, dNm_ref, w, T, p, diffusivity,
              dt):
        det, inv = det_inverse(jnp.einsum("ai,qaj->qij", Xe, dN_ref))
        dN = jnp.einsum("qaj,qji->qai", dN_ref, inv)
        dNm = jnp.einsum("qaj,qji->qai", dNm_ref, inv)
        Bm = jnp.concatenate([Nm[:, None, :], jnp.swapaxes(dNm, 1, 2)], axis=1)
        return work(u_e, mu_e, lu_e, lmu_e, un_e, dN, Bm, det * w, T, p, diffusivity, dt)

    return jax.jit(jax.vmap(jax.grad(moved), in_axes=(0, 0, 0, 0, 0, 0, None, None, None,
                                                      None, None, 0, 0, None)))


class MixedGel:
    """The gel cells of a model as mixed (u, mu) elements (see the module docstring).

    The monolithic unknowns are ``x = (u over the free dofs of model.dofs, mu over the free mu
    nodes)``; mu is held at the bath's value on the immersed nodes. Vectors over all mu nodes
    are ordered as :attr:`mu_nodes` (mesh node ids, ascending).

    Attributes: ``mu_nodes`` ``(n_mu,)``, ``immersed`` ``(n_immersed,)`` and ``free_mu``
    ``(n_free_mu,)`` (indices into ``mu_nodes``), ``n_free_u``, ``n_free``, ``cells`` (the gel
    cells), ``sealed_components`` (connected gel pieces with no immersed node: their solvent
    is conserved).
    """

    name = "gel"

    def __init__(self, model: Model, boundary: SolventBoundary = SolventBoundary()):
        mesh = model.mesh
        self.model, self.mesh, self.dim = model, mesh, mesh.dim
        regions = kinetic_regions(model)
        if not regions:
            raise ConfigError("materials", "swelling kinetics needs at least one region of "
                              "the PNIPAM gel (type = 'gel')")
        laws = {model.materials[r].chi for r in regions}
        if len(laws) > 1:
            raise ConfigError("materials", "the gels of a kinetic model share one chi law; "
                              "got " + ", ".join(sorted(law.name for law in laws)))
        self._energy = model.materials[regions[0]].energy_fn()
        owner = model.material_of_cell()
        names = list(model.materials)
        cells, params, diffusivity = [], [], []
        for region in regions:
            material = model.materials[region]
            c = np.flatnonzero(owner == names.index(region))
            cells.append(c)
            params.append(broadcast_parameters(material, c.size))
            diffusivity.append(np.full(c.size, float(material.diffusivity)))
        self.cells = np.concatenate(cells)
        n = self.cells.size
        element = mesh.element
        linear = get_element(LINEAR_OF[mesh.cell_type])
        if element.degree == 1:
            log.warning("linear %s cells: u and mu share one interpolation (equal order, not "
                        "LBB stable: expect oscillations of mu near immersed surfaces); use the "
                        "quadratic cells for quadratic u with linear mu", mesh.cell_type)
        nc = element.n_corners
        conn = mesh.cells[self.cells]
        corners = conn[:, :nc]
        self.mu_nodes = np.unique(corners)
        index = -np.ones(mesh.n_nodes, dtype=np.int64)
        index[self.mu_nodes] = np.arange(self.mu_nodes.size)
        self.mu_index = index
        cell_mu = index[corners]
        self.n_mu = int(self.mu_nodes.size)

        # geometry of both interpolations at the u element's quadrature points
        rule = element.default_quadrature
        dN_ref = element.shape_gradients(rule.points)
        Xe = mesh.points[conn]
        jac = np.einsum("cai,qaj->cqij", Xe, dN_ref)
        detJ = np.linalg.det(jac)
        if np.any(detJ <= 0):
            raise ValueError("gel cells with a non-positive Jacobian; check the node ordering")
        inv = np.linalg.inv(jac)
        dN = np.einsum("qaj,cqji->cqai", dN_ref, inv)
        Nm = linear.shape_functions(rule.points)
        dNm = np.einsum("qaj,cqji->cqai", linear.shape_gradients(rule.points), inv)
        dV = detJ * rule.weights
        Bm = np.concatenate([np.broadcast_to(Nm[None, :, None, :], (n, rule.n_qp, 1, nc)),
                             np.swapaxes(dNm, 2, 3)], axis=2)  # (c, q, 1 + dim, nc)
        self.n_qp = rule.n_qp
        self._Nm, self._dNm, self._dV_raw = Nm, dNm, dV
        # the reference element's arrays, for the derivative in the reference coordinates
        self._dN_ref = jnp.asarray(dN_ref)
        self._dNm_ref = jnp.asarray(linear.shape_gradients(rule.points))
        self._weights = jnp.asarray(rule.weights, dtype=float)

        # padded copies for the jitted kernels (padding repeats cell 0 with zero weight)
        # padded cell counts are compiled once each: small meshes share one size, at least
        # as many cells as cost 64 quad9/quad4 elements (22 unknowns each), at most 64 (8 hex27
        # padded to 64 spent 8x the work), larger ones the elastic energy's buckets
        n_e = element.n_nodes * mesh.dim + nc
        floor = 1 << max(2, int(np.log2(64 * 22**2 / n_e**2)))
        n_pad = max(floor, 1 << max(0, (n - 1).bit_length())) if n <= 64 else padded_size(n)
        pad = np.zeros(n_pad, dtype=np.int64)
        pad[:n] = np.arange(n)
        self._n_pad = n_pad
        self._conn = conn[pad]
        self._Xe = jnp.asarray(Xe[pad])
        self._cell_mu = cell_mu[pad]
        self._dN = jnp.asarray(dN[pad])
        self._Bm = jnp.asarray(Bm[pad])
        weight = dV[pad].copy()
        weight[n:] = 0.0
        self._dV = jnp.asarray(weight)
        keys = sorted(params[0])
        self._params = {k: jnp.asarray(np.concatenate([p[k] for p in params])[pad])
                        for k in keys}
        self._diffusivity = jnp.asarray(np.concatenate(diffusivity)[pad])
        self._entropic = np.concatenate([p["entropic"] for p in params])
        self._t_ref = np.concatenate([p["t_ref"] for p in params])
        # mu is one field on the scale of the first gel cell's bath (the reference); each
        # cell's energy takes mu + (its own bath's mu - the reference): see the module
        # docstring, "Gels of different bath mu"
        bath_mu = np.concatenate([p["mu"] for p in params])
        self.reference_mu = float(bath_mu[0])
        self._offset = bath_mu - self.reference_mu  # (n_cells,)
        self._offset_padded = jnp.asarray(self._offset[pad])
        self._node_offset = self._corner_mean(self._offset, cell_mu, dV, Nm)
        self._nodal_interp = linear.shape_functions(element.nodes)  # (npe, nc)

        self.immersed = self._immersed_nodes(boundary)
        free = np.ones(self.n_mu, bool)
        free[self.immersed] = False
        self.free_mu = np.flatnonzero(free)
        self.n_free_u = model.dofs.n_free
        self.n_free = self.n_free_u + self.free_mu.size
        mu_free_index = -np.ones(self.n_mu, dtype=np.int64)
        mu_free_index[self.free_mu] = self.n_free_u + np.arange(self.free_mu.size)
        dim = self.dim
        u_dofs = (conn[:, :, None] * dim + np.arange(dim)).reshape(n, -1)
        self._cell_dofs = np.concatenate([u_dofs, model.dofs.n_dofs + cell_mu], axis=1)
        self._free_index = np.concatenate([model.dofs.free_index, mu_free_index])
        self._patterns: dict[str, tuple[SparsePattern, np.ndarray, np.ndarray]] = {}
        self.sealed_components = self._sealed_components(cell_mu)

    # ---------------------------------------------------------------- boundaries
    def _immersed_nodes(self, boundary: SolventBoundary) -> np.ndarray:
        """Indices into ``mu_nodes`` of the corner nodes of the immersed gel facets."""
        mesh = self.mesh
        facets = boundary_facets(mesh)
        facets = facets[np.isin(facets[:, 0], self.cells)]
        keep = np.ones(len(facets), bool)
        if boundary.immersed is not None:
            keep &= _facet_selection(mesh, facets, boundary.immersed, "kinetics.immersed")
        if boundary.sealed:
            keep &= ~_facet_selection(mesh, facets, boundary.sealed, "kinetics.sealed")
        n_fc = 2 if mesh.dim == 2 else (3 if mesh.element.shape == "simplex" else 4)
        nodes = np.unique(mesh.facet_nodes(facets[keep])[:, :n_fc])
        return np.sort(self.mu_index[nodes])

    def _sealed_components(self, cell_mu: np.ndarray) -> int:
        """The number of connected pieces of the gel with no immersed node."""
        nc = cell_mu.shape[1]
        rows = np.repeat(cell_mu, nc, axis=1).ravel()
        cols = np.tile(cell_mu, (1, nc)).ravel()
        graph = sp.coo_matrix((np.ones(rows.size), (rows, cols)), shape=(self.n_mu,) * 2)
        n_comp, label = connected_components(graph, directed=False)
        immersed = np.zeros(n_comp, bool)
        immersed[label[self.immersed]] = True
        return int(np.sum(~immersed))

    @staticmethod
    def _corner_mean(values: np.ndarray, cell_mu: np.ndarray, dV: np.ndarray,
                     Nm: np.ndarray) -> np.ndarray:
        """The cell values ``(n_cells,)`` projected on the corner nodes ``(n_mu,)`` (lumped:
        weighted by each corner's share of each cell's volume)."""
        share = np.einsum("cq,qa->ca", dV, Nm)
        n_mu = int(cell_mu.max()) + 1
        num = np.bincount(cell_mu.ravel(), (share * values[:, None]).ravel(), minlength=n_mu)
        den = np.bincount(cell_mu.ravel(), share.ravel(), minlength=n_mu)
        return num / den

    def bath(self, shift: float = 0.0) -> np.ndarray:
        """The field's value at the immersed nodes ``(n_immersed,)``: the bath (the
        reference mu plus ``shift``, kT), where every gel takes its own bath's mu."""
        return np.full(self.immersed.size, self.reference_mu + float(shift))

    def cell_bath_mu(self) -> np.ndarray:
        """Each gel cell's material ``mu`` (its bath's chemical potential) ``(n_cells,)``."""
        return np.asarray(self._params["mu"])[:self.cells.size]

    def uniform_mu(self, shift: float = 0.0) -> np.ndarray:
        """The field over all mu nodes in equilibrium with the bath ``(n_mu,)``."""
        return np.full(self.n_mu, self.reference_mu + float(shift))

    # ---------------------------------------------------------------- the unknowns
    def split(self, x: np.ndarray, mu_immersed: np.ndarray, load_factor: float = 1.0
              ) -> tuple[np.ndarray, np.ndarray]:
        """(full displacement ``(n_dofs,)``, mu over all mu nodes ``(n_mu,)``) of the
        monolithic ``x`` ``(n_free,)`` with the immersed values ``mu_immersed``."""
        u = self.model.dofs.full(x[:self.n_free_u], load_factor)
        mu = np.empty(self.n_mu)
        mu[self.free_mu] = x[self.n_free_u:]
        mu[self.immersed] = mu_immersed
        return u, mu

    def join(self, u_free: np.ndarray, mu: np.ndarray) -> np.ndarray:
        """The monolithic ``x`` of the free displacements and mu over all mu nodes."""
        return np.concatenate([u_free, mu[self.free_mu]])

    def _cells_of(self, u: np.ndarray, mu: np.ndarray | None = None):
        """Per cell: the nodal displacements and (with ``mu``, the field) each cell's own
        mu at its corners, the field plus its bath's offset from the reference."""
        u_e = jnp.asarray(u.reshape(-1, self.dim)[self._conn])
        if mu is None:
            return u_e
        return u_e, jnp.asarray(mu[self._cell_mu]) + self._offset_padded[:, None]

    # ---------------------------------------------------------------- per step
    def start(self, u: np.ndarray) -> SolventAtStepStart:
        """The content and mobility at the displacement ``u`` ``(n_dofs,)`` (the state at the
        start of a step)."""
        content, mob = _kernels(self.dim, self._energy).start(
            self._cells_of(u), self._dN, self._params, self._diffusivity)
        return SolventAtStepStart(content, mob)

    def scale(self, T: float) -> np.ndarray:
        """The entropic factor s(T) of every gel cell ``(n_cells,)``."""
        return entropic_scale(float(T), {"entropic": self._entropic, "t_ref": self._t_ref})

    def diffusion_matrix(self, start: SolventAtStepStart, T: float, dt: float) -> sp.csr_matrix:
        """``H = s dt int Grad N_a . M_n Grad N_b dV`` over all mu nodes ``(n_mu, n_mu)``:
        minus the mu-mu block of the step's Hessian (symmetric positive semi-definite)."""
        n = self.cells.size
        M = np.asarray(start.mobility)[:n]
        w = self._dV_raw * (float(dt) * self.scale(T))[:, None]
        He = np.einsum("cqaJ,cqJL,cqbL,cq->cab", self._dNm, M, self._dNm, w)
        idx = self._cell_mu[:n]
        nc = idx.shape[1]
        rows = np.repeat(idx, nc, axis=1).ravel()
        cols = np.tile(idx, (1, nc)).ravel()
        return sp.csr_matrix((He.ravel(), (rows, cols)), shape=(self.n_mu, self.n_mu))

    def content(self, u: np.ndarray) -> np.ndarray:
        """The solvent content ``v C`` at the quadrature points of the gel cells
        ``(n_cells, n_qp)`` at the displacement ``u`` ``(n_dofs,)``."""
        k = _kernels(self.dim, self._energy)
        return np.asarray(k.content(self._cells_of(u), self._dN, self._params))[:self.cells.size]

    def content_load(self, u: np.ndarray, start: SolventAtStepStart, T: float) -> np.ndarray:
        """``b_a = s int (C_n - C(u)) N_a dV`` over all mu nodes ``(n_mu,)``: the linear
        term in mu of the step's functional (its mu-stationarity is ``H mu = b``)."""
        n = self.cells.size
        content = self.content(u)
        w = self._dV_raw * self.scale(T)[:, None] * (np.asarray(start.content)[:n] - content)
        nodal = np.einsum("cq,qa->ca", w, self._Nm)
        return np.bincount(self._cell_mu[:n].ravel(), nodal.ravel(), minlength=self.n_mu)

    def value(self, u: np.ndarray, mu: np.ndarray, T: float, start: SolventAtStepStart,
              dt: float) -> float:
        """The step's functional over the gel cells (inf where inadmissible)."""
        u_e, mu_e = self._cells_of(u, mu)
        w, ok = _kernels(self.dim, self._energy).energy(
            u_e, mu_e, self._dN, self._Bm, self._dV, float(T), self._params, start.content,
            start.mobility, float(dt))
        n = self.cells.size
        if not bool(np.all(np.asarray(ok)[:n])):
            return np.inf
        return float(np.sum(np.asarray(w)[:n]))

    def _pattern(self, storage: str):
        if storage not in self._patterns:
            pat = build_pattern(self._cell_dofs, self._free_index, self.n_free, storage)
            upper = pat.pos_a.ravel()
            lower = pat.pos_b.ravel() if pat.pos_b.size else np.empty(0, np.int64)
            self._patterns[storage] = (pat, upper, lower)
        return self._patterns[storage]

    def gradient_and_hessian(self, u: np.ndarray, mu: np.ndarray, T: float,
                             start: SolventAtStepStart, dt: float, projected: bool = False,
                             storage: str = "upper"
                             ) -> tuple[np.ndarray, np.ndarray, sp.csr_matrix]:
        """(gradient over all displacement dofs ``(n_dofs,)``, over all mu nodes
        ``(n_mu,)``, Hessian over the monolithic free unknowns in CSR ``storage``).
        ``projected``: each quadrature point's displacement block made positive
        semi-definite (the mu blocks stay exact)."""
        u_e, mu_e = self._cells_of(u, mu)
        r_e, k_e = _kernels(self.dim, self._energy).assemble(
            u_e, mu_e, self._dN, self._Bm, self._dV, float(T), self._params, start.content,
            start.mobility, float(dt), bool(projected))
        n = self.cells.size
        r_e = np.asarray(r_e)[:n]
        k_e = np.asarray(k_e)[:n].ravel()
        n_dofs = self.model.dofs.n_dofs
        r = np.bincount(self._cell_dofs.ravel(), r_e.ravel(), minlength=n_dofs + self.n_mu)
        pat, upper, lower = self._pattern(storage)
        ok = upper >= 0
        data = np.bincount(upper[ok], k_e[ok], minlength=pat.nnz)
        if lower.size:
            ok = lower >= 0
            data += np.bincount(lower[ok], k_e[ok], minlength=pat.nnz)
        return r[:n_dofs], r[n_dofs:], pat.matrix(data)

    def residual_work_gradients(self, u: np.ndarray, mu: np.ndarray, lam_u: np.ndarray,
                                lam_mu: np.ndarray, u_start: np.ndarray, T: float, dt: float
                                ) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray],
                                           np.ndarray]:
        """The derivatives of ``lambda . r`` (r the gel's part of the step's gradient over all
        displacement dofs and mu nodes, at ``u``, ``mu``, ``T``, ``dt``, from the state
        ``u_start`` ``(n_dofs,)`` at the step's start) for the fixed adjoint ``lam_u``
        ``(n_dofs,)``, ``lam_mu`` ``(n_mu,)``: with respect to the field ``mu`` ``(n_mu,)``
        (the immersed nodes' share is what a shift of the bath does), to ``u_start``
        ``(n_dofs,)`` (through the content and mobility of :meth:`start`), to every parameter
        of every gel cell ``{name: (n_cells,)}`` (the cells in the order of :attr:`cells`)
        and to each cell's diffusivity ``(n_cells,)``. JAX (:func:`_work_kernel`); the adjoint
        of a kinetic path (:mod:`hydrofold.solvers.kinetics_adjoint`)."""
        n = self.cells.size
        u_e, mu_e = self._cells_of(u, mu)
        lu_e = np.asarray(lam_u, float).reshape(-1, self.dim)[self._conn]
        lu_e[n:] = 0.0  # the padding repeats cell 0 (with zero weight: zero anyway)
        lmu_e = np.asarray(lam_mu, float)[self._cell_mu]
        lmu_e[n:] = 0.0
        d_mu, d_un, d_p, d_D = _work_kernel(self.dim, self._energy)(
            u_e, mu_e, jnp.asarray(lu_e), jnp.asarray(lmu_e), self._cells_of(u_start),
            self._dN, self._Bm, self._dV, float(T), self._params, self._diffusivity, float(dt))
        out = np.zeros((self.mesh.n_nodes, self.dim))
        np.add.at(out, self._conn[:n], np.asarray(d_un)[:n])
        field = np.bincount(self._cell_mu[:n].ravel(), np.asarray(d_mu)[:n].ravel(),
                            minlength=self.n_mu)
        return (field, out.ravel(), {k: np.asarray(v)[:n] for k, v in d_p.items()},
                np.asarray(d_D)[:n])

    def residual_work_coordinates(self, u: np.ndarray, mu: np.ndarray, lam_u: np.ndarray,
                                  lam_mu: np.ndarray, u_start: np.ndarray, T: float, dt: float
                                  ) -> np.ndarray:
        """``d(lambda . r)/dX`` ``(n_nodes, dim)``: the derivative of the gel's residual work
        of one step (as :meth:`residual_work_gradients`, the same arguments) with respect to
        the reference coordinates of the mesh's nodes, at fixed ``u``, ``mu``, ``u_start``
        (JAX, :func:`_coordinate_work_kernel`)."""
        n = self.cells.size
        u_e, mu_e = self._cells_of(u, mu)
        lu_e = np.asarray(lam_u, float).reshape(-1, self.dim)[self._conn]
        lu_e[n:] = 0.0
        lmu_e = np.asarray(lam_mu, float)[self._cell_mu]
        lmu_e[n:] = 0.0
        dX = _coordinate_work_kernel(self.dim, self._energy)(
            self._Xe, u_e, mu_e, jnp.asarray(lu_e), jnp.asarray(lmu_e),
            self._cells_of(u_start), self._dN_ref, jnp.asarray(self._Nm), self._dNm_ref,
            self._weights, float(T), self._params, self._diffusivity, float(dt))
        out = np.zeros((self.mesh.n_nodes, self.dim))
        np.add.at(out, self._conn[:n], np.asarray(dX)[:n])
        return out

    # ---------------------------------------------------------------- output
    def nodal_mu(self, mu: np.ndarray) -> np.ndarray:
        """The gels' own mu (kT) at every mesh node ``(n_nodes,)`` from the field ``mu``
        ``(n_mu,)``: the field plus each corner's bath offset (at a corner shared by gels of
        different bath mu, the mean of their offsets weighted by the volume each brings),
        interpolated linearly to the other nodes of gel cells; NaN off the gel."""
        return self._interpolated(mu + self._node_offset)

    def _interpolated(self, corner: np.ndarray) -> np.ndarray:
        """Values at the corner nodes ``(n_mu,)`` on every mesh node, linear in each gel
        cell; NaN off the gel."""
        out = np.full(self.mesh.n_nodes, np.nan)
        n = self.cells.size
        out[self._conn[:n]] = corner[self._cell_mu[:n]] @ self._nodal_interp.T
        return out

    def nodal_content(self, u: np.ndarray) -> np.ndarray:
        """The solvent content ``v C`` at every mesh node ``(n_nodes,)``: the lumped
        projection onto the corner interpolation, interpolated like mu; NaN off the gel."""
        n = self.cells.size
        content = self.content(u)
        idx = self._cell_mu[:n].ravel()
        num = np.bincount(idx, np.einsum("cq,qa->ca", content * self._dV_raw,
                                         self._Nm).ravel(), minlength=self.n_mu)
        den = np.bincount(idx, np.einsum("cq,qa->ca", self._dV_raw, self._Nm).ravel(),
                          minlength=self.n_mu)
        return self._interpolated(num / den)

    def totals(self, u: np.ndarray) -> tuple[float, float, float]:
        """(reference volume, current volume, solvent volume) of all gel cells."""
        n = self.cells.size
        content = self.content(u)
        F = np.eye(self.dim) + np.einsum("cai,cqaJ->cqiJ", u.reshape(-1, self.dim)[
            self._conn[:n]], np.asarray(self._dN)[:n])
        J = np.linalg.det(F)
        return (float(self._dV_raw.sum()), float(np.sum(J * self._dV_raw)),
                float(np.sum(content * self._dV_raw)))

    def mean_mu(self, mu: np.ndarray) -> np.ndarray:
        """The mean of each gel cell's own mu over its reference volume ``(n_cells,)`` from
        the field ``mu`` ``(n_mu,)`` (the field plus the cell's bath offset; for the
        pressure term of the Cauchy stress, ``-s mu I``)."""
        n = self.cells.size
        values = np.einsum("qa,ca->cq", self._Nm, mu[self._cell_mu[:n]])
        return (np.sum(values * self._dV_raw, axis=1) / self._dV_raw.sum(axis=1)
                + self._offset)

    def mean_content(self, u: np.ndarray) -> np.ndarray:
        """The mean solvent content ``v C`` over each gel cell's reference volume
        ``(n_cells,)``."""
        return np.sum(self.content(u) * self._dV_raw, axis=1) / self._dV_raw.sum(axis=1)
