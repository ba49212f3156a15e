"""Homogeneous swelling equilibria of the PNIPAM gel (scipy root finding; derivatives by JAX).

The gel (Hong et al. 2008; Cai & Suo 2011; ``docs/gel.md``) has, per unit *dry* volume and in
units of kT/v, the free energy of :mod:`~hydrofold.materials.flory_huggins`, its coefficients
one :class:`~hydrofold.materials.flory_huggins.GelCoefficients` argument (default
``CAI_SUO_2011``), after the Legendre transform that makes the chemical potential ``mu``
(units kT) the control variable::

    Wd = 1/2 Nv (I1d - 3 - 2 ln Jd) + (Jd - 1) ln(1 - 1/Jd) + chi(T, phi) (1 - 1/Jd) - mu (Jd - 1)
    chi(T, phi) = A0 + B0 T + (A1 + B1 T) phi,   phi = 1/Jd,

with ``Fd`` the deformation gradient from the dry network, ``Jd = det Fd`` and
``I1d = tr(Fd^T Fd)``. ``d/dJd`` of the mixing and chi terms is the *mixing chemical potential*

    g(phi, T) = ln(1 - phi) + phi + (chi0 - chi1) phi^2 + 2 chi1 phi^3,
    chi0 = A0 + B0 T,  chi1 = A1 + B1 T.

Every homogeneous state studied here has one free stretch ``s`` (the others fixed or tied to
it) and is in equilibrium when ``mu = g(phi, T) + Nv e(phi)``, with ``e`` the network term of
the case:

==========================  ===========================  ================================
case                        free stretch ``s`` (dry)     ``e(phi)``
==========================  ===========================  ================================
free (isotropic)            ``s = phi^(-1/3)``           ``phi^(1/3) - phi``
laterally constrained       ``s = lambda3``,             ``(lambda3 - 1/lambda3) / l0^2``
(in-plane ``l0`` fixed)     ``phi = 1/(l0^2 lambda3)``
plane strain                ``s = lambda1 = lambda2``,   ``1/l0 - phi``
(out-of-plane ``l0``)       ``phi = 1/(l0 s^2)``
==========================  ===========================  ================================

(derivations in the docstrings below and in ``docs/gel.md``). These closed forms are the
tests' oracles; the code takes ``g`` and ``Nv e`` as ``d/dJd`` of Wd's mixing and network terms
along the case's family of states, and every further derivative by JAX from Wd itself.

For Cai & Suo's law the right-hand side is linear in T (chi is), ``g = g0(phi) + T g1(phi)``,
so at fixed ``mu`` the temperature of an equilibrium is an explicit function of ``phi``
(:func:`equilibrium_temperature`); that is how the branches, the bistable range and the
Maxwell temperature are found without missing any. For any other mixing law
(:mod:`~hydrofold.materials.chi_laws`) T(phi) is the root in T of ``mu_eq(phi, T) = mu``,
searched in a window of temperatures (:mod:`~hydrofold.materials.implicit_temperature`; the
law must make ``mu_eq`` rise with T there, as a gel that shrinks on heating does), and
everything else follows as for the linear law. The coefficients are a
:class:`~hydrofold.materials.flory_huggins.GelCoefficients` (Cai & Suo) or a
:class:`~hydrofold.materials.flory_huggins.LawCoefficients` (any law).

A state is *stable* (a minimum of the free energy along its free stretch) where
``d mu_eq / d s > 0``, i.e. ``d mu_eq / d phi < 0``.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.optimize import brentq

from .._jax import jax
from ..errors import ConfigError, check_range
from . import implicit_temperature as implicit
from ._kernel import NumpyKernel
from .flory_huggins import (
    CAI_SUO_2011,
    Coefficients,
    GelCoefficients,
    LawCoefficients,
    dry_free_energy,
    mixing_free_energy,
    network_free_energy,
)

#: The as-prepared state of the paper: stretch from dry and its temperature (K).
LAMBDA0_DEFAULT = 1.5
T_REF_DEFAULT = 300.0

FREE = "free"
CONSTRAINED = "laterally-constrained"
PLANE_STRAIN = "plane-strain"

# Where the equilibria are searched: polymer fraction phi in [_PHI_MIN, 1 - _ONE_MINUS_MIN],
# i.e. stretches from dry below ~1e4 (free swelling). Dense grid: log-spaced near 0 and 1,
# uniform in between.
_PHI_MIN = 1e-12
_ONE_MINUS_MIN = 1e-15
_GRID = np.unique(np.concatenate([
    np.geomspace(_PHI_MIN, 1e-2, 600),
    np.linspace(1e-3, 1.0 - 1e-3, 20001),
    1.0 - np.geomspace(1e-2, _ONE_MINUS_MIN, 600),
]))
_BRENTQ = {"xtol": 1e-15, "rtol": 4 * np.finfo(float).eps, "maxiter": 200}


# --------------------------------------------------------------------------------------------
# Results


@dataclass(frozen=True)
class SwellingEquilibria:
    """Every homogeneous equilibrium of one swelling case at one temperature.

    Attributes
    ----------
    case : ``"free"``, ``"laterally-constrained"`` or ``"plane-strain"``.
    temperature : K.
    mu : chemical potential (kT).
    stretch_from_dry : the free stretch at each equilibrium, ascending (free: the isotropic
        stretch; laterally constrained: the thickness stretch lambda3; plane strain: the equal
        in-plane stretches).
    stable : per equilibrium, whether it is a minimum of the free energy along the free stretch.
    fixed_stretch : the stretch from dry held fixed (in-plane for the laterally constrained
        layer, out-of-plane in plane strain); ``None`` for free swelling.
    constraint_stress : per equilibrium, the true (Cauchy) stress in the fixed direction(s), in
        kT/v (times T/T_ref when the entropic factor is on); zero for free swelling. Negative is
        compressive: a swelling layer pushes on its substrate.
    """

    case: str
    temperature: float
    mu: float
    stretch_from_dry: tuple[float, ...]
    stable: tuple[bool, ...]
    fixed_stretch: float | None = None
    constraint_stress: tuple[float, ...] = ()

    @property
    def n_equilibria(self) -> int:
        return len(self.stretch_from_dry)

    @property
    def volume_ratio(self) -> tuple[float, ...]:
        """Jd = swollen volume / dry volume = 1/phi, per equilibrium."""
        return tuple(1.0 / p for p in self.polymer_fraction)

    @property
    def polymer_fraction(self) -> tuple[float, ...]:
        """phi = 1/Jd per equilibrium."""
        return tuple(_phi_of_stretch(self.case, s, self.fixed_stretch)
                     for s in self.stretch_from_dry)

    @property
    def stable_stretches(self) -> tuple[float, ...]:
        return tuple(s for s, ok in zip(self.stretch_from_dry, self.stable) if ok)

    def stretch_from_reference(self, lambda0: float) -> tuple[float, ...]:
        """The free stretch measured from a reference swollen isotropically by ``lambda0``."""
        return tuple(s / lambda0 for s in self.stretch_from_dry)


# --------------------------------------------------------------------------------------------
# The derivatives of Wd, by JAX. Scalar functions of phi; T, mu, the fixed stretch and the
# GelCoefficients are traced arguments, so each is compiled once whatever their values.


def _g(phi, T, c):
    """g(phi, T): d/dJd of the mixing and chi terms of Wd at Jd = 1/phi (kT). Carrying the
    state as Jd moves phi by ~1e-16, so g differs from its closed form by ~1e-16 / (1 - phi):
    harmless for the roots and stability signs, visible only near the dry state phi = 1."""
    return jax.grad(mixing_free_energy)(1.0 / phi, T, c)


_dg_dphi = jax.grad(_g)


def _g0(phi, c):
    """The T-independent part of g = g0 + T g1."""
    return _g(phi, 0.0, c)


def _g1(phi, c):
    """The coefficient of T in g: dg/dT, exact because g is linear in T (chi is)."""
    return jax.grad(_g, argnums=1)(phi, 0.0, c)


def _network_potential(case: str) -> Callable:
    """``Nv e(phi)`` of a case as a scalar function ``(phi, fixed, nv)``: d/dJd of Wd's
    network term along the case's family of states, at Jd = 1/phi."""
    if case == FREE:            # Fd = s I: Jd = s^3, I1d = 3 s^2
        def I1d(Jd, fixed):  # noqa: N802 (the invariant I1d, as in the docs)
            return 3.0 * Jd ** (2.0 / 3.0)
    elif case == CONSTRAINED:   # Fd = diag(l0, l0, s): Jd = l0^2 s
        def I1d(Jd, fixed):  # noqa: N802 (the invariant I1d, as in the docs)
            s = Jd / (fixed * fixed)
            return 2.0 * fixed * fixed + s * s
    else:                       # plane strain, Fd = diag(s, s, l0): Jd = l0 s^2
        def I1d(Jd, fixed):  # noqa: N802 (the invariant I1d, as in the docs)
            return 2.0 * Jd / fixed + fixed * fixed

    def potential(phi, fixed, nv):
        return jax.grad(lambda Jd: network_free_energy(I1d(Jd, fixed), Jd, nv))(1.0 / phi)

    return potential


def _equilibrium_kernels(case: str) -> tuple[NumpyKernel, NumpyKernel]:
    """``(mu_eq, d mu_eq / d phi)`` of a case, as kernels of ``(phi, T, fixed, c)``."""
    network = _network_potential(case)
    d_network = jax.grad(network)

    def mu_eq(phi, T, fixed, c):
        return _g(phi, T, c) + network(phi, fixed, c.nv)

    def slope(phi, T, fixed, c):
        return _dg_dphi(phi, T, c) + d_network(phi, fixed, c.nv)

    return NumpyKernel(mu_eq), NumpyKernel(slope)


_EQUILIBRIUM = {case: _equilibrium_kernels(case) for case in (FREE, CONSTRAINED, PLANE_STRAIN)}
_free_network = _network_potential(FREE)


def _temperature(phi, mu, c):
    """T(phi) = (mu - g0 - Nv e) / g1 of free swelling at fixed mu (K)."""
    return (mu - _g0(phi, c) - _free_network(phi, None, c.nv)) / _g1(phi, c)


_TEMPERATURE = NumpyKernel(_temperature)
_DTEMPERATURE = NumpyKernel(jax.grad(_temperature))
_G = NumpyKernel(_g)
_G1 = NumpyKernel(_g1, n_arrays=1)
_FREE_ENERGY = NumpyKernel(lambda s, T, mu, c: dry_free_energy(3.0 * s * s, s**3, T, mu, c),
                       n_arrays=3)


# --------------------------------------------------------------------------------------------
# Validation, and the chemical potential


def _coefficients(coefficients) -> Coefficients:
    if not isinstance(coefficients, (GelCoefficients, LawCoefficients)):
        raise ConfigError("coefficients", "expected a GelCoefficients or LawCoefficients, "
                          f"got {type(coefficients).__name__}")
    return coefficients


def _check_temperature(T: float, field: str = "T") -> float:
    T = check_range(field, T, 0.0, None)
    if not np.isfinite(T):
        raise ConfigError(field, f"{T} is outside the allowed range (0, inf)")
    return T


def _check_mu(mu: float) -> float:
    if not np.isfinite(mu := check_range("mu", mu)):
        raise ConfigError("mu", f"{mu} is not finite; allowed range (-inf, inf)")
    return mu


def _phi_of_stretch(case: str, s, fixed):
    s = np.asarray(s, dtype=float)
    if case == FREE:
        out = s ** -3.0
    elif case == CONSTRAINED:
        out = 1.0 / (fixed * fixed * s)
    else:
        out = 1.0 / (fixed * s * s)
    return float(out) if out.ndim == 0 else out


def _stretch_of_phi(case: str, phi, fixed):
    phi = np.asarray(phi, dtype=float)
    if case == FREE:
        return np.cbrt(1.0 / phi)
    if case == CONSTRAINED:
        return 1.0 / (fixed * fixed * phi)
    return np.sqrt(1.0 / (fixed * phi))


def mixing_chemical_potential(phi, T, coefficients: Coefficients = CAI_SUO_2011):
    """g(phi, T) = ln(1 - phi) + phi + (chi0 - chi1) phi^2 + 2 chi1 phi^3 (kT): the mixing
    and chi terms of Wd differentiated with respect to Jd = 1/phi (by JAX). The polymer
    fraction ``phi`` in (0, 1) and ``T`` (K) broadcast; a float for scalars, else an array."""
    return _G(phi, T, _coefficients(coefficients))


def chemical_potential(stretch_from_dry, T, coefficients: Coefficients = CAI_SUO_2011):
    """The chemical potential (kT) in equilibrium with a freely swollen gel.

    ``mu = ln(1 - phi) + phi + (chi0 - chi1) phi^2 + 2 chi1 phi^3 + Nv (phi^(1/3) - phi)`` with
    ``phi = stretch_from_dry^-3``: the stationarity ``dWd/dJd = 0`` of Wd at the isotropic
    stretch (``docs/gel.md``). ``stretch_from_dry`` (> 1) and ``T`` (K, > 0) broadcast;
    returns a float for scalar input, else an array.
    """
    c = _coefficients(coefficients)
    s = np.asarray(stretch_from_dry, dtype=float)
    if s.size == 0 or np.any(~(s > 1.0)) or np.any(~np.isfinite(s)):
        raise ConfigError("stretch_from_dry", "must be > 1 (the dry state is 1); allowed "
                          "range (1, inf)")
    T = np.asarray(T, dtype=float)
    if np.any(~(T > 0.0)) or np.any(~np.isfinite(T)):
        raise ConfigError("T", "temperature must be in the allowed range (0, inf) K")
    mu_eq, _ = _EQUILIBRIUM[FREE]
    return mu_eq(s ** -3.0, T, None, c)


def stress_free_mu(lambda0: float = LAMBDA0_DEFAULT, T_ref: float = T_REF_DEFAULT,
                   coefficients: Coefficients = CAI_SUO_2011) -> float:
    """The mu (kT) for which a gel freely swollen by ``lambda0`` at ``T_ref`` (K) is
    stress-free.

    PNIPAM, Nv = 0.01, lambda0 = 1.5, T_ref = 300 K: -0.03430.
    """
    check_range("lambda0", lambda0, 1.0, None)
    T_ref = _check_temperature(T_ref, "T_ref")
    return chemical_potential(lambda0, T_ref, coefficients)


def free_swelling_free_energy(stretch_from_dry, T, mu,
                              coefficients: Coefficients = CAI_SUO_2011):
    """Wd at the isotropic stretch (kT/v per dry volume; fixed mu): the free energy whose
    stationary points are the free-swelling equilibria and whose lower minimum is the
    equilibrium (Maxwell) state. ``stretch_from_dry``, ``T`` (K) and ``mu`` (kT) broadcast;
    a float for scalars, else an array."""
    return _FREE_ENERGY(stretch_from_dry, T, mu, _coefficients(coefficients))


# --------------------------------------------------------------------------------------------
# Equilibria at one temperature


def _sign_change_roots(f: Callable, x: np.ndarray, fx: np.ndarray) -> list[float]:
    """Roots of f bracketed by sign changes of the sampled values (exact zeros included)."""
    roots = []
    for i in np.nonzero(fx == 0.0)[0]:
        roots.append(float(x[i]))
    s = np.sign(fx)
    for i in np.nonzero(s[:-1] * s[1:] < 0)[0]:
        roots.append(brentq(f, x[i], x[i + 1], **_BRENTQ))
    return sorted(roots)


def _equilibria(case: str, T: float, mu: float, fixed: float | None,
                c: Coefficients) -> SwellingEquilibria:
    """Solve ``g(phi, T) + Nv e(phi) = mu`` for every root in phi.

    Robust against missed branches: first the turning points of mu_eq(phi) (roots of its
    derivative, bracketed on a dense grid) split (0, 1) into intervals on which mu_eq is
    monotone; each interval then holds at most one root, found by brentq when its end values
    bracket mu.
    """
    if case not in _EQUILIBRIUM:
        raise ConfigError("case", f"unknown swelling case {case!r}; allowed: {FREE!r}, "
                          f"{CONSTRAINED!r}, {PLANE_STRAIN!r}")
    mu_eq, slope = _EQUILIBRIUM[case]

    def f(p):
        return mu_eq(p, T, fixed, c) - mu

    def df(p):
        return slope(p, T, fixed, c)

    grid = _GRID
    turning = _sign_change_roots(df, grid, df(grid))
    knots = np.unique(np.concatenate([[grid[0]], turning, [grid[-1]]]))
    fk = f(knots)
    roots = set()
    for i in range(len(knots) - 1):
        lo, hi = knots[i], knots[i + 1]
        if fk[i] == 0.0:
            roots.add(float(lo))
        elif fk[i] * fk[i + 1] < 0.0:
            roots.add(brentq(f, lo, hi, **_BRENTQ))
    if fk[-1] == 0.0:
        roots.add(float(knots[-1]))
    phis = np.array(sorted(roots, reverse=True))  # descending phi = ascending stretch
    stretches = _stretch_of_phi(case, phis, fixed) if phis.size else np.empty(0)
    stable = tuple(bool(df(p) < 0.0) for p in phis)
    if case == FREE:
        stress: tuple[float, ...] = tuple(0.0 for _ in phis)
    else:
        # sigma = Nv (fixed^2 - s^2) / Jd in the fixed direction(s) (see the public functions).
        stress = tuple(float(c.nv * (fixed**2 - s**2) * p) for s, p in zip(stretches, phis))
    return SwellingEquilibria(case=case, temperature=float(T), mu=float(mu),
                              stretch_from_dry=tuple(float(s) for s in stretches),
                              stable=stable, fixed_stretch=fixed, constraint_stress=stress)


def free_swelling_stretches(T: float, mu: float, coefficients: Coefficients = CAI_SUO_2011
                            ) -> SwellingEquilibria:
    """Every free (stress-free, isotropic) swelling equilibrium at temperature ``T`` (K) and
    chemical potential ``mu`` (kT).

    Returns a :class:`SwellingEquilibria` with the stretches from dry in ascending order and a
    stability flag each (stable where ``d mu_eq / d stretch > 0``: a minimum of the free energy
    of free swelling, :func:`free_swelling_free_energy`). Equilibria with stretch beyond ~1e4
    (phi < 1e-12) are not searched; for ``mu >= 0`` the gel may have none (it swells without
    bound).
    """
    c = _coefficients(coefficients)
    return _equilibria(FREE, _check_temperature(T), _check_mu(mu), None, c)


def constrained_swelling_stretch(T: float, mu: float, lambda0: float = LAMBDA0_DEFAULT,
                                 coefficients: Coefficients = CAI_SUO_2011
                                 ) -> SwellingEquilibria:
    """A gel layer bonded to a rigid substrate: in-plane stretches fixed at ``lambda0`` (from
    dry; the as-prepared state), the thickness stretch ``lambda3`` free. ``T`` in K, ``mu``
    in kT.

    Derivation. With ``lambda1 = lambda2 = lambda0``: ``Jd = lambda0^2 lambda3``,
    ``I1d = 2 lambda0^2 + lambda3^2``, and ``dJd/dlambda3 = lambda0^2``, so::

        dWd/dlambda3 = Nv (lambda3 - 1/lambda3) + lambda0^2 [g(phi, T) - mu] = 0,

    where ``g`` is the mixing chemical potential (``dWd/dJd`` of the mixing and chi terms) and
    ``phi = 1/(lambda0^2 lambda3)``. The normal (thickness) stress
    ``sigma33 = lambda3/Jd dWd/dlambda3`` vanishes there; the equilibrium condition reads
    ``mu = g(phi, T) + Nv (lambda3 - 1/lambda3) / lambda0^2``. At ``lambda3 = lambda0`` it is
    the free-swelling condition, so the layer is stress-free in the as-prepared state. The
    substrate holds the in-plane true stress::

        sigma11 = sigma22 = (lambda1/Jd) dWd/dlambda1 = [Nv (lambda0^2 - 1) + Jd (g - mu)] / Jd
                = Nv (lambda0^2 - lambda3^2) / Jd           (using the equilibrium),

    compressive when the layer swells (lambda3 > lambda0); returned as ``constraint_stress``.
    Stable: ``d^2 Wd / d lambda3^2 > 0``, i.e. ``d mu_eq / d lambda3 > 0`` (with respect to the
    thickness only; a compressed layer may still wrinkle).
    """
    c = _coefficients(coefficients)
    lambda0 = check_range("lambda0", lambda0, 0.0, None)
    return _equilibria(CONSTRAINED, _check_temperature(T), _check_mu(mu), float(lambda0), c)


def plane_strain_swelling_stretch(T: float, mu: float, lambda0: float = LAMBDA0_DEFAULT,
                                  coefficients: Coefficients = CAI_SUO_2011
                                  ) -> SwellingEquilibria:
    """A plane-strain gel block: out-of-plane stretch held at ``lambda0`` from dry (F33 = 1 from
    the as-prepared reference), the two in-plane stretches equal (``lambda``) and free. ``T``
    in K, ``mu`` in kT.

    Derivation. ``Jd = lambda^2 lambda0``, ``I1d = 2 lambda^2 + lambda0^2``,
    ``dJd/dlambda = 2 lambda lambda0``::

        dWd/dlambda = 2 Nv (lambda - 1/lambda) + 2 lambda lambda0 [g(phi, T) - mu] = 0,
        phi = 1/(lambda0 lambda^2),   i.e.   mu = g(phi, T) + Nv (1/lambda0 - phi).

    At ``lambda = lambda0`` this is the free-swelling condition. The out-of-plane true stress
    needed to hold the block is ``sigma33 = Nv (lambda0^2 - lambda^2) / Jd`` (returned as
    ``constraint_stress``). The in-plane stretch from the reference is ``lambda / lambda0``,
    the value a 2D plane-strain FE gel block must reach. Stable: ``d mu_eq / d lambda > 0``
    (for equal-biaxial in-plane perturbations).
    """
    c = _coefficients(coefficients)
    lambda0 = check_range("lambda0", lambda0, 0.0, None)
    return _equilibria(PLANE_STRAIN, _check_temperature(T), _check_mu(mu), float(lambda0), c)


# --------------------------------------------------------------------------------------------
# Fixed mu, temperature as a function of the state: branches, bistability, Maxwell


def equilibrium_temperature(stretch_from_dry, mu: float,
                            coefficients: Coefficients = CAI_SUO_2011):
    """The temperature (K) at which a free gel swollen by ``stretch_from_dry`` is in
    equilibrium with ``mu`` (kT). For Cai & Suo's law ``T = (mu - g0(phi) - Nv e(phi)) /
    g1(phi)``, explicit because mu_eq is linear in T (``g = g0 + T g1``); NaN where that is
    not a positive temperature (``g1(phi) = 0`` at phi = (B0 - B1)/(-2 B1) ~ 0.895 for PNIPAM;
    beyond, T < 0). For any other law the root in T (NaN where there is none in the window
    of :mod:`~hydrofold.materials.implicit_temperature`). A float for a scalar stretch, else
    an array of its shape."""
    c = _coefficients(coefficients)
    s = np.asarray(stretch_from_dry, dtype=float)
    if not c.law.linear_in_temperature:
        T = np.asarray(implicit.temperature(s ** -3.0, float(mu), c))
        return float(T) if T.ndim == 0 else T
    T = np.asarray(_TEMPERATURE(s ** -3.0, mu, c))
    T = np.where(np.isfinite(T) & (T > 0.0), T, np.nan)
    return float(T) if T.ndim == 0 else T


def _temperature_of_phi(mu: float, c: Coefficients) -> tuple[Callable, Callable]:
    """(T(phi), dT/dphi) of free swelling at fixed mu, for float or array phi."""
    if not c.law.linear_in_temperature:
        return (lambda p: implicit.temperature(p, mu, c)), \
            (lambda p: implicit.temperature_slope(p, mu, c))
    return (lambda p: _TEMPERATURE(p, mu, c)), (lambda p: _DTEMPERATURE(p, mu, c))


def _physical_segment(c: GelCoefficients) -> tuple[float, float]:
    """The phi interval where g1 = dmu_eq/dT > 0: there T(phi) is finite and the stability
    rule reads dT/dphi > 0. It ends where g1 first falls from positive to zero on the grid
    (refined by brentq); without such a fall, at the grid's end."""
    hi = 1.0 - _ONE_MINUS_MIN
    g1 = _G1(_GRID, c)
    falls = np.nonzero((g1[:-1] > 0.0) & (g1[1:] <= 0.0))[0]
    if falls.size:
        i = falls[0]
        pole = _GRID[i + 1] if g1[i + 1] == 0.0 else brentq(lambda p: _G1(p, c), _GRID[i],
                                                           _GRID[i + 1], **_BRENTQ)
        hi = pole * (1.0 - 1e-12)
    return _PHI_MIN, hi


def _segments(mu: float, c: Coefficients) -> list[tuple[float, float]]:
    """The phi intervals on which T(phi) is defined and stability reads dT/dphi > 0: the
    physical segment of a linear law, the pieces of the window of any other."""
    if c.law.linear_in_temperature:
        return [_physical_segment(c)]
    return implicit.segments(mu, c, _GRID)


def _turning_points(mu: float, c: Coefficients, segment: tuple[float, float] | None = None
                    ) -> list[tuple[float, float]]:
    """(phi, T) at the turning points of T(phi) (fixed mu) with T > 0, on ``segment`` (default:
    every segment)."""
    T, dT = _temperature_of_phi(mu, c)
    out = []
    for lo, hi in [segment] if segment is not None else _segments(mu, c):
        grid = _GRID[(_GRID > lo) & (_GRID < hi)]
        d = dT(grid)
        ok = np.isfinite(d)
        pts = _sign_change_roots(dT, grid[ok], d[ok])
        out += [(p, T(p)) for p in pts if T(p) > 0.0]
    return out


def bistable_range(mu: float, coefficients: Coefficients = CAI_SUO_2011
                   ) -> tuple[float, float] | None:
    """``(T_low, T_high)`` (K): between them free swelling at ``mu`` (kT) has three equilibria
    (swollen and collapsed stable, one unstable between); ``None`` when no such range exists
    (the transition is continuous at this mu).

    Found from the turning points of T(phi) at fixed mu: T rises from the swollen branch to a
    local maximum T_high (where the swollen branch ends), falls along the unstable branch to a
    local minimum T_low (where the collapsed branch begins) and rises again.
    """
    c = _coefficients(coefficients)
    tp = _turning_points(_check_mu(mu), c)
    if len(tp) < 2:
        return None
    temps = [t for _, t in tp]
    return (min(temps), max(temps))


def _branch_phi(T_target, T_fn, lo, hi):
    return brentq(lambda p: T_fn(p) - T_target, lo, hi, **_BRENTQ)


def _state_at(T: float, lo: float, hi: float, mu: float, c: Coefficients) -> float:
    """The phi at ``T`` on a monotone piece ``[lo, hi]`` of the curve at ``mu``."""
    if c.law.linear_in_temperature:
        return _branch_phi(T, _temperature_of_phi(mu, c)[0], lo, hi)
    return implicit.state_at(T, lo, hi, mu, c)


def maxwell_temperature(mu: float, coefficients: Coefficients = CAI_SUO_2011
                        ) -> float | None:
    """The temperature (K) where the swollen and collapsed stable branches have equal free
    energy of free swelling (:func:`free_swelling_free_energy`, fixed ``mu`` in kT): the
    equilibrium volume phase transition. ``None`` without a bistable range.

    Each stable branch is a monotone piece of T(phi), so at a trial T its phi is found by
    brentq on that piece, and the energy difference is bracketed over the bistable range.
    """
    c = _coefficients(coefficients)
    mu = _check_mu(mu)
    for phi_lo, phi_hi in _segments(mu, c):
        tp = sorted(_turning_points(mu, c, (phi_lo, phi_hi)))  # ascending phi
        if len(tp) >= 2:
            break
    else:
        return None
    (phi_a, T_high), (phi_b, T_low) = tp[0], tp[-1]
    if not T_low < T_high:
        return None
    if c.law.linear_in_temperature:
        phi_lo = _PHI_MIN

    def delta_G(T):  # noqa: N802 (the free-energy difference, as in the docs)
        p_swollen = _state_at(T, phi_lo, phi_a, mu, c)
        p_collapsed = _state_at(T, phi_b, phi_hi, mu, c)
        G = [free_swelling_free_energy(p ** (-1.0 / 3.0), T, mu, c)
             for p in (p_collapsed, p_swollen)]
        return G[0] - G[1]

    span = T_high - T_low
    lo, hi = T_low + 1e-9 * span, T_high - 1e-9 * span
    return float(brentq(delta_G, lo, hi, xtol=1e-12, maxiter=200))


@dataclass(frozen=True)
class SwellingBranch:
    """A continuous piece of the free-swelling curve at fixed mu (for plots).

    Attributes
    ----------
    temperature : ``(n,)`` K, along the branch.
    stretch_from_dry : ``(n,)``.
    stable : whether the whole piece is stable.
    """

    temperature: np.ndarray
    stretch_from_dry: np.ndarray
    stable: bool


def free_swelling_branches(mu: float, t_min: float, t_max: float,
                           coefficients: Coefficients = CAI_SUO_2011,
                           n_points: int = 4000) -> list[SwellingBranch]:
    """The free-swelling curve lambda(T) at fixed ``mu`` (kT) restricted to ``[t_min, t_max]``
    (K), traced parametrically in phi (T is a function of it) and split at the turning points into
    stable (dT/dphi > 0) and unstable pieces of up to ``n_points`` points each."""
    c = _coefficients(coefficients)
    mu = _check_mu(mu)
    t_min = _check_temperature(t_min, "t_min")
    t_max = _check_temperature(t_max, "t_max")
    if not t_min < t_max:
        raise ConfigError("t_max", f"{t_max:g} must be > t_min = {t_min:g}")
    T_fn, _ = _temperature_of_phi(mu, c)
    knots = []
    for lo, hi in _segments(mu, c):
        tp = [p for p, _ in _turning_points(mu, c, (lo, hi))]
        knots += list(itertools.pairwise([lo] + sorted(tp) + [hi]))
    branches = []
    for p0, p1 in knots:
        # The branch end values of T; keep the phi interval that maps into [t_min, t_max].
        stable = bool(T_fn(0.5 * (p0 + p1)) > 0 and _is_rising(T_fn, p0, p1))
        ends = []
        for target in (t_min, t_max):
            v0, v1 = T_fn(p0) - target, T_fn(p1) - target
            ends.append(_state_at(target, p0, p1, mu, c) if v0 * v1 < 0 else None)
        inside = [p for p in (p0, p1) if t_min <= T_fn(p) <= t_max]
        candidates = [p for p in ends if p is not None] + inside
        if len(candidates) < 2:
            continue
        a, b = min(candidates), max(candidates)
        phi = np.geomspace(a, b, n_points) if b / a > 10 else np.linspace(a, b, n_points)
        T = T_fn(phi)
        keep = (T >= t_min - 1e-9) & (T <= t_max + 1e-9)
        if keep.sum() >= 2:
            branches.append(SwellingBranch(T[keep], phi[keep] ** (-1.0 / 3.0), stable))
    return branches


def _is_rising(T_fn, p0, p1) -> bool:
    a, b = p0 + 0.25 * (p1 - p0), p0 + 0.75 * (p1 - p0)
    return bool(T_fn(b) > T_fn(a))
