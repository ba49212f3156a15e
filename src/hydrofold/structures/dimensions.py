"""The physical kind of each builder parameter that carries a unit (a kind of
:data:`hydrofold.units.KINDS`), so that a run file may give it as a quantity string
(``hinge_width = "50 um"``, ``E_ends = "2 MPa"``).

Builder parameters share their names across builders (``length`` is a length in every
builder), so one table keyed by name serves them all. A parameter not listed takes a bare
number (or its own kind of value) only. ``"material"`` marks a material spec: a quantity
string there is a Young's modulus (a stress); ``"gel"`` and tables stay as they are.
Sequences (``hinges``, ``segments``, ``clamp_portion``, ``gravity``) are converted entry by
entry.
"""

from __future__ import annotations

_LENGTHS = ("length", "thickness", "gel_thickness", "polymer_thickness", "passive_thickness",
            "layer_thickness", "end_length", "gap", "joint_length", "side", "hinge_width",
            "hinge_depth", "lid_hinge_width", "lid_hinge_depth", "lid_length", "lid_offset",
            "wall_overhang", "clamp_length", "clamp_portion", "free_end", "floor_gap",
            "arm_length", "arm_width", "tip_width", "cell_size", "segments", "hinges",
            "panel_length", "thin_thickness", "thin_width", "thick_width", "thicknesses",
            "widths")
_MODULI = ("E_centre", "E_ends", "E_upper", "E_lower", "E_joint", "E_polymer", "E_tips",
           "passive_E")

#: builder parameter name -> kind (``hydrofold.units.KINDS``, or ``"material"``)
PARAMETER_KINDS: dict[str, str] = {
    **{name: "length" for name in _LENGTHS},
    **{name: "stress" for name in _MODULI},
    "gravity": "acceleration", "density": "density", "stop": "temperature",
    "polymer": "material", "gel": "material", "joint": "material",
}
