"""The units of the shape measures of :func:`hydrofold.analysis.shapes.measure`, apart from the
code that computes them (which imports ipctk and the structures): what a sweep's ``measures``
and ``map`` are checked against before anything heavy is imported."""

from __future__ import annotations

__all__ = ["MEASURE_UNITS"]

#: The unit of each shape measure: ``"deg"`` (angles), ``"length"`` (the geometry's length
#: unit), ``"1"`` (a ratio) or ``""`` (not a number: a flag or a name). A list or a table of
#: values has the unit of its entries.
MEASURE_UNITS: dict[str, str] = {
    "structure": "", "intersecting": "", "opposite_senses": "",
    "min_surface_distance": "length", "height": "length", "width": "length",
    "inner_radius": "length", "layer_gap": "length", "layer_gap_min": "length",
    "turns": "1",
    "side": "length", "end_gap": "length", "tip_heights": "length",
    "tip_height_mean": "length",
    "end_rotations_deg": "deg", "end_rotation_deg": "deg", "segment_turn_deg": "deg",
    "lower_tip_rotation_deg": "deg", "upper_tip_rotation_deg": "deg",
    "hinge_angles_deg": "deg", "panel_rotations_deg": "deg", "fold_angle_deg": "deg",
    "tip_angles_deg": "deg", "panel_angles_deg": "deg", "wall_angle_error_deg": "deg",
    "lid_tilt_deg": "deg",
    "symmetry_error_relative": "1", "tip_distance_relative": "1",
    "lower_closure_relative": "1", "upper_closure_relative": "1",
    "tip_separation_relative": "1", "end_gap_relative": "1",
    "tip_height_spread_relative": "1", "tip_height_relative": "1",
    "closure_gaps_relative": "1", "closure_relative": "1",
}
