"""The names and units of the output fields of :func:`hydrofold.assembly.fields.cell_fields`,
apart from the JAX code that computes them: what a run file's ``[output] field`` and ``hydrofold
plot --field`` are checked against without importing JAX."""

from __future__ import annotations

__all__ = ["FIELD_NAMES", "FIELD_UNITS", "KINETIC_FIELDS", "SCALAR_FIELDS"]

#: keys of :func:`~hydrofold.assembly.fields.cell_fields`
FIELD_NAMES = ("volume_ratio", "cauchy_stress", "von_mises", "swelling_ratio",
               "polymer_fraction")
#: the fields of :func:`~hydrofold.assembly.fields.cell_fields` with one number per cell (what
#: a picture can colour by)
SCALAR_FIELDS = ("von_mises", "swelling_ratio", "polymer_fraction", "volume_ratio")
#: the scalar cell fields a time schedule adds (swelling kinetics,
#: :meth:`hydrofold.solvers.KineticProblem.cell_fields`): each gel cell's mean chemical
#: potential and solvent content ``v C``, NaN off the gel
KINETIC_FIELDS = ("mu", "solvent_concentration")
#: unit of each field ("" for a ratio): stresses in kT/v, the model's unit of stress
FIELD_UNITS = {"volume_ratio": "", "cauchy_stress": "kT/v", "von_mises": "kT/v",
               "swelling_ratio": "", "polymer_fraction": "", "mu": "kT",
               "solvent_concentration": ""}
