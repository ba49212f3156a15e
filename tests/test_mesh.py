"""Meshes: structured generators, regions, boundary extraction, gmsh import."""

import numpy as np
import pytest

from hydrofold.errors import ConfigError
from hydrofold.fem.kinematics import cell_geometry
from hydrofold.mesh import boundary_facets, box, grid, read_mesh, rectangle


@pytest.mark.parametrize("cell_type", ["quad", "quad8", "quad9", "triangle", "triangle6"])
def test_layered_rectangle_regions_and_areas(cell_type):
    mesh = grid([[0, 5, 15, 20], [0, 0.5, 1.0]], [[2, 4, 2], [1, 2]], cell_type)
    geo = cell_geometry(mesh.points, mesh.cells, mesh.element)
    area = geo.dV.sum(axis=1)
    assert area.sum() == pytest.approx(20.0)
    assert area[mesh.cells_of("x1y0")].sum() == pytest.approx(10 * 0.5)
    assert area[mesh.cells_of("y1")].sum() == pytest.approx(20 * 0.5)
    assert np.all(mesh.cell_centroids()[mesh.cells_of("x2"), 0] > 15)
    # facet regions: the left edge has length 1 and lies on x = 0
    left = mesh.nodes_of("left")
    assert np.allclose(mesh.points[left, 0], 0.0)
    assert np.ptp(mesh.points[left, 1]) == pytest.approx(1.0)
    assert len(mesh.facet_regions["left"]) == 3  # 1 + 2 cells through the thickness
    with pytest.raises(ConfigError, match="unknown region"):
        mesh.nodes_of("nowhere")


@pytest.mark.parametrize("cell_type", ["hexahedron", "hexahedron20", "hexahedron27", "tetra",
                                       "tetra10"])
def test_box_volume_and_boundary(cell_type):
    mesh = box(2.0, 1.0, 0.5, 2, 2, 1, cell_type)
    geo = cell_geometry(mesh.points, mesh.cells, mesh.element)
    assert geo.dV.sum() == pytest.approx(1.0)
    facets = boundary_facets(mesh)
    # boundary area from the facet corner polygons equals the box surface
    nodes = mesh.facet_nodes(facets)
    n_fc = 3 if mesh.element.shape == "simplex" else 4
    P = mesh.points[nodes[:, :n_fc]]
    if n_fc == 3:
        areas = 0.5 * np.linalg.norm(np.cross(P[:, 1] - P[:, 0], P[:, 2] - P[:, 0]), axis=1)
    else:
        areas = 0.5 * np.linalg.norm(np.cross(P[:, 2] - P[:, 0], P[:, 3] - P[:, 1]), axis=1)
    assert areas.sum() == pytest.approx(2 * (2 * 1 + 2 * 0.5 + 1 * 0.5))
    assert set(["bottom", "top", "front", "back", "left", "right"]) <= set(mesh.facet_regions)


def test_submesh_keeps_regions_and_renumbers():
    mesh = rectangle(3.0, 1.0, 3, 1, "quad9")
    sub = mesh.submesh(np.array([True, False, True]))
    assert sub.n_cells == 2 and sub.n_nodes == 2 * 9
    assert sub.cells.max() == sub.n_nodes - 1


def test_gmsh_file_with_physical_groups(tmp_path):
    gmsh = pytest.importorskip("gmsh")
    path = tmp_path / "strip.msh"
    gmsh.initialize(["", "-nopopup"])
    try:
        gmsh.option.setNumber("General.Terminal", 0)
        gmsh.model.add("strip")
        a = gmsh.model.occ.addRectangle(0, 0, 0, 4, 0.5)
        b = gmsh.model.occ.addRectangle(0, 0.5, 0, 4, 0.5)
        gmsh.model.occ.fragment([(2, a)], [(2, b)])
        gmsh.model.occ.synchronize()
        surfaces = sorted(gmsh.model.getEntities(2),
                          key=lambda e: gmsh.model.occ.getCenterOfMass(*e)[1])
        gmsh.model.addPhysicalGroup(2, [surfaces[0][1]], name="gel")
        gmsh.model.addPhysicalGroup(2, [surfaces[1][1]], name="passive")
        left = [e[1] for e in gmsh.model.getEntities(1)
                if abs(gmsh.model.occ.getCenterOfMass(*e)[0]) < 1e-9]
        gmsh.model.addPhysicalGroup(1, left, name="clamp")
        gmsh.option.setNumber("Mesh.CharacteristicLengthMax", 0.25)
        gmsh.option.setNumber("Mesh.ElementOrder", 2)
        gmsh.model.mesh.generate(2)
        gmsh.write(str(path))
    finally:
        gmsh.finalize()
    mesh = read_mesh(path)
    assert mesh.cell_type == "triangle6" and mesh.dim == 2
    geo = cell_geometry(mesh.points, mesh.cells, mesh.element)
    area = geo.dV.sum(axis=1)
    assert area[mesh.cells_of("gel")].sum() == pytest.approx(2.0)
    assert area[mesh.cells_of("passive")].sum() == pytest.approx(2.0)
    clamp = mesh.nodes_of("clamp")
    assert np.allclose(mesh.points[clamp, 0], 0.0) and np.ptp(mesh.points[clamp, 1]) == \
        pytest.approx(1.0)
    assert len(mesh.facet_regions["clamp"]) > 0


def test_missing_mesh_file_is_a_config_error(tmp_path):
    with pytest.raises(ConfigError, match="no such file"):
        read_mesh(tmp_path / "nope.msh")
