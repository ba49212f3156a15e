"""Homogeneous swelling equilibria of the PNIPAM gel (numpy/scipy; no JAX).

The gel (Hong et al. 2008; Cai & Suo 2011; DESIGN §1.2) has, per unit *dry* volume and in units
of kT/v, the free energy (after the Legendre transform that makes the chemical potential ``mu``,
in units of kT, the control variable)::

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

(derivations in the docstrings below and in ``docs/gel.md``). The right-hand side is linear
in T, so at fixed ``mu`` the temperature of an equilibrium is an explicit function of
``phi`` (:func:`equilibrium_temperature`); that is how the branches, the bistable range and
the Maxwell temperature are found without missing any.

A state is *stable* (a minimum of the free energy along its free stretch) where
``d mu_eq / d s > 0``, i.e. ``d mu_eq / d phi < 0``.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np
from scipy.optimize import brentq

from ..errors import ConfigError, check_range

# Cai & Suo (2011) PNIPAM coefficients. B0 = 0.04496 /K; the paper (Guo et al. 2013) prints
# 0.0449, which moves the stress-free mu at 300 K from -0.0343 to -0.0359 (DESIGN §1.2).
CAI_SUO_2011 = {"a0": -12.947, "b0": 0.04496, "a1": 17.92, "b1": -0.0569}
NV_DEFAULT = 0.01
LAMBDA0_DEFAULT = 1.5
T_REF_DEFAULT = 300.0

_A0, _B0, _A1, _B1 = (CAI_SUO_2011[k] for k in ("a0", "b0", "a1", "b1"))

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
# The chemical potential and its pieces


def _validate_coefficients(nv: float, a0: float, b0: float, a1: float, b1: float) -> None:
    check_range("nv", nv, 0.0, None)
    for key, value in (("a0", a0), ("b0", b0), ("a1", a1), ("b1", b1)):
        if not np.isfinite(check_range(key, value)):
            raise ConfigError(key, f"{value} is not finite; allowed range (-inf, inf)")


def _check_temperature(T: float, field: str = "T") -> float:
    T = check_range(field, T, 0.0, None)
    if not np.isfinite(T):
        raise ConfigError(field, f"{T} is outside the allowed range (0, inf)")
    return T


def _check_mu(mu: float) -> float:
    mu = check_range("mu", mu)
    if not np.isfinite(mu):
        raise ConfigError("mu", f"{mu} is not finite; allowed range (-inf, inf)")
    return mu


def _g0(phi, a0, a1):
    """Temperature-independent part of the mixing chemical potential g = g0 + T g1."""
    return np.log1p(-phi) + phi + (a0 - a1) * phi**2 + 2.0 * a1 * phi**3


def _g1(phi, b0, b1):
    """Coefficient of T in g."""
    return (b0 - b1) * phi**2 + 2.0 * b1 * phi**3


def _dg0(phi, a0, a1):
    return -1.0 / (1.0 - phi) + 1.0 + 2.0 * (a0 - a1) * phi + 6.0 * a1 * phi**2


def _dg1(phi, b0, b1):
    return 2.0 * (b0 - b1) * phi + 6.0 * b1 * phi**2


def _network_term(case: str, fixed: float | None) -> tuple[Callable, Callable]:
    """``(e(phi), de/dphi)`` of the case (the network's share of mu_eq, divided by Nv)."""
    if case == FREE:
        return (lambda p: np.cbrt(p) - p,
                lambda p: np.cbrt(p) ** -2 / 3.0 - 1.0)
    if case == CONSTRAINED:
        l0sq = fixed * fixed

        def e(p):
            lam3 = 1.0 / (l0sq * p)
            return (lam3 - 1.0 / lam3) / l0sq

        def de(p):
            lam3 = 1.0 / (l0sq * p)
            return -(lam3 * lam3 + 1.0)

        return e, de
    if case == PLANE_STRAIN:
        return (lambda p: 1.0 / fixed - p,
                lambda p: -np.ones_like(np.asarray(p, dtype=float)))
    raise ConfigError("case", f"unknown swelling case {case!r}; allowed: {FREE!r}, "
                      f"{CONSTRAINED!r}, {PLANE_STRAIN!r}")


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


def mixing_chemical_potential(phi, T, a0: float = _A0, b0: float = _B0, a1: float = _A1,
                              b1: float = _B1):
    """g(phi, T) = ln(1 - phi) + phi + (chi0 - chi1) phi^2 + 2 chi1 phi^3 (kT): the mixing
    and chi terms of Wd differentiated with respect to Jd = 1/phi."""
    phi = np.asarray(phi, dtype=float)
    return _g0(phi, a0, a1) + T * _g1(phi, b0, b1)


def chemical_potential(stretch_from_dry, T, nv: float = NV_DEFAULT, a0: float = _A0,
                       b0: float = _B0, a1: float = _A1, b1: float = _B1):
    """The chemical potential (kT) in equilibrium with a freely swollen gel.

    ``mu = ln(1 - phi) + phi + (chi0 - chi1) phi^2 + 2 chi1 phi^3 + Nv (phi^(1/3) - phi)`` with
    ``phi = stretch_from_dry^-3``: the stationarity ``dWd/dJd = 0`` of Wd at the isotropic
    stretch (DESIGN §1.2). ``stretch_from_dry`` (> 1) and ``T`` (K, > 0) broadcast; returns a
    float for scalar input, else an array.
    """
    _validate_coefficients(nv, a0, b0, a1, b1)
    s = np.asarray(stretch_from_dry, dtype=float)
    if s.size == 0 or np.any(~(s > 1.0)) or np.any(~np.isfinite(s)):
        raise ConfigError("stretch_from_dry", "must be > 1 (the dry state is 1); allowed "
                          "range (1, inf)")
    T = np.asarray(T, dtype=float)
    if np.any(~(T > 0.0)) or np.any(~np.isfinite(T)):
        raise ConfigError("T", "temperature must be in the allowed range (0, inf) K")
    phi = s ** -3.0
    out = _g0(phi, a0, a1) + T * _g1(phi, b0, b1) + nv * (np.cbrt(phi) - phi)
    return float(out) if out.ndim == 0 else out


def stress_free_mu(lambda0: float = LAMBDA0_DEFAULT, T_ref: float = T_REF_DEFAULT,
                   nv: float = NV_DEFAULT, a0: float = _A0, b0: float = _B0, a1: float = _A1,
                   b1: float = _B1) -> float:
    """The mu (kT) for which a gel freely swollen by ``lambda0`` at ``T_ref`` is stress-free.

    PNIPAM, Nv = 0.01, lambda0 = 1.5, T_ref = 300 K: -0.03430.
    """
    check_range("lambda0", lambda0, 1.0, None)
    T_ref = _check_temperature(T_ref, "T_ref")
    return chemical_potential(lambda0, T_ref, nv, a0, b0, a1, b1)


def free_swelling_free_energy(stretch_from_dry, T, mu, nv: float = NV_DEFAULT, a0: float = _A0,
                              b0: float = _B0, a1: float = _A1, b1: float = _B1):
    """Wd at the isotropic stretch (kT/v per dry volume; fixed mu): the free energy whose
    stationary points are the free-swelling equilibria and whose lower minimum is the
    equilibrium (Maxwell) state."""
    s = np.asarray(stretch_from_dry, dtype=float)
    J = s**3
    phi = 1.0 / J
    chi = a0 + b0 * T + (a1 + b1 * T) * phi
    out = (0.5 * nv * (3.0 * s * s - 3.0 - 2.0 * np.log(J)) + (J - 1.0) * np.log1p(-phi)
           + chi * (1.0 - phi) - mu * (J - 1.0))
    return float(out) if out.ndim == 0 else out


# --------------------------------------------------------------------------------------------
# Equilibria at one temperature


def _sign_change_roots(f: Callable, x: np.ndarray, fx: np.ndarray) -> list[float]:
    """Roots of f bracketed by sign changes of the sampled values (exact zeros included)."""
    roots = []
    for i in np.nonzero(fx == 0.0)[0]:
        roots.append(float(x[i]))
    s = np.sign(fx)
    for i in np.nonzero(s[:-1] * s[1:] < 0)[0]:
        roots.append(brentq(f, x[i], x[i + 1], xtol=1e-15, rtol=4 * np.finfo(float).eps,
                            maxiter=200))
    return sorted(roots)


def _equilibria(case: str, T: float, mu: float, fixed: float | None, nv: float, a0: float,
                b0: float, a1: float, b1: float) -> SwellingEquilibria:
    """Solve ``g(phi, T) + Nv e(phi) = mu`` for every root in phi.

    Robust against missed branches: first the turning points of mu_eq(phi) (roots of its
    analytic derivative, bracketed on a dense grid) split (0, 1) into intervals on which mu_eq is
    monotone; each interval then holds at most one root, found by brentq when its end values
    bracket mu.
    """
    e, de = _network_term(case, fixed)

    def f(p):
        return _g0(p, a0, a1) + T * _g1(p, b0, b1) + nv * e(p) - mu

    def df(p):
        return _dg0(p, a0, a1) + T * _dg1(p, b0, b1) + nv * de(p)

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
            roots.add(brentq(f, lo, hi, xtol=1e-15, rtol=4 * np.finfo(float).eps, maxiter=200))
    if fk[-1] == 0.0:
        roots.add(float(knots[-1]))
    phis = np.array(sorted(roots, reverse=True))  # descending phi = ascending stretch
    stretches = _stretch_of_phi(case, phis, fixed) if phis.size else np.empty(0)
    stable = tuple(bool(df(p) < 0.0) for p in phis)
    if case == FREE:
        stress: tuple[float, ...] = tuple(0.0 for _ in phis)
    else:
        # sigma = Nv (fixed^2 - s^2) / Jd in the fixed direction(s) (see the public functions).
        stress = tuple(float(nv * (fixed**2 - s**2) * p) for s, p in zip(stretches, phis))
    return SwellingEquilibria(case=case, temperature=float(T), mu=float(mu),
                              stretch_from_dry=tuple(float(s) for s in stretches),
                              stable=stable, fixed_stretch=fixed, constraint_stress=stress)


def free_swelling_stretches(T: float, mu: float, nv: float = NV_DEFAULT, a0: float = _A0,
                            b0: float = _B0, a1: float = _A1, b1: float = _B1
                            ) -> SwellingEquilibria:
    """Every free (stress-free, isotropic) swelling equilibrium at temperature ``T`` and
    chemical potential ``mu``.

    Returns a :class:`SwellingEquilibria` with the stretches from dry in ascending order and a
    stability flag each (stable where ``d mu_eq / d stretch > 0``: a minimum of the free energy
    of free swelling, :func:`free_swelling_free_energy`). Equilibria with stretch beyond ~1e4
    (phi < 1e-12) are not searched; for ``mu >= 0`` the gel may have none (it swells without
    bound).
    """
    _validate_coefficients(nv, a0, b0, a1, b1)
    return _equilibria(FREE, _check_temperature(T), _check_mu(mu), None, nv, a0, b0, a1, b1)


def constrained_swelling_stretch(T: float, mu: float, lambda0: float = LAMBDA0_DEFAULT,
                                 nv: float = NV_DEFAULT, a0: float = _A0, b0: float = _B0,
                                 a1: float = _A1, b1: float = _B1) -> SwellingEquilibria:
    """A gel layer bonded to a rigid substrate: in-plane stretches fixed at ``lambda0`` (from
    dry; the as-prepared state), the thickness stretch ``lambda3`` free.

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
    _validate_coefficients(nv, a0, b0, a1, b1)
    lambda0 = check_range("lambda0", lambda0, 0.0, None)
    return _equilibria(CONSTRAINED, _check_temperature(T), _check_mu(mu), float(lambda0), nv,
                       a0, b0, a1, b1)


def plane_strain_swelling_stretch(T: float, mu: float, lambda0: float = LAMBDA0_DEFAULT,
                                  nv: float = NV_DEFAULT, a0: float = _A0, b0: float = _B0,
                                  a1: float = _A1, b1: float = _B1) -> SwellingEquilibria:
    """A plane-strain gel block: out-of-plane stretch held at ``lambda0`` from dry (F33 = 1 from
    the as-prepared reference), the two in-plane stretches equal (``lambda``) and free.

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
    _validate_coefficients(nv, a0, b0, a1, b1)
    lambda0 = check_range("lambda0", lambda0, 0.0, None)
    return _equilibria(PLANE_STRAIN, _check_temperature(T), _check_mu(mu), float(lambda0), nv,
                       a0, b0, a1, b1)


# --------------------------------------------------------------------------------------------
# Fixed mu, temperature as a function of the state: branches, bistability, Maxwell


def equilibrium_temperature(stretch_from_dry, mu: float, nv: float = NV_DEFAULT,
                            a0: float = _A0, b0: float = _B0, a1: float = _A1, b1: float = _B1):
    """The temperature (K) at which a free gel swollen by ``stretch_from_dry`` is in
    equilibrium with ``mu``: ``T = (mu - g0(phi) - Nv e(phi)) / g1(phi)``, explicit because
    mu_eq is linear in T (``g = g0 + T g1``). NaN where that is not a positive temperature
    (``g1(phi) = 0`` at phi = (B0 - B1)/(-2 B1) ~ 0.895 for PNIPAM; beyond, T < 0)."""
    _validate_coefficients(nv, a0, b0, a1, b1)
    s = np.asarray(stretch_from_dry, dtype=float)
    phi = s ** -3.0
    with np.errstate(divide="ignore", invalid="ignore"):
        T = (mu - _g0(phi, a0, a1) - nv * (np.cbrt(phi) - phi)) / _g1(phi, b0, b1)
    T = np.where(np.isfinite(T) & (T > 0.0), T, np.nan)
    return float(T) if T.ndim == 0 else T


def _temperature_of_phi(mu, nv, a0, b0, a1, b1):
    """(T(phi), dT/dphi) of free swelling at fixed mu."""
    def T(p):
        return (mu - _g0(p, a0, a1) - nv * (np.cbrt(p) - p)) / _g1(p, b0, b1)

    def dT(p):
        num = mu - _g0(p, a0, a1) - nv * (np.cbrt(p) - p)
        dnum = -_dg0(p, a0, a1) - nv * (np.cbrt(p) ** -2 / 3.0 - 1.0)
        g1 = _g1(p, b0, b1)
        return (dnum * g1 - num * _dg1(p, b0, b1)) / (g1 * g1)

    return T, dT


def _physical_segment(b0, b1) -> tuple[float, float]:
    """The phi interval where g1 = dmu_eq/dT > 0: there T(phi) is finite and the stability
    rule reads dT/dphi > 0."""
    hi = 1.0 - _ONE_MINUS_MIN
    if b1 < 0.0:
        pole = (b0 - b1) / (-2.0 * b1)
        if 0.0 < pole < 1.0:
            hi = pole * (1.0 - 1e-12)
    return _PHI_MIN, hi


def _turning_points(mu, nv, a0, b0, a1, b1) -> list[tuple[float, float]]:
    """(phi, T) at the turning points of T(phi) (fixed mu) with T > 0."""
    T, dT = _temperature_of_phi(mu, nv, a0, b0, a1, b1)
    lo, hi = _physical_segment(b0, b1)
    grid = _GRID[(_GRID > lo) & (_GRID < hi)]
    with np.errstate(divide="ignore", invalid="ignore"):
        d = dT(grid)
    ok = np.isfinite(d)
    pts = _sign_change_roots(dT, grid[ok], d[ok])
    return [(p, float(T(p))) for p in pts if T(p) > 0.0]


def bistable_range(mu: float, nv: float = NV_DEFAULT, a0: float = _A0, b0: float = _B0,
                   a1: float = _A1, b1: float = _B1) -> tuple[float, float] | None:
    """``(T_low, T_high)`` (K): between them free swelling has three equilibria (swollen and
    collapsed stable, one unstable between); ``None`` when no such range exists (the
    transition is continuous at this mu).

    Found from the turning points of the explicit T(phi) at fixed mu: T rises from the swollen
    branch to a local maximum T_high (where the swollen branch ends), falls along the unstable
    branch to a local minimum T_low (where the collapsed branch begins) and rises again.
    """
    _validate_coefficients(nv, a0, b0, a1, b1)
    mu = _check_mu(mu)
    tp = _turning_points(mu, nv, a0, b0, a1, b1)
    if len(tp) < 2:
        return None
    temps = [t for _, t in tp]
    return (min(temps), max(temps))


def _branch_phi(T_target, T_fn, lo, hi):
    return brentq(lambda p: T_fn(p) - T_target, lo, hi, xtol=1e-15,
                  rtol=4 * np.finfo(float).eps, maxiter=200)


def maxwell_temperature(mu: float, nv: float = NV_DEFAULT, a0: float = _A0, b0: float = _B0,
                        a1: float = _A1, b1: float = _B1) -> float | None:
    """The temperature (K) where the swollen and collapsed stable branches have equal free
    energy of free swelling (:func:`free_swelling_free_energy`, fixed mu): the equilibrium
    volume phase transition. ``None`` without a bistable range.

    Each stable branch is a monotone piece of T(phi), so at a trial T its phi is found by
    brentq on that piece, and the energy difference is bracketed over the bistable range.
    """
    _validate_coefficients(nv, a0, b0, a1, b1)
    mu = _check_mu(mu)
    tp = sorted(_turning_points(mu, nv, a0, b0, a1, b1))  # ascending phi
    if len(tp) < 2:
        return None
    (phi_a, T_high), (phi_b, T_low) = tp[0], tp[-1]
    if not T_low < T_high:
        return None
    T_fn, _ = _temperature_of_phi(mu, nv, a0, b0, a1, b1)
    _, phi_hi = _physical_segment(b0, b1)

    def delta_G(T):
        p_swollen = _branch_phi(T, T_fn, _PHI_MIN, phi_a)
        p_collapsed = _branch_phi(T, T_fn, phi_b, phi_hi)
        G = [free_swelling_free_energy(p ** (-1.0 / 3.0), T, mu, nv, a0, b0, a1, b1)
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


def free_swelling_branches(mu: float, t_min: float, t_max: float, nv: float = NV_DEFAULT,
                           a0: float = _A0, b0: float = _B0, a1: float = _A1, b1: float = _B1,
                           n_points: int = 4000) -> list[SwellingBranch]:
    """The free-swelling curve lambda(T) at fixed ``mu`` restricted to ``[t_min, t_max]``,
    traced parametrically in phi (T is explicit) and split at the turning points into stable
    (dT/dphi > 0) and unstable pieces."""
    _validate_coefficients(nv, a0, b0, a1, b1)
    mu = _check_mu(mu)
    t_min = _check_temperature(t_min, "t_min")
    t_max = _check_temperature(t_max, "t_max")
    if not t_min < t_max:
        raise ConfigError("t_max", f"{t_max:g} must be > t_min = {t_min:g}")
    T_fn, _ = _temperature_of_phi(mu, nv, a0, b0, a1, b1)
    lo, hi = _physical_segment(b0, b1)
    tp = [p for p, _ in _turning_points(mu, nv, a0, b0, a1, b1)]
    knots = [lo] + sorted(tp) + [hi]
    branches = []
    for p0, p1 in zip(knots[:-1], knots[1:]):
        # The branch end values of T; keep the phi interval that maps into [t_min, t_max].
        stable = bool(T_fn(0.5 * (p0 + p1)) > 0 and _is_rising(T_fn, p0, p1))
        ends = []
        for target in (t_min, t_max):
            v0, v1 = T_fn(p0) - target, T_fn(p1) - target
            ends.append(_branch_phi(target, T_fn, p0, p1) if v0 * v1 < 0 else None)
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
