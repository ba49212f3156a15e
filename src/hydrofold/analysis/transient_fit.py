"""Fitting the solvent diffusivity ``D`` of a gel to a measured swelling or deswelling transient
after a temperature step (``docs/calibrate.md``).

The sample is a free cube (edge ``a``), a free disk (diameter ``d``, thickness ``h``) or a
layer of thickness ``h`` bonded to a rigid impermeable substrate (laterally constrained, its
top face in the bath), of the gel whose swelling law is known (fitted first). At ``t = 0`` the
bath's temperature steps from ``T0`` (where the sample is in equilibrium and has the stated
size) to ``T1``. The model is hydrofold's own kinetics (``docs/kinetics.md``: the mixed (u, mu)
element, backward Euler, the steps of the continuation) on an eighth of the cube or of the
disk with its symmetry planes sealed, or on a column of the layer, lengths in units of the
stated size ``l`` (edge, diameter, thickness).

**One simulation for every D.** With D uniform, time enters the equations only as ``D t``:
the state at time t with diffusivity D is the state at ``D t / l^2`` of the sample of unit
size with D = 1 (``tests/test_kinetics.py::test_diffusivity_rescales_time`` checks it to 1e-9,
and the free cube's L^2 scaling to 1e-4). So the model's measured quantity is ``S(D t / l^2)``
with ``S`` the curve of one simulation at D = 1, interpolated monotonically (PCHIP) between its
steps, and the fit of D is a one-parameter least-squares problem whose Jacobian is
``dS/dtau * t / l^2``: ``scipy.optimize.least_squares`` on ``ln S - ln y``, the errors from
:mod:`~hydrofold.analysis.fit_statistics`.

What is measured: the ``edge`` of the cube (the distance between opposite face centres),
the ``diameter`` of the disk (across its mid-plane) or its ``thickness`` (at the centre), the
layer's ``thickness``, or a ``volume`` ratio, each as a ratio to its value at t = 0.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import PchipInterpolator
from scipy.optimize import least_squares

from ..assembly.mixed import SolventBoundary
from ..errors import ConfigError, ConvergenceError
from ..materials import swelling_equilibria
from ..materials.gel import PNIPAMGel
from ..mesh import grid
from ..mesh.mesh import Mesh
from ..model import Clamp, Model
from ..solvers import ContinuationOptions, History, NewtonOptions, TimeSchedule, simulate_kinetics
from .fit_statistics import FitStatistics, fit_statistics

__all__ = ["MEASURES", "SAMPLES", "TransientCurve", "TransientData", "TransientFit",
           "fit_diffusivity", "transient_curve"]

SAMPLES = ("cube", "disk", "layer")
#: What each sample's transient may measure.
MEASURES = {"cube": ("edge", "volume"), "disk": ("diameter", "thickness", "volume"),
            "layer": ("thickness", "volume")}
# The simulated span in units of the slowest drainage time l_d^2 / D* (l_d the drainage
# length; D* the gel's small-strain cooperative diffusivity at T0): the linearised layer is
# within 5e-5 of its end by tau = 4 (Terzaghi's series), free shapes drain faster.
_SPAN = 4.0
_STEPS = ContinuationOptions(initial_step=1e-6, grow=1.15, max_step=0.02, min_step=1e-12)


@dataclass(frozen=True)
class TransientData:
    """A measured transient.

    time : ``(m,)`` s (> 0 after the step at t = 0).
    ratio : ``(m,)`` the measured quantity over its value at t = 0.
    sample : ``"cube"``, ``"disk"`` or ``"layer"``.
    measure : what was measured (:data:`MEASURES`).
    size : the stated size at t = 0 in m: the cube's edge, the disk's diameter, the layer's
        thickness.
    thickness : the disk's thickness at t = 0 in m (disks only).
    temperatures : ``(T0, T1)`` K, before and after the step.
    label : for reports.
    """

    time: np.ndarray
    ratio: np.ndarray
    sample: str
    measure: str
    size: float
    temperatures: tuple[float, float]
    thickness: float | None = None
    label: str = "transient"

    def __post_init__(self):
        t = np.asarray(self.time, dtype=float).reshape(-1)
        y = np.asarray(self.ratio, dtype=float).reshape(-1)
        where = self.label
        if t.size != y.size or t.size < 2:
            raise ConfigError(where, f"need two or more (time, size) rows, got {t.size}")
        if not (np.all(np.isfinite(t)) and np.all(t > 0.0)):
            raise ConfigError(f"{where}.time", "every time must be in the allowed range "
                              "(0, inf): the step is at t = 0")
        if not (np.all(np.isfinite(y)) and np.all(y > 0.0)):
            raise ConfigError(f"{where}.size", "every size must be in the allowed range "
                              "(0, inf)")
        if self.sample not in SAMPLES:
            raise ConfigError(f"{where}.sample", f"{self.sample!r} is not one of "
                              + ", ".join(repr(s) for s in SAMPLES))
        if self.measure not in MEASURES[self.sample]:
            raise ConfigError(f"{where}.measure", f"a {self.sample} measures "
                              + ", ".join(repr(m) for m in MEASURES[self.sample])
                              + f", not {self.measure!r}")
        if not (np.isfinite(self.size) and self.size > 0.0):
            raise ConfigError(f"{where}.size", f"{self.size!r} is outside the allowed range "
                              "(0, inf)")
        if self.sample == "disk" and not (self.thickness is not None and self.thickness > 0):
            raise ConfigError(f"{where}.thickness", "a disk needs its thickness, in the "
                              "allowed range (0, inf)")
        T0, T1 = (float(v) for v in self.temperatures)
        if not (T0 > 0.0 and T1 > 0.0) or T0 == T1:
            raise ConfigError(f"{where}.temperatures", f"need two different temperatures in "
                              f"(0, inf) K, got {T0:g} -> {T1:g}")
        object.__setattr__(self, "time", t)
        object.__setattr__(self, "ratio", y)
        object.__setattr__(self, "temperatures", (T0, T1))


@dataclass(frozen=True)
class TransientCurve:
    """The simulated curve ``S(tau)`` of the sample of unit size with D = 1: ``tau``
    ``(k,)`` (units l^2/D, from 0) and ``ratio`` ``(k,)`` (the measure over its value at
    tau = 0), the equilibrium ratio at T1, the wall time (s) and steps."""

    tau: np.ndarray
    ratio: np.ndarray
    equilibrium: float
    wall_s: float
    steps: int

    def __post_init__(self):
        object.__setattr__(self, "_interp", PchipInterpolator(self.tau, self.ratio,
                                                             extrapolate=False))

    def __call__(self, tau) -> np.ndarray:
        tau = np.asarray(tau, dtype=float)
        v = self._interp(np.clip(tau, 0.0, self.tau[-1]))
        return np.where(tau >= self.tau[-1], self.ratio[-1], v)

    def slope(self, tau) -> np.ndarray:
        tau = np.asarray(tau, dtype=float)
        d = self._interp.derivative()(np.clip(tau, 0.0, self.tau[-1]))
        return np.where(tau >= self.tau[-1], 0.0, d)


def _quarter_disk(mesh: Mesh, radius: float) -> Mesh:
    """The unit-square grid (x, y in [0, 1]) mapped onto a quarter disk of ``radius``
    (x sqrt(1 - y^2/2), y sqrt(1 - x^2/2): the square's edges x = 1 and y = 1 become the rim,
    x = 0 and y = 0 stay the symmetry planes)."""
    p = mesh.points.copy()
    x, y = p[:, 0].copy(), p[:, 1].copy()
    p[:, 0] = radius * x * np.sqrt(1.0 - 0.5 * y * y)
    p[:, 1] = radius * y * np.sqrt(1.0 - 0.5 * x * x)
    return Mesh(p, mesh.cells, mesh.cell_type, mesh.cell_regions, mesh.facet_regions,
                mesh.node_regions)


def _sample_model(data: TransientData, gel: PNIPAMGel, resolution: int
                  ) -> tuple[Model, SolventBoundary, int, int, float]:
    """The model of the sample of unit size (reference dimensions so that it has the stated
    size in equilibrium at T0), its boundary, the node and axis whose coordinate measures it,
    and its drainage length (units of the stated size)."""
    T0 = data.temperatures[0]
    l0 = float(gel.lambda0)
    n = int(resolution)
    if data.sample == "layer":
        eq = swelling_equilibria.constrained_swelling_stretch(T0, gel.chemical_potential, l0,
                                                   gel.coefficients)
        h = l0 / _nearest(eq, l0)  # reference thickness: the stated one at T0
        mesh = grid([[0.0, 0.05 * h], [0.0, h]], [1, 4 * n], "quad9")
        model = Model(mesh, {"all": gel}, [Clamp("bottom"), Clamp("left", (0,)),
                                           Clamp("right", (0,))])
        top = int(np.argmax(mesh.points[:, 1] - 1e-3 * mesh.points[:, 0]))
        return model, SolventBoundary(immersed=("top",)), top, 1, 1.0
    scale = l0 / _nearest(gel.free_swelling(T0), l0)  # reference over T0 size
    planes = ("xmin", "ymin", "zmin")
    if data.sample == "cube":
        half = 0.5 * scale
        mesh = grid([[0.0, half]] * 3, [n, n, n], "hexahedron27")
        drain = 0.5
    else:
        radius = 0.5 * scale
        half_h = 0.5 * scale * data.thickness / data.size
        mesh = _quarter_disk(grid([[0.0, 1.0], [0.0, 1.0], [0.0, half_h]],
                                  [n, n, max(1, n // 2)], "hexahedron27"), radius)
        drain = 0.5 * min(1.0, data.thickness / data.size)
    model = Model(mesh, {"all": gel}, [Clamp(p, (k,)) for k, p in enumerate(planes)])
    X = mesh.points
    if data.sample == "disk" and data.measure == "thickness":
        axis = 2
        node = int(np.argmin(X[:, 0] ** 2 + X[:, 1] ** 2 - X[:, 2]))
    else:
        axis = 0
        node = int(np.argmax(X[:, 0] - X[:, 1] - X[:, 2]))  # (max x, 0, 0): a face centre
    return model, SolventBoundary(sealed=planes), node, axis, drain


def _nearest(eq, l0: float) -> float:
    states = eq.stable_stretches or eq.stretch_from_dry
    if not states:
        raise ConfigError("gel", f"no swelling equilibrium at {eq.temperature:g} K")
    return min(states, key=lambda s: abs(s - l0))


def _equilibrium_ratio(data: TransientData, gel: PNIPAMGel) -> float:
    T0, T1 = data.temperatures
    l0, mu = float(gel.lambda0), gel.chemical_potential
    if data.sample == "layer":
        def thick(T):
            return _nearest(swelling_equilibria.constrained_swelling_stretch(
                T, mu, l0, gel.coefficients), l0)
        r = thick(T1) / thick(T0)
        return r
    r = _nearest(gel.free_swelling(T1), l0) / _nearest(gel.free_swelling(T0), l0)
    return r ** 3 if data.measure == "volume" else r


def transient_curve(data: TransientData, gel: PNIPAMGel, resolution: int = 3,
                    linear_solver: str = "auto") -> TransientCurve:
    """The measured quantity of ``data``'s sample against ``tau = D t / l^2`` from hydrofold's
    kinetics at D = 1 (``resolution``: cells along the cube's or disk's half side; the layer
    has four times as many through its thickness)."""
    gel = gel.with_values(diffusivity=1.0)
    model, boundary, node, axis, drain = _sample_model(data, gel, resolution)
    T0, T1 = data.temperatures
    E, nu, K, G = gel.small_strain_moduli(T0)
    d_star = (1.0 - float(gel.lambda0) ** -3) * (K + 4.0 * G / 3.0)
    stop = _SPAN * drain * drain / d_star
    steps = ContinuationOptions(initial_step=_STEPS.initial_step * stop, grow=_STEPS.grow,
                                max_step=_STEPS.max_step * stop,
                                min_step=_STEPS.min_step * stop)
    schedule = TimeSchedule(stop=stop, temperature=History(((0.0, T0), (0.0, T1))),
                            steps=steps)
    result = simulate_kinetics(model, schedule, NewtonOptions(rtol=1e-10, atol=1e-12),
                               linear_solver, boundary)
    X = model.mesh.points
    tau = np.array([st.time for st in result.steps])
    if data.measure == "volume":
        value = np.array([st.gel_volume_ratio for st in result.steps])
    else:
        value = np.array([X[node, axis] + st.displacement[node, axis] for st in result.steps])
    keep = np.concatenate([[True], np.diff(tau) > 0])
    ratio = value[keep] / value[0]
    equilibrium = _equilibrium_ratio(data, gel)
    change = equilibrium - 1.0
    if abs(ratio[-1] - equilibrium) > 2e-3 * abs(change) + 1e-9:
        raise ConvergenceError(f"the simulated {data.sample} is not in equilibrium at the end "
                               f"of its span (ratio {ratio[-1]:.6g}, equilibrium "
                               f"{equilibrium:.6g})")
    return TransientCurve(tau[keep], ratio, equilibrium, float(result.wall_time_s),
                          len(result.steps))


@dataclass(frozen=True)
class TransientFit:
    """The fitted diffusivity ``D`` (m^2/s) with its statistics, the curve it used, the
    residuals (ln model - ln data) and the optimiser's report."""

    diffusivity: float
    statistics: FitStatistics
    data: TransientData
    curve: TransientCurve
    residuals: np.ndarray
    message: str

    def model(self, time) -> np.ndarray:
        """The model's ratio at ``time`` (s) with the fitted D."""
        return self.curve(self.diffusivity * np.asarray(time, dtype=float)
                          / self.data.size ** 2)


def fit_diffusivity(data: TransientData, gel: PNIPAMGel, curve: TransientCurve | None = None,
                    initial: float | None = None, resolution: int = 3,
                    linear_solver: str = "auto") -> TransientFit:
    """Fit D (m^2/s) to ``data`` (module docstring); ``curve``: a simulated curve to reuse
    (else simulated here); ``initial``: a starting D (default: the one that puts the data's
    half-change time on the curve's)."""
    curve = curve or transient_curve(data, gel, resolution, linear_solver)
    t, y = data.time, data.ratio
    l2 = data.size ** 2
    if initial is None:
        half = 1.0 + 0.5 * (curve.equilibrium - 1.0)
        i = int(np.argmin(np.abs(y - half)))
        j = int(np.argmin(np.abs(curve.ratio - half)))
        initial = max(curve.tau[j], 1e-12) * l2 / t[i]

    def residuals(x):
        return np.log(curve(np.exp(x[0]) * t / l2)) - np.log(y)

    def jacobian(x):
        tau = np.exp(x[0]) * t / l2
        return (curve.slope(tau) * tau / curve(tau))[:, None]

    result = least_squares(residuals, [np.log(initial)], jac=jacobian, method="trf",
                           x_scale=1.0, xtol=1e-14, ftol=1e-14, gtol=1e-14)
    D = float(np.exp(result.x[0]))
    r = residuals(result.x)
    J = jacobian(result.x) / D  # d r / d D
    if not np.any(J):
        raise ConfigError(f"{data.label}.time", "every measurement lies after the model's "
                          "transient has ended: the data do not constrain D")
    stats = fit_statistics(("D",), np.array([D]), r, J)
    return TransientFit(D, stats, data, curve, r, str(result.message))
