"""Input and output: atomic writes, XDMF/VTU result files, derived fields for output."""

from .atomic import write_bytes_atomic, write_json_atomic, write_text_atomic
from .fields import cell_fields
from .xdmf import XdmfSeriesWriter, read_series_info, read_xdmf_series, resume_series, write_vtu
