"""Pictures: 2D and 3D deformed shapes coloured by material, curved quadratic edges, GIFs."""

import numpy as np
import pytest
from PIL import Image

from hydrofold.errors import ConfigError
from hydrofold.mesh import grid
from hydrofold.viz import make_gif, material_colors, plot_deformed_2d, plot_deformed_3d
from hydrofold.viz.plot2d import GEL_COLOR, cell_outlines, facet_curves
from hydrofold.viz.plot3d import facet_loops, facet_normals


def _arc(points, kappa):
    """Displacement bending a strip along x into an arc of curvature ``kappa`` (centre
    above the strip at (0, 1/kappa)); the bottom line y = 0 maps onto the circle of radius
    1/kappa."""
    X, Y = points[:, 0], points[:, 1]
    r = 1.0 / kappa - Y
    x = np.stack([r * np.sin(kappa * X), 1.0 / kappa - r * np.cos(kappa * X)], axis=1)
    return x - points


def _bilayer(cell_type="quad9", nx=10):
    mesh = grid([[0, 20], [0, 0.5, 1.0]], [[nx], 1], cell_type)
    return mesh, mesh.region_id_per_cell(["y0", "y1"])


def _n_colours(path):
    with Image.open(path) as im:
        return len(im.convert("RGB").getcolors(maxcolors=1 << 20))


def test_material_colours_gel_is_green_and_passive_distinct():
    colours = material_colors(["passive A", "PNIPAM gel", "passive B"],
                              ["polymer", "gel", "polymer"])
    assert colours[1] == GEL_COLOR
    assert len({*colours}) == 3
    # the kind decides, not the label: a polymer called "gel" is not green
    assert GEL_COLOR not in material_colors(["gel", "polymer"], ["polymer", "user"])
    assert material_colors(["my gel"], ["gel"]) == [GEL_COLOR]
    assert material_colors(["a"], colors={"a": "red"}) == ["red"]
    with pytest.raises(ConfigError):
        material_colors(["a", "b"], ["gel"])


def test_plot_2d_png_size_and_colours(tmp_path):
    mesh, ids = _bilayer()
    path = tmp_path / "frame.png"
    plot_deformed_2d(mesh, _arc(mesh.points, np.pi / 20), ids, ["gel", "passive"], path,
                     title="bent", show_undeformed=True, figsize=(6.0, 3.5), dpi=100)
    with Image.open(path) as im:
        assert im.format == "PNG" and im.size == (600, 350)
    assert _n_colours(path) > 2
    assert [p.name for p in tmp_path.iterdir()] == ["frame.png"]  # atomic, nothing else


def test_plot_2d_auto_size_follows_the_shape(tmp_path):
    mesh, ids = _bilayer()
    flat, bent = tmp_path / "flat.png", tmp_path / "bent.png"
    plot_deformed_2d(mesh, np.zeros((mesh.n_nodes, 2)), ids, ["gel", "passive"], flat)
    plot_deformed_2d(mesh, _arc(mesh.points, 1.5 * np.pi / 20), ids, ["gel", "passive"], bent)
    with Image.open(flat) as a, Image.open(bent) as b:
        assert a.width == b.width == 800
        assert a.height < b.height  # a flat strip gets a flat picture


def test_quadratic_edges_are_drawn_curved():
    mesh, _ = _bilayer("quad9", nx=4)
    kappa = np.pi / 20
    x = mesh.points + _arc(mesh.points, kappa)
    outlines = cell_outlines(mesh, x, samples_per_edge=8)
    assert outlines.shape == (mesh.n_cells, 4 * 8, 2)  # more vertices than the 4 corners
    # the bottom edges lie on the circle of radius 1/kappa; chords between corners would not
    bottom = facet_curves(mesh, x, mesh.facet_regions["bottom"], samples_per_edge=8)
    radius = np.linalg.norm(bottom - np.array([0.0, 1.0 / kappa]), axis=-1)
    chord_sag = 1.0 / kappa * (1 - np.cos(kappa * 20 / 4 / 2))  # mid-chord gap of a corner chord
    assert np.max(np.abs(radius - 1.0 / kappa)) < 0.02 * chord_sag
    # linear cells keep straight edges: one vertex per corner
    linear, _ = _bilayer("quad", nx=4)
    assert cell_outlines(linear, linear.points).shape == (linear.n_cells, 4, 2)
    tri, _ = _bilayer("triangle6", nx=2)
    assert cell_outlines(tri, tri.points, samples_per_edge=8).shape[1] == 3 * 8


def test_plot_2d_into_given_axes_and_bad_input(tmp_path):
    from matplotlib.figure import Figure

    mesh, ids = _bilayer()
    fig = Figure(figsize=(4, 3))
    ax = fig.add_subplot(1, 1, 1)
    assert plot_deformed_2d(mesh, np.zeros((mesh.n_nodes, 2)), ids, ["gel", "passive"],
                            None, ax=ax) is fig
    assert len(ax.collections) >= 2
    with pytest.raises(ConfigError) as err:
        plot_deformed_2d(mesh, np.zeros((mesh.n_nodes, 2)), ids, ["gel"], tmp_path / "x.png")
    assert err.value.field == "material_ids"
    with pytest.raises(ConfigError) as err:
        plot_deformed_2d(mesh, np.zeros((3, 2)), ids, ["gel", "passive"], tmp_path / "x.png")
    assert err.value.field == "displacement"
    assert not (tmp_path / "x.png").exists()


def _plate(cell_type):
    mesh = grid([[0, 10], [0, 3], [0, 0.5, 1.0]], [[6], 2, 1], cell_type)
    X, Y, Z = mesh.points.T
    kappa = np.pi / 10
    r = 1.0 / kappa - Z
    x = np.stack([r * np.sin(kappa * X), Y, 1.0 / kappa - r * np.cos(kappa * X)], axis=1)
    return mesh, x - mesh.points, mesh.region_id_per_cell(["z0", "z1"])


@pytest.mark.parametrize("cell_type", ["hexahedron", "hexahedron27", "tetra10"])
def test_plot_3d_png_size_and_colours(tmp_path, cell_type):
    mesh, u, ids = _plate(cell_type)
    path = tmp_path / "plate.png"
    plot_deformed_3d(mesh, u, ids, ["gel", "passive"], path, title=cell_type,
                     view=(30, -50), figsize=(5.0, 4.0), dpi=80, backend="matplotlib")
    with Image.open(path) as im:
        assert im.size == (400, 320)
    assert _n_colours(path) > 2


def test_facet_normals_point_outward_and_loops_are_curved():
    mesh = grid([[0, 1], [0, 1], [0, 1]], [1, 1, 1], "hexahedron27")
    facets = mesh.facet_regions["top"]
    np.testing.assert_allclose(facet_normals(mesh, mesh.points, facets), [[0, 0, 1]],
                               atol=1e-14)
    np.testing.assert_allclose(facet_normals(mesh, mesh.points, mesh.facet_regions["left"]),
                               [[-1, 0, 0]], atol=1e-14)
    assert facet_loops(mesh, mesh.points, facets, samples_per_edge=4).shape == (1, 16, 3)


def test_plot_3d_rejects_2d_mesh_and_unknown_backend(tmp_path):
    mesh, ids = _bilayer()
    with pytest.raises(ConfigError):
        plot_deformed_3d(mesh, np.zeros((mesh.n_nodes, 3)), ids, ["a", "b"], tmp_path / "x")
    mesh3, u, ids3 = _plate("hexahedron")
    with pytest.raises(ConfigError) as err:
        plot_deformed_3d(mesh3, u, ids3, ["a", "b"], tmp_path / "x.png", backend="povray")
    assert err.value.field == "backend"


def test_make_gif(tmp_path):
    mesh, ids = _bilayer(nx=4)
    frames = []
    for k, angle in enumerate([0.01, 0.5, 1.0]):
        frames.append(tmp_path / f"f{k}.png")
        plot_deformed_2d(mesh, _arc(mesh.points, angle / 20), ids, ["gel", "passive"],
                         frames[-1], figsize=(4, 3), dpi=50)
    gif = make_gif(frames, tmp_path / "anim.gif", duration_s=0.2, hold_last_s=0.5)
    with Image.open(gif) as im:
        assert im.format == "GIF" and im.n_frames == 3 and im.size == (200, 150)
        assert im.info["loop"] == 0 and im.info["duration"] == 200
        im.seek(2)
        assert im.info["duration"] == 700
    with pytest.raises(ConfigError):
        make_gif([], tmp_path / "none.gif")
    with pytest.raises(ConfigError):
        make_gif(frames, tmp_path / "bad.gif", duration_s=0.0)


def test_floor_and_supports_are_drawn(tmp_path):
    import matplotlib.image as mpimg

    from hydrofold.mesh import rectangle
    from hydrofold.viz import plot_deformed_2d

    mesh = rectangle(4.0, 1.0, 8, 2, "quad9")
    u = np.zeros((mesh.n_nodes, 2))
    ids = np.zeros(mesh.n_cells, dtype=int)
    plain = plot_deformed_2d(mesh, u, ids, ["polymer"], tmp_path / "a.png", figsize=(6, 3))
    plot_deformed_2d(mesh, u, ids, ["polymer"], tmp_path / "b.png", figsize=(6, 3),
                     floor=((0.0, -0.05), (0.0, 1.0)), clamped_nodes=mesh.nodes_of("left"))
    a, b = mpimg.imread(tmp_path / "a.png"), mpimg.imread(tmp_path / "b.png")
    assert plain is not None and a.shape == b.shape
    assert np.mean(np.any(np.abs(a - b) > 0.1, axis=-1)) > 0.005  # visibly more ink
