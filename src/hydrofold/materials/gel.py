"""The temperature-sensitive PNIPAM hydrogel (Hong et al. 2008; Cai & Suo 2011).

Energy per unit *reference* volume, units kT/v (about 4e7 Pa at room temperature), with ``F``
the deformation gradient from the as-prepared, free-swollen, stress-free reference (isotropic
stretch ``lambda0`` from the dry network; ``docs/gel.md``)::

    Fd = lambda0 F,  Jd = lambda0^3 det F,  I1d = lambda0^2 tr(F^T F),  phi = 1/Jd
    W(F, T) = s(T) Wd(I1d, Jd, T, mu) / lambda0^3

with Wd the dry free energy of :func:`~hydrofold.materials.flory_huggins.dry_free_energy`::

    Wd = 1/2 Nv (I1d - 3 - 2 ln Jd) + (Jd - 1) ln(1 - 1/Jd) + chi(T, phi) (1 - 1/Jd) - mu (Jd - 1)
    chi(T, phi) = A0 + B0 T + (A1 + B1 T) phi        (Cai & Suo; the default)

or any other mixing law of :mod:`~hydrofold.materials.chi_laws` (``chi = "tanh"``, a user's),
each with its own energy function (:func:`law_energy`; Cai & Suo's is :data:`gel_energy`).
``mu`` (units kT) is the chemical potential of the solvent, held fixed; ``s(T)`` is the entropic
factor (below). The mixing term is the Flory-Rehner form of Hong et al.; the paper's printed
equation (2), taken literally, lacks ``+chi`` and gives wrong swelling for chi depending on phi
(see ``docs/gel.md``).

Entropic factor
---------------
Every term of Wd is an entropy times T (network elasticity, mixing, and mu when mu is measured
in units of the current kT). Normalizing by kT_ref/v therefore gives ``s(T) = T / T_ref``. The
paper's UHYPER used fixed normalized constants, i.e. ``s = 1``. :data:`ENTROPIC_FACTOR_DEFAULT`
(``False``: s = 1, as in the paper) is the one place where the default is set. Because s(T)
multiplies the whole of Wd, it never moves a free-swelling equilibrium; it scales the gel's
stresses and stiffness relative to the inert passive polymers by T/T_ref (about 5% at 284 K).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass, field, fields, replace
from functools import lru_cache
from typing import Any

import numpy as np

from .._jax import jax, jnp
from ..errors import ConfigError, check_range
from . import swelling_equilibria
from .chi_laws import CAI_SUO, LAWS, ChiLaw, chi_law
from .flory_huggins import (
    CAI_SUO_2011,
    Coefficients,
    GelCoefficients,
    coefficients_from_parameters,
    dry_free_energy,
    make_coefficients,
)
from .invariants import IsotropicCondition, IsotropicEnergy

#: Default of :attr:`PNIPAMGel.entropic_factor`: ``False`` multiplies the energy by 1 at every
#: temperature (the paper's fixed normalized constants); ``True`` by T/T_ref.
ENTROPIC_FACTOR_DEFAULT = False


def _gel(I1, I2, J, T, p):
    """W of the PNIPAM gel in the invariants of F (I1 = tr F^T F, J = det F); see
    :data:`gel_energy`."""
    lambda0 = p["lambda0"]
    l0_cubed = lambda0**3
    Jd = l0_cubed * J
    ok = (J > 0.0) & (Jd > 1.0)
    Jd = jnp.where(ok, Jd, l0_cubed)
    Wd = dry_free_energy(lambda0**2 * I1, Jd, T, p["mu"], GelCoefficients.from_parameters(p))
    scale = 1.0 + p["entropic"] * (T / p["t_ref"] - 1.0)
    return scale * Wd / l0_cubed


def _gel_admissible(I1, I2, J, T, p):
    """(det F > 0) & (lambda0^3 det F > 1)."""
    return (J > 0.0) & (p["lambda0"] ** 3 * J > 1.0)


#: W(F, T) of the PNIPAM gel per unit reference volume (kT/v); see the module docstring.
#: ``F`` 3x3 from the swollen reference (plane strain: F33 = 1); ``T`` in K; ``p`` a dict of
#: scalars with keys ``nv, lambda0, a0, b0, a1, b1, mu, entropic (0 or 1), t_ref``.
#: Defined where ``det F > 0`` and ``Jd > 1`` (wetter than dry). Outside, the energy and its
#: derivatives are evaluated at the safe substitute ``Jd = lambda0^3`` (the reference volume)
#: so that they stay finite (no NaN in gradients through ``jnp.where``); the assembly rejects
#: such states by :data:`gel_admissible` before using them. An isotropic energy
#: (:class:`~hydrofold.materials.invariants.IsotropicEnergy`): it depends on F through
#: tr(F^T F) and det F only.
gel_energy = IsotropicEnergy(_gel)
#: ``(det F > 0) & (lambda0^3 det F > 1)``: positive volume and wetter than dry.
gel_admissible = IsotropicCondition(_gel_admissible)


@lru_cache(maxsize=None)
def law_energy(law: ChiLaw) -> IsotropicEnergy:
    """W(F, T, p) of the gel with the mixing law ``law``: :data:`gel_energy` for Cai & Suo's,
    else the same energy with ``chi`` the law's (``p`` holds ``nv``, the law's parameters,
    ``lambda0, mu, entropic, t_ref``). One object per law, so that cells of one law are
    assembled together and compiled once."""
    if law is CAI_SUO:
        return gel_energy

    def w(I1, I2, J, T, p):
        lambda0 = p["lambda0"]
        l0_cubed = lambda0**3
        Jd = l0_cubed * J
        ok = (J > 0.0) & (Jd > 1.0)
        Jd = jnp.where(ok, Jd, l0_cubed)
        Wd = dry_free_energy(lambda0**2 * I1, Jd, T, p["mu"],
                             coefficients_from_parameters(law, p))
        scale = 1.0 + p["entropic"] * (T / p["t_ref"] - 1.0)
        return scale * Wd / l0_cubed

    w.__qualname__ = f"gel_energy[{law.name}]"
    return IsotropicEnergy(w)


@lru_cache(maxsize=None)
def _tangent_about_state(law: ChiLaw):
    """d2W/dF2 about an isotropically stretched state ``stretch * I`` (from the reference), W
    per unit volume of that state as a function of F measured from it; traced arguments,
    compiled once per law."""
    energy = law_energy(law)

    def about_state(F, stretch, T, p):
        return energy(F * stretch, T, p) / stretch**3
    return jax.jit(jax.hessian(about_state))


@dataclass(frozen=True)
class PNIPAMGel:
    """The PNIPAM gel as a :class:`~hydrofold.materials.base.Material`.

    Parameters
    ----------
    nv : Nv, network shear modulus of the dry network in kT/v (> 0).
    lambda0 : isotropic swelling stretch of the reference from the dry network (> 1).
    a0, b0, a1, b1 : chi(T, phi) = a0 + b0 T + (a1 + b1 T) phi (b0, b1 in 1/K), the
        parameters of Cai & Suo's law (the default ``chi``).
    chi : the mixing law: a :class:`~hydrofold.materials.chi_laws.ChiLaw` or its name
        (``"cai-suo"``, ``"tanh"``).
    chi_parameters : the parameters of any other law by name (its defaults for those not
        given); empty for Cai & Suo's, whose numbers are ``a0 ... b1``. With ``nv`` the law
        and its parameters are the gel's :attr:`coefficients`.
    mu : chemical potential in kT; ``None`` derives it so that the reference is stress-free at
        ``reference_temperature`` (:meth:`stress_free_mu`).
    reference_temperature : T_ref in K (> 0).
    entropic_factor : multiply the energy by T/T_ref (default
        :data:`ENTROPIC_FACTOR_DEFAULT`, off).
    name, density : label, and mass per reference volume for gravity.
    diffusivity : D of the solvent in the gel (length^2 per unit time, > 0; default 1: time
        in units of l^2/D), used by swelling kinetics only
        (:mod:`hydrofold.materials.solvent_transport`, ``docs/kinetics.md``); equilibrium
        never depends on it.

    Defaults are Cai & Suo (2011) PNIPAM; :meth:`pnipam` is the named preset.
    """

    nv: float = CAI_SUO_2011.nv
    lambda0: float = swelling_equilibria.LAMBDA0_DEFAULT
    a0: float = CAI_SUO_2011.a0
    b0: float = CAI_SUO_2011.b0
    a1: float = CAI_SUO_2011.a1
    b1: float = CAI_SUO_2011.b1
    mu: float | None = None
    reference_temperature: float = swelling_equilibria.T_REF_DEFAULT
    entropic_factor: bool = ENTROPIC_FACTOR_DEFAULT
    name: str = "gel"
    density: float = 0.0
    diffusivity: float = 1.0
    chi: ChiLaw = CAI_SUO
    chi_parameters: Mapping[str, float] = field(default_factory=dict, hash=False)
    kind = "gel"

    def __post_init__(self):
        self._check_law()
        lower = {"nv": 0.0, "lambda0": 1.0, "reference_temperature": 0.0, "density": 0.0,
                 "diffusivity": 0.0}
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name in ("name", "entropic_factor", "chi", "chi_parameters") or (
                    f.name == "mu" and value is None):
                continue
            low = lower.get(f.name)
            field = f"{self.name}.{f.name}"
            v = check_range(field, value, low, None, low_inclusive=f.name == "density")
            if not np.isfinite(v):
                lo = "-inf" if low is None else f"{low:g}"
                lb = "[" if f.name == "density" else "("
                raise ConfigError(field, f"{v} is not finite; allowed range {lb}{lo}, inf)")
        if not isinstance(self.entropic_factor, (bool, np.bool_)):
            raise ConfigError(f"{self.name}.entropic_factor",
                              f"expected true or false, got {self.entropic_factor!r}")

    def _check_law(self):
        law = chi_law(self.chi, f"{self.name}.chi")
        object.__setattr__(self, "chi", law)
        given = dict(self.chi_parameters or {})
        if law is CAI_SUO:
            if given:
                raise ConfigError(f"{self.name}.{next(iter(given))}", "not a parameter of the "
                                  "'cai-suo' chi law; its parameters: a0, b0, a1, b1")
        else:
            for key in ("a0", "b0", "a1", "b1"):
                if getattr(self, key) != CAI_SUO.defaults[key]:
                    raise ConfigError(f"{self.name}.{key}", f"a parameter of the 'cai-suo' chi "
                                      f"law; the {law.name!r} law takes "
                                      f"{', '.join(law.parameters)}")
            given = dict(zip(law.parameters, law.values(given, self.name)))
        object.__setattr__(self, "chi_parameters", given)

    @classmethod
    def pnipam(cls, **overrides: Any) -> PNIPAMGel:
        """Cai & Suo (2011) PNIPAM as used by Guo et al. (2013): A0 = -12.947, B0 = 0.04496 /K,
        A1 = 17.92, B1 = -0.0569 /K, Nv = 0.01, lambda0 = 1.5, T_ref = 300 K, mu stress-free
        at T_ref (-0.0343). Any field may be overridden by keyword, and with ``chi`` another
        law (``chi="tanh"``) whose parameters are keywords too (or ``chi_parameters``)."""
        base = cls(lambda0=swelling_equilibria.LAMBDA0_DEFAULT,
                   reference_temperature=swelling_equilibria.T_REF_DEFAULT, **asdict(CAI_SUO_2011))
        if not overrides:
            return base
        overrides = dict(overrides)
        law = chi_law(overrides.get("chi", CAI_SUO), f"{overrides.get('name', 'gel')}.chi")
        own = {f.name for f in fields(cls)}
        chi_values = dict(overrides.pop("chi_parameters", None) or {})
        for key in [k for k in overrides if k not in own]:
            if law is not CAI_SUO and key in law.parameters:
                chi_values[key] = overrides.pop(key)
            elif other := [n for n, w in LAWS.items() if key in w.parameters]:
                raise ConfigError(f"{overrides.get('name', 'gel')}.{key}", f"a parameter of "
                                  f"the {other[0]!r} chi law; set chi = {other[0]!r}")
            else:
                allowed = sorted(own - {"chi_parameters"}) + (
                    list(law.parameters) if law is not CAI_SUO else [])
                raise ConfigError(f"{overrides.get('name', 'gel')}.{key}", "unknown gel "
                                  f"parameter; allowed: {', '.join(allowed)}")
        if law is not CAI_SUO:
            overrides.update({k: CAI_SUO.defaults[k] for k in ("a0", "b0", "a1", "b1")
                              if k not in overrides})
        return replace(base, **overrides, chi_parameters=chi_values)

    @property
    def chi_values(self) -> dict[str, float]:
        """The parameters of the gel's chi law by name (``a0 ... b1`` for Cai & Suo's)."""
        if self.chi is CAI_SUO:
            return {k: float(getattr(self, k)) for k in CAI_SUO.parameters}
        return {k: float(self.chi_parameters[k]) for k in self.chi.parameters}

    def with_values(self, **values: Any) -> PNIPAMGel:
        """This gel with fields or chi-law parameters (by name) changed, validated again."""
        chi = {k: values.pop(k) for k in list(values)
               if self.chi is not CAI_SUO and k in self.chi.parameters}
        if chi:
            values["chi_parameters"] = {**self.chi_parameters, **chi}
        return replace(self, **values)

    # ----------------------------------------------------------------------------------------

    @property
    def coefficients(self) -> Coefficients:
        """``GelCoefficients(nv, a0, b0, a1, b1)`` of this gel with Cai & Suo's law, else the
        :class:`~hydrofold.materials.flory_huggins.LawCoefficients` of its law."""
        if self.chi is CAI_SUO:
            return GelCoefficients(self.nv, self.a0, self.b0, self.a1, self.b1)
        return make_coefficients(self.chi, self.nv, self.chi_parameters, self.name)

    def stress_free_mu(self) -> float:
        """The mu (kT) for which the reference (stretch lambda0 from dry) is stress-free at
        ``reference_temperature``: -0.03430 for the preset."""
        return swelling_equilibria.stress_free_mu(
            float(self.lambda0), float(self.reference_temperature), self.coefficients)

    @property
    def chemical_potential(self) -> float:
        """The mu in use: ``mu`` if given, else :meth:`stress_free_mu`."""
        return self.stress_free_mu() if self.mu is None else float(self.mu)

    def parameters(self) -> Mapping[str, Any]:
        if self.chi is CAI_SUO:
            p: dict[str, float] = asdict(self.coefficients)
        else:
            p = {"nv": float(self.nv), **self.chi_values}
        p.update(lambda0=float(self.lambda0), mu=self.chemical_potential,
                 entropic=1.0 if self.entropic_factor else 0.0,
                 t_ref=float(self.reference_temperature))
        return p

    def energy_fn(self):
        return law_energy(self.chi)

    def admissible_fn(self):
        return gel_admissible

    def volumetric_split(self):
        return None

    # ----------------------------------------------------------------------------------------

    def network_shear_modulus(self) -> float:
        """Nv / lambda0 (kT/v): the small-strain shear modulus of the stress-free swollen
        network (0.00667 for the preset), times T/T_ref with the entropic factor."""
        return float(self.nv) / float(self.lambda0)

    def free_swelling(self, T: float) -> swelling_equilibria.SwellingEquilibria:
        """Every free-swelling equilibrium at ``T`` with this gel's mu."""
        return swelling_equilibria.free_swelling_stretches(T, self.chemical_potential,
                                                           self.coefficients)

    def small_strain_moduli(self, T: float | None = None) -> tuple[float, float, float, float]:
        """``(E, nu, K, G)`` (kT/v) of the gel at fixed mu, linearized about its stress-free,
        freely swollen state at ``T`` (default ``reference_temperature``, where that state is
        the reference F = I), from the AD tangent of W.

        The state is ``F0 = (lambda_T / lambda0) I`` with ``lambda_T`` the stable free-swelling
        stretch at T (the one nearest lambda0 if the gel is bistable there); the energy per
        volume of that state, ``W'(F') = W(F' F0) / det F0``, is stress-free at ``F' = I`` and
        its tangent ``A = d2W'/dF'2`` there is the isotropic elasticity tensor:
        ``G = A_1212``, ``lambda = A_1122``, ``K = lambda + 2G/3``, ``E = 9KG/(3K + G)``,
        ``nu = (3K - 2G)/(2(3K + G))``. Analytically ``G = Nv / lambda_T`` and
        ``K = -phi dmu_eq/dphi`` at ``phi = lambda_T^-3`` (times T/T_ref with the entropic
        factor). For the preset at 300 K: G = Nv/lambda0 = 0.00667, K = 0.0471, E = 0.0191,
        nu = 0.432.
        """
        T = float(self.reference_temperature) if T is None else check_range("T", T, 0.0, None)
        l0 = float(self.lambda0)
        if T == float(self.reference_temperature) and self.mu is None:
            stretch = 1.0
        else:
            stable = self.free_swelling(T).stable_stretches
            if not stable:
                raise ConfigError("T", f"no stable free-swelling state at {T:g} K")
            stretch = min(stable, key=lambda s: abs(s - l0)) / l0
        A = np.asarray(_tangent_about_state(self.chi)(jnp.eye(3), jnp.asarray(stretch), T,
                                                      self.parameters()))
        G = float(A[0, 1, 0, 1])
        lam = float(A[0, 0, 1, 1])
        K = lam + 2.0 * G / 3.0
        E = 9.0 * K * G / (3.0 * K + G)
        nu = (3.0 * K - 2.0 * G) / (2.0 * (3.0 * K + G))
        return E, nu, K, G
