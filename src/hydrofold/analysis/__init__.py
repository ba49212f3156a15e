"""Analyses of results: Timoshenko's bilayer formula, curvature of deformed strips."""

from .curvature import (CircleFit, curvature_history, fit_circle, measure_curvature,
                        result_curvature, strip_curvature)
from .timoshenko import (GelBilayerChart, GelLinearization, bilayer_curvature,
                         bilayer_strip_mesh, bilayer_strip_model, effective_layer,
                         gel_bilayer_chart, gel_timoshenko_curvature, linearize_gel,
                         timoshenko_curvature)

__all__ = ["CircleFit", "GelBilayerChart", "GelLinearization", "bilayer_curvature",
           "bilayer_strip_mesh", "bilayer_strip_model", "curvature_history", "effective_layer",
           "fit_circle", "gel_bilayer_chart", "gel_timoshenko_curvature", "linearize_gel",
           "measure_curvature", "result_curvature", "strip_curvature", "timoshenko_curvature"]
from .shapes import MEASURES, measure, min_surface_distance  # noqa: E402
