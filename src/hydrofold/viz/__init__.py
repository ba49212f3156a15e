"""Pictures of results: 2D and 3D deformed shapes coloured by material or by a cell field,
frames on one set of axes and one colour scale, GIF animations, and pictures of a finished run
folder or simulation result (:func:`plot_result`) without recomputing, and shape measures
against time (:func:`plot_measures`).

The drawing functions take arrays (:func:`plot_deformed_2d`, :func:`plot_deformed_3d`); a
:class:`Scene` and a :class:`FrameStyle` hold what every frame of one result shares
(:func:`draw_frame`, :func:`write_animation`); :func:`read_run_folder` and
:func:`frames_of_simulation` turn a result into :class:`ResultFrames`.
"""

from .._lazy import attach

# submodule -> its public names, imported on first use (hydrofold._lazy)
__getattr__, __dir__, __all__ = attach(__name__, {
    "animate": ["make_gif"],
    "frames": ["COLOUR_FIELDS", "FrameStyle", "Scene", "check_field", "draw_frame", "extent",
                "field_label", "frame_geometry", "value_range", "write_animation"],
    "measures": ["plot_measures", "plottable_measures"],
    "plot2d": ["axes_box", "colormap", "material_colors", "plot_deformed_2d"],
    "plot3d": ["plot_deformed_3d"],
    "result": ["RESULT_FILES", "ResultFrames", "animate_result", "frames_of_simulation",
                "plot_result", "read_run_folder"],
})
