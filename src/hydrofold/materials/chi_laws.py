"""Mixing laws of the gel: the Flory-Huggins interaction parameter ``chi(T, phi, params)`` as a
value (``docs/gel.md``, "Chi laws").

A :class:`ChiLaw` is a pure JAX function of the temperature ``T`` (K), the polymer fraction
``phi`` (dimensionless, in (0, 1)) and a dict of named scalar parameters, with the names, the
defaults, the bounds a fit may use and the unit kind of each parameter (for run files and
reports). Every analysis of the gel takes the law through its coefficients
(:class:`LawCoefficients`, or the Cai-Suo :class:`~hydrofold.materials.flory_huggins.
GelCoefficients`): the finite-element energy, free swelling (all branches, stability, the
Maxwell point), kinetics, the adjoint (its parameters are design fields) and the fits of
``hydrofold calibrate``; the stress-free chemical potential follows from the law.

Shipped laws:

==========  ================================================================  =============
name        chi                                                               parameters
==========  ================================================================  =============
cai-suo     ``a0 + b0 T + (a1 + b1 T) phi`` (Cai & Suo 2011)                  a0, b0, a1, b1
tanh        ``(chi_low + chi_high)/2                                          chi_low,
            + (chi_high - chi_low)/2 tanh((T - T_t)/width)``                  chi_high,
                                                                              transition_
                                                                              temperature,
                                                                              transition_width
user        any ``chi(T, phi, params)`` written with ``jax.numpy``            its own
==========  ================================================================  =============

Sign convention of the smooth step: ``chi -> chi_low`` well below the transition temperature
``T_t`` (a good solvent: the gel is swollen when cold) and ``chi -> chi_high`` well above it
(a poor solvent: the gel collapses when warm), the convention of the thermo-responsive gel
literature: ``(chi_L + chi_H)/2 - (chi_H - chi_L)/2 tanh((T_t - T)/Delta)`` is the same
function, since tanh is odd.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field

from .._jax import jnp
from ..errors import ConfigError

__all__ = ["CAI_SUO", "LAWS", "TANH", "ChiLaw", "chi_law", "user_chi_law"]

#: Parameter kinds (for quantity strings in run files): ``"dimensionless"``,
#: ``"inverse_temperature"``, ``"temperature"``, ``"temperature_difference"``.
KINDS = ("dimensionless", "inverse_temperature", "temperature", "temperature_difference")


@dataclass(frozen=True, eq=False)
class ChiLaw:
    """A mixing law ``chi(T, phi, params)``.

    Attributes
    ----------
    name : ``"cai-suo"``, ``"tanh"`` or a user law's label.
    function : ``chi(T, phi, params) -> chi`` with ``jax.numpy`` (``T`` in K, ``phi`` the
        polymer fraction, ``params`` a dict of scalars by the names below); broadcasts.
    parameters : the parameter names, in order.
    defaults : a default per name (a user law: the values its run file gave).
    kinds : the unit kind per name (:data:`KINDS`).
    bounds : ``(low, high)`` per name, the default box of a fit (``-inf``/``inf`` allowed).
    linear_in_temperature : chi is affine in T at every phi. Then the free-swelling
        temperature at a given state is explicit (``docs/gel.md``); otherwise it is found by
        a root search in T (any law).
    source : ``(module file, function name)`` of a user law (for the run-file table), else
        None.

    Laws compare by identity (two loads of one user function are two laws); the shipped
    ones are module constants.
    """

    name: str
    function: Callable
    parameters: tuple[str, ...]
    defaults: Mapping[str, float]
    kinds: Mapping[str, str] = field(default_factory=dict)
    bounds: Mapping[str, tuple[float, float]] = field(default_factory=dict)
    linear_in_temperature: bool = False
    source: tuple[str, str] | None = None

    def __repr__(self) -> str:
        return f"ChiLaw({self.name!r})"

    def __call__(self, T, phi, params: Mapping[str, float]):
        return self.function(T, phi, params)

    def kind(self, name: str) -> str:
        return self.kinds.get(name, "dimensionless")

    def bound(self, name: str) -> tuple[float, float]:
        return self.bounds.get(name, (-math.inf, math.inf))

    def values(self, given: Mapping[str, float] | None = None, owner: str = "gel"
               ) -> tuple[float, ...]:
        """The parameter values in order: ``given`` over the defaults, each a finite float
        within its bounds (ConfigError naming ``owner.name`` otherwise); unknown names are
        errors."""
        given = dict(given or {})
        unknown = [k for k in given if k not in self.parameters]
        if unknown:
            raise ConfigError(f"{owner}.{unknown[0]}", f"not a parameter of the {self.name!r} "
                              f"chi law; its parameters: {', '.join(self.parameters)}")
        out = []
        for name in self.parameters:
            value = given.get(name, self.defaults.get(name))
            where = f"{owner}.{name}"
            if value is None:
                raise ConfigError(where, f"required by the {self.name!r} chi law")
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                try:
                    value = float(value)
                except (TypeError, ValueError):
                    raise ConfigError(where, f"expected a number, got {value!r}") from None
            value = float(value)
            lo, hi = self.bound(name)
            if not math.isfinite(value) or not lo <= value <= hi:
                raise ConfigError(where, f"{value!r} is outside the allowed range "
                                  f"[{lo:g}, {hi:g}]")
            out.append(value)
        return tuple(out)


def _cai_suo(T, phi, p):
    return p["a0"] + p["b0"] * T + (p["a1"] + p["b1"] * T) * phi


def _tanh(T, phi, p):
    half_sum = 0.5 * (p["chi_low"] + p["chi_high"])
    half_step = 0.5 * (p["chi_high"] - p["chi_low"])
    return half_sum + half_step * jnp.tanh((T - p["transition_temperature"])
                                           / p["transition_width"]) + 0.0 * phi


#: Cai & Suo (2011) PNIPAM: chi = a0 + b0 T + (a1 + b1 T) phi (b0, b1 in 1/K).
CAI_SUO = ChiLaw(
    "cai-suo", _cai_suo, ("a0", "b0", "a1", "b1"),
    {"a0": -12.947, "b0": 0.04496, "a1": 17.92, "b1": -0.0569},
    {"a0": "dimensionless", "b0": "inverse_temperature", "a1": "dimensionless",
     "b1": "inverse_temperature"},
    linear_in_temperature=True)

#: The smooth step of the thermo-responsive gel literature (DESIGN.md 1.7; the defaults are
#: the Anand-Stewart FEniCS thermo-gel example's chi_L = 0.1, chi_H = 0.7, T_T = 307 K,
#: Delta = 5 K). chi does not depend on phi.
TANH = ChiLaw(
    "tanh", _tanh, ("chi_low", "chi_high", "transition_temperature", "transition_width"),
    {"chi_low": 0.1, "chi_high": 0.7, "transition_temperature": 307.0,
     "transition_width": 5.0},
    {"chi_low": "dimensionless", "chi_high": "dimensionless",
     "transition_temperature": "temperature", "transition_width": "temperature_difference"},
    {"transition_temperature": (0.0, math.inf), "transition_width": (1e-6, math.inf)})

#: The shipped laws by name.
LAWS: dict[str, ChiLaw] = {CAI_SUO.name: CAI_SUO, TANH.name: TANH}


def chi_law(law: str | ChiLaw, field: str = "chi") -> ChiLaw:
    """A law by name (``"cai-suo"``, ``"tanh"``) or the law itself."""
    if isinstance(law, ChiLaw):
        return law
    if isinstance(law, str) and law.lower() in LAWS:
        return LAWS[law.lower()]
    raise ConfigError(field, f"unknown chi law {law!r}; allowed: 'cai-suo', 'tanh', 'user' "
                      "(a function chi(T, phi, params) of a Python file)")


def user_chi_law(function: Callable, defaults: Mapping[str, float], name: str = "user",
                 source: tuple[str, str] | None = None,
                 bounds: Mapping[str, tuple[float, float]] | None = None) -> ChiLaw:
    """A law from any ``chi(T, phi, params)`` written with ``jax.numpy``; ``defaults`` names
    its parameters (their values: those of the run file). Checked once at (300 K, 0.2): it
    must give a finite number."""
    if not callable(function):
        raise ConfigError("chi_function", f"{function!r} is not callable")
    params = {k: float(v) for k, v in defaults.items()}
    try:
        value = float(function(300.0, 0.2, {k: jnp.asarray(v) for k, v in params.items()}))
    except Exception as exc:  # noqa: BLE001 (any error of user code is an input error)
        text = str(exc).strip().splitlines()
        raise ConfigError("chi_function", f"chi(T=300, phi=0.2, params) failed: "
                          f"{type(exc).__name__}: {text[0] if text else ''}") from None
    if not math.isfinite(value):
        raise ConfigError("chi_function", f"chi(T=300, phi=0.2, params) = {value}; it must "
                          "be finite")
    return ChiLaw(name, function, tuple(params), params, {}, dict(bounds or {}), False, source)
