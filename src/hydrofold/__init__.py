"""hydrofold: finite-element simulation and design of self-folding hydrogel structures."""

__version__ = "0.1.0"
