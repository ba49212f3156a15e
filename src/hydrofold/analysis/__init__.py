"""Analyses of results: Timoshenko's bilayer formula, curvature of deformed strips, shape
measures of the built structures."""

from .._lazy import attach

# submodule -> its public names, imported on first use (hydrofold._lazy)
__getattr__, __dir__, __all__ = attach(__name__, {
    "curvature": ["CircleFit", "curvature_history", "fit_circle", "measure_curvature",
                "result_curvature", "strip_curvature"],
    "shapes": ["measure", "min_surface_distance", "shape_measures"],
    "measure_units": ["MEASURE_UNITS"],
    "timoshenko": ["GelBilayerChart", "GelLinearization", "bilayer_curvature",
                "bilayer_strip_mesh", "bilayer_strip_model", "effective_layer", "gel_bilayer_chart",
                "gel_timoshenko_curvature", "linearize_gel", "timoshenko_curvature"],
})
