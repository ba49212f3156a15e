"""Pictures of a run: frames on one set of axes and one colour scale for the whole run, colour
by a cell field, the GIF's length, ``hydrofold.viz.plot_result`` and ``hydrofold plot``.

The run: the clamped 20 x 2 bilayer of ``test_cli_run`` (linear quads, 300 -> 299 K, outputs
at 299.5 K), its frames coloured by von Mises stress, the GIF interpolated between the
converged steps. It rolls down by more than its thickness, so the view box must grow.
"""

import json
import textwrap

import numpy as np
import pytest
from PIL import Image

from hydrofold.cli import main
from hydrofold.errors import ConfigError
from hydrofold.io.xdmf import read_xdmf_series
from hydrofold.run import build_structure, load_config
from hydrofold.run.folder import SERIES
from hydrofold.run.summary import SUMMARY
from hydrofold.solvers import simulate
from hydrofold import viz

RUN = """\
[structure]
builder = "bilayer"
n_length = 20
cell_type = "quad"

[schedule]
start = 300.0
stop = 299.0
outputs = [299.5]
initial_step = 0.25

[solver]
linear_solver = "superlu"

[output]
field = "von_mises"
interpolate = true
gif_duration = 1.0
fps = 6
"""


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    tmp = tmp_path_factory.mktemp("pictures")
    path = tmp / "run.toml"
    path.write_text(textwrap.dedent(RUN))
    assert main(["run", str(path), "--out", str(tmp / "out"), "--quiet"]) == 0
    return tmp / "out", path


def _summary(out):
    return json.loads((out / SUMMARY).read_text())


def _pixel(picture, x, y):
    """Pixel (column, row) of data point (x, y) from the summary's limits and axes box."""
    (x0, x1), (y0, y1) = picture["limits"]
    left, top, width, height = picture["axes"]
    return (int(round(left + width * (x - x0) / (x1 - x0))),
            int(round(top + height * (y1 - y) / (y1 - y0))))


def _is_white(rgb):
    return min(rgb) > 245


def test_frames_share_one_view_box_and_pixel_size(run_dir):
    out, _ = run_dir
    data = _summary(out)
    picture = data["picture"]
    frames = [out / f for f in data["frames"]]
    assert len(frames) == 3
    sizes = set()
    for f in frames:
        with Image.open(f) as im:
            sizes.add(im.size)
    assert sizes == {tuple(picture["size"])}
    # the box holds every written step read back from the series
    points, _, _, steps = read_xdmf_series(out / f"{SERIES}.xdmf")
    (x0, x1), (y0, y1) = picture["limits"]
    for _, p, _ in steps:
        x = points[:, :2] + p["displacement"][:, :2]
        assert x[:, 0].min() > x0 and x[:, 0].max() < x1
        assert x[:, 1].min() > y0 and x[:, 1].max() < y1
    tip_drop = -steps[-1][1]["displacement"][:, 1].min()
    assert tip_drop > 1.0  # the shape moves by more than the strip is thick
    # the free end's mid-thickness node sits at the pixel the stored box maps it to, in every
    # frame; where the end was at the start is empty at the end: one mapping for all frames
    tip = np.flatnonzero((points[:, 0] == points[:, 0].max()) &
                         np.isclose(points[:, 1], 0.5))[0]
    for f, (_, p, _) in zip(frames, steps):
        x, y = points[tip, :2] + p["displacement"][tip, :2]
        with Image.open(f) as im:
            rgb = im.convert("RGB")
            # a few pixels inside the end (its outline is drawn dark)
            assert not _is_white(rgb.getpixel(_pixel(picture, x - 0.2, y)))
    with Image.open(frames[-1]) as im:
        rgb = im.convert("RGB")
        assert _is_white(rgb.getpixel(_pixel(picture, 19.8, 0.5)))


def test_colour_scale_is_the_field_range_over_the_run(run_dir):
    out, _ = run_dir
    picture = _summary(out)["picture"]
    _, _, _, steps = read_xdmf_series(out / f"{SERIES}.xdmf")
    stress = np.concatenate([c["von_mises"].ravel() for _, _, c in steps])
    assert picture["field"] == "von_mises" and stress.max() > 0
    np.testing.assert_allclose(picture["value_range"], [np.nanmin(stress), np.nanmax(stress)],
                               rtol=1e-12)
    # the colour bar of a redrawn step has that range, and the most stressed cell of the last
    # step takes the colour map's top colour (only the last step reaches the maximum)
    fig = viz.plot_result(out, step=-1)
    bar = fig.axes[1]
    np.testing.assert_allclose(sorted(bar.get_ylim()), picture["value_range"], rtol=1e-9)
    cells = [c for c in fig.axes[0].collections if len(c.get_facecolors()) == 40][0]
    last = steps[-1][2]["von_mises"].ravel()
    top = viz.colormap("viridis")(1.0)
    np.testing.assert_allclose(cells.get_facecolors()[np.argmax(last)], top, atol=1e-6)
    first = viz.plot_result(out, step=0).axes[0].collections
    faces = [c for c in first if len(c.get_facecolors()) == 40][0].get_facecolors()
    assert np.all(np.abs(faces - np.array(top)).max(axis=1) > 1e-3)  # nothing at the top


def test_gif_lasts_its_duration_and_matches_the_frames(run_dir):
    out, _ = run_dir
    picture = _summary(out)["picture"]
    with Image.open(out / "folding.gif") as gif:
        assert gif.n_frames == 6 and gif.size == tuple(picture["size"])
        total = 0
        for k in range(gif.n_frames):
            gif.seek(k)
            total += gif.info["duration"]
    # 1 s of frames, 1 s on the last; GIF delays are whole centiseconds (1/6 s -> 0.16 s)
    assert total == pytest.approx(1000 * (1.0 + 1.0), abs=60)


def test_plot_redraws_a_frame_without_recomputing(run_dir, tmp_path, capsys):
    out, _ = run_dir
    data = _summary(out)
    target = tmp_path / "last.png"
    assert main(["plot", str(out), "--step", "-1", "--out", str(target)]) == 0
    assert capsys.readouterr().out.strip() == str(target)
    with Image.open(target) as a, Image.open(out / data["frames"][-1]) as b:
        assert a.size == b.size
        diff = np.abs(np.asarray(a.convert("RGB"), float) - np.asarray(b.convert("RGB"), float))
    assert diff.max() == 0  # the same picture as the run's own last frame
    # another field and step: default name in the folder, the same size
    assert main(["plot", str(out), "--field", "volume_ratio", "--step", "1"]) == 0
    written = out / "plot_volume_ratio_step_1.png"
    with Image.open(written) as im:
        assert im.size == tuple(data["picture"]["size"])
    assert main(["plot", str(out), "--field", "material", "--out", str(tmp_path / "a.gif")]) == 0
    with Image.open(tmp_path / "a.gif") as gif:
        assert gif.n_frames == 3  # the written steps in turn, 1 s each


@pytest.mark.parametrize("argv, field, words", [
    (["nowhere"], "DIR", "no such folder"),
    (["{tmp}"], "DIR", "not a run folder"),
    (["{out}", "--field", "von_mise"], "--field", "did you mean 'von_mises'"),
    (["{out}", "--step", "3"], "--step", "outside the allowed range -3..2"),
    (["{out}", "--colormap", "viridi"], "--colormap", "did you mean 'viridis'"),
])
def test_plot_bad_input_is_a_one_line_error(run_dir, tmp_path, capsys, argv, field, words):
    out, _ = run_dir
    args = [a.format(out=out, tmp=tmp_path) for a in argv]
    assert main(["plot", *args]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert err.startswith(f"hydrofold plot: error: {field}: ") and words in err


@pytest.mark.parametrize("key, value, words", [
    ("field", '"stress"', "unknown field 'stress'"),
    ("colormap", '"magam"', "did you mean 'magma'"),
    ("fps", "0", "outside the allowed range (0, 50]"),
    ("gif_duration", "-1", "outside the allowed range (0, 60]"),
    ("interpolate", '"yes"', "boolean"),
])
def test_output_keys_are_validated(tmp_path, key, value, words):
    path = tmp_path / "bad.toml"
    path.write_text(RUN.replace("[output]", f"[output]\n{key} = {value}").replace(
        f"\n{key} = 6\n", "\n").replace(f'\n{key} = "von_mises"\n', "\n").replace(
        f"\n{key} = true\n", "\n").replace(f"\n{key} = 1.0\n", "\n"))
    with pytest.raises(ConfigError) as err:
        load_config(path)
    assert f"output.{key}" in str(err.value) and words in str(err.value)
    assert len(str(err.value).splitlines()) == 1


def test_plot_result_of_a_simulation_result(run_dir, tmp_path):
    _, run_file = run_dir
    built = build_structure(load_config(run_file))
    result = simulate(built.model, built.schedule, linear_solver="superlu")
    frames = viz.frames_of_simulation(result, name="bilayer")
    ratio = np.concatenate([f["volume_ratio"] for f in frames.fields])
    fig = viz.plot_result(frames, field="volume_ratio", path=tmp_path / "j.png")
    np.testing.assert_allclose(sorted(fig.axes[1].get_ylim()), [ratio.min(), ratio.max()],
                               rtol=1e-9)
    assert ratio.max() > 1.01  # the gel swells on cooling: a scale worth drawing
    assert fig.axes[0].get_xlabel() == "x (h)" and fig.axes[0].get_ylabel() == "y (h)"
    assert (tmp_path / "j.png").is_file()
    with pytest.raises(ConfigError) as err:
        viz.plot_result(result, step=5)
    assert err.value.field == "step"


def test_3d_frames_with_one_box_have_one_view(tmp_path):
    from hydrofold.mesh import grid

    mesh = grid([[0, 4], [0, 2], [0, 0.5, 1.0]], [[4], 2, 1], "hexahedron")
    ids = mesh.region_id_per_cell(["z0", "z1"])
    scene = viz.Scene(mesh, ids, ("gel", "polymer"), ("gel", "polymer"), "plate")
    lift = np.zeros((mesh.n_nodes, 3))
    lift[:, 2] = 0.3 * mesh.points[:, 0] ** 2
    box = viz.extent(scene, [np.zeros_like(lift), lift])
    style = viz.FrameStyle(field="volume_ratio", backend="matplotlib").with_box(box, (0.9, 1.1))
    limits = []
    for k, u in enumerate([np.zeros_like(lift), lift]):
        fig = viz.draw_frame(scene, u, tmp_path / f"{k}.png", "t", np.ones(mesh.n_cells),
                             style)
        ax = fig.axes[0]
        limits.append((ax.get_xlim(), ax.get_ylim(), ax.get_zlim()))
        assert ax.get_zlabel() == "z (h)"
    assert limits[0] == limits[1]
    np.testing.assert_allclose(limits[0][2], box[2])
    with Image.open(tmp_path / "0.png") as a, Image.open(tmp_path / "1.png") as b:
        assert a.size == b.size == (800, 600)


def test_result_files_are_the_run_folder_files():
    assert viz.RESULT_FILES == (SUMMARY, f"{SERIES}.xdmf")


def test_the_gif_steps_survive_a_resume(tmp_path):
    """The converged steps the GIF interpolates are saved with each output; a resume takes
    back those up to the checkpoint's step."""
    from hydrofold.run.pictures import AnimationSteps

    path = AnimationSteps()
    for k in range(4):
        path.add(k, 0.25 * k, 300.0 - 0.25 * k, np.full((3, 2), k), np.full(2, 10.0 * k))
    path.save(tmp_path / "animation.npz")
    back = AnimationSteps.load(tmp_path / "animation.npz", last_index=2)
    assert back.indices == [0, 1, 2] and back.values == [300.0, 299.75, 299.5]
    np.testing.assert_array_equal(back.displacements[2], np.full((3, 2), 2.0))
    np.testing.assert_array_equal(back.fields[1], [10.0, 10.0])
    assert AnimationSteps.load(tmp_path / "none.npz", 5).indices == []


def test_pyvista_frames_keep_one_camera(tmp_path):
    pytest.importorskip("pyvista")
    from hydrofold.mesh import grid

    mesh = grid([[0, 4], [0, 2], [0, 0.5, 1.0]], [[4], 2, 1], "hexahedron")
    ids = mesh.region_id_per_cell(["z0", "z1"])
    scene = viz.Scene(mesh, ids, ("gel", "polymer"), ("gel", "polymer"), "plate")
    lift = np.zeros((mesh.n_nodes, 3))
    lift[:, 2] = 0.3 * mesh.points[:, 0] ** 2
    box = viz.extent(scene, [np.zeros_like(lift), lift])
    style = viz.FrameStyle(backend="pyvista").with_box(box, None)
    images = []
    for k, u in enumerate([np.zeros_like(lift), lift]):
        viz.draw_frame(scene, u, tmp_path / f"{k}.png", "t", None, style)
        with Image.open(tmp_path / f"{k}.png") as im:
            images.append(np.asarray(im.convert("RGB"), float))
    assert images[0].shape == images[1].shape
    # the flat plate sits where the lifted one starts (one camera): the left end's pixels agree
    # more than a re-framed picture would
    assert np.mean(np.abs(images[0] - images[1]) > 30) < 0.2


@pytest.mark.parametrize("units, output, label", [
    ("", "", "h"),
    ('[units]\nlength = "1 mm"\n', "", "mm"),
    ('[units]\nlength = "50 um"\n', "", "50 um"),
    ('[units]\nlength = "1 mm"\n', 'length_unit = "L"\n', "L"),
])
def test_the_axis_unit_follows_the_units_table(tmp_path, units, output, label):
    from hydrofold.run.pictures import length_unit

    path = tmp_path / "u.toml"
    path.write_text(units + RUN.replace("[output]\n", "[output]\n" + output))
    assert length_unit(load_config(path)) == label


def test_plot_writes_the_format_its_name_asks_for(run_dir, tmp_path, capsys):
    """A .pdf is a PDF and an .svg an SVG (not a PNG under another name); --dpi scales a
    PNG; a dpi out of range is a one-line error naming --dpi."""
    out, _ = run_dir
    pdf, svg, png = tmp_path / "a.pdf", tmp_path / "a.svg", tmp_path / "a.png"
    assert main(["plot", str(out), "--out", str(pdf)]) == 0
    assert pdf.read_bytes()[:5] == b"%PDF-"
    assert main(["plot", str(out), "--out", str(svg)]) == 0
    assert b"<svg" in svg.read_bytes()[:1000]
    assert main(["plot", str(out), "--out", str(png), "--dpi", "200"]) == 0
    with Image.open(png) as im, Image.open(sorted((out / "frames").glob("*.png"))[-1]) as frame:
        # twice the pixels each way (to the pixel: the inches are rounded per resolution)
        assert all(abs(a - 2 * b) <= 1 for a, b in zip(im.size, frame.size))
    capsys.readouterr()
    assert main(["plot", str(out), "--out", str(png), "--dpi", "5"]) == 2
    assert "--dpi" in capsys.readouterr().err
