"""The free-swelling curve at fixed mu for a mixing law that is not linear in T: the temperature
of a state, ``T(phi)``, as the root in T of ``mu_eq(phi, T) = mu`` (``docs/gel.md``, "Chi
laws").

Cai & Suo's chi is affine in T, which makes ``T(phi)`` explicit
(:func:`hydrofold.materials.swelling_equilibria.equilibrium_temperature`); a smooth-step law or
a user's is not. Here ``mu_eq(phi, T)`` is the free-swelling chemical potential,
``d Wd / d Jd`` along the isotropic stretch (JAX, from
:func:`~hydrofold.materials.flory_huggins.dry_free_energy`), and

- for an array of phi, T is found by bisection on :data:`T_WINDOW` for all of them at once
  (each halving one vectorised evaluation; 60 of them reach 1e-15 K);
- for one phi, by brentq;
- ``dT/dphi = -(d mu_eq/d phi) / (d mu_eq/d T)`` (implicit function theorem, both by JAX);
- the pieces of the phi axis where a root exists (:func:`segments`) end where ``T(phi)``
  leaves the window.

The law must make ``mu_eq`` rise with T in the window (heating expels solvent, as it does from
PNIPAM); where ``mu_eq(phi, T_lo) < mu < mu_eq(phi, T_hi)`` fails there is no root and T is
NaN.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import brentq

from .._jax import jax
from ._kernel import NumpyKernel
from .flory_huggins import dry_free_energy

#: Where the temperature of a state is searched (K).
T_WINDOW = (1.0, 1000.0)
_BISECTIONS = 60
_BRENTQ = {"xtol": 1e-13, "rtol": 4 * np.finfo(float).eps, "maxiter": 200}


def _mu_eq(phi, T, c):
    """``d Wd / d Jd`` of free swelling at ``Jd = 1/phi`` at mu = 0 (kT)."""
    def wd(Jd):
        return dry_free_energy(3.0 * Jd ** (2.0 / 3.0), Jd, T, 0.0, c)
    return jax.grad(wd)(1.0 / phi)


MU_EQ = NumpyKernel(_mu_eq)  # mu_eq(phi, T, c), numpy in and out
_DMU_DPHI = NumpyKernel(jax.grad(_mu_eq, argnums=0))
_DMU_DT = NumpyKernel(jax.grad(_mu_eq, argnums=1))


def _bracketed(phi: np.ndarray, mu: float, c) -> np.ndarray:
    lo, hi = T_WINDOW
    return (MU_EQ(phi, lo, c) - mu < 0.0) & (MU_EQ(phi, hi, c) - mu > 0.0)


def temperature(phi, mu: float, c):
    """T(phi) (K) of free swelling at ``mu``: a float for a float, else an array (NaN where
    no root lies in :data:`T_WINDOW`)."""
    phi = np.asarray(phi, dtype=float)
    lo, hi = T_WINDOW
    if phi.ndim == 0:
        p = float(phi)
        f_lo, f_hi = MU_EQ(p, lo, c) - mu, MU_EQ(p, hi, c) - mu
        if not (f_lo < 0.0 < f_hi):
            return np.nan
        return float(brentq(lambda T: MU_EQ(p, T, c) - mu, lo, hi, **_BRENTQ))
    ok = _bracketed(phi, mu, c)
    a = np.full(phi.shape, lo)
    b = np.full(phi.shape, hi)
    p = np.where(ok, phi, 0.5)
    for _ in range(_BISECTIONS):
        m = 0.5 * (a + b)
        below = MU_EQ(p, m, c) - mu < 0.0
        a = np.where(below, m, a)
        b = np.where(below, b, m)
    return np.where(ok, 0.5 * (a + b), np.nan)


def temperature_slope(phi, mu: float, c):
    """dT/dphi along the curve at ``mu`` (NaN where T is)."""
    T = temperature(phi, mu, c)
    if np.ndim(T) == 0:
        if not np.isfinite(T):
            return np.nan
        return float(-_DMU_DPHI(float(phi), T, c) / _DMU_DT(float(phi), T, c))
    p = np.asarray(phi, dtype=float)
    good = np.isfinite(T)
    Tg = np.where(good, T, 300.0)
    slope = -_DMU_DPHI(p, Tg, c) / _DMU_DT(p, Tg, c)
    return np.where(good, slope, np.nan)


def segments(mu: float, c, grid: np.ndarray) -> list[tuple[float, float]]:
    """The maximal phi intervals (within ``grid``'s span) where T(phi) exists, each end
    refined by brentq to where T reaches the window's edge (a relative 1e-12 inside)."""
    lo_T, hi_T = T_WINDOW
    f_lo = MU_EQ(grid, lo_T, c) - mu
    f_hi = MU_EQ(grid, hi_T, c) - mu
    ok = (f_lo < 0.0) & (f_hi > 0.0)
    out = []
    i = 0
    n = grid.size
    while i < n:
        if not ok[i]:
            i += 1
            continue
        j = i
        while j + 1 < n and ok[j + 1]:
            j += 1
        a = grid[i] if i == 0 else _edge(grid[i - 1], grid[i], f_lo[i - 1], f_hi[i - 1], mu, c)
        b = grid[j] if j == n - 1 else _edge(grid[j + 1], grid[j], f_lo[j + 1], f_hi[j + 1],
                                              mu, c)
        a, b = a + 1e-12 * (b - a), b - 1e-12 * (b - a)
        if b > a:
            out.append((float(a), float(b)))
        i = j + 1
    return out


def _edge(outside: float, inside: float, f_lo: float, f_hi: float, mu: float, c) -> float:
    """The phi between a grid point without a root and its neighbour with one where T(phi)
    reaches the window's edge (the edge whose sign condition fails outside)."""
    T_edge = T_WINDOW[0] if f_lo >= 0.0 else T_WINDOW[1]
    return float(brentq(lambda p: MU_EQ(p, T_edge, c) - mu, min(outside, inside),
                        max(outside, inside), **_BRENTQ))


def state_at(T: float, lo: float, hi: float, mu: float, c) -> float:
    """The phi in ``[lo, hi]`` (a monotone piece of the curve) in equilibrium with ``mu`` at
    ``T``: the root in phi (brentq)."""
    return float(brentq(lambda p: MU_EQ(p, T, c) - mu, lo, hi, **_BRENTQ))
