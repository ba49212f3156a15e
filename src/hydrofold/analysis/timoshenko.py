"""Timoshenko's (1925) bilayer formula, and finite-element bilayer strips to check it against.

Two layers bonded along their length: layer 1 of thickness ``a1``, Young's modulus ``E1`` and
free (eigen)strain ``e1``, layer 2 of ``a2``, ``E2``, ``e2``. With ``h = a1 + a2``,
``m = a1/a2`` and ``n = E1/E2`` the strip bends into an arc of curvature

    1/rho = 6 (e2 - e1) (1 + m)^2 / ( h [3 (1 + m)^2 + (1 + m n) (m^2 + 1/(m n))] ),

positive when layer 2 expands more: layer 2 on the convex side, layer 1 on the concave side.
``m = n = 1`` gives ``kappa h = 1.5 (e2 - e1)``. The formula is beam theory (uniaxial stress,
small strains, exact away from the ends for a linear-elastic strip). Other stress states change
the effective moduli and mismatch (derivations in ``docs/timoshenko.md``):

============  =====================================  ===============================
state         modulus of layer i                     mismatch
============  =====================================  ===============================
beam          ``E_i`` (narrow 3D strip)              ``e2 - e1``
plane-strain  ``E_i / (1 - nu_i^2)`` (2D FE)         ``(1 + nu2) e2 - (1 + nu1) e1``
plate         ``E_i / (1 - nu_i)`` (free plate,      ``e2 - e1``
              small deflection: spherical bending)
============  =====================================  ===============================

The FE strips built here are free: ``length`` long, layer 2 at the bottom (``y`` in
``[0, a2]``; ``z`` in 3D), layer 1 on top, held only by the symmetry of the mid-span section
(``u_x = 0`` at ``x = L/2``), of the mid-width plane in 3D (``u_y = 0``) and one node pinned
in the thickness direction, so nothing resists the bending. A positive curvature of
:mod:`~hydrofold.analysis.curvature` (centre on the +thickness side) is then a positive
Timoshenko curvature (curling towards layer 1).
"""

from __future__ import annotations

import logging
import math
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np

from ..errors import ConfigError, check_range
from ..materials import NeoHookean, swelling_equilibria
from ..materials.gel import PNIPAMGel
from ..mesh import grid
from ..model import Clamp, Model
from ..solvers import ContinuationOptions, Schedule, simulate
from .curvature import strip_curvature

log = logging.getLogger(__name__)

STATES = ("beam", "plane-strain", "plate")


def _positive(field: str, value: float) -> float:
    v = check_range(field, value, 0.0, None)
    if not math.isfinite(v):
        raise ConfigError(field, f"{v} is outside the allowed range (0, inf)")
    return v


def _finite(field: str, value: float) -> float:
    v = check_range(field, value)
    if not math.isfinite(v):
        raise ConfigError(field, f"{v} is outside the allowed range (-inf, inf)")
    return v


def timoshenko_curvature(m: float, n: float, strain_mismatch: float, thickness: float) -> float:
    """Timoshenko's bilayer curvature ``1/rho`` (1/length).

    Parameters
    ----------
    m : thickness ratio a1/a2 (> 0).
    n : modulus ratio E1/E2 (> 0).
    strain_mismatch : e2 - e1, free strain of layer 2 minus that of layer 1 (finite).
    thickness : total thickness h = a1 + a2 (> 0, length units).

    Positive when ``strain_mismatch > 0``: the strip curls towards layer 1.
    """
    m = _positive("m", m)
    n = _positive("n", n)
    de = _finite("strain", strain_mismatch)
    h = _positive("thickness", thickness)
    one_m = (1.0 + m) ** 2
    return 6.0 * de * one_m / (h * (3.0 * one_m + (1.0 + m * n) * (m * m + 1.0 / (m * n))))


def effective_layer(modulus: float, nu: float, strain: float, state: str
                    ) -> tuple[float, float]:
    """(modulus, free strain) of one layer as it enters the beam formula in ``state``
    (``"beam"``, ``"plane-strain"`` or ``"plate"``; table in the module docstring)."""
    nu = check_range("nu", nu, -1.0, 0.5)
    if state == "beam":
        return modulus, strain
    if state == "plane-strain":
        return modulus / (1.0 - nu * nu), (1.0 + nu) * strain
    if state == "plate":
        return modulus / (1.0 - nu), strain
    raise ConfigError("state", f"{state!r} is not one of {', '.join(STATES)}")


def bilayer_curvature(thickness_1: float, thickness_2: float, modulus_1: float,
                      modulus_2: float, strain_1: float, strain_2: float, nu_1: float = 0.0,
                      nu_2: float = 0.0, state: str = "beam") -> float:
    """Curvature (1/length) of a bilayer from its layers: Timoshenko with the moduli and
    mismatch of ``state`` (:func:`effective_layer`). Positive: curls towards layer 1."""
    a1 = _positive("thickness_1", thickness_1)
    a2 = _positive("thickness_2", thickness_2)
    E1, s1 = effective_layer(_positive("modulus_1", modulus_1), nu_1,
                             _finite("strain_1", strain_1), state)
    E2, s2 = effective_layer(_positive("modulus_2", modulus_2), nu_2,
                             _finite("strain_2", strain_2), state)
    return timoshenko_curvature(a1 / a2, E1 / E2, s2 - s1, a1 + a2)


# --------------------------------------------------------------------------------------------
# Gel bilayer: the formula with the gel linearized


@dataclass(frozen=True)
class GelLinearization:
    """The gel as a thermally expanding linear solid at temperature T.

    Attributes
    ----------
    temperature : K.
    swelling_strain : ``lambda_free(T)/lambda0 - 1``, the free (isotropic) swelling strain
        from the as-prepared reference.
    plane_strain_swelling_strain : ``lambda_ps(T)/lambda0 - 1``, the exact in-plane strain of
        a free plane-strain block (out-of-plane stretch held); ``(1 + nu) swelling_strain`` to
        first order.
    modulus, poisson : small-strain E (kT/v) and nu of the gel at fixed mu, from the AD
        tangent of its energy at the reference (``PNIPAMGel.small_strain_moduli``).
    """

    temperature: float
    swelling_strain: float
    plane_strain_swelling_strain: float
    modulus: float
    poisson: float


@lru_cache(maxsize=32)
def _reference_moduli(gel: Any) -> tuple[float, float]:
    E, nu, _, _ = gel.small_strain_moduli()
    return float(E), float(nu)


def linearize_gel(gel: Any, T: float) -> GelLinearization:
    """The swelling strains of ``gel`` (a :class:`~hydrofold.materials.gel.PNIPAMGel`) at
    ``T`` (the stable free-swelling state nearest the reference) and its small-strain moduli
    at the reference."""
    T = _positive("T", T)
    l0 = float(gel.lambda0)

    def nearest_stable(eq):
        stable = [s for s, ok in zip(eq.stretch_from_dry, eq.stable) if ok]
        if not stable:
            raise ConfigError("T", f"no stable swelling state of the gel at {T:g} K")
        return min(stable, key=lambda s: abs(s - l0))

    free = nearest_stable(gel.free_swelling(T))
    ps = nearest_stable(swelling_equilibria.plane_strain_swelling_stretch(
        T, gel.chemical_potential, l0, gel.coefficients))
    E, nu = _reference_moduli(gel)
    return GelLinearization(T, free / l0 - 1.0, ps / l0 - 1.0, float(E), float(nu))


def gel_timoshenko_curvature(lin: GelLinearization, passive_modulus: float,
                             gel_thickness: float, passive_thickness: float,
                             passive_nu: float = 0.3, state: str = "plane-strain",
                             exact_plane_strain_swelling: bool = False) -> float:
    """Timoshenko curvature of a gel layer (layer 2) bonded to a passive layer (layer 1) with
    the gel linearized by ``lin``. Positive: curls towards the passive layer.

    ``exact_plane_strain_swelling`` (plane strain only) replaces the first-order mismatch
    ``(1 + nu) e`` by the exact plane-strain swelling strain of the gel.
    """
    c = bilayer_curvature(passive_thickness, gel_thickness, passive_modulus, lin.modulus,
                          0.0, lin.swelling_strain, passive_nu, lin.poisson, state)
    if exact_plane_strain_swelling and state == "plane-strain" and lin.swelling_strain != 0.0:
        c *= lin.plane_strain_swelling_strain / ((1.0 + lin.poisson) * lin.swelling_strain)
    return c


# --------------------------------------------------------------------------------------------
# Finite-element strips


def bilayer_strip_mesh(length: float, thickness_1: float, thickness_2: float,
                       n_length: int, n_layer_1: int, n_layer_2: int,
                       cell_type: str = "quad9", width: float | None = None, n_width: int = 1):
    """A straight bilayer strip, layer 2 at the bottom, layer 1 on top.

    2D (``width=None``): ``x`` in ``[0, length]``, ``y`` through the thickness. 3D: ``x``
    along, ``y`` across (``[0, width]``), ``z`` through the thickness. Cell regions
    ``layer1``, ``layer2``; node regions ``interface`` (the bond line/surface),
    ``centerline`` (the bond line; in 3D its mid-width line), ``midspan`` (``x = L/2``),
    ``pin`` (the interface node at mid-span, mid-width) and in 3D ``midwidth``
    (``y = width/2``). The mid-span and mid-width nodes exist for quadratic
    cells with any division and for linear cells with even ``n_length``/``n_width``.
    """
    length = _positive("length", length)
    a1 = _positive("thickness_1", thickness_1)
    a2 = _positive("thickness_2", thickness_2)
    h = a1 + a2
    through = [0.0, a2, h]
    if width is None:
        mesh = grid([[0.0, length], through], [[int(n_length)], [int(n_layer_2), int(n_layer_1)]],
                    cell_type)
        t_axis = 1
    else:
        width = _positive("width", width)
        mesh = grid([[0.0, length], [0.0, width], through],
                    [[int(n_length)], [int(n_width)], [int(n_layer_2), int(n_layer_1)]],
                    cell_type)
        t_axis = 2
    lay = "yz"[t_axis - 1]
    mesh = mesh.with_regions(cell_regions={"layer2": mesh.cells_of(f"{lay}0"),
                                           "layer1": mesh.cells_of(f"{lay}1")})
    tol = 1e-9 * max(length, h)
    X = mesh.points
    on_interface = np.abs(X[:, t_axis] - a2) < tol
    midspan = np.abs(X[:, 0] - 0.5 * length) < tol
    nodes = {"interface": np.flatnonzero(on_interface), "midspan": np.flatnonzero(midspan)}
    centerline = on_interface.copy()
    if width is not None:
        midwidth = np.abs(X[:, 1] - 0.5 * width) < tol
        nodes["midwidth"] = np.flatnonzero(midwidth)
        centerline &= midwidth
    nodes["centerline"] = np.flatnonzero(centerline)
    nodes["pin"] = np.flatnonzero(centerline & midspan)
    for name in ("midspan", "pin") + (("midwidth",) if width is not None else ()):
        if nodes[name].size == 0:
            raise ConfigError("n_length" if name != "midwidth" else "n_width",
                              f"the mesh has no {name} nodes; use quadratic cells or an even "
                              "number of divisions")
    return mesh.with_regions(node_regions=nodes)


def bilayer_strip_model(mesh, material_1, material_2):
    """The free strip of :func:`bilayer_strip_mesh` with ``material_1`` in layer 1 (top),
    ``material_2`` in layer 2 (bottom), held by symmetry only (module docstring)."""
    if mesh.dim == 2:
        constraints = [Clamp("midspan", (0,)), Clamp("pin", (1,))]
    else:
        constraints = [Clamp("midspan", (0,)), Clamp("midwidth", (1,)), Clamp("pin", (2,))]
    return Model(mesh, {"layer1": material_1, "layer2": material_2}, constraints)


# --------------------------------------------------------------------------------------------
# Gel bilayer design chart: FE against the formula


@dataclass(frozen=True)
class GelBilayerChart:
    """Curvature of plane-strain gel/passive bilayer strips against temperature.

    Attributes
    ----------
    temperatures : ``(n_T,)`` K, ordered away from the reference temperature.
    passive_moduli : ``(n_E,)`` Young's moduli of the passive layer (kT/v).
    fe_curvature : ``(n_E, n_T)`` curvature of the FE strip's bond line (1/length; positive:
        curled towards the passive layer).
    formula_curvature : ``(n_E, n_T)`` plane-strain Timoshenko curvature with the gel
        linearized (:func:`gel_timoshenko_curvature`).
    fit_residual : ``(n_E, n_T)`` RMS distance of the bond-line nodes from the fitted circle.
    linearizations : the gel's swelling strains and moduli at each temperature.
    length, gel_thickness, passive_thickness, passive_nu : the strip.
    reference_temperature : K, where the strip is straight and stress free.
    """

    temperatures: np.ndarray
    passive_moduli: np.ndarray
    fe_curvature: np.ndarray
    formula_curvature: np.ndarray
    fit_residual: np.ndarray
    linearizations: tuple[GelLinearization, ...]
    length: float
    gel_thickness: float
    passive_thickness: float
    passive_nu: float
    reference_temperature: float = 300.0

    @property
    def relative_difference(self) -> np.ndarray:
        """``fe / formula - 1``, ``(n_E, n_T)``."""
        return self.fe_curvature / self.formula_curvature - 1.0

    @property
    def swelling_strain(self) -> np.ndarray:
        """``(n_T,)`` free-swelling strain ``lambda_free(T)/lambda0 - 1``."""
        return np.array([lin.swelling_strain for lin in self.linearizations])


def gel_bilayer_chart(passive_moduli, temperatures, length: float = 10.0,
                      gel_thickness: float = 0.5, passive_thickness: float = 0.5,
                      passive_nu: float = 0.3, gel: Any = None,
                      divisions: tuple[int, int, int] = (40, 2, 2), trim: float = 0.25,
                      linear_solver: str = "superlu") -> GelBilayerChart:
    """FE curvature of a gel layer (bottom) under a passive neo-Hookean layer (top), plane
    strain, quad9, cooled (or heated) continuously from the gel's reference temperature
    through ``temperatures``, against the linearized Timoshenko formula.

    Parameters
    ----------
    passive_moduli : Young's moduli of the passive layer (kT/v, each > 0).
    temperatures : K, all on one side of the reference temperature (the chart runs one
        continuation per modulus through all of them).
    length, gel_thickness, passive_thickness : the strip (length units).
    passive_nu : Poisson's ratio of the passive layer.
    gel : a :class:`~hydrofold.materials.gel.PNIPAMGel` (default ``PNIPAMGel.pnipam()``).
    divisions : cells along the length, through the passive layer, through the gel.
    trim : fraction of the length left out of the circle fit at each end.
    linear_solver : as in :func:`~hydrofold.solvers.simulate` (SuperLU is the fastest for
        these few thousand unknowns).

    The strip carries no contact: curvatures with ``curvature * length`` beyond ~2 pi would
    make it pass through itself (logged as a warning).
    """
    gel = PNIPAMGel.pnipam() if gel is None else gel
    t_ref = float(gel.reference_temperature)
    moduli = np.array([_positive("passive_modulus", E) for E in np.atleast_1d(passive_moduli)])
    temps = np.array([_positive("temperature", T) for T in np.atleast_1d(temperatures)])
    if moduli.size == 0 or temps.size == 0:
        raise ConfigError("temperatures" if moduli.size else "passive_modulus",
                          "give at least one value")
    side = np.sign(temps - t_ref)
    if np.any(side == 0) or np.any(side != side[0]):
        raise ConfigError("temperatures", f"all must lie on one side of the reference "
                          f"temperature {t_ref:g} K (and differ from it)")
    temps = np.unique(temps) if side[0] > 0 else np.unique(temps)[::-1]  # away from T_ref
    passive_nu = check_range("passive_nu", passive_nu, -1.0, 0.5)
    lins = tuple(linearize_gel(gel, float(T)) for T in temps)
    mesh = bilayer_strip_mesh(length, passive_thickness, gel_thickness, *divisions)
    span = abs(float(temps[-1]) - t_ref)
    steps = ContinuationOptions(initial_step=min(0.25, span), max_step=min(1.0, span))
    fe = np.empty((moduli.size, temps.size))
    resid = np.empty_like(fe)
    formula = np.empty_like(fe)
    for i, E in enumerate(moduli):
        model = bilayer_strip_model(mesh, NeoHookean(float(E), passive_nu), gel)
        result = simulate(model, Schedule("temperature", t_ref, float(temps[-1]),
                                          outputs=tuple(temps), steps=steps),
                          linear_solver=linear_solver)
        by_T = {st.temperature: st for st in result.outputs}
        for j, T in enumerate(temps):
            fit = strip_curvature(mesh, by_T[float(T)].displacement, "centerline", trim)
            fe[i, j], resid[i, j] = fit.curvature, fit.residual
            formula[i, j] = gel_timoshenko_curvature(lins[j], float(E), gel_thickness,
                                                     passive_thickness, passive_nu)
            if abs(fit.curvature) * length > 2.0 * np.pi:
                log.warning("E = %g, T = %g K: curvature * length = %.2f > 2 pi; the strip "
                            "would meet itself (no contact modelled)", E, T,
                            abs(fit.curvature) * length)
        log.info("passive E = %g: %d steps", E, len(result.steps))
    return GelBilayerChart(temps, moduli, fe, formula, resid, lins, float(length),
                           float(gel_thickness), float(passive_thickness), float(passive_nu),
                           t_ref)
