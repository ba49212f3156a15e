"""The elastic energy of a model: strain energy, residual and tangent over the free dofs.

The strain energy is the sum over cells and quadrature points of each material's density
``W(F, T, params) dV`` (one JAX kernel per material energy). Unknowns are the nodal
displacements ``u`` ``(n_nodes, dim)``, flattened node-major (dof = node * dim + component);
constrained dofs are eliminated (the tangent is the free-free block). :class:`ElasticEnergy` is
one energy term of the total potential (:mod:`hydrofold.solvers.potential`): it answers
``value / gradient / hessian / max_step / begin_solve`` like gravity and contact do, with its
residual fused into the tangent kernel.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
import scipy.sparse as sp

from .._jax import jnp
from ..fem.kinematics import CellGeometry, cell_geometry
from ..fem.quadrature import simplex_rule, tensor_rule
from ..materials.base import broadcast_parameters
from ..materials.invariants import IsotropicCondition, IsotropicEnergy
from ..model import LoadState, Model
from . import cpu
from .qp import INVARIANT_DERIVATIVES, make_invariant_kernels, make_kernels
from .sparse import SparsePattern, build_pattern


def reduced_rule(element):
    """The quadrature rule one order below the element's default (for the volumetric part):
    2x2 (2x2x2) Gauss for quadratic quads (hexes), one point for linear cells and simplices."""
    if element.shape == "cube":
        return tensor_rule(element.degree, element.dim)
    return simplex_rule(1, element.dim)


def padded_size(n: int) -> int:
    """Cell count rounded up to a coarse bucket (at most 1/8 more): the jitted kernels then
    compile once for many meshes of similar size (design sweeps, refinement studies)."""
    if n <= 64:
        return 64
    step = 1 << max(0, int(np.log2(n)) - 3)
    return -(-n // step) * step


@dataclass
class _Group:
    kernels: Any
    cells: np.ndarray  # global cell indices of this group
    params: dict
    conn: np.ndarray
    dNdX: np.ndarray
    dV: np.ndarray
    cell_dofs: np.ndarray
    color_order: np.ndarray
    color_ptr: np.ndarray
    pos: dict  # storage -> (pos_a, pos_b) restricted to this group
    isotropic: bool = False  # kernels of w(I1, I2, J): the chain rule in the numba kernels
    blocks: cpu.CellBlocks | None = None  # the cells in blocks for the tangent kernel
    padded_params: dict | None = None
    F_buffer: np.ndarray | None = None
    I_buffer: np.ndarray | None = None


@dataclass
class _Stack:
    """Groups of one kind (isotropic or not) on one quadrature rule, assembled by one call of
    the tangent kernel: their cells concatenated (group k owns rows ``offsets[k]:offsets[k +
    1]``), coloured and blocked together. Each group's JAX kernel still runs on its own
    cells (different energies); only the contraction and scatter, which see nothing but F
    and the invariant derivatives (or P and A), run once for all of them."""

    groups: list  # the _Group objects, in row order
    offsets: np.ndarray  # (n_groups + 1,)
    isotropic: bool
    conn: np.ndarray
    dNdX: np.ndarray
    dV: np.ndarray
    cell_dofs: np.ndarray
    color_order: np.ndarray
    color_ptr: np.ndarray
    blocks: cpu.CellBlocks
    cells: np.ndarray  # global cell indices, in row order
    pos: dict  # storage -> (pos_a, pos_b) of the stacked cells
    buffers: list | None = None  # two (F, D) pairs of an isotropic stack, used in turn


def _stack(groups: list) -> _Stack:
    """One :class:`_Stack` of ``groups`` (a single group keeps its own arrays)."""
    sizes = [g.cells.size for g in groups]
    offsets = np.concatenate([[0], np.cumsum(sizes)]).astype(np.int64)
    if len(groups) == 1:
        g = groups[0]
        return _Stack(groups, offsets, g.isotropic, g.conn, g.dNdX, g.dV, g.cell_dofs,
                      g.color_order, g.color_ptr, g.blocks, g.cells, g.pos)
    conn = np.ascontiguousarray(np.concatenate([g.conn for g in groups]))
    dNdX = np.ascontiguousarray(np.concatenate([g.dNdX for g in groups]))
    dV = np.ascontiguousarray(np.concatenate([g.dV for g in groups]))
    order, ptr = cpu.greedy_coloring(conn, int(conn.max()) + 1)
    return _Stack(groups, offsets, groups[0].isotropic, conn, dNdX, dV,
                  np.ascontiguousarray(np.concatenate([g.cell_dofs for g in groups])),
                  order, ptr, cpu.cell_blocks(dNdX, dV, order, ptr),
                  np.concatenate([g.cells for g in groups]), {})


class ElasticEnergy:
    """Compiled strain energy, residual and tangent of a :class:`~hydrofold.model.Model`.

    The energy term ``"elastic"`` of the total potential. Besides the term protocol (methods
    taking a :class:`~hydrofold.model.LoadState`) it offers the same quantities at a bare
    temperature: :meth:`strain_energy`, :meth:`internal_force`, :meth:`gradient_and_tangent`
    and :meth:`tangent_action`.
    """

    name = "elastic"

    def __init__(self, model: Model, stacked: bool = True):
        self.model = model
        mesh = model.mesh
        self.mesh = mesh
        self.dim = mesh.dim
        self.dofs = model.dofs
        self.n_dofs = self.dofs.n_dofs
        geo = cell_geometry(mesh.points, mesh.cells, mesh.element)
        self.geometry: CellGeometry = geo
        dim = self.dim
        self.cell_dofs = (mesh.cells[:, :, None] * dim + np.arange(dim)).reshape(
            mesh.n_cells, -1)
        self.free_dofs = self.dofs.free
        self.n_free = self.dofs.n_free
        self._patterns: dict[str, SparsePattern] = {}
        self._last_tangent = None
        self._last_qp_tangents = None

        owner = model.material_of_cell()
        materials = list(model.materials.values())
        reduced = reduced_rule(mesh.element) if model.volumetric_integration == "reduced" \
            else None
        geometries = {None: geo}
        by_kind: dict[tuple, list[int]] = {}
        for i, m in enumerate(materials):
            names = tuple(sorted(m.parameters()))
            split = m.volumetric_split() if reduced is not None else None
            if split is not None:
                w_shear, w_vol = split
                by_kind.setdefault((w_shear, m.admissible_fn(), names, None), []).append(i)
                by_kind.setdefault((w_vol, m.admissible_fn(), names, "reduced"), []).append(i)
            else:
                by_kind.setdefault((m.energy_fn(), m.admissible_fn(), names, None), []).append(i)
        self.groups: list[_Group] = []
        rules = []
        for (energy, admissible, names, rule), mat_ids in by_kind.items():
            rules.append(rule)
            if rule not in geometries:
                geometries[rule] = cell_geometry(mesh.points, mesh.cells, mesh.element, reduced)
            g = geometries[rule]
            cells_list, params_list = [], []
            for i in mat_ids:
                region_cells = np.flatnonzero(owner == i)
                # parameters given per cell follow the order of the region's cells
                p = broadcast_parameters(materials[i], region_cells.size)
                cells_list.append(region_cells)
                params_list.append(p)
            cells = np.concatenate(cells_list)
            params = {k: jnp.asarray(np.concatenate([p[k] for p in params_list]))
                      for k in names}
            conn = mesh.cells[cells]
            order, ptr = cpu.greedy_coloring(conn, mesh.n_nodes)
            isotropic = (isinstance(energy, IsotropicEnergy)
                         and isinstance(admissible, IsotropicCondition))
            kernels = (make_invariant_kernels(energy.w, admissible.condition) if isotropic
                       else make_kernels(energy, admissible, dim))
            self.groups.append(_Group(kernels, cells, params,
                                      np.ascontiguousarray(conn),
                                      np.ascontiguousarray(g.dNdX[cells]),
                                      np.ascontiguousarray(g.dV[cells]),
                                      np.ascontiguousarray(self.cell_dofs[cells]),
                                      order, ptr, {}, isotropic,
                                      cpu.cell_blocks(g.dNdX[cells], g.dV[cells], order,
                                                      ptr)))
        # the tangent kernel runs once per stack: groups of one kind on one quadrature rule
        # (the box example's polymer and gel: two calls of the contraction became one, its
        # blocks fuller and its colours fewer; benchmarks/README.md, "box")
        self.group_rules = rules  # the quadrature rule of each group (None: the element's)
        by_stack: dict[tuple, list[_Group]] = {}
        for rule, grp in zip(rules, self.groups):
            key = (rule, grp.isotropic) if stacked else (len(by_stack),)
            by_stack.setdefault(key, []).append(grp)
        self.stacks: list[_Stack] = [_stack(grps) for grps in by_stack.values()]

    # ---------------------------------------------------------------- helpers
    def pattern(self, storage: str) -> SparsePattern:
        if storage not in self._patterns:
            pat = build_pattern(self.cell_dofs, self.dofs.free_index, self.n_free, storage)
            self._patterns[storage] = pat
            for grp in self.groups:
                grp.pos[storage] = (np.ascontiguousarray(pat.pos_a[grp.cells]),
                                    np.ascontiguousarray(pat.pos_b[grp.cells]))
            for st in self.stacks:
                if len(st.groups) > 1:
                    st.pos[storage] = (np.ascontiguousarray(pat.pos_a[st.cells]),
                                       np.ascontiguousarray(pat.pos_b[st.cells]))
        return self._patterns[storage]

    def _deformation_gradients(self, grp: _Group, u: np.ndarray) -> np.ndarray:
        """Deformation gradients ``(n_cells_group, n_qp, dim, dim)`` of a group."""
        n_cells, n_qp, _, dim = grp.dNdX.shape
        F = np.empty((n_cells, n_qp, dim, dim))
        cpu.deformation_gradient(u.reshape(-1, dim), grp.conn, grp.dNdX, F)
        return F

    def _padded_params(self, grp: _Group) -> dict:
        """The group's parameters padded to the bucket size (repeated last values)."""
        if grp.padded_params is None:
            n_cells = grp.cells.size
            n_pad = padded_size(n_cells)
            grp.padded_params = {k: jnp.asarray(np.pad(np.asarray(v), (0, n_pad - n_cells),
                                                       mode="edge"))
                                 for k, v in grp.params.items()}
        return grp.padded_params

    def _padded_deformation(self, grp: _Group, u: np.ndarray) -> tuple[np.ndarray, dict]:
        """F and parameters padded to the bucket size (identity / repeated values)."""
        n_cells, n_qp, _, dim = grp.dNdX.shape
        if grp.F_buffer is None:
            grp.F_buffer = np.empty((padded_size(n_cells), n_qp, dim, dim))
            grp.F_buffer[n_cells:] = np.eye(dim)
        cpu.deformation_gradient(u.reshape(-1, dim), grp.conn, grp.dNdX, grp.F_buffer)
        return grp.F_buffer, self._padded_params(grp)

    def _call_args(self, grp: _Group, u: np.ndarray, T: float, F_out=None):
        """The arguments of the group's JAX kernels: (F padded, T, params), or for an
        isotropic group (invariants padded, T, params) with F (not padded) written to
        ``F_out`` (default: the group's scratch ``F_buffer``)."""
        if not grp.isotropic:
            F, params = self._padded_deformation(grp, u)
            return F, float(T), params
        n_cells, n_qp, _, dim = grp.dNdX.shape
        if grp.I_buffer is None:
            grp.I_buffer = np.empty((padded_size(n_cells), n_qp, 3))
            grp.I_buffer[n_cells:] = (3.0, 3.0, 1.0)  # the invariants of F = I
            grp.F_buffer = np.empty((n_cells, n_qp, dim, dim))
        F = grp.F_buffer if F_out is None else F_out
        cpu.deformation_invariants(u.reshape(-1, dim), grp.conn, grp.dNdX, F, grp.I_buffer)
        return grp.I_buffer, float(T), self._padded_params(grp)

    def _stress_and_tangents(self, grp: _Group, u: np.ndarray, T: float, tangent: bool):
        """(P, quadrature-point tangents) of the group's cells at ``u``: the tangents as the
        packed A, or for an isotropic group as (F, invariant derivatives); None without
        ``tangent`` (isotropic groups: the derivatives come anyway)."""
        n = grp.cells.size
        args = self._call_args(grp, u, T)
        if grp.isotropic:
            F = grp.F_buffer
            D = np.asarray(grp.kernels.derivatives(*args))[:n]
            P = np.empty(F.shape)
            cpu.isotropic_stress(F, D, P)
            return P, ((F.copy(), D) if tangent else None)
        if not tangent:
            return np.asarray(grp.kernels.stress(*args))[:n], None
        P, A = grp.kernels.stress_tangent(*args)
        return np.asarray(P)[:n], np.asarray(A)[:n]

    # ------------------------------------------------------------- energies
    def strain_energy(self, u: np.ndarray, T: float) -> float:
        """Total strain energy (inf where any quadrature point is inadmissible)."""
        total = 0.0
        for grp in self.groups:
            n = grp.cells.size
            W, ok = grp.kernels.density(*self._call_args(grp, u, T))
            W, ok = np.asarray(W)[:n], np.asarray(ok)[:n]
            if not ok.all():
                return np.inf
            total += float(np.sum(W * grp.dV))
        return total

    def internal_force(self, u: np.ndarray, T: float) -> np.ndarray:
        """Gradient of the strain energy over all dofs ``(n_dofs,)``."""
        r = np.zeros(self.n_dofs)
        for grp in self.groups:
            P, _ = self._stress_and_tangents(grp, u, T, tangent=False)
            cpu.residual_into(grp.dNdX, grp.dV, P, grp.cell_dofs, r, grp.color_order,
                              grp.color_ptr)
        return r

    def _new_buffers(self, st: _Stack) -> tuple[np.ndarray, np.ndarray]:
        return (np.empty(st.dV.shape + (self.dim,) * 2),
                np.empty(st.dV.shape + (len(INVARIANT_DERIVATIVES),)))

    def _stack_tangents(self, st: _Stack, u: np.ndarray, T: float, buffered: bool = True):
        """The quadrature-point data of the tangent kernel for the stack's cells at ``u``:
        (F, invariant derivatives D) of an isotropic stack, written into the one of its two
        buffer pairs that the cached tangents do not hold (``buffered``; else into new
        arrays); else (P, packed A)."""
        if not st.isotropic:
            parts = [self._stress_and_tangents(grp, u, T, tangent=True) for grp in st.groups]
            if len(parts) == 1:
                return parts[0]
            return (np.concatenate([p for p, _ in parts]),
                    np.concatenate([a for _, a in parts]))
        if st.buffers is None:
            st.buffers = [self._new_buffers(st) for _ in range(2)]
        if buffered:
            st.buffers.reverse()
            F, D = st.buffers[0]
        else:
            F, D = self._new_buffers(st)
        for k, grp in enumerate(st.groups):
            lo, hi = st.offsets[k], st.offsets[k + 1]
            # F of the group straight into its rows of the stack (a contiguous view)
            args = self._call_args(grp, u, T, F[lo:hi])
            D[lo:hi] = np.asarray(grp.kernels.derivatives(*args))[:hi - lo]
        return F, D

    def gradient_and_tangent(self, u: np.ndarray, T: float, projected: bool = False,
                             storage: str = "upper") -> tuple[np.ndarray, sp.csr_matrix]:
        """(internal force over all dofs, tangent over the free dofs in CSR ``storage``),
        from one fused kernel pass per stack of material groups.

        ``projected`` makes every quadrature-point tangent positive semi-definite, so the
        assembled matrix is positive semi-definite by construction. The arrays returned are
        kept for the next request at the same state: treat them as read-only. The
        quadrature-point data (F and the JAX derivatives) of the last state serve a request
        at the same state with the other ``projected`` or ``storage`` (Newton asks for the
        projected tangent where the exact one is not positive definite)."""
        key = (float(T), bool(projected), storage)
        last = self._last_tangent
        if last is not None and last[0] == key and np.array_equal(last[1], u):
            return last[2], last[3]
        cached = self._last_qp_tangents
        reuse = cached is not None and cached[0] == float(T) and np.array_equal(cached[1], u)
        pat = self.pattern(storage)
        data = np.zeros(pat.nnz)
        r = np.zeros(self.n_dofs)
        tangents = []
        for k, st in enumerate(self.stacks):
            pos_a, pos_b = st.pos[storage]
            qp = cached[2][k] if reuse else self._stack_tangents(st, u, T)
            tangents.append(qp)
            if st.isotropic:  # stress and tangent formed in the kernel from F and D
                cpu.isotropic_tangent_into(st.blocks, qp[0], qp[1], st.cell_dofs, pos_a,
                                           pos_b, data, r, projected)
            else:
                cpu.tangent_into(st.blocks, qp[1], qp[0], st.cell_dofs, pos_a, pos_b, data, r,
                                 projected)
        K = pat.matrix(data)
        # the last state's tangent serves the next request at the same state (the Dirichlet
        # predictor asks for the tangent Newton has just assembled at the converged state)
        self._last_tangent = (key, u.copy(), r, K)
        if not reuse:
            self._last_qp_tangents = (float(T), u.copy(), tangents)
        return r, K

    def tangent_action(self, u: np.ndarray, T: float, du: np.ndarray) -> np.ndarray:
        """K(u) du over all dofs, matrix-free (used for the Dirichlet predictor)."""
        out = np.zeros(self.n_dofs)
        dim = self.dim
        cached = self._last_qp_tangents
        reuse = cached is not None and cached[0] == float(T) and np.array_equal(cached[1], u)
        for k, st in enumerate(self.stacks):
            # not into the buffers: the cached tangents of another state may hold them
            qp = cached[2][k] if reuse else self._stack_tangents(st, u, T, buffered=False)
            n_cells, n_qp = st.dV.shape
            dF = np.empty((n_cells, n_qp, dim, dim))
            cpu.deformation_gradient(du.reshape(-1, dim), st.conn, st.dNdX, dF)
            dF -= np.eye(dim)  # the gradient of du alone
            dP = np.empty_like(dF)
            if st.isotropic:
                cpu.isotropic_tangent_stress(qp[0], qp[1], dF, dP)
            else:
                cpu.tangent_stress(dF, qp[1], dP)
            cpu.residual_into(st.dNdX, st.dV, dP, st.cell_dofs, out, st.color_order,
                              st.color_ptr)
        return out

    # ------------------------------------------------------------- the term protocol
    def value(self, u: np.ndarray, load: LoadState) -> float:
        """The strain energy at ``load.temperature`` (inf where inadmissible)."""
        return self.strain_energy(u, load.temperature)

    def gradient(self, u: np.ndarray, load: LoadState) -> np.ndarray:
        """The internal force ``(n_dofs,)``: the fused kernel's residual when the tangent was
        just assembled at this state, else a residual pass."""
        last = self._last_tangent
        if last is not None and last[0][0] == float(load.temperature) \
                and np.array_equal(last[1], u):
            return last[2]
        return self.internal_force(u, load.temperature)

    def hessian(self, u: np.ndarray, load: LoadState, projected: bool = False,
                storage: str = "upper") -> sp.csr_matrix:
        """The tangent over the free dofs (see :meth:`gradient_and_tangent`)."""
        return self.gradient_and_tangent(u, load.temperature, projected, storage)[1]

    def max_step(self, u: np.ndarray, du: np.ndarray) -> float:
        """1: admissibility (J > 0) is left to the line search, which sees an infinite
        energy beyond it."""
        return 1.0

    def begin_solve(self, u: np.ndarray, load: LoadState, force) -> None:
        """Nothing to adapt between solves."""

    def smooth(self, u: np.ndarray) -> bool:
        """True: the strain energies are smooth wherever they are finite."""
        return True
