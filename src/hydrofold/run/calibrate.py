"""``hydrofold calibrate``'s folders: the fits of :mod:`hydrofold.analysis.swelling_fit` and
:mod:`hydrofold.analysis.transient_fit` run on CSV files (:mod:`hydrofold.run.calibrate_data`)
and written as a report (``docs/calibrate.md``).

A calibration folder holds

- ``fit.png``: data and model (every branch), and the residuals;
- ``report.json``: the fitted parameters with standard errors, 95 % intervals,
  correlations, the condition number, the warnings, the residuals and the optimiser's
  report;
- ``report.txt``: the same as a table (what the command prints);
- ``gel.toml``: a ``[materials.gel]`` table to paste into a run file (``hydrofold swell --gel
  DIR/gel.toml`` and ``hydrofold calibrate transient --gel`` read it as it is).
"""

from __future__ import annotations

from pathlib import Path
from typing import Mapping, Sequence

import numpy as np
import tomli_w

from ..analysis.fit_statistics import FitStatistics
from ..analysis.swelling_fit import SwellingFit, fit_free_swelling
from ..analysis.transient_fit import TransientFit, fit_diffusivity
from ..errors import ConfigError
from ..io.atomic import write_json_atomic, write_text_atomic
from ..materials.gel import PNIPAMGel
from ..units import UnitSystem
from ..viz.calibration import plot_swelling_fit, plot_transient_fit
from .calibrate_data import read_swelling, read_transient
from .gel_law import gel_table

__all__ = ["calibrate_swelling", "calibrate_transient", "parameter_table", "snippet"]

#: Units of the fitted numbers in the report.
UNITS = {"nv": "kT/v", "lambda0": "", "a0": "", "b0": "1/K", "a1": "", "b1": "1/K",
         "chi_low": "", "chi_high": "", "transition_temperature": "K",
         "transition_width": "K", "D": "m^2/s"}


def _out(out_dir: str | Path) -> Path:
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise ConfigError("out_dir", f"{str(out)!r} is not a folder")
    if not out.parent.is_dir():
        raise ConfigError("out_dir", f"folder {str(out.parent)!r} does not exist")
    out.mkdir(exist_ok=True)
    return out


def parameter_table(stats: FitStatistics, units: Mapping[str, str] = UNITS) -> str:
    """The fitted parameters as a text table with errors, intervals and correlations."""
    lines = [f"{'parameter':>24}  {'value':>13}  {'std. error':>10}  {'rel.':>7}  "
             f"{'95 % interval':>27}  unit"]
    for i, name in enumerate(stats.names):
        v, e = float(stats.values[i]), float(stats.standard_errors[i])
        lo, hi = stats.interval(name)
        rel = f"{100 * e / abs(v):6.2g}%" if v and np.isfinite(e) else "     -"
        lines.append(f"{name:>24}  {v:13.6g}  {e:10.3g}  {rel:>7}  [{lo:12.6g}, {hi:12.6g}]  "
                     f"{units.get(name, '')}")
    if len(stats.names) > 1:
        lines.append("correlations:")
        width = max(len(n) for n in stats.names)
        for i, name in enumerate(stats.names):
            row = " ".join(f"{c:6.3f}" for c in stats.correlations[i])
            lines.append(f"  {name:>{width}}  {row}")
    lines.append(f"residual standard deviation s = {stats.residual_std:.4g} "
                 f"({stats.dof} degrees of freedom); condition number of J^T J "
                 f"(relative) {stats.condition:.3g}")
    lines += [f"warning: {w}" for w in stats.warnings]
    return "\n".join(lines)


def snippet(gel: PNIPAMGel, comment: str, region: str = "gel", **keys) -> str:
    """A ``[materials.REGION]`` table of ``gel`` (``keys`` over its own) with comment lines
    above it."""
    table = {"materials": {region: {**gel_table(gel), **keys}}}
    head = "".join(f"# {line}\n" for line in comment.splitlines())
    return head + tomli_w.dumps(table)


def calibrate_swelling(files: Sequence[str | Path], gel: PNIPAMGel, names: Sequence[str],
                       out_dir: str | Path, bounds: Mapping | None = None,
                       others: Sequence[tuple[str, PNIPAMGel, Sequence[str]]] = ()
                       ) -> tuple[SwellingFit, str]:
    """Fit ``names`` of ``gel`` to the free-swelling CSV ``files`` and write the folder
    (module docstring); ``others``: further (label, gel, names) fits of the same data drawn
    in the picture and reported. Returns the fit and the text report."""
    out = _out(out_dir)
    data = [read_swelling(f) for f in files]
    fit = fit_free_swelling(data, gel, names, bounds)
    extra = [(label, fit_free_swelling(data, g, n, bounds)) for label, g, n in others]
    plot_swelling_fit(out / "fit.png", fit, others=extra)
    stats = fit.statistics
    text = [f"free swelling, {fit.gel.chi.name} law: {sum(d.ratio.size for d in data)} "
            f"measurements in {', '.join(d.label for d in data)}; fitted "
            f"{', '.join(stats.names)} ({fit.evaluations} model evaluations: {fit.message})",
            parameter_table(stats),
            f"rms misfit {100 * fit.rms:.3g} % (ln ratio); mu = {fit.mu:.6g} kT "
            + ("(fixed)" if fit.gel.mu is not None else "(stress-free at lambda0, T_ref)"),
            "nv = {:.4g} kT/v = {:.4g} Pa (kT/v at 300 K, v = 1e-28 m^3)".format(
                float(fit.gel.nv), float(fit.gel.nv) * UnitSystem().stress_pa)]
    for label, f in extra:
        text.append(f"{label}: rms misfit {100 * f.rms:.3g} %, "
                    + ", ".join(f"{n} = {v:.6g}" for n, v in zip(f.statistics.names,
                                                                  f.statistics.values)))
    table = snippet(fit.gel, "fitted by hydrofold calibrate swelling from "
                    + ", ".join(d.label for d in data) + "\n"
                    + "; ".join(f"{n} = {v:.6g} +- {e:.2g}" for n, v, e in zip(
                        stats.names, stats.values, stats.standard_errors)))
    report = {"kind": "swelling", "law": fit.gel.chi.name, "files": [str(f) for f in files],
              **stats.as_dict(), "rms_misfit": fit.rms, "mu": fit.mu,
              "initial": fit.initial, "evaluations": fit.evaluations, "message": fit.message,
              "residuals": {d.label: r.tolist() for d, r in zip(data, fit.residuals)},
              "gel": gel_table(fit.gel),
              "compared": [{"label": label, "law": f.gel.chi.name, "rms_misfit": f.rms,
                            **f.statistics.as_dict()} for label, f in extra]}
    write_json_atomic(out / "report.json", report)
    write_text_atomic(out / "gel.toml", table)
    body = "\n".join(text) + "\n\nrun-file table (" + str(out / "gel.toml") + "):\n" + table
    write_text_atomic(out / "report.txt", body)
    return fit, body


def calibrate_transient(file: str | Path, gel: PNIPAMGel, out_dir: str | Path,
                        resolution: int = 3, linear_solver: str = "auto"
                        ) -> tuple[TransientFit, str]:
    """Fit the diffusivity of ``gel`` to the transient CSV ``file`` and write the folder."""
    out = _out(out_dir)
    data = read_transient(file)
    fit = fit_diffusivity(data, gel, resolution=resolution, linear_solver=linear_solver)
    plot_transient_fit(out / "fit.png", fit, _time_unit(data.time))
    stats = fit.statistics
    curve = fit.curve
    text = [f"transient of a {data.sample} ({data.measure}), {data.temperatures[0]:.2f} K -> "
            f"{data.temperatures[1]:.2f} K: {data.time.size} measurements; the model: "
            f"hydrofold kinetics at D = 1 ({curve.steps} steps, {curve.wall_s:.1f} s), time "
            "scaled by D / l^2",
            parameter_table(stats),
            f"rms misfit {100 * float(np.sqrt(np.mean(fit.residuals ** 2))):.3g} % "
            f"(ln ratio); the model's equilibrium ratio {curve.equilibrium:.5g}, the last "
            f"measured {data.ratio[np.argmax(data.time)]:.5g}"]
    fitted = gel.with_values(diffusivity=1.0)
    table = snippet(fitted, f"fitted by hydrofold calibrate transient from {data.label}:\n"
                    f"D = {fit.diffusivity:.4g} +- {stats.standard_errors[0]:.2g} m^2/s (a "
                    "diffusivity with a unit needs [units] length and time in the run file)",
                    diffusivity=f"{fit.diffusivity:.6g} m^2/s")
    report = {"kind": "transient", "file": str(file), "sample": data.sample,
              "measure": data.measure, "temperatures": list(data.temperatures),
              **stats.as_dict(), "diffusivity_m2_s": fit.diffusivity,
              "residuals": fit.residuals.tolist(), "message": fit.message,
              "model": {"steps": curve.steps, "wall_s": curve.wall_s,
                        "equilibrium_ratio": curve.equilibrium,
                        "tau": curve.tau.tolist(), "ratio": curve.ratio.tolist()},
              "gel": {**gel_table(fitted), "diffusivity": f"{fit.diffusivity:.6g} m^2/s"}}
    write_json_atomic(out / "report.json", report)
    write_text_atomic(out / "gel.toml", table)
    body = "\n".join(text) + "\n\nrun-file table (" + str(out / "gel.toml") + "):\n" + table
    write_text_atomic(out / "report.txt", body)
    return fit, body


def _time_unit(t: np.ndarray) -> str:
    """A readable unit for times ``t`` (s)."""
    top = float(np.max(t))
    return "h" if top > 7200 else "min" if top > 600 else "s"
