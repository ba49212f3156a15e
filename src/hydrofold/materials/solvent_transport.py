"""Solvent transport in the gel (Hong, Zhao, Zhou & Suo, JMPS 56 (2008) 1779): the solvent
content, the mobility and the incremental functional of one backward-Euler step.

Everything is per unit volume of the gel's *reference* (the as-prepared swollen state, stretch
``lambda0`` from dry; ``docs/kinetics.md`` derives each line from the dry-state theory):

- solvent content (volume of solvent per reference volume, i.e. ``v C`` with ``C`` the number of
  solvent molecules per reference volume), by molecular incompressibility
  ``v C = (Jd - 1) / lambda0^3 = det F - lambda0^-3``, obtained from the energy as
  ``-dW/dmu / s(T)`` (the Legendre transform of the free energy makes the solvent content the
  conjugate of the chemical potential ``mu``, in units kT; ``s`` the entropic factor of
  :mod:`hydrofold.materials.gel`);
- mobility (Hong et al.'s kinetic law ``j = -(c D / kT) grad_x mu`` pulled back): the nominal
  flux of solvent volume per reference area and time is ``-M Grad mu`` with
  ``M = D (v C) C_R^-1``, ``C_R = F^T F``, in units of length^2 per time when ``mu`` is in kT;
  ``D`` the diffusivity of the gel material (length^2 per unit time; time in units of l^2/D
  when D = 1);
- the incremental functional of a backward-Euler step from ``t_n`` to ``t_n + dt`` with the
  mobility frozen at ``t_n`` (``docs/kinetics.md``, "The incremental functional")::

      pi(F, mu, Grad mu) = W(F, T, mu) + s(T) [ C_n mu - dt/2 Grad mu . M_n Grad mu ]

  Its stationary point in (u, mu) is the step: d/du gives mechanical equilibrium at mu^{n+1},
  d/dmu the weak form of ``(C - C_n)/dt + Div(-M_n Grad mu) = 0``. It is convex-like in u and
  concave in mu (W is linear in mu, the flux term negative definite): a saddle point.
"""

from __future__ import annotations

from .._jax import jax, jnp
from .gel import gel_energy


def entropic_scale(T, p):
    """``s(T) = 1 + entropic (T / t_ref - 1)``: 1 without the entropic factor, T/T_ref with it
    (``p`` a gel parameter dict; JAX or floats)."""
    return 1.0 + p["entropic"] * (T / p["t_ref"] - 1.0)


def solvent_content(F, T, p, energy=gel_energy):
    """``v C = -dW/dmu / s(T)``: the solvent volume per reference volume of the gel at the 3x3
    deformation gradient ``F`` from the reference (``det F - lambda0^-3`` where admissible;
    at the energy's safe substitute ``1 - lambda0^-3`` outside). ``energy``: the gel's W
    (:func:`~hydrofold.materials.gel.law_energy` of its chi law). JAX, scalar."""
    def at_mu(mu):
        return energy(F, T, {**p, "mu": mu})
    return -jax.grad(at_mu)(p["mu"]) / entropic_scale(T, p)


def mobility(F, T, p, diffusivity, dim: int, energy=gel_energy):
    """``M = D (v C) (F^T F)^-1`` ``(dim, dim)``: the in-plane block (plane strain: F33 = 1, so
    the block of the inverse is the inverse of the block). JAX."""
    C_R = (F.T @ F)[:dim, :dim]
    return diffusivity * solvent_content(F, T, p, energy) * jnp.linalg.inv(C_R)


def step_density(F, mu, grad_mu, T, p, content_n, mobility_n, dt, energy=gel_energy):
    """The incremental functional ``pi`` per reference volume (kT/v; module docstring) at
    ``F`` (3x3), the chemical potential ``mu`` (kT) and its reference gradient ``grad_mu``
    ``(dim,)``, with the content ``content_n`` and mobility ``mobility_n`` ``(dim, dim)`` of the
    state at the step's start and the step ``dt``; ``energy`` the gel's W. JAX, scalar."""
    s = entropic_scale(T, p)
    flux = grad_mu @ (mobility_n @ grad_mu)
    return energy(F, T, {**p, "mu": mu}) + s * (content_n * mu - 0.5 * dt * flux)
