"""Fitting a structure's numbers to the shape of a sample (``docs/calibrate.md``, "From the
shape of a sample"): digitised outlines of the folded strip at stated temperatures against
the run file's structure, with the design machinery.

The model: the run file's structure with some material numbers free (``materials.R.E``,
``materials.gel.nv``, ``lambda0``, the chi law's parameters), solved at each outline's
temperature by :class:`~hydrofold.design.DesignProblem` (its forward solves: warm
from the previous evaluation, else the temperature path; the contact barrier frozen at the
start). The residuals are correspondence free, the points-to-curve half of the design's
``curve`` objective (:class:`~hydrofold.analysis.objectives.CurveDistance`): the distance of
each outline point to the polyline of the strip's line of nodes (default: a beam's
mid-thickness), optionally after a rigid motion of the outline (``align``: a photograph has
its own frame). Their Jacobian is the adjoint's: per temperature, the exact tangent at the
converged state is factorized once, each residual's ``dr/du`` is one back substitution, and
its parameter sensitivity is chained through the materials' JAX parameter maps, as
:meth:`DesignProblem._gradient` does for one objective. ``scipy.optimize.least_squares`` (trust
region, bounds) fits; :mod:`~hydrofold.analysis.fit_statistics` gives the errors.

The coupling to the design code is :class:`DesignProblem` (forward solves, structures of a
design, warm starts) and :class:`~hydrofold.design.MaterialVariable` with its
scaling; the adjoint and the parameter maps are the solvers' and the materials'.
"""

from __future__ import annotations

import logging
import math
import time
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Mapping, Sequence

import numpy as np
import scipy.sparse as sp
import scipy.sparse.linalg as spla
import tomli_w
from scipy.optimize import least_squares

from .._jax import jax, jnp
from ..analysis.fit_statistics import FitStatistics, fit_statistics
from ..analysis.objectives import CurveDistance, line_nodes
from ..assembly.sensitivity import ResidualSensitivity
from ..design import DesignProblem, MaterialVariable
from ..design.variables import scaled_jnp
from ..errors import ConfigError
from ..io.atomic import write_json_atomic, write_text_atomic
from ..materials.design_fields import design_fields, field_value, parameter_map
from ..materials.gel import PNIPAMGel
from ..solvers import Schedule, build_potential
from ..solvers.linear import NotPositiveDefinite
from ..structures import BeamGeometry, Structure
from ..viz.calibration import plot_shape_fit
from .build import build_structure, linear_solver, newton_options, schedule
from .calibrate import parameter_table
from .calibrate_data import read_outline
from .config import RunConfig, config_from_dict, load_config
from .design import best_run_file, run_data

log = logging.getLogger(__name__)

__all__ = ["ShapeFit", "ShapeFitter", "calibrate_shape", "shape_problem"]


def _rotation(a):
    c, s = jnp.cos(a[0]), jnp.sin(a[0])
    return jnp.array([[c, -s], [s, c]])


def _distances(x_line, points, a, ends):
    """The distance of each point (moved by the rigid motion ``a = (angle, dx, dy)``) to the
    polyline ``x_line`` ``(n, 2)`` and, with ``ends`` (1.0), the offsets of the first and last
    points from the line's first and last nodes (four more residuals; 0.0: none). JAX."""
    q = points @ _rotation(a).T + a[1:]
    p0, p1 = x_line[:-1], x_line[1:]
    ab = p1 - p0
    ap = q[:, None, :] - p0[None]
    t = jnp.clip(jnp.sum(ap * ab[None], -1) / jnp.maximum(jnp.sum(ab * ab, -1), 1e-300),
                 0.0, 1.0)
    d2 = jnp.sum((q[:, None, :] - (p0[None] + t[..., None] * ab[None])) ** 2, -1)
    d = jnp.sqrt(jnp.min(d2, axis=1) + 1e-300)
    tips = jnp.concatenate([q[0] - x_line[0], q[-1] - x_line[-1]]) * ends
    return jnp.concatenate([d, tips])


_DISTANCES = jax.jit(_distances)
_D_DX = jax.jit(jax.jacrev(_distances, argnums=0))
_D_DA = jax.jit(jax.jacrev(_distances, argnums=2))


@dataclass(frozen=True)
class ShapeFit:
    """The fit of a structure to outlines: the values of the fitted numbers (by their
    ``materials.R.F`` names), the rigid motion (angle rad, dx, dy) when aligned, the
    statistics (of the material numbers and the motion), the residuals per outline, the
    model's lines at the start and at the optimum, and the optimiser's report."""

    values: dict
    motion: np.ndarray | None
    statistics: FitStatistics
    residuals: tuple[np.ndarray, ...]
    start_lines: tuple[np.ndarray, ...]
    lines: tuple[np.ndarray, ...]
    evaluations: int
    jacobians: int
    wall_s: float
    message: str

    @property
    def rms(self) -> float:
        r = np.concatenate(self.residuals)
        return float(np.sqrt(np.mean(r * r)))


class ShapeFitter:
    """Residuals and their adjoint Jacobian of a :class:`DesignProblem`'s material variables
    against outlines ``[(temperature, points (m, 2)), ...]`` (module docstring)."""

    def __init__(self, problem: DesignProblem, outlines, line: tuple[int, float],
                 align: bool = False, ends: bool = True):
        if problem.base.mesh.dim != 2:
            raise ConfigError("outline", "a shape fit takes a 2D (plane-strain) structure; "
                              f"this one is {problem.base.mesh.dim}D")
        self.problem = problem
        self.outlines = [(float(T), np.asarray(p, dtype=float)) for T, p in outlines]
        self.nodes = line_nodes(problem.base, int(line[0]), float(line[1]))
        self.align = bool(align)
        self.ends = 1.0 if ends else 0.0
        self.n_z = problem.n
        self.evaluations = 0
        self.jacobians = 0
        # the last forward solve's equilibria: the next one starts from them (a value the
        # fitter holds, not state of the problem)
        self.warm = None
        self._cache: dict = {}

    def _split(self, y):
        y = np.asarray(y, dtype=float)
        return y[:self.n_z], (y[self.n_z:] if self.align else np.zeros(3))

    def solve(self, z):
        """(structure, potential, states by temperature) at the scaled design ``z``."""
        key = tuple(np.round(np.asarray(z, dtype=float), 15))
        if key not in self._cache:
            p = self.problem
            structure = p.structure(p.values(np.asarray(z, dtype=float)))
            potential = build_potential(structure.model)
            states, _, self.warm = p.forward(structure, potential, p.newton, self.warm)
            self._cache = {key: (structure, potential, states)}
            self.evaluations += 1
        return self._cache[key]

    def line(self, structure: Structure, state) -> np.ndarray:
        X = structure.mesh.points
        return X[self.nodes] + state.u.reshape(X.shape)[self.nodes]

    def residuals(self, y) -> np.ndarray:
        z, a = self._split(y)
        structure, _, states = self.solve(z)
        r = [np.asarray(_DISTANCES(jnp.asarray(self.line(structure, states[T])),
                                   jnp.asarray(pts), jnp.asarray(a), self.ends))
             for T, pts in self.outlines]
        return np.concatenate([ri if self.ends else ri[:-4] for ri in r])

    def jacobian(self, y) -> np.ndarray:
        """``dr/dy`` ``(m, n_z [+ 3])`` (module docstring)."""
        z, a = self._split(y)
        structure, potential, states = self.solve(z)
        p = self.problem
        sensitivity = ResidualSensitivity(structure.model)
        materials = structure.model.materials
        mesh = structure.mesh
        chains = []
        for v, j in zip(p.variables, range(self.n_z)):
            n = mesh.cells_of(v.region).size
            pmap = parameter_map(materials[v.region], v.field, n)

            def chain(s, v=v, pmap=pmap, n=n):
                return pmap(jnp.full(n, scaled_jnp(v, s)))
            _, vjp = jax.vjp(chain, jnp.asarray(float(z[j])))
            chains.append((v, vjp))
        rows = []
        dim = mesh.dim
        free = potential.free_dofs
        dofs = (self.nodes[:, None] * dim + np.arange(dim)).reshape(-1)
        for T, pts in self.outlines:
            state = states[T]
            x_line = jnp.asarray(self.line(structure, state))
            G = np.asarray(_D_DX(x_line, jnp.asarray(pts), jnp.asarray(a), self.ends))
            m = len(pts) + (4 if self.ends else 0)
            G = G[:m].reshape(m, -1)
            solve = self._factorized(potential, p.linear_solver, state)
            Jz = np.zeros((m, self.n_z))
            for i in range(m):
                g = np.zeros(potential.n_dofs)
                g[dofs] = G[i]
                lam = np.zeros(potential.n_dofs)
                lam[free] = solve(g[free])
                sens = sensitivity.parameters(state.u, T, lam)
                for j, (v, vjp) in enumerate(chains):
                    cot = {k: -jnp.asarray(d) for k, d in sens[v.region].items()}
                    Jz[i, j] = float(vjp(cot)[0])
            if self.align:
                Ja = np.asarray(_D_DA(x_line, jnp.asarray(pts), jnp.asarray(a), self.ends))
                Jz = np.concatenate([Jz, Ja[:m]], axis=1)
            rows.append(Jz)
        self.jacobians += 1
        return np.concatenate(rows)

    @staticmethod
    def _factorized(potential, linear, state):
        """A solve with the exact tangent at ``state``: factorized once, each right-hand side
        one back substitution (an indefinite tangent, an unstable state: scipy's LU)."""
        _, K = potential.gradient_and_tangent(state.u, state.load, projected=False,
                                              storage=linear.storage)
        try:
            return linear.factorize(K).solve
        except NotPositiveDefinite:
            log.warning("the exact tangent at %s is not positive definite (an unstable "
                        "state); the Jacobian uses an LU factorization", state.load)
            if linear.storage == "upper":
                K = K + K.T - sp.diags(K.diagonal())
            return spla.splu(sp.csc_matrix(K)).solve


def _variables(cfg: RunConfig, base: Structure, fit: Sequence[str], bounds: Mapping
               ) -> list[MaterialVariable]:
    out = []
    for name in fit:
        parts = name.split(".")
        if len(parts) != 3 or parts[0] != "materials":
            raise ConfigError("--fit", f"{name!r}: expected materials.<region>.<field>")
        region, field = parts[1], parts[2]
        materials = base.model.materials
        if region not in materials:
            raise ConfigError("--fit", f"{name!r}: no region {region!r}; regions: "
                              + ", ".join(materials))
        material = materials[region]
        fields = design_fields(material)
        if field not in fields:
            raise ConfigError("--fit", f"{name!r}: {type(material).__name__} {region!r} has "
                              f"no field {field!r}; its fields: {', '.join(fields) or '-'}")
        value = float(field_value(material, field, 1, name)[0])
        if field == "lambda0":
            lo, hi, log_scale = 1.01, 5.0, False
        elif value > 0.0 and (field in ("E", "nv") or not isinstance(material, PNIPAMGel)):
            lo, hi, log_scale = value / 100.0, value * 100.0, True
        else:
            width = max(1.0, abs(value))
            lo, hi, log_scale = value - width, value + width, False
        if name in bounds:
            lo, hi = bounds[name]
            log_scale = log_scale and lo > 0.0
        if not lo < value < hi:
            raise ConfigError("--bounds", f"{name}: the starting value {value:g} is outside "
                              f"({lo:g}, {hi:g})")
        out.append(MaterialVariable(name, region, field, float(lo), float(hi), log_scale))
    unknown = [n for n in bounds if n not in fit]
    if unknown:
        raise ConfigError("--bounds", f"{unknown[0]!r} is not among the fitted numbers")
    return out


def _default_line(base: Structure, line: str | None) -> tuple[int, float]:
    if line is None:
        geometry = base.geometry
        if isinstance(geometry, BeamGeometry):
            return 1, 0.5 * float(geometry.thickness)
        raise ConfigError("--line", "name the strip's line the outline traces, e.g. y=0.5")
    axis, sep, value = line.partition("=")
    if not sep or axis.strip() not in ("x", "y"):
        raise ConfigError("--line", f"{line!r}: expected x=VALUE or y=VALUE")
    try:
        return {"x": 0, "y": 1}[axis.strip()], float(value)
    except ValueError:
        raise ConfigError("--line", f"{line!r}: {value!r} is not a number") from None


def shape_problem(cfg: RunConfig, fit: Sequence[str], outlines, line: str | None,
                  bounds: Mapping | None = None, smoke: bool = False
                  ) -> tuple[DesignProblem, tuple[int, float]]:
    """The :class:`DesignProblem` of a shape fit: the run file's structure, the fitted
    numbers as material variables, one curve term per outline (which fixes the
    temperatures the forward solves reach)."""
    data = run_data(cfg)
    data.pop("design", None)
    params = cfg.structure.params() if cfg.structure is not None else {}

    def build(p: Mapping[str, Any]) -> Structure:
        if cfg.structure is None:
            return build_structure(cfg, smoke=smoke)
        table = {"builder": cfg.structure.builder, **p}
        return build_structure(config_from_dict({**data, "structure": table}, cfg.source,
                                                cfg.base_dir), smoke=smoke)

    base = build(params)
    axis_value = _default_line(base, line)
    variables = _variables(cfg, base, fit, dict(bounds or {}))
    sched = schedule(cfg, base)
    if not isinstance(sched, Schedule) or sched.parameter != "temperature":
        raise ConfigError("schedule.parameter", "a shape fit follows a temperature schedule")
    temps = sorted({T for T, _ in outlines})
    direction = np.sign(sched.stop - sched.start)
    far = max(temps, key=lambda T: direction * T)
    if direction * (far - sched.stop) > 0:
        sched = replace(sched, stop=far)
    terms = [CurveDistance(pts, T, axis_value) for T, pts in outlines]
    try:
        problem = DesignProblem(build, params, variables, terms, (), (), sched,
                                newton_options(cfg), linear_solver(cfg))
    except ConfigError as exc:
        field = exc.field.replace("design.objective.temperature", "outline temperature")
        raise ConfigError(field, exc.message) from None
    return problem, axis_value


def fit_shape(problem: DesignProblem, outlines, line: tuple[int, float], align: bool = False,
              ends: bool = True, max_evaluations: int = 60) -> ShapeFit:
    """Least squares of the outlines' residuals over the problem's variables (and the rigid
    motion with ``align``; with ``ends``, the outline's end points are the strip's ends); see
    the module docstring."""
    t0 = time.perf_counter()
    fitter = ShapeFitter(problem, outlines, line, align, ends)
    z0 = np.asarray(problem.z0, dtype=float)
    y0 = np.concatenate([z0, np.zeros(3)]) if align else z0
    lo = np.concatenate([np.zeros(fitter.n_z), np.full(3, -np.inf)]) if align else \
        np.zeros(fitter.n_z)
    hi = np.concatenate([np.ones(fitter.n_z), np.full(3, np.inf)]) if align else \
        np.ones(fitter.n_z)
    structure, _, states = fitter.solve(z0)
    start = tuple(fitter.line(structure, states[T]) for T, _ in fitter.outlines)
    result = least_squares(fitter.residuals, y0, jac=fitter.jacobian, bounds=(lo, hi),
                           x_scale="jac", method="trf", max_nfev=max_evaluations,
                           xtol=1e-10, ftol=1e-10, gtol=1e-10)
    y = result.x
    z, a = fitter._split(y)
    r = fitter.residuals(y)
    Jy = fitter.jacobian(y)
    values = problem.values(z)
    names = [v.name for v in problem.variables]
    phys = np.array([values[n] for n in names])
    # d value / d z of each variable: the columns in the physical numbers
    dvdz = np.array([float(jax.grad(lambda s, v=v: scaled_jnp(v, s))(float(zj)))
                     for v, zj in zip(problem.variables, z)])
    J = Jy.copy()
    J[:, :fitter.n_z] = Jy[:, :fitter.n_z] / dvdz
    all_names = names + (["rotation", "shift_x", "shift_y"] if align else [])
    all_values = np.concatenate([phys, a]) if align else phys
    at_bound = [bool(zj <= 1e-9 or zj >= 1 - 1e-9) for zj in z] + [False] * (3 if align else 0)
    stats = fit_statistics(all_names, all_values, r, J, at_bound)
    structure, _, states = fitter.solve(z)
    lines = tuple(fitter.line(structure, states[T]) for T, _ in fitter.outlines)
    extra = 4 if ends else 0
    split = np.cumsum([len(p) + extra for _, p in fitter.outlines])[:-1]
    per_outline = tuple(ri[:len(ri) - extra] for ri in np.split(r, split))
    return ShapeFit(values, a if align else None, stats, per_outline, start,
                    lines, fitter.evaluations, fitter.jacobians, time.perf_counter() - t0,
                    str(result.message))


def calibrate_shape(run_file: str | Path, outline_files: Sequence[str | Path],
                    fit: Sequence[str], out_dir: str | Path, line: str | None = None,
                    align: bool = False, bounds: Mapping | None = None, smoke: bool = False,
                    ends: bool = True) -> tuple[ShapeFit, str]:
    """Fit ``fit`` (``materials.R.F`` names) of the run file's structure to the outline CSV
    files and write the folder: ``fit.png``, ``report.json``, ``report.txt`` and
    ``fitted.toml`` (the run file with the fitted numbers)."""
    out = Path(out_dir)
    if not out.parent.is_dir():
        raise ConfigError("out_dir", f"folder {str(out.parent)!r} does not exist")
    cfg = load_config(run_file)
    outlines = [read_outline(f, cfg.unit_system) for f in outline_files]
    problem, axis_value = shape_problem(cfg, fit, outlines, line, bounds, smoke)
    result = fit_shape(problem, outlines, axis_value, align, ends)
    out.mkdir(exist_ok=True)
    shown = []
    for (T, pts) in outlines:
        a = result.motion if result.motion is not None else np.zeros(3)
        c, s = math.cos(a[0]), math.sin(a[0])
        shown.append((T, pts @ np.array([[c, -s], [s, c]]).T + a[1:]))
    unit = cfg.unit_system.length_text or ""
    plot_shape_fit(out / "fit.png", shown, result.lines, result.start_lines,
                   list(result.residuals), unit)
    table = best_run_file(cfg, problem, result.values)
    header = (f"# {Path(run_file).name} with the numbers fitted by hydrofold calibrate shape "
              f"to {', '.join(Path(f).name for f in outline_files)}\n")
    write_text_atomic(out / "fitted.toml", header + tomli_w.dumps(_plain(table)))
    stats = result.statistics
    text = [f"shape of {Path(run_file).name}: {sum(len(p) for _, p in outlines)} outline "
            f"points at {', '.join(f'{T:.2f} K' for T, _ in outlines)} against the line "
            f"{'xy'[axis_value[0]]} = {axis_value[1]:g}; {result.evaluations} forward "
            f"solves, {result.jacobians} adjoint Jacobians, {result.wall_s:.1f} s "
            f"({result.message})",
            parameter_table(stats, {}),
            f"rms distance of the outline to the model {result.rms:.4g} (length units of "
            "the run file)"]
    report = {"kind": "shape", "run_file": str(run_file),
              "outlines": [str(f) for f in outline_files], "line": list(axis_value),
              **stats.as_dict(), "rms_distance": result.rms,
              "residuals": [r.tolist() for r in result.residuals],
              "evaluations": result.evaluations, "jacobians": result.jacobians,
              "wall_s": result.wall_s, "message": result.message}
    write_json_atomic(out / "report.json", report)
    body = "\n".join(text) + f"\n\nthe run file with the fitted numbers: {out / 'fitted.toml'}\n"
    write_text_atomic(out / "report.txt", body)
    return result, body


def _plain(value):
    """Tuples as lists, numpy numbers as floats (what tomli_w writes)."""
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items() if v is not None}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    return value
