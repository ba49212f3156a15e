"""The total potential: the energy terms of a model summed over the free dofs.

Every physical effect is one energy term answering :class:`EnergyTerm`: the strain energy
(:class:`~hydrofold.assembly.ElasticEnergy`), gravity (:class:`~hydrofold.assembly.
GravityPotential`) and the contact barrier (:class:`~hydrofold.contact.ContactTerm`).
:class:`TotalPotential` sums them; it is what Newton minimizes and what the continuation
follows. :func:`build_potential` builds the terms a model asks for.
"""

from __future__ import annotations

from typing import Callable, Protocol, Sequence

import numpy as np
import scipy.sparse as sp

from ..assembly import ElasticEnergy, GravityPotential
from ..contact import make_contact_term
from ..model import DofMap, LoadState, Model, as_load


class EnergyTerm(Protocol):
    """One energy of the total potential, a function of the full dof vector ``u``
    ``(n_dofs,)`` (node-major) at a :class:`~hydrofold.model.LoadState`.

    name : the term's name (``"elastic"``, ``"gravity"``, ``"contact"``, ...).
    """

    name: str

    def value(self, u: np.ndarray, load: LoadState) -> float:
        """The energy (``inf`` where ``u`` is inadmissible for the term)."""
        ...

    def gradient(self, u: np.ndarray, load: LoadState) -> np.ndarray:
        """The gradient ``(n_dofs,)`` over all dofs (reactions at prescribed ones)."""
        ...

    def hessian(self, u: np.ndarray, load: LoadState, projected: bool = False,
                storage: str = "upper") -> sp.csr_matrix | None:
        """The Hessian over the free dofs ``(n_free, n_free)`` in CSR ``storage`` ("upper":
        the upper triangle, "full"); ``projected``: positive semi-definite by construction
        (each local block projected); None where it is zero."""
        ...

    def max_step(self, u: np.ndarray, du: np.ndarray) -> float:
        """The largest fraction in (0, 1] of the move ``u -> u + du`` the term admits (the
        CCD bound of contact; 1 for smooth terms)."""
        ...

    def begin_solve(self, u: np.ndarray, load: LoadState,
                    force: Callable[[], np.ndarray]) -> None:
        """Called before every Newton solve at its start ``u``; ``force()`` gives the
        gradient of the rest of the potential there (evaluated on demand). A term may adapt
        its own parameters here (the barrier stiffness), never inside a solve."""
        ...

    def smooth(self, u: np.ndarray) -> bool:
        """Whether the term is twice continuously differentiable around ``u``: False where
        it is only piecewise smooth there (contact pairs within the barrier's reach: the
        distance to a piecewise-linear surface changes its formula where the closest point
        crosses a vertex). The step control reads it (``continuation.step_factor``)."""
        ...


class TotalPotential:
    """The sum of energy terms of one model over its free dofs.

    Its methods take the load as a :class:`~hydrofold.model.LoadState` or, for a temperature
    at load factor 1, as a bare number (K).

    Parameters
    ----------
    elastic : the model's elastic energy (the first term; it also serves the matrix-free
        tangent action and the cell geometry).
    terms : the other energy terms (gravity, contact, ...), summed in this order.

    Attributes ``model``, ``elastic``, ``terms`` (all of them, the elastic energy first) and
    the model's ``dofs``.
    """

    def __init__(self, elastic: ElasticEnergy, terms: Sequence[EnergyTerm] = ()):
        model = elastic.model
        self.model = model
        self.elastic = elastic
        self.terms: tuple[EnergyTerm, ...] = (elastic, *terms)
        self.mesh = model.mesh
        self.dim = self.mesh.dim
        self.dofs: DofMap = model.dofs
        self.n_dofs = self.dofs.n_dofs
        self.n_free = self.dofs.n_free
        self.free_dofs = self.dofs.free
        self._last = None

    def term(self, name: str) -> EnergyTerm:
        """The term called ``name``; KeyError if there is none."""
        for t in self.terms:
            if t.name == name:
                return t
        raise KeyError(f"no energy term {name!r}; terms: {[t.name for t in self.terms]}")

    @property
    def geometry(self):
        return self.elastic.geometry

    def full_vector(self, x_free: np.ndarray, load_factor: float = 1.0) -> np.ndarray:
        """Full dof vector from the free values and the prescribed values at the load."""
        return self.dofs.full(x_free, load_factor)

    # ------------------------------------------------------------------ sums
    def energy(self, u: np.ndarray, load: LoadState | float) -> float:
        """The total potential (inf where any term is inadmissible)."""
        load = as_load(load)
        total = 0.0
        for term in self.terms:
            e = term.value(u, load)
            if not np.isfinite(e):
                return np.inf
            total += e
        return total

    def gradient(self, u: np.ndarray, load: LoadState | float) -> np.ndarray:
        """The gradient over all dofs (reactions at the prescribed dofs)."""
        load = as_load(load)
        g = self.terms[0].gradient(u, load).copy()
        for term in self.terms[1:]:
            g += term.gradient(u, load)
        return g

    def gradient_and_tangent(self, u: np.ndarray, load: LoadState | float,
                             projected: bool = False, storage: str = "upper"
                             ) -> tuple[np.ndarray, sp.csr_matrix]:
        """(gradient over all dofs, tangent over the free dofs in CSR ``storage``); each
        term's exact or (``projected``) PSD-projected Hessian. The last result is kept for a
        repeated request at the same state: treat it as read-only."""
        load = as_load(load)
        key = (load, bool(projected), storage)
        last = self._last
        if last is not None and last[0] == key and np.array_equal(last[1], u):
            return last[2], last[3]
        K = None
        g = None
        for term in self.terms:
            H = term.hessian(u, load, projected, storage)  # before gradient: the elastic
            gt = term.gradient(u, load)  # term's residual comes fused with its tangent
            g = gt.copy() if g is None else g + gt
            if H is not None and H.nnz:
                K = H if K is None else K + H
        K = sp.csr_matrix(K)
        self._last = (key, u.copy(), g, K)
        return g, K

    def max_step(self, u: np.ndarray, du: np.ndarray) -> float:
        """The largest admissible fraction of the step ``du`` (the smallest over terms)."""
        alpha = 1.0
        for term in self.terms:
            alpha = min(alpha, term.max_step(u, du))
        return alpha

    def smooth(self, u: np.ndarray) -> bool:
        """Whether every term is smooth around ``u`` (:meth:`EnergyTerm.smooth`)."""
        return all(term.smooth(u) for term in self.terms)

    def begin_solve(self, u: np.ndarray, load: LoadState | float) -> None:
        """Every term's hook before a Newton solve; a term's ``force()`` is the gradient of
        the other terms at ``u`` (computed only if the term asks for it)."""
        load = as_load(load)
        for term in self.terms:
            term.begin_solve(u, load, self._force_without(term, u, load))

    def _force_without(self, skipped: EnergyTerm, u: np.ndarray,
                       load: LoadState) -> Callable[[], np.ndarray]:
        def force() -> np.ndarray:
            g = np.zeros(self.n_dofs)
            for term in self.terms:
                if term is not skipped:
                    g = g + term.gradient(u, load)
            return g
        return force

    def tangent_action(self, u: np.ndarray, load: LoadState | float,
                       du: np.ndarray) -> np.ndarray:
        """The elastic tangent times ``du`` over all dofs, matrix-free (the Dirichlet
        predictor's K_fp du_p; the other terms' curvature is left out)."""
        return self.elastic.tangent_action(u, as_load(load).temperature, du)

    def reactions(self, u: np.ndarray, load: LoadState | float) -> np.ndarray:
        """Reaction forces ``(n_nodes, dim)``: the gradient at constrained dofs, zero at free."""
        g = self.gradient(u, load)
        out = np.zeros(self.n_dofs)
        out[self.dofs.prescribed] = g[self.dofs.prescribed]
        return out.reshape(-1, self.dim)


def build_potential(model: Model, extra_terms: Sequence[EnergyTerm] = ()) -> TotalPotential:
    """The total potential of ``model``: its elastic energy, gravity (when the model has
    one), the contact barrier (when its contact options are enabled) and ``extra_terms``."""
    elastic = ElasticEnergy(model)
    terms: list[EnergyTerm] = []
    if model.gravity is not None:
        terms.append(GravityPotential(model, elastic.geometry))
    if model.contact is not None and model.contact.enabled:
        terms.append(make_contact_term(model))
    terms.extend(extra_terms)
    return TotalPotential(elastic, terms)
