"""File formats: atomic writes, XDMF time series and VTU files (ParaView, meshio)."""

from .._lazy import attach

# submodule -> its public names, imported on first use (hydrofold._lazy)
__getattr__, __dir__, __all__ = attach(__name__, {
    "atomic": ["write_bytes_atomic", "write_json_atomic", "write_text_atomic"],
    "xdmf": ["XdmfSeriesWriter", "read_series_info", "read_xdmf_series", "resume_series",
                "write_vtu"],
})
