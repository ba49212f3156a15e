"""Fitting a gel's free-swelling law to measured swelling ratios (``docs/calibrate.md``).

The data: temperatures with a swelling ratio each, the ratio of volumes, lengths or diameters,
referred to the dry network or to the as-prepared state (:class:`SwellingData`), and the
protocol that was followed (``"heating"``: the swollen branch is kept while it exists,
``"cooling"``: the collapsed one, ``"equilibrium"``: the state of lowest free energy). The
model: the free-swelling equilibrium of a :class:`~hydrofold.materials.gel.PNIPAMGel` at each
temperature, with some of its numbers free (``nv``, ``lambda0`` and the chi law's parameters)
and the others held; the chemical potential is the gel's (stress-free at ``lambda0`` and T_ref
unless the gel fixes ``mu``), so it moves with the fitted numbers.

Residuals are ``ln(model ratio) - ln(measured ratio)`` (a relative misfit: measurement errors
of a few per cent of the value weigh alike at every swelling). Their Jacobian comes from JAX
through the equilibrium: with ``f(lambda; T, p) = mu_eq(lambda, T, p) - mu(p) = 0``,
``d lambda/dp = -(df/dlambda)^-1 df/dp``, ``mu_eq`` the free-swelling chemical potential
(:func:`free_mu`) and ``mu(p)`` the stress-free one. ``scipy.optimize.least_squares`` (trust
region, bounds) minimises their squares; :mod:`~hydrofold.analysis.fit_statistics` gives the
errors.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
from scipy.optimize import least_squares

from .._jax import jax, jnp
from ..errors import ConfigError, ConvergenceError
from ..materials import swelling_equilibria
from ..materials.flory_huggins import coefficients_from_parameters, dry_free_energy
from ..materials.gel import PNIPAMGel
from .fit_statistics import FitStatistics, fit_statistics

__all__ = ["PROTOCOLS", "QUANTITIES", "REFERENCES", "SwellingData", "SwellingFit",
           "SwellingModel", "fit_free_swelling", "free_mu"]

QUANTITIES = ("volume", "length", "diameter")
REFERENCES = ("dry", "as-prepared")
PROTOCOLS = ("heating", "cooling", "equilibrium")
#: Default box of the network's numbers in a fit.
NETWORK_BOUNDS = {"nv": (1e-6, 10.0), "lambda0": (1.0 + 1e-6, 20.0)}


@dataclass(frozen=True)
class SwellingData:
    """Free-swelling measurements.

    temperature : ``(m,)`` K.
    ratio : ``(m,)`` the measured swelling ratio (> 0).
    quantity : ``"volume"``, ``"length"`` or ``"diameter"`` (a diameter ratio is a length
        ratio: free swelling is isotropic).
    reference : ``"dry"`` (the dry network) or ``"as-prepared"`` (the gel's reference state,
        stretch ``lambda0`` from dry).
    protocol : ``"heating"``, ``"cooling"`` or ``"equilibrium"`` (module docstring).
    label : for reports (the file).
    """

    temperature: np.ndarray
    ratio: np.ndarray
    quantity: str = "volume"
    reference: str = "dry"
    protocol: str = "equilibrium"
    label: str = "data"

    def __post_init__(self):
        T = np.asarray(self.temperature, dtype=float).reshape(-1)
        y = np.asarray(self.ratio, dtype=float).reshape(-1)
        if T.size != y.size or T.size == 0:
            raise ConfigError(self.label, f"{T.size} temperatures for {y.size} ratios")
        if not (np.all(np.isfinite(T)) and np.all(T > 0.0)):
            raise ConfigError(f"{self.label}.temperature", "every temperature must be in the "
                              "allowed range (0, inf) K")
        if not (np.all(np.isfinite(y)) and np.all(y > 0.0)):
            raise ConfigError(f"{self.label}.ratio", "every swelling ratio must be in the "
                              "allowed range (0, inf)")
        for name, value, allowed in (("quantity", self.quantity, QUANTITIES),
                                     ("reference", self.reference, REFERENCES),
                                     ("protocol", self.protocol, PROTOCOLS)):
            if value not in allowed:
                raise ConfigError(f"{self.label}.{name}", f"{value!r} is not one of "
                                  + ", ".join(repr(a) for a in allowed))
        object.__setattr__(self, "temperature", T)
        object.__setattr__(self, "ratio", y)

    @property
    def exponent(self) -> int:
        """3 for a volume ratio, 1 for a length or diameter ratio."""
        return 3 if self.quantity == "volume" else 1

    def model_ratio(self, stretch_from_dry, lambda0):
        """The ratio this data set measures, of free swelling by ``stretch_from_dry``."""
        s = stretch_from_dry if self.reference == "dry" else stretch_from_dry / lambda0
        return s ** self.exponent


def free_mu(stretch_from_dry, T, coefficients):
    """The chemical potential (kT) of free swelling by ``stretch_from_dry`` at ``T``: ``d Wd /
    d Jd`` at ``Jd = stretch^3`` along the isotropic stretch (JAX, differentiable in all
    three)."""
    def wd(Jd):
        return dry_free_energy(3.0 * Jd ** (2.0 / 3.0), Jd, T, 0.0, coefficients)
    return jax.grad(wd)(stretch_from_dry ** 3)


class SwellingModel:
    """The free-swelling equilibria of ``gel`` with the numbers ``names`` free (the others as
    the gel has them). ``theta`` is the vector of their values in the order of ``names``."""

    def __init__(self, gel: PNIPAMGel, names: Sequence[str]):
        self.gel = gel
        self.names = tuple(names)
        allowed = ("nv", "lambda0", *gel.chi.parameters)
        for name in self.names:
            if name not in allowed:
                raise ConfigError("fit", f"{name!r} is not a number of the "
                                  f"{gel.chi.name!r} gel; allowed: {', '.join(allowed)}")
        if len(set(self.names)) != len(self.names) or not self.names:
            raise ConfigError("fit", f"name one or more distinct parameters, got "
                              f"{list(self.names)}")
        law = gel.chi
        fixed = {"nv": float(gel.nv), "lambda0": float(gel.lambda0), **gel.chi_values}
        t_ref = float(gel.reference_temperature)
        mu_fixed = None if gel.mu is None else float(gel.mu)
        names_ = self.names

        def params(theta):
            return {**fixed, **{n: theta[i] for i, n in enumerate(names_)}}

        def mu_of(theta):
            p = params(theta)
            if mu_fixed is not None:
                return jnp.asarray(mu_fixed)
            return free_mu(p["lambda0"], t_ref, coefficients_from_parameters(law, p))

        def f(lam, T, theta):
            p = params(theta)
            return free_mu(lam, T, coefficients_from_parameters(law, p)) - mu_of(theta)

        self._dfdl = jax.jit(jax.vmap(jax.grad(f, 0), in_axes=(0, 0, None)))
        self._dfdp = jax.jit(jax.vmap(jax.grad(f, 2), in_axes=(0, 0, None)))
        self._mu = jax.jit(mu_of)
        self.fixed = fixed

    def values(self) -> np.ndarray:
        """The gel's own values of the free numbers."""
        return np.array([self.fixed[n] for n in self.names])

    def with_values(self, theta) -> PNIPAMGel:
        """The gel with the free numbers set to ``theta`` (validated)."""
        return self.gel.with_values(**{n: float(v) for n, v in zip(self.names, theta)})

    def mu(self, theta) -> float:
        return float(self._mu(jnp.asarray(theta, dtype=float)))

    def lambda0(self, theta) -> float:
        d = dict(zip(self.names, theta))
        return float(d.get("lambda0", self.fixed["lambda0"]))

    def stretches(self, theta, data: SwellingData) -> np.ndarray:
        """The equilibrium stretch from dry at each temperature of ``data`` on its protocol's
        branch (NaN where the gel has no equilibrium)."""
        gel = self.with_values(theta)
        mu, c = self.mu(theta), gel.coefficients
        order = np.argsort(data.temperature)
        if data.protocol == "cooling":
            order = order[::-1]
        out = np.full(data.temperature.size, np.nan)
        previous = None
        for i in order:
            T = float(data.temperature[i])
            eq = swelling_equilibria.free_swelling_stretches(T, mu, c)
            states = list(eq.stable_stretches) or list(eq.stretch_from_dry)
            if not states:
                continue
            out[i] = _branch_state(states, previous, data.protocol, T, mu, c)
            previous = out[i]
        return out

    def jacobian(self, theta, data: SwellingData, stretches: np.ndarray) -> np.ndarray:
        """``d ln(model ratio) / d theta`` ``(m, n)`` at the equilibria ``stretches``, by the
        implicit function theorem (module docstring)."""
        theta = jnp.asarray(theta, dtype=float)
        lam = jnp.asarray(np.where(np.isfinite(stretches), stretches, 2.0))
        T = jnp.asarray(data.temperature)
        dfdl = np.asarray(self._dfdl(lam, T, theta))
        dfdp = np.asarray(self._dfdp(lam, T, theta))
        dl = -dfdp / dfdl[:, None]  # d lambda / d theta
        k = data.exponent
        J = k * dl / np.asarray(lam)[:, None]
        if data.reference == "as-prepared" and "lambda0" in self.names:
            J[:, self.names.index("lambda0")] -= k / self.lambda0(np.asarray(theta))
        J[~np.isfinite(stretches)] = 0.0
        return J


def _branch_state(states, previous, protocol, T, mu, c) -> float:
    """The state a protocol is on among the stable ``states`` (stretches, ascending): the
    nearest (in ln stretch) to the previous one while there is one (a branch is followed until
    it ends); at the start, the swollen one on heating, the collapsed one on cooling; the one of
    lowest free energy at equilibrium."""
    if len(states) == 1:
        return float(states[0])
    if protocol == "equilibrium":
        G = [swelling_equilibria.free_swelling_free_energy(s, T, mu, c) for s in states]
        return float(states[int(np.argmin(G))])
    if previous is None:
        return float(states[-1] if protocol == "heating" else states[0])
    return float(min(states, key=lambda s: abs(math.log(s / previous))))


@dataclass(frozen=True)
class SwellingFit:
    """A fitted free-swelling law: the fitted ``gel``, the statistics, the model's
    ``residuals`` per data set (ln model - ln data) and the optimiser's report."""

    gel: PNIPAMGel
    statistics: FitStatistics
    data: tuple[SwellingData, ...]
    residuals: tuple[np.ndarray, ...]
    stretches: tuple[np.ndarray, ...]
    mu: float
    cost: float
    evaluations: int
    message: str
    initial: dict = field(default_factory=dict)

    @property
    def rms(self) -> float:
        """The root-mean-square relative misfit (of ln ratio)."""
        r = np.concatenate(self.residuals)
        return float(np.sqrt(np.mean(r * r)))


def _bounds(gel: PNIPAMGel, names, bounds) -> tuple[np.ndarray, np.ndarray]:
    lo, hi = [], []
    for n in names:
        b = (bounds or {}).get(n) or NETWORK_BOUNDS.get(n) or gel.chi.bound(n)
        if not b[0] < b[1]:
            raise ConfigError(f"bounds.{n}", f"needs lower < upper, got {b[0]:g}, {b[1]:g}")
        lo.append(float(b[0]))
        hi.append(float(b[1]))
    return np.array(lo), np.array(hi)


def fit_free_swelling(data: Sequence[SwellingData], gel: PNIPAMGel, names: Sequence[str],
                      bounds: dict | None = None, max_evaluations: int = 200) -> SwellingFit:
    """Fit the numbers ``names`` of ``gel`` (its values are the starting point) to the data
    sets by least squares (module docstring). ``bounds``: name -> (low, high), over the
    defaults (:data:`NETWORK_BOUNDS`, the law's). Raises ConfigError for unusable input and
    :class:`~hydrofold.errors.ConvergenceError` if the model has no equilibrium at a
    measured temperature at the optimum."""
    data = tuple(data)
    if not data:
        raise ConfigError("data", "no measurements")
    model = SwellingModel(gel, names)
    lo, hi = _bounds(gel, model.names, bounds)
    x0 = np.clip(model.values(), lo, hi)
    for name, v, a, b in zip(model.names, model.values(), lo, hi):
        if not a <= v <= b:
            raise ConfigError(f"initial.{name}", f"{v:g} is outside the bounds [{a:g}, {b:g}]")
    cache: dict = {}

    def solve(theta):
        key = tuple(np.asarray(theta, dtype=float))
        if key not in cache:
            cache.clear()
            cache[key] = [model.stretches(theta, d) for d in data]
        return cache[key]

    def residuals(theta):
        out = []
        for d, s in zip(data, solve(theta)):
            m = d.model_ratio(s, model.lambda0(theta))
            r = np.log(m) - np.log(d.ratio)
            out.append(np.where(np.isfinite(r), r, 10.0))  # no state there: a large misfit
        return np.concatenate(out)

    def jacobian(theta):
        return np.concatenate([model.jacobian(theta, d, s) for d, s in zip(data, solve(theta))])

    result = least_squares(residuals, x0, jac=jacobian, bounds=(lo, hi), x_scale="jac",
                           method="trf", max_nfev=max_evaluations, xtol=1e-12, ftol=1e-12,
                           gtol=1e-12)
    theta = result.x
    stretches = solve(theta)
    if any(not np.all(np.isfinite(s)) for s in stretches):
        raise ConvergenceError("the fitted gel has no free-swelling equilibrium at some "
                               "measured temperatures")
    r = residuals(theta)
    J = jacobian(theta)
    span = hi - lo
    at_bound = (np.abs(theta - lo) <= 1e-8 * np.where(np.isfinite(span), span, 1.0)) | (
        np.abs(theta - hi) <= 1e-8 * np.where(np.isfinite(span), span, 1.0))
    stats = fit_statistics(model.names, theta, r, J, at_bound)
    fitted = model.with_values(theta)
    split = np.cumsum([d.ratio.size for d in data])[:-1]
    return SwellingFit(fitted, stats, data, tuple(np.split(r, split)), tuple(stretches),
                       model.mu(theta), float(result.cost), int(result.nfev),
                       str(result.message), dict(zip(model.names, map(float, x0))))
