"""Crash-safe XDMF time series (ParaView, meshio) and single VTU files.

Layout of a series named ``result`` in ``DIR``::

    DIR/result.xdmf              the light XML: one Uniform Grid per completed step in a
                                 Temporal Collection (rewritten atomically after every step)
    DIR/result_h5/mesh.h5        /geometry (n_nodes, 3), /topology (n_cells, npe) and the
                                 static cell data /cell_data/<name> (e.g. ``material``)
    DIR/result_h5/step_00000.h5  /point_data/<name>, /cell_data/<name> of step 0
    DIR/result_h5/step_00001.h5  ...

The heavy data of the mesh is stored once; every step's Grid points its Topology and Geometry
at ``mesh.h5`` (plain HDF references, no XInclude, so both ParaView readers and
:class:`meshio.xdmf.TimeSeriesReader` follow them; paths are relative to the XML file).

Crash safety: a step's HDF5 file is written under a temporary name and renamed
(:func:`~hydrofold.io.atomic.atomic_path`) *before* the XML that lists it is replaced, so a
kill at any moment leaves a ``result.xdmf`` that lists exactly the completed steps, each of
whose files is complete. Step files not listed in the XML (a kill between the two renames)
are removed by :meth:`XdmfSeriesWriter.resume`.

Conventions: geometry is always written with 3 coordinates (z = 0 in 2D) and every 2-component
array of a 2D mesh (point or cell data) is padded with a zero third component, so that
ParaView's *Warp By Vector* works on ``displacement``. Cells keep the meshio/VTK node order
(ParaView's XDMF readers copy the connectivity into VTK cells unchanged); quadratic cells use
meshio's XDMF topology names (quad9 -> Quadrilateral_9, hexahedron27 -> Hexahedron_27, ...).
"""

from __future__ import annotations

import logging
import math
import os
import re
import xml.etree.ElementTree as ET
from pathlib import Path
from typing import Any, Mapping

import h5py
import meshio
import numpy as np
from meshio.xdmf.common import meshio_to_xdmf_type, numpy_to_xdmf_dtype

from ..errors import ConfigError
from ..mesh.mesh import Mesh
from .atomic import atomic_path, stray_temporaries, write_bytes_atomic

__all__ = ["XdmfSeriesWriter", "read_series_info", "read_xdmf_series", "resume_series",
           "write_vtu"]

log = logging.getLogger(__name__)

MESH_FILE = "mesh.h5"
_STEP_RE = re.compile(r"^step_(\d+)\.h5$")
_NAME_RE = re.compile(r"^[A-Za-z0-9_.\- ]+$")


def _step_file(index: int) -> str:
    return f"step_{index:05d}.h5"


def _pad3(points: np.ndarray) -> np.ndarray:
    """``(n, 2)`` -> ``(n, 3)`` with a zero third column; other shapes unchanged."""
    if points.ndim == 2 and points.shape[1] == 2:
        return np.concatenate([points, np.zeros((points.shape[0], 1), points.dtype)], axis=1)
    return points


def _prepare(field: str, name: str, data: Any, n_rows: int, dim: int) -> np.ndarray:
    """Validate one array for output: name, row count, dtype; pad 2-vectors in 2D."""
    if not isinstance(name, str) or not _NAME_RE.match(name):
        raise ConfigError(f"{field}.{name}", "array names may contain letters, digits, "
                          "'_', '-', '.' and spaces only")
    arr = np.asarray(data)
    if arr.dtype == np.bool_:
        arr = arr.astype(np.uint8)
    if arr.dtype.name not in numpy_to_xdmf_dtype:
        raise ConfigError(f"{field}.{name}", f"dtype {arr.dtype} is not writable; use one of "
                          f"{', '.join(sorted(numpy_to_xdmf_dtype))}")
    if arr.ndim == 0 or arr.shape[0] != n_rows:
        raise ConfigError(f"{field}.{name}", f"needs {n_rows} rows (one per "
                          f"{'node' if field == 'point_data' else 'cell'}), got shape "
                          f"{arr.shape}")
    if dim == 2:
        arr = _pad3(arr)
    return np.ascontiguousarray(arr)


def _data_item(parent: ET.Element, arr_shape: tuple, dtype: np.dtype, ref: str) -> None:
    dt, prec = numpy_to_xdmf_dtype[np.dtype(dtype).name]
    item = ET.SubElement(parent, "DataItem", DataType=dt,
                         Dimensions=" ".join(str(s) for s in arr_shape), Format="HDF",
                         Precision=prec)
    item.text = ref


def _attribute_type(shape: tuple) -> str:
    """XDMF AttributeType of an array of ``shape`` (rows first)."""
    comps = shape[1:]
    if comps in ((), (1,)):
        return "Scalar"
    if comps == (3,):
        return "Vector"
    if comps in ((9,), (3, 3)):
        return "Tensor"
    if comps == (6,):
        return "Tensor6"
    return "Matrix"


def _attribute(parent: ET.Element, name: str, center: str, shape: tuple, dtype: np.dtype,
               ref: str) -> None:
    att = ET.SubElement(parent, "Attribute", Name=name, AttributeType=_attribute_type(shape),
                        Center=center)
    _data_item(att, shape, dtype, ref)


class XdmfSeriesWriter:
    """Append-only, crash-safe XDMF time series of one mesh.

    Parameters
    ----------
    directory : output folder (created if missing).
    mesh : the :class:`~hydrofold.mesh.Mesh` (reference configuration).
    name : base name: ``<name>.xdmf`` and folder ``<name>_h5``.
    cell_data_static : cell arrays written once with the mesh and attached to every step,
        e.g. ``{"material": ids}`` with ``ids`` ``(n_cells,)`` integer.

    A new writer starts a new series: an existing ``<name>.xdmf`` and its step files are
    replaced. Use :meth:`resume` to continue one instead.
    """

    def __init__(self, directory: str | os.PathLike, mesh: Mesh, name: str = "result",
                 cell_data_static: Mapping[str, Any] | None = None):
        self._setup(directory, mesh, name)
        static = {k: _prepare("cell_data_static", k, v, mesh.n_cells, mesh.dim)
                  for k, v in (cell_data_static or {}).items()}
        self._static = {k: (v.shape, v.dtype) for k, v in static.items()}
        self._steps: list[ET.Element] = []
        self._next_index = 0
        self.h5_dir.mkdir(parents=True, exist_ok=True)  # and the output directory
        # empty XML first: a crash below leaves a series with no steps, never old steps
        # pointing at a new mesh
        self._write_xml(self._steps)
        with atomic_path(self.h5_dir / MESH_FILE) as tmp:
            with h5py.File(tmp, "w") as f:
                f["geometry"] = _pad3(np.asarray(mesh.points, dtype=float))
                f["topology"] = np.asarray(mesh.cells, dtype=np.int64)
                f.attrs["cell_type"] = mesh.cell_type
                f.attrs["dim"] = mesh.dim
                grp = f.create_group("cell_data")
                for k, v in static.items():
                    grp[k] = v
        self._write_xml(self._steps)  # now with the mesh grid readable
        self._remove_unlisted()

    # ------------------------------------------------------------------ set-up
    def _setup(self, directory, mesh: Mesh, name: str) -> None:
        if not isinstance(name, str) or not re.match(r"^[A-Za-z0-9_.\-]+$", name):
            raise ConfigError("name", f"{name!r}: use letters, digits, '_', '-', '.' only")
        self.directory = Path(directory)
        self.mesh = mesh
        self.name = name
        self.xdmf_path = self.directory / f"{name}.xdmf"
        self.h5_dir = self.directory / f"{name}_h5"
        self._h5_ref = f"{name}_h5"
        if mesh.cell_type not in meshio_to_xdmf_type:
            raise ConfigError("mesh.cell_type", f"{mesh.cell_type!r} has no XDMF name")

    @classmethod
    def resume(cls, directory: str | os.PathLike, mesh: Mesh,
               name: str = "result") -> "XdmfSeriesWriter":
        """Open the series ``<directory>/<name>.xdmf`` to append further steps.

        Checks that it was written for ``mesh`` (same cell type, topology and reference
        points), keeps every step the XML lists and deletes step files it does not list
        (left by a kill between writing a step file and the XML) and stray temporary files.
        """
        self = cls.__new__(cls)
        self._setup(directory, mesh, name)
        if not self.xdmf_path.is_file():
            raise ConfigError("resume", f"no result series at {self.xdmf_path}")
        mesh_h5 = self.h5_dir / MESH_FILE
        try:
            root = ET.parse(self.xdmf_path).getroot()
            with h5py.File(mesh_h5, "r") as f:
                geometry = f["geometry"][()]
                topology = f["topology"][()]
                cell_type = str(f.attrs["cell_type"])
                self._static = {k: (f["cell_data"][k].shape, f["cell_data"][k].dtype)
                                for k in f["cell_data"]}
        except (OSError, KeyError, ET.ParseError) as exc:
            raise ConfigError("resume", f"cannot read the series {self.xdmf_path}: {exc}"
                              ) from None
        if (cell_type != mesh.cell_type or topology.shape != mesh.cells.shape
                or geometry.shape[0] != mesh.n_nodes
                or not np.array_equal(topology, mesh.cells)
                or not np.allclose(geometry[:, :mesh.dim], mesh.points, rtol=1e-12,
                                   atol=1e-12 * (1.0 + np.abs(mesh.points).max()))):
            raise ConfigError("resume", f"{self.xdmf_path} was written for a different mesh "
                              f"({cell_type}, {topology.shape[0]} cells); start a new run")
        collection = _collection(root)
        self._steps = list(collection)
        indices = [_step_index(g) for g in self._steps]
        self._next_index = max(indices) + 1 if indices else 0
        self._remove_unlisted()
        log.info("resuming %s at step %d (%d steps listed)", self.xdmf_path,
                 self._next_index, len(self._steps))
        return self

    # --------------------------------------------------------------- queries
    @property
    def n_steps(self) -> int:
        """Number of completed (listed) steps."""
        return len(self._steps)

    @property
    def times(self) -> list[float]:
        """Times of the completed steps, in the order written."""
        return [float(g.find("Time").get("Value")) for g in self._steps]

    def last_step(self) -> tuple[float, dict[str, np.ndarray], dict[str, np.ndarray],
                                 dict[str, str]] | None:
        """``(time, point_data, cell_data, info)`` of the last completed step (arrays as
        stored: padded to 3 components in 2D), or None if there is none."""
        if not self._steps:
            return None
        return _read_step_grid(self._steps[-1], self.directory)

    # ---------------------------------------------------------------- writing
    def write_step(self, time: float, point_data: Mapping[str, Any] | None = None,
                   cell_data: Mapping[str, Any] | None = None,
                   info: Mapping[str, Any] | None = None) -> int:
        """Append one step; returns its index. Returns only after the step is on disk.

        time : the step's time value (finite; ParaView orders steps by it, so keep it
            increasing: e.g. the continuation parameter's distance from its start).
        point_data : name -> ``(n_nodes,)`` or ``(n_nodes, k)``; ``displacement``
            ``(n_nodes, dim)`` is padded to 3 components.
        cell_data : name -> ``(n_cells,)`` or ``(n_cells, k)`` (e.g. ``cauchy_stress``
            ``(n_cells, 9)``, written as a Tensor).
        info : small metadata (e.g. ``{"temperature": 290.0}``) stored as XDMF
            ``Information`` elements of the step (ignored by ParaView; see
            :func:`read_series_info`).
        """
        t = float(time)
        if not math.isfinite(t):
            raise ConfigError("time", f"{time!r} is not finite")
        times = self.times
        if times and t <= times[-1]:
            log.warning("%s: step time %g does not increase (last %g); ParaView sorts steps "
                        "by time", self.xdmf_path.name, t, times[-1])
        mesh = self.mesh
        pdata = {k: _prepare("point_data", k, v, mesh.n_nodes, mesh.dim)
                 for k, v in (point_data or {}).items()}
        cdata = {k: _prepare("cell_data", k, v, mesh.n_cells, mesh.dim)
                 for k, v in (cell_data or {}).items()}
        clash = set(cdata) & set(self._static)
        if clash:
            raise ConfigError("cell_data", f"{sorted(clash)} are static cell data already")
        index = self._next_index
        fname = _step_file(index)
        with atomic_path(self.h5_dir / fname) as tmp:
            with h5py.File(tmp, "w") as f:
                for group, arrays in (("point_data", pdata), ("cell_data", cdata)):
                    grp = f.create_group(group)
                    for k, v in arrays.items():
                        grp[k] = v
                f.attrs["time"] = t
        grid = self._step_grid(index, t, fname, pdata, cdata, info or {})
        self._write_xml(self._steps + [grid])
        self._steps.append(grid)
        self._next_index = index + 1
        return index

    def _step_grid(self, index: int, t: float, fname: str, pdata, cdata, info) -> ET.Element:
        grid = ET.Element("Grid", Name=f"step_{index:05d}", GridType="Uniform")
        ET.SubElement(grid, "Time", Value=repr(t))
        for key, value in info.items():
            ET.SubElement(grid, "Information", Name=str(key), Value=str(value))
        self._mesh_elements(grid)
        for k, v in pdata.items():
            _attribute(grid, k, "Node", v.shape, v.dtype,
                       f"{self._h5_ref}/{fname}:/point_data/{k}")
        for k, v in cdata.items():
            _attribute(grid, k, "Cell", v.shape, v.dtype,
                       f"{self._h5_ref}/{fname}:/cell_data/{k}")
        return grid

    def _mesh_elements(self, grid: ET.Element) -> None:
        mesh = self.mesh
        ref = f"{self._h5_ref}/{MESH_FILE}"
        topo = ET.SubElement(grid, "Topology",
                             TopologyType=meshio_to_xdmf_type[mesh.cell_type][0],
                             NumberOfElements=str(mesh.n_cells))
        _data_item(topo, mesh.cells.shape, np.int64, f"{ref}:/topology")
        geo = ET.SubElement(grid, "Geometry", GeometryType="XYZ")
        _data_item(geo, (mesh.n_nodes, 3), np.float64, f"{ref}:/geometry")
        for k, (shape, dtype) in self._static.items():
            _attribute(grid, k, "Cell", shape, dtype, f"{ref}:/cell_data/{k}")

    def _write_xml(self, steps: list[ET.Element]) -> None:
        root = ET.Element("Xdmf", Version="3.0")
        domain = ET.SubElement(root, "Domain")
        if not steps:
            # no step yet: expose the bare mesh so that the file opens (and meshio finds a
            # mesh grid); once steps exist each carries the mesh itself
            mesh_grid = ET.SubElement(domain, "Grid", Name="mesh", GridType="Uniform")
            self._mesh_elements(mesh_grid)
        collection = ET.SubElement(domain, "Grid", Name=self.name, GridType="Collection",
                                   CollectionType="Temporal")
        collection.extend(steps)
        ET.indent(root)
        write_bytes_atomic(self.xdmf_path,
                           b'<?xml version="1.0"?>\n' + ET.tostring(root) + b"\n")

    def _remove_unlisted(self) -> None:
        listed = {f for g in self._steps for f in _files_of(g)}
        for path in self.h5_dir.glob("step_*.h5"):
            if _STEP_RE.match(path.name) and path.name not in listed:
                log.info("removing %s (not listed in %s)", path, self.xdmf_path.name)
                path.unlink()
        for path in (stray_temporaries(self.directory, self.xdmf_path.name)
                     + [p for p in self.h5_dir.glob(".*.tmp")]):
            path.unlink(missing_ok=True)


def resume_series(directory: str | os.PathLike, mesh: Mesh,
                  name: str = "result") -> XdmfSeriesWriter:
    """Open an existing series for appending (see :meth:`XdmfSeriesWriter.resume`)."""
    return XdmfSeriesWriter.resume(directory, mesh, name)


# ------------------------------------------------------------------------ reading
def _collection(root: ET.Element) -> ET.Element:
    for grid in root.iter("Grid"):
        if grid.get("GridType") == "Collection":
            return grid
    raise ConfigError("xdmf", "no temporal collection in the file")


def _step_index(grid: ET.Element) -> int:
    m = re.match(r"^step_(\d+)$", grid.get("Name", ""))
    if m is None:
        raise ConfigError("xdmf", f"unexpected grid name {grid.get('Name')!r}")
    return int(m.group(1))


def _files_of(grid: ET.Element) -> set[str]:
    return {Path(item.text.strip().split(":")[0]).name for item in grid.iter("DataItem")}


def _read_step_grid(grid: ET.Element, directory: Path):
    t = float(grid.find("Time").get("Value"))
    info = {e.get("Name"): e.get("Value") for e in grid.findall("Information")}
    point_data, cell_data = {}, {}
    for att in grid.findall("Attribute"):
        file_name, h5path = att.find("DataItem").text.strip().split(":")
        with h5py.File(directory / file_name, "r") as f:
            data = f[h5path][()]
        (point_data if att.get("Center") == "Node" else cell_data)[att.get("Name")] = data
    return t, point_data, cell_data, info


def read_xdmf_series(path: str | os.PathLike):
    """Read a series with :class:`meshio.xdmf.TimeSeriesReader`.

    Returns ``(points (n_nodes, 3), cells (n_cells, npe), cell_type,
    [(time, point_data, cell_data), ...])`` with ``point_data`` and ``cell_data`` dicts of
    arrays (static cell data such as ``material`` included in every step).
    """
    with meshio.xdmf.TimeSeriesReader(os.fspath(path)) as reader:
        points, blocks = reader.read_points_cells()
        steps = []
        for k in range(reader.num_steps):
            t, point_data, cell_data = reader.read_data(k)
            steps.append((t, point_data, {name: blocks_data[0]
                                          for name, blocks_data in cell_data.items()}))
    return points, blocks[0].data, blocks[0].type, steps


def read_series_info(path: str | os.PathLike) -> list[dict[str, Any]]:
    """Per completed step: ``{"index", "time", "file", **info}`` (info values as strings)."""
    root = ET.parse(path).getroot()
    out = []
    for grid in _collection(root):
        files = sorted(f for f in _files_of(grid) if f != MESH_FILE)
        entry: dict[str, Any] = {"index": _step_index(grid),
                                 "time": float(grid.find("Time").get("Value")),
                                 "file": files[0] if files else None}
        entry.update({e.get("Name"): e.get("Value") for e in grid.findall("Information")})
        out.append(entry)
    return out


# ---------------------------------------------------------------------------- VTU
def write_vtu(path: str | os.PathLike, mesh: Mesh,
              point_data: Mapping[str, Any] | None = None,
              cell_data: Mapping[str, Any] | None = None) -> Path:
    """Write one state as a VTK unstructured grid ``.vtu`` (binary, zlib), atomically.

    Arrays follow the conventions of :class:`XdmfSeriesWriter` (3D points, 2-vectors padded).
    """
    pdata = {k: _prepare("point_data", k, v, mesh.n_nodes, mesh.dim)
             for k, v in (point_data or {}).items()}
    cdata = {k: [_prepare("cell_data", k, v, mesh.n_cells, mesh.dim)]
             for k, v in (cell_data or {}).items()}
    out = meshio.Mesh(_pad3(np.asarray(mesh.points, dtype=float)),
                      [(mesh.cell_type, np.asarray(mesh.cells))], point_data=pdata,
                      cell_data=cdata)
    with atomic_path(path) as tmp:
        meshio.write(tmp, out, file_format="vtu")
    return Path(path)
