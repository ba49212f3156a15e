"""Analyses of results: Timoshenko's bilayer formula, curvature of deformed strips, shape
measures of the built structures."""

from .curvature import (CircleFit, curvature_history, fit_circle, measure_curvature,
                        result_curvature, strip_curvature)
from .shapes import measure, min_surface_distance, shape_measures
from .timoshenko import (GelBilayerChart, GelLinearization, bilayer_curvature,
                         bilayer_strip_mesh, bilayer_strip_model, effective_layer,
                         gel_bilayer_chart, gel_timoshenko_curvature, linearize_gel,
                         timoshenko_curvature)

__all__ = ["CircleFit", "GelBilayerChart", "GelLinearization", "bilayer_curvature",
           "bilayer_strip_mesh", "bilayer_strip_model", "curvature_history", "effective_layer",
           "fit_circle", "gel_bilayer_chart", "gel_timoshenko_curvature", "linearize_gel",
           "measure_curvature", "measure", "min_surface_distance", "result_curvature",
           "shape_measures", "strip_curvature", "timoshenko_curvature"]
