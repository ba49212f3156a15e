"""Run files: every kind of bad input exits 2 with one line naming the file, the field and
what is allowed (through ``hydrofold.cli.main``); good input maps one-to-one onto the API."""

import textwrap

import numpy as np
import pytest

from hydrofold import structures
from hydrofold.cli import main
from hydrofold.errors import ConfigError
from hydrofold.run import bundled as run_examples
from hydrofold.run import (RunFileError, build_structure, config_from_dict, example_description,
                           linear_solver, load_config, newton_options, resolve_run_file,
                           schedule)

BASE = """\
# a small bilayer
[structure]
builder = "bilayer"
n_length = 8
cell_type = "quad"

[materials.passive]
type = "neo-hookean"
E = 0.05
nu = 0.3

[schedule]
start = 300.0
stop = 299.0
outputs = [299.5]

[solver]
linear_solver = "superlu"
"""


def write(tmp_path, text, name="run.toml"):
    path = tmp_path / name
    path.write_text(textwrap.dedent(text))
    return path


def cli_error(capsys, argv):
    """Run the CLI; assert exit 2 and one line on stderr without a traceback; return it.
    The notice that user code runs (before a user module's own error) is its only
    companion."""
    rc = main(argv)
    err = capsys.readouterr().err
    assert rc == 2, err
    assert "Traceback" not in err
    lines = [line for line in err.strip().splitlines()
             if "warning: running user code from " not in line]
    assert len(lines) == 1, err
    return lines[0]


def bad(capsys, tmp_path, text, *fragments):
    path = write(tmp_path, text)
    line = cli_error(capsys, ["run", str(path), "--out", str(tmp_path / "out")])
    assert str(path) in line, line
    for fragment in fragments:
        assert fragment in line, line
    assert not (tmp_path / "out").exists(), "nothing may be written for bad input"
    return line


# ---------------------------------------------------------------------------- good input
def test_good_file_maps_onto_the_api(tmp_path):
    text = BASE.replace('linear_solver = "superlu"',
                        'linear_solver = "superlu"\nrtol = 1e-9\nmax_iterations = 12')
    path = write(tmp_path, text + textwrap.dedent("""\
        [materials.gel]
        type = "gel"
        lambda0 = 1.6
        nv = 0.02
        [[constraints]]
        type = "clamp"
        region = "left"
        [[constraints]]
        type = "prescribed"
        region = "right"
        component = 1
        value = 0.1
        [gravity]
        acceleration = [0.0, -1e-4]
        density = { gel = 1.0 }
        [contact]
        enabled = true
        dhat = 0.02
        """))
    cfg = load_config(path)
    built = build_structure(cfg)
    model = built.model
    assert model.mesh.n_cells == 16 and model.mesh.cell_type == "quad"
    gel, passive = model.materials["gel"], model.materials["passive"]
    assert (gel.lambda0, gel.nv, gel.b0) == (1.6, 0.02, 0.04496)  # preset + overrides
    assert (passive.E, passive.nu) == (0.05, 0.3)
    assert [type(c).__name__ for c in model.constraints] == ["Clamp", "Prescribed"]
    assert model.constraints[1].value == 0.1 and model.constraints[1].component == 1
    assert model.gravity.acceleration == (0.0, -1e-4) and model.gravity.density == {"gel": 1.0}
    assert model.contact.enabled and model.contact.dhat == 0.02
    sched = schedule(cfg, built)
    assert (sched.parameter, sched.start, sched.stop, sched.outputs) == \
        ("temperature", 300.0, 299.0, (299.5,))
    assert sched.steps.initial_step == 0.5  # the builder's default, not overridden
    opts = newton_options(cfg)
    assert (opts.rtol, opts.max_iterations, opts.atol) == (1e-9, 12, 1e-10)
    assert linear_solver(cfg) == "superlu"


def test_builder_defaults_fill_the_schedule_and_drop_outputs_outside(tmp_path):
    cfg = config_from_dict({"structure": {"builder": "bilayer"},
                            "schedule": {"stop": 299.0}})
    sched = schedule(cfg, build_structure(cfg))
    # bilayer's default outputs (298.75, ...) lie beyond the new stop and are dropped
    assert sched.stop == 299.0 and sched.outputs == ()


def test_per_cell_modulus_and_user_energy(tmp_path):
    (tmp_path / "my_energy.py").write_text(textwrap.dedent("""\
        import jax.numpy as jnp

        def W(F, T, p):
            J = jnp.linalg.det(F)
            return 0.5 * p["shear_modulus"] * (jnp.sum(F * F) - 3 - 2 * jnp.log(J)) \\
                + 0.5 * p["lame_lambda"] * jnp.log(J) ** 2
        """))
    text = BASE.replace('E = 0.05', 'E = [0.05, 0.06, 0.07, 0.08, 0.09, 0.1, 0.2, 0.3]')
    text += textwrap.dedent("""\
        [materials.gel]
        type = "user"
        module = "my_energy.py"
        function = "W"
        params = { shear_modulus = 0.5, lame_lambda = 2.0 }
        """)
    model = build_structure(load_config(write(tmp_path, text)))
    np.testing.assert_allclose(model.materials["passive"].E[-1], 0.3)
    user = model.materials["gel"]
    F = np.array([[1.1, 0.2, 0.0], [0.0, 0.9, 0.0], [0.0, 0.0, 1.0]])
    J = np.linalg.det(F)
    expected = 0.25 * (np.sum(F * F) - 3 - 2 * np.log(J)) + np.log(J) ** 2
    assert float(user.energy_fn()(F, 300.0, user.parameters())) == pytest.approx(expected)


def test_mesh_file_groups_become_regions(tmp_path):
    mesh_path = _msh(tmp_path)
    text = """\
        [mesh]
        file = "part.msh"
        [materials.gel]
        type = "gel"
        [materials.passive]
        type = "neo-hookean"
        E = 0.05
        [[constraints]]
        type = "clamp"
        region = "left"
        """
    model = build_structure(load_config(write(tmp_path, text)))
    assert mesh_path.is_file() and model.mesh.n_cells == 8
    assert sorted(model.materials) == ["gel", "passive"]
    assert model.name == "mesh:part.msh"


def _msh(tmp_path):
    """A 4 x 2 quad mesh with physical groups 'passive', 'gel' (cells), 'left' (edges)."""
    import meshio

    from hydrofold.mesh import grid

    m = grid([[0, 4.0], [0, 0.5, 1.0]], [[4], 1], "quad")
    tags = np.where(np.isin(np.arange(m.n_cells), m.cells_of("y1")), 2, 1)
    left = m.facet_nodes(m.facet_regions["left"])[:, :2]
    out = meshio.Mesh(m.points, [("quad", m.cells), ("line", left)],
                      cell_data={"gmsh:physical": [tags, np.full(len(left), 3)],
                                 "gmsh:geometrical": [tags, np.full(len(left), 3)]},
                      field_data={"passive": np.array([1, 2]), "gel": np.array([2, 2]),
                                  "left": np.array([3, 1])})
    path = tmp_path / "part.msh"
    meshio.write(path, out, file_format="gmsh22", binary=False)
    return path


# ---------------------------------------------------------------------------- bad input
def test_missing_file(capsys, tmp_path):
    line = cli_error(capsys, ["run", str(tmp_path / "nope.toml"), "--out", str(tmp_path / "o")])
    assert "nope.toml" in line and "no such file" in line


def test_toml_syntax_error_names_the_line(capsys, tmp_path):
    bad(capsys, tmp_path, BASE.replace("stop = 299.0", "stop = = 299.0"), "line 14",
        "invalid TOML")


def test_unknown_key_did_you_mean(capsys, tmp_path):
    bad(capsys, tmp_path, BASE.replace("stop = 299.0", "stpo = 299.0"), "schedule.stpo",
        "did you mean 'stop'", "allowed:")


def test_unknown_section(capsys, tmp_path):
    bad(capsys, tmp_path, BASE + "[solvers]\nrtol = 1e-3\n", "solvers", "did you mean 'solver'")


def test_unknown_material_key(capsys, tmp_path):
    bad(capsys, tmp_path, BASE.replace("nu = 0.3", "nuu = 0.3"), "materials.passive.nuu",
        "did you mean 'nu'")


def test_wrong_type(capsys, tmp_path):
    bad(capsys, tmp_path, BASE.replace("E = 0.05", 'E = "stiff"'), "materials.passive.E",
        "expected a pressure", "a number", '"200 kPa"', "'stiff'")


def test_boolean_is_not_a_number(capsys, tmp_path):
    bad(capsys, tmp_path, BASE.replace("start = 300.0", "start = true"), "schedule.start",
        "expected a number")


@pytest.mark.parametrize("old,new,field,allowed", [
    ("E = 0.05", "E = 0.0", "materials.passive.E", "(0, inf)"),
    ("E = 0.05", "E = -1", "materials.passive.E", "(0, inf)"),
    ("E = 0.05", "E = [0.05, -0.1]", "materials.passive.E", "entry 1"),
    ("nu = 0.3", "nu = 0.5", "materials.passive.nu", "(-1, 0.5)"),
    ("nu = 0.3", "nu = -1.2", "materials.passive.nu", "(-1, 0.5)"),
    ("E = 0.05", "E = inf", "materials.passive.E", "(0, inf)"),
], ids=["E-zero", "E-negative", "E-per-cell", "nu-half", "nu-below", "E-inf"])
def test_out_of_range_material(capsys, tmp_path, old, new, field, allowed):
    bad(capsys, tmp_path, BASE.replace(old, new), field, allowed)


def test_lambda0_at_most_one(capsys, tmp_path):
    bad(capsys, tmp_path, BASE + '[materials.gel]\ntype = "gel"\nlambda0 = 1.0\n',
        "materials.gel.lambda0", "(1, inf)")


def test_unknown_material_type(capsys, tmp_path):
    bad(capsys, tmp_path, BASE.replace('type = "neo-hookean"', 'type = "rubber"'),
        "materials.passive.type", "'rubber'", "'gel'", "'neo-hookean'", "'user'")


@pytest.mark.parametrize("old,new,field", [
    ("start = 300.0", "start = -3.0", "schedule.start"),
    ("stop = 299.0", "stop = 0.0", "schedule.stop"),
], ids=["start", "stop"])
def test_non_positive_temperature(capsys, tmp_path, old, new, field):
    bad(capsys, tmp_path, BASE.replace(old, new), field, "(0, inf)")


def test_output_outside_the_schedule(capsys, tmp_path):
    bad(capsys, tmp_path, BASE.replace("outputs = [299.5]", "outputs = [299.5, 301.0]"),
        "schedule.outputs[1]", "301", "between start 300", "stop 299")


def test_unknown_region_for_material(capsys, tmp_path):
    bad(capsys, tmp_path, BASE.replace("[materials.passive]", "[materials.pasive]"),
        "materials.pasive", "did you mean 'passive'", "gel, passive")


def test_unknown_region_for_constraint(capsys, tmp_path):
    bad(capsys, tmp_path, BASE + '[[constraints]]\ntype = "clamp"\nregion = "lft"\n',
        "constraints[0].region", "did you mean 'left'", "known:")


def test_component_outside_dimension(capsys, tmp_path):
    bad(capsys, tmp_path, BASE + '[[constraints]]\ntype = "clamp"\nregion = "left"\n'
        "components = [0, 2]\n", "constraints[0].components", "0..1")


def test_gravity_needs_dim_components(capsys, tmp_path):
    bad(capsys, tmp_path, BASE + "[gravity]\nacceleration = [0.0, 0.0, -1.0]\n",
        "gravity.acceleration", "needs 2 components")


def test_mesh_file_without_the_named_group(capsys, tmp_path):
    _msh(tmp_path)
    bad(capsys, tmp_path, """\
        [mesh]
        file = "part.msh"
        [materials.gel]
        type = "gel"
        [materials.polymer]
        type = "neo-hookean"
        E = 0.05
        """, "materials.polymer", "no physical group 'polymer'", "gel, passive")


def test_mesh_file_missing(capsys, tmp_path):
    bad(capsys, tmp_path, '[mesh]\nfile = "missing.msh"\n[materials.all]\ntype = "gel"\n',
        "mesh.file", "no such file")


def test_structure_and_mesh_exclusive(capsys, tmp_path):
    bad(capsys, tmp_path, '[materials.all]\ntype = "gel"\n', "structure", "exactly one")


def test_unknown_builder_did_you_mean(capsys, tmp_path):
    bad(capsys, tmp_path, BASE.replace('builder = "bilayer"', 'builder = "bilayr"'),
        "structure.builder", "did you mean 'bilayer'", "allowed:")


def test_unknown_builder_parameter(capsys, tmp_path):
    bad(capsys, tmp_path, BASE.replace("n_length = 8", "n_lenght = 8"), "structure.n_lenght",
        "did you mean 'n_length'", "allowed:")


def test_builder_parameter_of_wrong_kind(capsys, tmp_path):
    bad(capsys, tmp_path, BASE.replace("n_length = 8", "n_length = 8.5"),
        "structure.n_length", "expected an integer")


def test_builder_own_error_is_located(capsys, tmp_path, monkeypatch):
    def tiny(size: float = 1.0, smoke: bool = False):
        raise ConfigError("size", "must be below 2")

    monkeypatch.setitem(structures.BUILDERS, "tiny", tiny)
    bad(capsys, tmp_path, '[structure]\nbuilder = "tiny"\nsize = 3.0\n', "structure.size",
        "must be below 2")


def test_unknown_example_did_you_mean(capsys, tmp_path, monkeypatch):
    example = write(tmp_path, BASE, "heart.toml")
    monkeypatch.setattr(run_examples, "examples", lambda: {"heart": example})
    line = cli_error(capsys, ["run", "hart", "--out", str(tmp_path / "o")])
    assert "'hart'" in line and "did you mean 'heart'" in line and "examples: heart" in line
    assert resolve_run_file("heart") == example


def test_user_module_errors(capsys, tmp_path):
    user = BASE + '[materials.gel]\ntype = "user"\nmodule = "energy.py"\nfunction = "W"\n'
    bad(capsys, tmp_path, user, "materials.gel.module", "no such file")
    (tmp_path / "energy.py").write_text("def W2(F, T, p):\n    return 0.0\n")
    bad(capsys, tmp_path, user, "materials.gel.function", "no function 'W'",
        "did you mean 'W2'")
    (tmp_path / "energy.py").write_text("def W(F, T, p):\n    return p['c10'] * 0.0\n")
    bad(capsys, tmp_path, user, "materials.gel.function", "KeyError", "c10")
    (tmp_path / "energy.py").write_text("import not_a_module_anywhere\n")
    bad(capsys, tmp_path, user, "materials.gel.module", "ModuleNotFoundError")


def test_out_path_is_a_file(capsys, tmp_path):
    path = write(tmp_path, BASE)
    (tmp_path / "taken").write_text("x")
    line = cli_error(capsys, ["run", str(path), "--out", str(tmp_path / "taken")])
    assert "--out" in line and "not a directory" in line


def test_resume_without_a_run(capsys, tmp_path):
    path = write(tmp_path, BASE)
    line = cli_error(capsys, ["run", str(path), "--out", str(tmp_path / "empty"), "--resume"])
    assert "--resume" in line and "nothing to resume" in line


def test_run_file_error_keeps_field_and_message():
    with pytest.raises(RunFileError) as info:
        config_from_dict({"structure": {"builder": "bilayer"}, "schedule": {"cut": 1.5}},
                         source="x.toml")
    exc = info.value
    assert isinstance(exc, ConfigError) and exc.field == "schedule.cut"
    assert str(exc) == "x.toml: schedule.cut: 1.5 is outside the allowed range (0, 1)"


def test_example_description(tmp_path):
    assert example_description(write(tmp_path, BASE)) == "a small bilayer"


def test_the_documented_example_is_valid(monkeypatch):
    """The annotated run file of docs/runfiles.md passes validation and builds."""
    import re
    import tomllib
    from pathlib import Path

    doc = (Path(__file__).parents[1] / "docs" / "runfiles.md").read_text()
    data = tomllib.loads(re.search(r"```toml\n(.*?)```", doc, re.S).group(1))
    cfg = config_from_dict(data, source="runfiles.md")
    built = build_structure(cfg)
    assert built.materials["polymer"].E == 0.05 and built.model.contact.enabled
    assert schedule(cfg, built).outputs == (296.0, 293.0)


def test_user_material_kind_colours_it(tmp_path):
    (tmp_path / "energy.py").write_text(
        "def W(F, T, p):\n    return p['c'] * ((F * F).sum() - 3.0)\n")
    text = BASE + ('[materials.gel]\ntype = "user"\nmodule = "energy.py"\nfunction = "W"\n'
                   'params = { c = 0.01 }\nkind = "gel"\n')
    built = build_structure(load_config(write(tmp_path, text)))
    assert built.kinds == {"passive": "polymer", "gel": "gel"}
    with pytest.raises(RunFileError) as info:
        load_config(write(tmp_path, text.replace('kind = "gel"', 'kind = "rubber"')))
    assert info.value.field == "materials.gel.kind"
