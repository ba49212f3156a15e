"""Reading meshes written by gmsh (or any format meshio reads) with physical groups."""

from __future__ import annotations

from pathlib import Path

import meshio
import numpy as np

from ..errors import ConfigError
from ..fem.elements import ELEMENT_TYPES, get_element
from .mesh import Mesh, boundary_facets


def read_mesh(path: str | Path, dim: int | None = None) -> Mesh:
    """Read a mesh file through meshio.

    The cells of the highest dimension become the mesh (one cell type). Physical groups
    (gmsh ``$PhysicalNames``) of that dimension become cell regions; physical groups of
    dimension ``dim - 1`` become facet regions (matched to boundary facets of the cells), and
    those of lower dimension become node regions. In 2D, points are cut to (x, y) when the
    file's z coordinates are all zero.
    """
    path = Path(path)
    if not path.is_file():
        raise ConfigError("mesh.file", f"no such file: {path}")
    try:
        m = meshio.read(path)
    except Exception as exc:  # noqa: BLE001 (meshio raises many types for a bad file)
        raise ConfigError("mesh.file", f"cannot read {path}: {exc}") from None
    blocks = [(b.type, b.data, i) for i, b in enumerate(m.cells) if b.type in ELEMENT_TYPES]
    if not blocks:
        raise ConfigError("mesh.file", f"{path} has no volume or surface cells of a supported "
                          f"type ({', '.join(ELEMENT_TYPES)})")
    top_dim = max(get_element(t).dim for t, _, _ in blocks)
    dim = dim or top_dim
    top = [(t, d, i) for t, d, i in blocks if get_element(t).dim == dim]
    types = {t for t, _, _ in top}
    if len(types) != 1:
        raise ConfigError("mesh.file", f"{path} mixes cell types {sorted(types)}; hydrofold "
                          "meshes have one cell type")
    cell_type = types.pop()
    points = np.asarray(m.points, dtype=float)
    if dim == 2:
        if points.shape[1] == 3 and np.any(np.abs(points[:, 2]) > 0):
            raise ConfigError("mesh.file", "2D mesh with non-zero z coordinates")
        points = points[:, :2]

    phys = m.cell_data.get("gmsh:physical")
    names_by_tag: dict[tuple[int, int], str] = {}
    for name, (tag, gdim) in (m.field_data or {}).items():
        names_by_tag[(int(gdim), int(tag))] = name

    cells = np.concatenate([d for _, d, _ in top])
    cell_regions: dict[str, list] = {}
    offset = 0
    if phys is not None:
        for _, d, i in top:
            tags = np.asarray(phys[i])
            for tag in np.unique(tags):
                name = names_by_tag.get((dim, int(tag)), f"physical{int(tag)}")
                cell_regions.setdefault(name, []).append(offset + np.flatnonzero(tags == tag))
            offset += len(d)
    mesh = Mesh(points, cells, cell_type, {k: np.concatenate(v) for k, v in cell_regions.items()})
    mesh = mesh.submesh(np.ones(mesh.n_cells, bool))
    # facet and node regions from lower-dimensional physical groups
    if phys is not None:
        bfacets = boundary_facets(mesh)
        n_fc = get_element(mesh.element.facet_type).n_corners if mesh.element.facet_type else 1
        keys = {tuple(sorted(k)): row for row, k in
                enumerate(mesh.facet_nodes(bfacets)[:, :n_fc].tolist())}
        used = np.unique(cells)
        renum = -np.ones(len(m.points), dtype=np.int64)
        renum[used] = np.arange(used.size)
        facet_regions: dict[str, list] = {}
        node_regions: dict[str, list] = {}
        for i, b in enumerate(m.cells):
            bdim = get_element(b.type).dim if b.type in ELEMENT_TYPES + ("line", "line3") \
                else (0 if b.type == "vertex" else None)
            if bdim is None or bdim >= dim:
                continue
            tags = np.asarray(phys[i])
            for tag in np.unique(tags):
                name = names_by_tag.get((bdim, int(tag)), f"physical{int(tag)}")
                conn = renum[np.asarray(b.data)[tags == tag]]
                node_regions.setdefault(name, []).append(conn.ravel()[conn.ravel() >= 0])
                if bdim == dim - 1:
                    rows = [keys.get(tuple(sorted(c[:n_fc]))) for c in conn.tolist()]
                    rows = [r for r in rows if r is not None]
                    facet_regions.setdefault(name, []).append(bfacets[rows])
        mesh = mesh.with_regions(
            facet_regions={k: np.concatenate(v) for k, v in facet_regions.items()},
            node_regions={k: np.concatenate(v) for k, v in node_regions.items()
                          if k not in facet_regions})
    return mesh
