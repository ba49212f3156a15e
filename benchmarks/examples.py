"""The full-size example check: every bundled example run as a user runs it, its measures
compared with the numbers the README states.

``python benchmarks/examples.py --check`` runs each example of ``benchmarks/examples.toml``
(``hydrofold run NAME``, ``hydrofold design NAME`` or ``hydrofold sweep NAME`` into a fresh
folder), evaluates the checks listed there against the run's own files (``summary.json``,
``design.json``, ``sweep.csv``) and

- compares each measured value with the stated one (``value`` within ``tol``, or ``max``);
- checks that the README's table row of the example states every checked number as the file
  writes it (``text``), and that it states no number that no check covers, so a README number
  that no run reproduces fails;
- compares the wall time with the README's (``time``, seconds): slower than ``TIME_FACTOR``
  times the stated time fails (machines differ in speed; a regression of that size does not).

It prints one line per check and a table of wall times, writes the same as JSON to
``--report`` (default ``DIR/examples.json``) and exits 1 if any check failed (2 on bad
arguments). ``--only NAME ...`` runs a subset; ``--readme-only`` checks the README's rows
against the expectations without running anything.

The expressions of ``examples.toml`` are evaluated with ``final`` (the summary's
``final_measures``), ``summary``, ``measures`` (the summary's measures at every output),
``at(value)`` (the measures of the output at a parameter value or time), ``design``
(``design.json``), ``best`` (the final measures of ``best/summary.json``), ``best_at(value)``
(the measures of ``best/``'s output at a parameter value or time), ``best_time_of(key, index,
value)`` (the time at which ``best/``'s measure ``key[index]`` first reaches ``value``,
interpolated linearly between outputs), ``sweep`` (the rows
of ``sweep.csv``), ``case(**columns)`` (the row of ``sweep.csv`` with those values),
``scatter`` (``yield.json`` of a ``[scatter]`` study) and
``fraction_time(key, index, fraction)`` (the time at which measure ``key[index]`` first
reaches ``fraction`` of its final value, interpolated linearly between outputs).
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import os
import re
import shutil
import subprocess
import sys
import tempfile
import time
import tomllib
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
EXPECTATIONS = HERE / "examples.toml"
README = ROOT / "README.md"

#: A run slower than this many times the README's time fails the check.
TIME_FACTOR = 3.0
#: lines of a failed example's log printed with its failure
LOG_TAIL = 15

NUMBER = re.compile(r"(?<![\w.])[-+]?\d+(?:\.\d+)?(?:e[-+]?\d+)?")


# ----------------------------------------------------------------------------- README
def readme_rows(text: str) -> dict[str, str]:
    """The README's table rows by example name: the first cell's backticked name."""
    rows = {}
    for line in text.splitlines():
        m = re.match(r"\|\s*`([\w-]+)`", line)
        if m and m.group(1) not in rows:
            rows[m.group(1)] = line
    return rows


def measured_cell(row: str) -> str:
    """The last cell of a table row: what the README says was measured."""
    cells = [c.strip() for c in row.strip().strip("|").split("|")]
    return cells[-1]


def numbers(text: str) -> list[str]:
    """The numbers of a text, as written, outside backticked names and figure references."""
    text = re.sub(r"`[^`]*`", " ", text)
    text = re.sub(r"Fig\.\s*\d+[a-z]?(-[a-z])?", " ", text)
    return NUMBER.findall(text)


def readme_problems(name: str, spec: dict, rows: dict[str, str]) -> list[str]:
    """What is wrong with the README's row of example ``name`` against its checks."""
    if name not in rows:
        return [f"README has no table row for `{name}`"]
    cell = measured_cell(rows[name])
    problems = []
    claimed = []
    for check in spec.get("check", []):
        text = check["text"]
        if text not in cell:
            problems.append(f"README's row for `{name}` does not say {text!r}")
        claimed += numbers(text)
    time_text = spec.get("time_text")
    if time_text:
        if time_text not in cell:
            problems.append(f"README's row for `{name}` does not say {time_text!r}")
        claimed += numbers(time_text)
    for number in numbers(cell):
        if number in claimed:
            claimed.remove(number)
        else:
            problems.append(f"README's row for `{name}` states {number} that no check of "
                            "benchmarks/examples.toml measures")
    return problems


# ----------------------------------------------------------------------------- running
def command(name: str, spec: dict, out: Path) -> list[str]:
    kind = spec.get("command", "run")
    exe = shutil.which("hydrofold")
    base = [exe] if exe else [sys.executable, "-c",
                              "import sys; from hydrofold.cli import main; sys.exit(main())"]
    return [*base, kind, name, "--out", str(out), *spec.get("args", [])]


def run_example(name: str, spec: dict, out: Path, log) -> tuple[int, float]:
    if out.exists():
        shutil.rmtree(out)
    cmd = command(name, spec, out)
    t0 = time.perf_counter()
    with open(out.parent / f"{name}.log", "w") as f:
        proc = subprocess.run(cmd, stdout=f, stderr=subprocess.STDOUT)
    wall = time.perf_counter() - t0
    log(f"{name}: exit {proc.returncode} in {wall:.1f} s ({' '.join(cmd[1:])})")
    return proc.returncode, wall


def fraction_time(summary: dict, key: str, index: int, fraction: float) -> float:
    rows = [m for m in summary["measures"] if "time" in m or "value" in m]
    times = [float(m.get("time", m["value"])) for m in rows]
    values = [float(m[key][index] if index is not None else m[key]) for m in rows]
    final = values[-1]
    f = [v / final for v in values]
    for k in range(1, len(f)):
        if f[k] >= fraction > f[k - 1] or (f[k] >= fraction and k == 0):
            return times[k - 1] + (fraction - f[k - 1]) * (times[k] - times[k - 1]) / (
                f[k] - f[k - 1])
    return math.nan


def _time_of(summary: dict, key: str, index: int, value: float) -> float:
    """The time at which measure ``key[index]`` first reaches ``value`` (linear between
    outputs; NaN if it never does)."""
    rows = [m for m in summary["measures"] if "time" in m]
    times = [float(m["time"]) for m in rows]
    values = [float(m[key][index]) for m in rows]
    for k in range(1, len(values)):
        if values[k] >= value > values[k - 1]:
            return times[k - 1] + (value - values[k - 1]) * (times[k] - times[k - 1]) / (
                values[k] - values[k - 1])
    return math.nan


def _output_at(summary: dict, value: float) -> dict:
    """The measures of the output at the parameter value or time ``value``."""
    for m in summary.get("measures") or []:
        v = m.get("time", m.get("value"))
        if v is not None and abs(float(v) - value) <= 1e-9 * max(1.0, abs(value)):
            return m
    raise KeyError(f"no output at {value}")


def namespace(out: Path) -> dict:
    """The names the checks' expressions see (module docstring)."""
    ns: dict = {"math": math, "abs": abs, "min": min, "max": max, "len": len, "all": all,
                "any": any, "sum": sum, "sorted": sorted}
    summary_file = out / "summary.json"
    if summary_file.exists():
        summary = json.loads(summary_file.read_text())
        ns["summary"] = summary
        ns["final"] = summary.get("final_measures") or {}
        ns["measures"] = summary.get("measures") or []

        ns["at"] = lambda value, s=summary: _output_at(s, value)
        ns["fraction_time"] = lambda key, index, fraction, s=summary: fraction_time(
            s, key, index, fraction)
        ns["equilibrium_at"] = lambda value, s=summary: _equilibrium_at(s, value)
    design_file = out / "design.json"
    if design_file.exists():
        ns["design"] = json.loads(design_file.read_text())
        best = out / "best" / "summary.json"
        if best.exists():
            best_summary = json.loads(best.read_text())
            ns["best"] = best_summary.get("final_measures") or {}
            ns["best_at"] = lambda value, s=best_summary: _output_at(s, value)
            ns["best_time_of"] = lambda key, index, value, s=best_summary: _time_of(
                s, key, index, value)
    yield_file = out / "yield.json"
    if yield_file.exists():
        ns["scatter"] = json.loads(yield_file.read_text())
    sweep_file = out / "sweep.csv"
    if sweep_file.exists():
        with open(sweep_file, newline="") as f:
            rows = list(csv.DictReader(f))
        ns["sweep"] = rows

        def case(rows=rows, **columns):
            for row in rows:
                if all(abs(float(row[k.replace("__", ".").replace("_degC", " [degC]")]) - v)
                       <= 1e-9 for k, v in columns.items()):
                    return {k: _number(v) for k, v in row.items()}
            raise KeyError(f"no sweep case {columns}")

        ns["case"] = case
    return ns


def _number(v: str):
    try:
        return float(v)
    except ValueError:
        return v


def _equilibrium_at(summary: dict, time_value: float) -> dict:
    """The equilibrium path's measures at the temperature of the kinetic output at
    ``time_value``."""
    entry = next(m for m in summary["measures"]
                 if abs(float(m.get("time", math.nan)) - time_value) <= 1e-9)
    temperature = float(entry["temperature"])
    for e in summary.get("equilibrium_measures") or []:
        if abs(float(e["temperature"]) - temperature) <= 1e-6:
            return e
    raise KeyError(f"no equilibrium state at {temperature} K")


def evaluate(check: dict, ns: dict) -> tuple[bool, object, str]:
    """(passed, measured value, what was compared)."""
    try:
        # the project's own file; the names are globals so that generator expressions
        # see them
        value = eval(check["expr"], {"__builtins__": {}, **ns})
    except Exception as exc:  # noqa: BLE001 - a check that cannot be made fails
        return False, None, f"cannot be evaluated: {type(exc).__name__}: {exc}"
    if "value" in check:
        target, tol = float(check["value"]), float(check["tol"])
        ok = isinstance(value, (int, float)) and math.isfinite(value) and \
            abs(value - target) <= tol
        return ok, value, f"{value!r} vs {target:g} +- {tol:g}"
    if "max" in check:
        ok = isinstance(value, (int, float)) and math.isfinite(value) and \
            value <= float(check["max"])
        return ok, value, f"{value!r} <= {check['max']:g}"
    if "equals" in check:
        return value == check["equals"], value, f"{value!r} == {check['equals']!r}"
    return bool(value), value, f"{value!r} is true"


# ----------------------------------------------------------------------------- main
def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--check", action="store_true",
                        help="exit 1 when a measured value or the README disagrees")
    parser.add_argument("--out", type=Path, default=None,
                        help="folder for the runs (default: a temporary folder)")
    parser.add_argument("--only", nargs="+", default=None, help="run only these examples")
    parser.add_argument("--report", type=Path, default=None, help="JSON report file")
    parser.add_argument("--readme-only", action="store_true",
                        help="check the README rows against the expectations, run nothing")
    args = parser.parse_args(argv)

    expectations = tomllib.loads(EXPECTATIONS.read_text())
    names = list(expectations)
    if args.only:
        unknown = sorted(set(args.only) - set(names))
        if unknown:
            parser.exit(2, f"examples.py: error: --only: unknown example(s) {unknown}; "
                           f"known: {', '.join(names)}\n")
        names = [n for n in names if n in args.only]
    rows = readme_rows(README.read_text())
    failures: list[str] = []
    report: dict = {"examples": {}, "failures": failures}

    def log(msg: str) -> None:
        print(msg, flush=True)

    for name in names:
        for problem in readme_problems(name, expectations[name], rows):
            failures.append(problem)
            log(f"FAIL {problem}")
    if args.readme_only:
        log(f"{len(failures)} README problem(s)")
        return 1 if failures and args.check else 0

    out = args.out or Path(tempfile.mkdtemp(prefix="hydrofold-examples-"))
    out.mkdir(parents=True, exist_ok=True)
    for name in names:
        spec = expectations[name]
        folder = out / name
        code, wall = run_example(name, spec, folder, log)
        entry: dict = {"exit": code, "wall_s": round(wall, 1), "checks": []}
        report["examples"][name] = entry
        if code != int(spec.get("exit", 0)):
            failures.append(f"{name}: exit status {code} (see {out / (name + '.log')})")
            log(f"FAIL {failures[-1]}")
        ns = namespace(folder)
        for check in spec.get("check", []):
            ok, value, how = evaluate(check, ns)
            entry["checks"].append({"text": check["text"], "expr": check["expr"],
                                    "measured": value, "passed": ok})
            log(f"{'ok  ' if ok else 'FAIL'} {name}: {check['text']}: {how}")
            if not ok:
                failures.append(f"{name}: {check['text']}: {how}")
        if code != int(spec.get("exit", 0)) or not all(c["passed"] for c in entry["checks"]):
            # the run's own last lines: a CI machine's temporary folder is gone afterwards
            lines = (out / f"{name}.log").read_text(errors="replace").splitlines()
            for line in lines[-LOG_TAIL:]:
                log(f"     | {line}")
        stated = spec.get("time")
        if stated is not None:
            slow = wall > TIME_FACTOR * float(stated)
            entry["time_stated_s"] = float(stated)
            log(f"{'FAIL' if slow else 'ok  '} {name}: {wall:.1f} s (README: "
                f"{spec.get('time_text', stated)}; fails beyond {TIME_FACTOR:g}x)")
            if slow:
                failures.append(f"{name}: {wall:.1f} s, over {TIME_FACTOR:g}x the README's "
                                f"{spec.get('time_text', stated)}")
    log("\nexample              exit   wall s   stated s")
    for name, entry in report["examples"].items():
        stated = entry.get("time_stated_s")
        log(f"{name:20s} {entry['exit']:4d} {entry['wall_s']:8.1f}   "
            f"{'' if stated is None else f'{stated:8.0f}'}")
    total = sum(e["wall_s"] for e in report["examples"].values())
    log(f"{'total':20s}      {total:8.1f}")
    log(f"{len(failures)} failure(s)")
    report_file = args.report or out / "examples.json"
    tmp = report_file.with_suffix(".tmp")
    tmp.write_text(json.dumps(report, indent=1, default=str))
    os.replace(tmp, report_file)
    log(f"report: {report_file}")
    return 1 if failures and args.check else 0


if __name__ == "__main__":
    sys.exit(main())
