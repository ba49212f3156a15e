"""Fingerprints of everything a result depends on: the settings, the content of every file the
run file names (user module, mesh file, design target files) and hydrofold's version. A
resume is refused, and a sweep re-runs a finished case, when any of them changed, and the one
line says which; neither executes the user's module to find out."""

import json
import logging

import pytest

from hydrofold.cli import main
from hydrofold.run import fingerprint as fp
from hydrofold.run import load_config
from hydrofold.run.sweep import _finished

RUN = """\
[structure]
builder = "bilayer"
n_length = 8
cell_type = "quad"

[materials.gel]
type = "user"
module = "energy.py"
function = "W"

[schedule]
start = 300.0
stop = 299.5
outputs = []
"""
ENERGY = "open({marker!r}, 'w').close()\ndef W(F, T, p):\n    return 0.0 * F[0, 0]\n"


@pytest.fixture
def run_file(tmp_path):
    (tmp_path / "energy.py").write_text(ENERGY.format(marker=str(tmp_path / "executed")))
    path = tmp_path / "run.toml"
    path.write_text(RUN)
    return path


def recorded_run(out, cfg, status="interrupted", smoke=False):
    """A run folder whose summary records ``cfg``'s fingerprint (as the runner writes it)."""
    out.mkdir(parents=True, exist_ok=True)
    (out / "summary.json").write_text(json.dumps({
        "status": status, "run_file": cfg.source, "smoke": smoke,
        "config_hash": fp.config_hash(cfg), "fingerprint": fp.fingerprint(cfg),
        "overrides": cfg.overrides, "message": "", "final_measures": {}}))
    return out


def resume_error(capsys, run_file, out):
    rc = main(["run", str(run_file), "--out", str(out), "--resume", "-q"])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and len(err.splitlines()) == 1 and "Traceback" not in err, err
    assert "--resume: " in err and "different settings" in err
    return err


def test_the_fingerprint_holds_files_settings_and_version(run_file):
    cfg = load_config(run_file)
    print_ = fp.fingerprint(cfg)
    assert set(print_) == {"settings", "files", "hydrofold"}
    assert print_["hydrofold"] == __import__("hydrofold").__version__
    entry = print_["files"]["materials.gel.module"]
    assert entry["path"].endswith("energy.py") and len(entry["sha256"]) == 64
    before = fp.config_hash(cfg)
    (run_file.parent / "energy.py").write_text("def W(F, T, p):\n    return 1.0\n")
    assert fp.config_hash(cfg) != before  # the same settings, another module
    assert fp.fingerprint(cfg)["settings"] == print_["settings"]


def test_a_resume_after_the_user_module_changed_is_refused_without_running_it(
        capsys, tmp_path, run_file):
    cfg = load_config(run_file)
    out = recorded_run(tmp_path / "out", cfg)
    (run_file.parent / "energy.py").write_text(
        ENERGY.format(marker=str(tmp_path / "executed")) + "# edited\n")
    err = resume_error(capsys, run_file, out)
    assert "materials.gel.module" in err and "energy.py" in err and "has changed" in err
    assert not (tmp_path / "executed").exists()


def test_a_resume_under_another_hydrofold_is_refused(capsys, tmp_path, run_file,
                                                     monkeypatch):
    out = recorded_run(tmp_path / "out", load_config(run_file))
    monkeypatch.setattr(fp, "__version__", "99.0")
    err = resume_error(capsys, run_file, out)
    assert "hydrofold 0.1.0" in err and "99.0" in err


def test_a_resume_of_the_same_run_passes_the_check(tmp_path, run_file):
    cfg = load_config(run_file)
    out = recorded_run(tmp_path / "out", cfg)
    assert fp.check_resume(out, cfg, smoke=False)["status"] == "interrupted"
    with pytest.raises(Exception, match="smoke size"):
        fp.check_resume(recorded_run(tmp_path / "smoke", cfg, smoke=True), cfg, smoke=False)
    assert not (tmp_path / "executed").exists()


def test_a_mesh_file_and_a_target_file_are_in_the_fingerprint(tmp_path):
    mesh = tmp_path / "part.msh"
    mesh.write_text("not read here\n")
    target = tmp_path / "target.txt"
    target.write_text("0 0\n1 0\n")
    path = tmp_path / "run.toml"
    path.write_text('[mesh]\nfile = "part.msh"\n[materials.body]\ntype = "neo-hookean"\n'
                    "E = 1.0\n[schedule]\nparameter = \"load\"\nstart = 0.0\nstop = 1.0\n"
                    "outputs = []\n[design]\n[[design.objective]]\ntype = \"nodes\"\n"
                    "temperature = 290.0\ntarget = { file = \"target.txt\" }\n")
    cfg = load_config(path)
    files = fp.named_files(cfg)
    assert files == {"mesh.file": mesh, "design.objective[0].target.file": target}
    summary = {"status": "completed", "config_hash": fp.config_hash(cfg),
               "fingerprint": fp.fingerprint(cfg), "overrides": {}, "smoke": False}
    assert fp.what_changed(summary, cfg, False) is None
    target.write_text("0 0\n2 0\n")
    assert "design.objective[0].target.file" in fp.what_changed(summary, cfg, False)
    target.unlink()
    assert "cannot be read" in fp.what_changed(summary, cfg, False)


def test_a_sweep_runs_a_finished_case_again_when_its_module_changed(tmp_path, run_file,
                                                                   caplog):
    cfg = load_config(run_file)
    case = recorded_run(tmp_path / "cases" / "000-x", cfg, status="completed")
    assert _finished(case, cfg, {}, False) is not None  # unchanged: skipped
    (run_file.parent / "energy.py").write_text("def W(F, T, p):\n    return 0.0\n")
    with caplog.at_level(logging.WARNING):
        assert _finished(case, cfg, {}, False) is None
    line = [r.getMessage() for r in caplog.records if "000-x" in r.getMessage()]
    assert len(line) == 1 and "materials.gel.module" in line[0] and "again" in line[0]
    assert not (tmp_path / "executed").exists()
