"""File formats: atomic writes, XDMF time series and VTU files (ParaView, meshio)."""

from .atomic import write_bytes_atomic, write_json_atomic, write_text_atomic
from .xdmf import XdmfSeriesWriter, read_series_info, read_xdmf_series, resume_series, write_vtu

__all__ = ["XdmfSeriesWriter", "read_series_info", "read_xdmf_series", "resume_series",
           "write_bytes_atomic", "write_json_atomic", "write_text_atomic", "write_vtu"]
