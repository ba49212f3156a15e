"""How fast the command line answers: ``hydrofold --help``, ``info``, ``examples``, ``plot`` of a
finished run and input errors, each timed as a whole process (the interpreter's start, the
imports, the answer), the median of several runs after a warm-up.

Each command runs as ``python -m hydrofold.cli ...`` with ``PYTHONPATH`` set to the source
tree under test (``--src``, default the ``src`` beside this folder). ``--compare OTHER_SRC``
times a second tree too, each run of it right after the same run of the first, so that both
see the same load (this machine's load changes by the minute): the table then has both
medians and their ratio. The finished run that
``plot`` draws is a bilayer of 8 x 2 quads cooled by half a kelvin, computed once first by the
same tree. The target (issue 18): every row but ``info --devices`` and the reference rows below
1.5 s on the project's machine.

Usage::

    python benchmarks/startup.py [--runs 5] [--src PATH] [--compare OTHER_SRC]

Exit status 1, with a ``FAILURE:`` line, when a command's exit status is not the expected one.
"""

from __future__ import annotations

import argparse
import os
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

RUN = """\
[structure]
builder = "bilayer"
n_length = 8
cell_type = "quad"

[schedule]
start = 300.0
stop = 299.5
outputs = []

[solver]
linear_solver = "superlu"
"""


def commands(tmp: Path) -> list[tuple[str, list[str], int, bool]]:
    """(label, arguments, expected exit status, counts toward the 1.5 s target)."""
    run_file, bad_key, bad_unit = tmp / "run.toml", tmp / "bad_key.toml", tmp / "bad_unit.toml"
    bad_key.write_text(RUN.replace("n_length = 8", "n_lenght = 8"))
    bad_unit.write_text(RUN.replace("stop = 299.5", 'stop = "26 degc"'))
    out = str(tmp / "never")
    return [
        ("python -c pass (reference)", ["-c", "pass"], 0, False),
        ("hydrofold --help", ["--help"], 0, True),
        ("hydrofold info", ["info"], 0, True),
        ("hydrofold info --devices (imports JAX)", ["info", "--devices"], 0, False),
        ("hydrofold examples", ["examples"], 0, True),
        ("hydrofold plot DIR", ["plot", str(tmp / "out"), "--out", str(tmp / "p.png")], 0,
         True),
        ("run FILE: unknown key", ["run", str(bad_key), "--out", out], 2, True),
        ("run FILE --set: unknown key", ["run", str(run_file), "--out", out, "--set",
                                         "structure.E=1"], 2, True),
        ("run FILE --set: bad TOML", ["run", str(run_file), "--out", out, "--set",
                                      "structure.n_length=[1,"], 2, True),
        ("run FILE: unit typo", ["run", str(bad_unit), "--out", out], 2, True),
    ]


def timed(argv: list[str], envs: list[dict], runs: int) -> tuple[list[list[float]], list[int]]:
    """Times of ``runs`` runs of ``argv`` under each environment (taken in turn, run by run)
    after one warm-up each, and the last exit status of each."""
    cmd = [sys.executable, *argv] if argv[0] == "-c" else \
        [sys.executable, "-m", "hydrofold.cli", *argv]
    times: list[list[float]] = [[] for _ in envs]
    codes = [0 for _ in envs]
    for k in range(runs + 1):  # the first run warms the caches (bytecode, the disk)
        for i, env in enumerate(envs):
            t0 = time.perf_counter()
            done = subprocess.run(cmd, env=env, capture_output=True, text=True)
            if k:
                times[i].append(time.perf_counter() - t0)
            codes[i] = done.returncode
    return times, codes


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--runs", type=int, default=5, help="timed runs per command")
    parser.add_argument("--src", default=str(Path(__file__).resolve().parents[1] / "src"),
                        help="the source tree whose hydrofold is timed")
    parser.add_argument("--compare", default=None, metavar="OTHER_SRC",
                        help="another source tree, timed run by run beside --src")
    args = parser.parse_args()
    trees = [args.src] + ([args.compare] if args.compare else [])
    envs = [{**os.environ, "PYTHONPATH": tree} for tree in trees]
    failures = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        (tmp / "run.toml").write_text(RUN)
        done = subprocess.run([sys.executable, "-m", "hydrofold.cli", "run",
                               str(tmp / "run.toml"), "--out", str(tmp / "out"), "-q"],
                              env=envs[0], capture_output=True, text=True)
        if done.returncode != 0:
            print(f"FAILURE: the run to plot failed: {done.stderr.strip()}")
            return 1
        load = os.getloadavg()[0]
        print(f"hydrofold from {' and '.join(trees)}; {os.cpu_count()} cores, load average "
              f"{load:.1f}; median of {args.runs} runs after a warm-up")
        if args.compare:
            print("| command | median s | min s | exit | other tree: median s | exit | ratio "
                  "| target 1.5 s |\n|---|---|---|---|---|---|---|---|")
        else:
            print("| command | median s | min s | max s | exit | target 1.5 s |\n"
                  "|---|---|---|---|---|---|")
        for label, argv, expected, target in commands(tmp):
            times, codes = timed(argv, envs, args.runs)
            med = statistics.median(times[0])
            mark = ("met" if med < 1.5 else "**missed**") if target else "-"
            if args.compare:
                other = statistics.median(times[1])
                print(f"| {label} | {med:.2f} | {min(times[0]):.2f} | {codes[0]} | "
                      f"{other:.2f} | {codes[1]} | {med / other:.2f} | {mark} |", flush=True)
            else:
                print(f"| {label} | {med:.2f} | {min(times[0]):.2f} | {max(times[0]):.2f} | "
                      f"{codes[0]} | {mark} |", flush=True)
            if codes[0] != expected:
                failures.append(f"{label}: exit {codes[0]}, expected {expected}")
        print(f"load average at the end {os.getloadavg()[0]:.1f}")
    for line in failures:
        print(f"FAILURE: {line}")
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
