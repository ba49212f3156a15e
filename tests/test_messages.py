"""Messages of the command line: one style for warnings and errors, each said once; the note
before the first run compiles the kernels; the columns of ``hydrofold timoshenko``."""


import pytest

from hydrofold.assembly import kernel_cache
from hydrofold.cli import main
from hydrofold.run import runner

from test_cli_run import RUN, summary, write


def test_a_warning_is_said_once_in_the_command_style(capsys, tmp_path, monkeypatch):
    from hydrofold.run import summary as run_summary

    monkeypatch.setattr(run_summary, "measure",
                        lambda structure, u: {"structure": "x", "intersecting": True,
                                              "min_surface_distance": 0.0})
    monkeypatch.setattr(runner, "kernels_cached", lambda: True)
    text = RUN.replace("outputs = [299.5]", "outputs = []").replace("stop = 299.0",
                                                                    "stop = 299.75")
    assert main(["run", str(write(tmp_path, text)), "--out", str(tmp_path / "out"),
                 "--quiet"]) == 0
    lines = capsys.readouterr().err.strip().splitlines()
    warned = [line for line in lines if "pass through each other" in line]
    # two output steps (start and stop), one line each, nothing else said twice
    assert len(warned) == 2 == len(summary(tmp_path / "out")["warnings"])
    assert all(line.startswith("hydrofold run: warning: surfaces pass through each other at T")
               for line in warned)
    assert len(set(warned)) == 2 and len(lines) == 2


def test_a_failed_run_is_one_error_line(capsys, tmp_path, monkeypatch):
    monkeypatch.setattr(runner, "kernels_cached", lambda: True)
    text = RUN.replace("rtol = 1e-10", "rtol = 1e-10\nmax_iterations = 2").replace(
        "initial_step = 0.25", "initial_step = 0.25\nmin_step = 0.2")
    assert main(["run", str(write(tmp_path, text)), "--out", str(tmp_path / "out"),
                 "--quiet"]) == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("hydrofold run: error: solve failed at step 1")
    log = (tmp_path / "out" / "hydrofold.log").read_text()
    assert "ERROR hydrofold.run.runner: failed: solve failed" in log  # the log keeps it


def test_the_first_run_says_it_compiles_the_kernels(capsys, tmp_path, monkeypatch):
    monkeypatch.setattr(runner, "kernels_cached", lambda: False)
    text = RUN.replace("outputs = [299.5]", "outputs = []").replace("stop = 299.0",
                                                                    "stop = 299.75")
    path = write(tmp_path, text + "\n[output]\nframes = false\n")
    assert main(["run", str(path), "--out", str(tmp_path / "a")]) == 0
    err = capsys.readouterr().err.splitlines()
    assert err[0] == runner.COMPILING == "compiling kernels (first run only, about 30 s)"
    assert sum(runner.COMPILING in line for line in err) == 1
    monkeypatch.setattr(runner, "kernels_cached", lambda: True)
    assert main(["run", str(path), "--out", str(tmp_path / "b")]) == 0
    assert runner.COMPILING not in capsys.readouterr().err


def test_kernel_cache_marker(tmp_path, monkeypatch):
    monkeypatch.setattr(kernel_cache, "_cache_dir", lambda: tmp_path)
    assert not kernel_cache.kernels_cached()
    kernel_cache.mark_kernels_cached()  # nothing compiled there: no marker
    assert not kernel_cache.kernels_cached()
    (tmp_path / "cpu.kernel-10.py311.nbi").write_bytes(b"")
    assert not kernel_cache.kernels_cached()
    kernel_cache.mark_kernels_cached()
    assert kernel_cache.kernels_cached()
    # a marker of another cpu.py (size or time differ) does not count
    for p in tmp_path.glob("hydrofold-kernels-*.ok"):
        p.rename(tmp_path / "hydrofold-kernels-000000000000.ok")
    assert not kernel_cache.kernels_cached()


def test_timoshenko_table_names_its_columns_and_units(capsys):
    assert main(["timoshenko", "--gel", "--passive-modulus", "0.2", "-T", "299.5",
                 "--cells", "4"]) == 0
    lines = capsys.readouterr().out.splitlines()
    header = next(k for k, line in enumerate(lines) if "E_passive" in line)
    assert lines[header].split() == ["E_passive", "T", "e_free", "1/rho", "FE",
                                     "1/rho", "formula", "FE/formula-1"]
    assert lines[header + 1].split() == ["(kT/v)", "(K)", "(-)", "(1/length)", "(1/length)",
                                         "(-)"]
    assert lines[header - 1].startswith("columns: ")
    row = lines[header + 2].split()
    assert float(row[0]) == pytest.approx(0.2) and float(row[1]) == pytest.approx(299.5)


def test_override_errors_name_the_override_that_caused_them(capsys, tmp_path):
    """Of two overrides in one table, the error names the one whose value is wrong; a word
    where a temperature belongs says that units are welcome; an output of the file pushed
    out of the schedule by an override says so; an index beyond an array is said once."""
    out = str(tmp_path / "o")

    def error(*sets):
        argv = ["run", "heart", "--out", out, "--quiet"]
        for s in sets:
            argv += ["--set", s]
        assert main(argv) == 2
        lines = capsys.readouterr().err.strip().splitlines()
        assert len(lines) == 1
        return lines[0]

    line = error("materials.gel.type=gel", "materials.gel.lambda0=0.9")
    assert "(from --set materials.gel.lambda0)" in line
    line = error("schedule.stop=abc")
    assert "expected a temperature" in line and '"25 degC"' in line
    line = error("schedule.stop=350")
    assert "schedule.outputs[0]" in line and "came from an override" in line
    line = error("schedule.outputs[5]=290")
    assert line.count("override") <= 1 and "(from --set schedule.outputs[5])" in line


def test_timoshenko_takes_temperatures_with_units(capsys):
    assert main(["timoshenko", "--gel", "-T", "12degC", "--passive-modulus", "0.05"]) == 0
    assert "285.15" in capsys.readouterr().out
    assert main(["timoshenko", "--gel", "-T", "12"]) == 2
    assert 'did you mean "12 degC"' in capsys.readouterr().err


def test_a_closed_pipe_ends_the_command_quietly():
    """``hydrofold examples --paths | head -1``: no BrokenPipeError traceback."""
    import subprocess
    import sys

    code = ("import sys; from hydrofold.cli import main; sys.exit(main(['examples', "
            "'--paths']))")
    proc = subprocess.Popen([sys.executable, "-c", code], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE)
    proc.stdout.close()  # the reader is gone before the first line
    err = proc.stderr.read().decode()
    assert proc.wait(timeout=60) == 0 and "Traceback" not in err, err
