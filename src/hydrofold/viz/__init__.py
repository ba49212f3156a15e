"""Pictures of results: 2D and 3D deformed shapes coloured by material, GIF animations."""

from .animate import make_gif
from .plot2d import material_colors, plot_deformed_2d
from .plot3d import plot_deformed_3d

__all__ = ["make_gif", "material_colors", "plot_deformed_2d", "plot_deformed_3d"]
