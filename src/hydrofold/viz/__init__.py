"""Pictures of results: 2D and 3D deformed shapes coloured by material or by a cell field,
frames on one set of axes and one colour scale, GIF animations, and pictures of a finished run
folder or simulation result (:func:`plot_result`) without recomputing, and shape measures
against time (:func:`plot_measures`).

The drawing functions take arrays (:func:`plot_deformed_2d`, :func:`plot_deformed_3d`); a
:class:`Scene` and a :class:`FrameStyle` hold what every frame of one result shares
(:func:`draw_frame`, :func:`write_animation`); :func:`read_run_folder` and
:func:`frames_of_simulation` turn a result into :class:`ResultFrames`.
"""

from .animate import make_gif
from .frames import (COLOUR_FIELDS, FrameStyle, Scene, check_field, draw_frame, extent,
                     field_label, frame_geometry, value_range, write_animation)
from .measures import plot_measures, plottable_measures
from .plot2d import axes_box, colormap, material_colors, plot_deformed_2d
from .plot3d import plot_deformed_3d
from .result import (RESULT_FILES, ResultFrames, animate_result, frames_of_simulation,
                     plot_result, read_run_folder)

__all__ = ["COLOUR_FIELDS", "RESULT_FILES", "FrameStyle", "ResultFrames", "Scene",
           "animate_result", "axes_box", "check_field", "colormap", "draw_frame", "extent",
           "field_label", "frame_geometry", "frames_of_simulation", "make_gif",
           "material_colors", "plot_deformed_2d", "plot_deformed_3d", "plot_measures",
           "plot_result", "plottable_measures", "read_run_folder", "value_range",
           "write_animation"]
