"""Result files: atomic writes, the crash-safe XDMF series (round trip, kill, resume), VTU, and
the derived fields (Cauchy stress against closed forms, von Mises, swelling)."""

import json
import math
import xml.etree.ElementTree as ET

import meshio
import numpy as np
import pytest

from hydrofold.solvers import build_potential
from hydrofold.errors import ConfigError
from hydrofold.assembly import cell_fields, von_mises
from hydrofold.io import (XdmfSeriesWriter, read_series_info, read_xdmf_series, resume_series,
                          write_json_atomic, write_text_atomic, write_vtu)
from hydrofold.io import atomic, xdmf
from hydrofold.materials import NeoHookean
from hydrofold.materials.gel import PNIPAMGel
from hydrofold.mesh import grid
from hydrofold.model import Model


# ------------------------------------------------------------------------------- atomic
def test_json_atomic_converts_numpy_and_nonfinite(tmp_path):
    path = tmp_path / "sub" / "summary.json"
    write_json_atomic(path, {"a": np.float64(1.5), "b": np.arange(3), "c": float("nan"),
                             "d": (np.int32(2), np.bool_(True)), "e": tmp_path})
    assert json.loads(path.read_text()) == {"a": 1.5, "b": [0, 1, 2], "c": None,
                                            "d": [2, True], "e": str(tmp_path)}
    assert list(path.parent.iterdir()) == [path]  # no temporary left


def test_atomic_write_failure_keeps_old_file(tmp_path):
    path = tmp_path / "x.txt"
    write_text_atomic(path, "old")
    with pytest.raises(RuntimeError):
        with atomic.atomic_path(path) as tmp:
            tmp.write_text("half-writ")
            raise RuntimeError("killed")
    assert path.read_text() == "old"
    assert atomic.stray_temporaries(tmp_path, "x.txt") == []


# ------------------------------------------------------------------------- XDMF series
MESHES = {
    "quad9-2d": lambda: grid([[0, 2, 4], [0, 0.5, 1.0]], [[2, 2], 1], "quad9"),
    "hex8-3d": lambda: grid([[0, 2], [0, 1], [0, 0.5, 1.0]], [2, 1, 1], "hexahedron"),
}


def _step_arrays(mesh, k):
    rng = np.random.default_rng(k)
    u = rng.normal(size=(mesh.n_nodes, mesh.dim))
    return ({"displacement": u},
            {"von_mises": rng.random(mesh.n_cells),
             "cauchy_stress": rng.normal(size=(mesh.n_cells, 9))})


def _write(directory, mesh, n_steps, writer=None, start=0):
    ids = mesh.region_id_per_cell([r for r in mesh.cell_regions if len(r) == 2][:2])
    writer = writer or XdmfSeriesWriter(directory, mesh, cell_data_static={"material": ids})
    for k in range(start, start + n_steps):
        writer.write_step(0.5 * k, *_step_arrays(mesh, k), info={"temperature": 300 - k})
    return writer, ids


@pytest.mark.parametrize("name", MESHES)
def test_round_trip_through_meshio(tmp_path, name):
    mesh = MESHES[name]()
    _, ids = _write(tmp_path, mesh, 3)
    points, cells, cell_type, steps = read_xdmf_series(tmp_path / "result.xdmf")
    assert cell_type == mesh.cell_type
    np.testing.assert_array_equal(cells, mesh.cells)
    assert points.shape == (mesh.n_nodes, 3)
    np.testing.assert_array_equal(points[:, :mesh.dim], mesh.points)
    np.testing.assert_array_equal(points[:, mesh.dim:], 0.0)
    assert [t for t, _, _ in steps] == [0.0, 0.5, 1.0]
    for k, (_, point_data, cell_data) in enumerate(steps):
        pd, cd = _step_arrays(mesh, k)
        u = point_data["displacement"]
        assert u.shape == (mesh.n_nodes, 3)  # always 3 components
        np.testing.assert_array_equal(u[:, :mesh.dim], pd["displacement"])
        np.testing.assert_array_equal(u[:, mesh.dim:], 0.0)
        assert np.issubdtype(cell_data["material"].dtype, np.integer)
        np.testing.assert_array_equal(cell_data["material"], ids)
        np.testing.assert_array_equal(cell_data["von_mises"], cd["von_mises"])
        np.testing.assert_array_equal(cell_data["cauchy_stress"], cd["cauchy_stress"])
    # the mesh is stored once; one heavy file per step
    files = sorted(p.name for p in (tmp_path / "result_h5").iterdir())
    assert files == ["mesh.h5", "step_00000.h5", "step_00001.h5", "step_00002.h5"]
    info = read_series_info(tmp_path / "result.xdmf")
    assert [(e["index"], e["file"], e["temperature"]) for e in info] == [
        (0, "step_00000.h5", "300"), (1, "step_00001.h5", "299"), (2, "step_00002.h5", "298")]


def test_xml_uses_quadratic_topology_names_and_attribute_types(tmp_path):
    mesh = MESHES["quad9-2d"]()
    _write(tmp_path, mesh, 1)
    root = ET.parse(tmp_path / "result.xdmf").getroot()
    grid_ = root.find("Domain/Grid/Grid")
    assert grid_.find("Topology").get("TopologyType") == "Quadrilateral_9"
    assert grid_.find("Geometry").get("GeometryType") == "XYZ"
    kinds = {a.get("Name"): a.get("AttributeType") for a in grid_.findall("Attribute")}
    assert kinds == {"material": "Scalar", "displacement": "Vector", "von_mises": "Scalar",
                     "cauchy_stress": "Tensor"}


def test_empty_series_is_readable(tmp_path):
    mesh = MESHES["hex8-3d"]()
    XdmfSeriesWriter(tmp_path, mesh)
    points, cells, cell_type, steps = read_xdmf_series(tmp_path / "result.xdmf")
    assert steps == [] and cells.shape == mesh.cells.shape and cell_type == "hexahedron"


def test_kill_between_step_file_and_xml_keeps_completed_steps(tmp_path, monkeypatch):
    mesh = MESHES["quad9-2d"]()
    writer, _ = _write(tmp_path, mesh, 2)

    def killed(self, steps):
        raise KeyboardInterrupt("killed while writing the XML")

    monkeypatch.setattr(XdmfSeriesWriter, "_write_xml", killed)
    with pytest.raises(KeyboardInterrupt):
        writer.write_step(1.0, *_step_arrays(mesh, 2))
    monkeypatch.undo()
    # the step file made it to disk, but the XML still lists exactly the 2 completed steps
    assert (tmp_path / "result_h5" / "step_00002.h5").exists()
    _, _, _, steps = read_xdmf_series(tmp_path / "result.xdmf")
    assert [t for t, _, _ in steps] == [0.0, 0.5]
    # resume drops the unlisted file and continues numbering after the listed steps
    resumed = resume_series(tmp_path, mesh)
    assert resumed.n_steps == 2 and resumed.times == [0.0, 0.5]
    assert not (tmp_path / "result_h5" / "step_00002.h5").exists()
    _write(tmp_path, mesh, 2, writer=resumed, start=2)
    _, _, _, steps = read_xdmf_series(tmp_path / "result.xdmf")
    assert [t for t, _, _ in steps] == [0.0, 0.5, 1.0, 1.5]
    np.testing.assert_array_equal(steps[3][1]["displacement"][:, :2],
                                  _step_arrays(mesh, 3)[0]["displacement"])


def test_kill_inside_heavy_write_leaves_no_partial_file(tmp_path, monkeypatch):
    mesh = MESHES["hex8-3d"]()
    writer, _ = _write(tmp_path, mesh, 2)
    real_file = xdmf.h5py.File

    def dying_file(path, mode="r", **kw):
        f = real_file(path, mode, **kw)
        if mode == "w":
            f["partial"] = np.zeros(10)
            f.close()
            raise OSError("no space left on device")
        return f

    monkeypatch.setattr(xdmf.h5py, "File", dying_file)
    with pytest.raises(OSError):
        writer.write_step(1.0, *_step_arrays(mesh, 2))
    monkeypatch.undo()
    h5_dir = tmp_path / "result_h5"
    assert sorted(p.name for p in h5_dir.iterdir()) == ["mesh.h5", "step_00000.h5",
                                                        "step_00001.h5"]
    assert len(read_xdmf_series(tmp_path / "result.xdmf")[3]) == 2
    assert writer.n_steps == 2
    writer.write_step(1.0, *_step_arrays(mesh, 2))  # the writer is still usable
    assert len(read_xdmf_series(tmp_path / "result.xdmf")[3]) == 3


def test_resume_removes_stray_temporaries_and_checks_the_mesh(tmp_path):
    mesh = MESHES["quad9-2d"]()
    _write(tmp_path, mesh, 1)
    # what a kill -9 in the middle of an atomic write leaves behind
    (tmp_path / ".result.xdmf.abc123.tmp").write_text("<Xdmf")
    (tmp_path / "result_h5" / ".step_00001.h5.def456.tmp").write_bytes(b"\x89HDF")
    writer = XdmfSeriesWriter.resume(tmp_path, mesh)
    assert writer.n_steps == 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["result.xdmf", "result_h5"]
    assert sorted(p.name for p in (tmp_path / "result_h5").iterdir()) == [
        "mesh.h5", "step_00000.h5"]
    time, point_data, cell_data, info = writer.last_step()
    assert time == 0.0 and info == {"temperature": "300"}
    np.testing.assert_array_equal(point_data["displacement"][:, :2],
                                  _step_arrays(mesh, 0)[0]["displacement"])
    other = grid([[0, 4], [0, 1.0]], [4, 1], "quad9")
    with pytest.raises(ConfigError, match="different mesh"):
        XdmfSeriesWriter.resume(tmp_path, other)
    with pytest.raises(ConfigError, match="no result series"):
        XdmfSeriesWriter.resume(tmp_path / "nothing", mesh)
    assert not (tmp_path / "nothing").exists()


def test_new_writer_replaces_an_old_series(tmp_path):
    mesh = MESHES["quad9-2d"]()
    _write(tmp_path, mesh, 3)
    XdmfSeriesWriter(tmp_path, mesh).write_step(7.0, {"displacement": np.zeros((mesh.n_nodes,
                                                                                 2))})
    assert [t for t, _, _ in read_xdmf_series(tmp_path / "result.xdmf")[3]] == [7.0]
    assert sorted(p.name for p in (tmp_path / "result_h5").iterdir()) == ["mesh.h5",
                                                                          "step_00000.h5"]


def test_bad_arrays_raise_config_errors_naming_the_field(tmp_path):
    mesh = MESHES["quad9-2d"]()
    writer = XdmfSeriesWriter(tmp_path, mesh)
    with pytest.raises(ConfigError) as err:
        writer.write_step(0.0, {"displacement": np.zeros((3, 2))})
    assert err.value.field == "point_data.displacement"
    with pytest.raises(ConfigError) as err:
        writer.write_step(0.0, cell_data={"bad/name": np.zeros(mesh.n_cells)})
    assert err.value.field == "cell_data.bad/name"
    with pytest.raises(ConfigError):
        writer.write_step(float("nan"))
    assert writer.n_steps == 0


def test_vtu_round_trip(tmp_path):
    mesh = MESHES["quad9-2d"]()
    u = np.random.default_rng(0).normal(size=(mesh.n_nodes, 2))
    ids = np.arange(mesh.n_cells) % 2
    path = write_vtu(tmp_path / "final.vtu", mesh, {"displacement": u}, {"material": ids})
    back = meshio.read(path)
    assert back.cells[0].type == "quad9"
    np.testing.assert_array_equal(back.cells[0].data, mesh.cells)
    np.testing.assert_allclose(back.point_data["displacement"][:, :2], u)
    assert back.point_data["displacement"].shape[1] == 3
    np.testing.assert_array_equal(back.cell_data["material"][0], ids)
    assert [p.name for p in tmp_path.iterdir()] == ["final.vtu"]


# ------------------------------------------------------------------------ derived fields
E, NU = 2.0, 0.3
MU, LAM = E / (2 * (1 + NU)), E * NU / ((1 + NU) * (1 - 2 * NU))


def _affine(mesh, F):
    """Nodal displacement of the homogeneous deformation x = F X."""
    return (mesh.points @ np.asarray(F).T - mesh.points).ravel()


def _neo_hookean_cauchy(F3):
    """Closed form: sigma = (mu (B - I) + lambda ln J I) / J."""
    J = np.linalg.det(F3)
    return (MU * (F3 @ F3.T - np.eye(3)) + LAM * np.log(J) * np.eye(3)) / J


def _block_3d(material=None):
    mesh = grid([[0, 1], [0, 1], [0, 1]], [2, 1, 1], "hexahedron")
    return build_potential(Model(mesh, {"all": material or NeoHookean(E, NU)}))


def _rotation(angle, axis):
    a = np.asarray(axis, float) / np.linalg.norm(axis)
    K = np.array([[0, -a[2], a[1]], [a[2], 0, -a[0]], [-a[1], a[0], 0]])
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * K @ K


@pytest.mark.parametrize("F", [np.diag([1.3, 1.0, 1.0]), np.diag([1.2, 1.2, 1.0]),
                               np.diag([0.8, 1.1, 1.25]),
                               _rotation(0.7, (1, 2, 3)) @ np.diag([1.3, 0.9, 1.05])],
                         ids=["uniaxial", "equibiaxial", "triaxial", "rotated"])
def test_cauchy_stress_of_homogeneous_stretch_3d(F):
    system = _block_3d()
    out = cell_fields(system.model, _affine(system.mesh, F), 300.0)
    expected = _neo_hookean_cauchy(F)
    assert np.abs(expected).max() > 0.05  # non-vacuous
    for cell in range(system.mesh.n_cells):
        np.testing.assert_allclose(out["cauchy_stress"][cell].reshape(3, 3), expected,
                                   rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(out["volume_ratio"], np.linalg.det(F), rtol=1e-12)
    np.testing.assert_allclose(out["von_mises"], von_mises(expected), rtol=1e-10)
    assert np.all(np.isnan(out["swelling_ratio"])) and np.all(np.isnan(out["polymer_fraction"]))


def test_plane_strain_out_of_plane_stress():
    mesh = grid([[0, 2], [0, 1]], [2, 1], "quad9")
    system = build_potential(Model(mesh, {"all": NeoHookean(E, NU)}))
    F2 = np.array([[1.25, 0.1], [0.0, 0.9]])
    out = cell_fields(system.model, _affine(mesh, F2), 300.0)
    F3 = np.eye(3)
    F3[:2, :2] = F2
    expected = _neo_hookean_cauchy(F3)
    # sigma_33 = lambda ln J / J is not zero in plane strain, and only the 3x3 energy has it
    assert abs(expected[2, 2]) > 0.01
    np.testing.assert_allclose(out["cauchy_stress"].reshape(-1, 3, 3),
                               np.broadcast_to(expected, (mesh.n_cells, 3, 3)), rtol=1e-10,
                               atol=1e-12)


def test_zero_stress_at_reference_and_gel_swelling():
    mesh = grid([[0, 1, 2], [0, 1], [0, 1]], [[1, 1], 1, 1], "hexahedron")
    gel = PNIPAMGel.pnipam()
    system = build_potential(Model(mesh, {"x0": NeoHookean(E, NU), "x1": gel}))
    out = cell_fields(system.model, np.zeros(system.n_dofs), 300.0)
    np.testing.assert_allclose(out["cauchy_stress"], 0.0, atol=1e-12)
    np.testing.assert_allclose(out["von_mises"], 0.0, atol=1e-12)
    np.testing.assert_allclose(out["volume_ratio"], 1.0)
    gel_cells, passive = mesh.cells_of("x1"), mesh.cells_of("x0")
    np.testing.assert_allclose(out["swelling_ratio"][gel_cells], 1.5**3)
    np.testing.assert_allclose(out["polymer_fraction"][gel_cells], 1.5**-3)
    assert np.all(np.isnan(out["swelling_ratio"][passive]))
    assert np.all(np.isnan(out["polymer_fraction"][passive]))


def test_gel_freely_swollen_at_284K_is_stress_free():
    gel = PNIPAMGel.pnipam()
    stretch_dry = max(gel.free_swelling(284.0).stable_stretches)
    assert stretch_dry == pytest.approx(1.9359, abs=1e-4)  # DESIGN §1.2
    system = _block_3d(gel)
    s = stretch_dry / gel.lambda0
    out = cell_fields(system.model, _affine(system.mesh, s * np.eye(3)), 284.0)
    np.testing.assert_allclose(out["swelling_ratio"], stretch_dry**3, rtol=1e-12)
    np.testing.assert_allclose(out["polymer_fraction"], stretch_dry**-3, rtol=1e-12)
    # a nearby state is stressed: the zero above is not vacuous
    off = cell_fields(system.model, _affine(system.mesh, 1.02 * s * np.eye(3)), 284.0)
    assert np.abs(off["cauchy_stress"]).max() > 1e-4
    assert np.abs(out["cauchy_stress"]).max() < 1e-9


def test_von_mises_of_shear():
    tau = 0.37
    shear = np.zeros((3, 3))
    shear[0, 1] = shear[1, 0] = tau
    assert von_mises(shear) == pytest.approx(math.sqrt(3) * tau, rel=1e-14)
    assert von_mises(5.0 * np.eye(3)) == pytest.approx(0.0, abs=1e-14)  # hydrostatic
    # simple shear of the neo-Hookean block: sigma = mu [[g^2, g, 0], [g, 0, 0], [0, 0, 0]]
    g = 0.2
    system = _block_3d()
    F = np.eye(3)
    F[0, 1] = g
    out = cell_fields(system.model, _affine(system.mesh, F), 300.0)
    np.testing.assert_allclose(out["von_mises"], MU * math.sqrt(g**4 + 3 * g**2), rtol=1e-10)


def test_volume_ratio_is_deformed_over_reference_cell_volume():
    mesh = grid([[0, 1, 2], [0, 1]], [[1, 1], 1], "quad9")
    system = build_potential(Model(mesh, {"all": NeoHookean(E, NU)}))
    X, Y = mesh.points.T
    u = np.stack([0.2 * X * Y, 0.15 * X**2], axis=1)  # J = 1 + 0.2 y - 0.06 x^2, exact in 3x3
    out = cell_fields(system.model, u.ravel(), 300.0)
    for cell in range(mesh.n_cells):
        x0, x1 = X[mesh.cells[cell]].min(), X[mesh.cells[cell]].max()
        exact = 1.0 + 0.1 - 0.02 * (x1**3 - x0**3) / (x1 - x0)  # mean of J over the cell
        assert out["volume_ratio"][cell] == pytest.approx(exact, rel=1e-12)
