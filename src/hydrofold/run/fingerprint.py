"""Fingerprints of what a run's results depend on: its settings, the content of every file its
run file names, and hydrofold's version.

A run's ``summary.json`` keeps its :func:`fingerprint` and :func:`config_hash` (a digest of
it). ``--resume`` continues a run only when both agree with the run file now, and a sweep
re-runs a finished case only when they do not; either names what changed in one line
(:func:`what_changed`): a setting (and, for ``--set``, which override), a file (the user
module ``materials.R.module``, the mesh ``mesh.file``, a design target
``design.objective[i].target.file`` or ``.run``) or the version. Files are hashed, not
executed (:mod:`hydrofold.run.usercode` executes a user module only to build a structure).

The settings are everything but ``[output]``, the Newton and linear-solver options, the step
control (:data:`STEP_KEYS`) and how the path is followed (:data:`PATH_KEYS`), which a resume may
change, e.g. to get past a failed step.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from .. import __version__
from ..errors import ConfigError
from .bundled import resolve_run_file
from .overrides import changed_keys

__all__ = ["PATH_KEYS", "STEP_KEYS", "check_resume", "config_hash", "fingerprint",
           "named_files", "what_changed"]

#: The step-control keys of ``[schedule]`` (``ContinuationOptions``); ``--resume`` may change
#: them, e.g. to get past a failed step.
STEP_KEYS = ("initial_step", "min_step", "max_step", "grow", "cut", "easy_iterations",
             "predictor", "target_iterations")
#: How ``[schedule]`` follows its path (``Schedule.path``, ``Schedule.stability``): like the
#: step control, ``--resume`` may change them (e.g. ``path = "arclength"`` to get past a limit
#: point that stopped a plain run).
PATH_KEYS = ("path", "stability")

SUMMARY = "summary.json"


def _settings(cfg) -> dict[str, Any]:
    data = cfg.model_dump(mode="json", exclude_unset=True)
    data.pop("output", None)
    data.pop("sweep", None)  # a case of a sweep is the run of its values, not of the sweep
    data.pop("scatter", None)  # nor of the scatter it samples
    if isinstance(data.get("units"), dict):
        data["units"].pop("report", None)  # how numbers are reported, not what they are
    data["solver"] = {k: v for k, v in data.get("solver", {}).items()
                      if k == "volumetric_integration"}
    data["schedule"] = {k: v for k, v in data.get("schedule", {}).items()
                        if k not in STEP_KEYS + PATH_KEYS}
    return data


def named_files(cfg) -> dict[str, Path]:
    """Run-file key -> the file it names (relative paths resolved against the run file's
    folder): the mesh, each user module, each design target file or target run file."""
    base = Path(cfg.base_dir)
    out: dict[str, Path] = {}
    if cfg.mesh is not None:
        out["mesh.file"] = base / cfg.mesh.file
    for region, mat in cfg.materials.items():
        if getattr(mat, "type", None) == "user":
            out[f"materials.{region}.module"] = base / mat.module
        if getattr(mat, "chi", None) == "user" and getattr(mat, "chi_module", None):
            out[f"materials.{region}.chi_module"] = base / mat.chi_module
    objective = (cfg.design or {}).get("objective") if isinstance(cfg.design, dict) else None
    for i, term in enumerate(objective if isinstance(objective, list) else []):
        target = term.get("target") if isinstance(term, dict) else None
        if not isinstance(target, dict):
            continue
        if isinstance(target.get("file"), str):
            out[f"design.objective[{i}].target.file"] = base / target["file"]
        if isinstance(target.get("run"), str):
            local = base / target["run"]
            try:
                out[f"design.objective[{i}].target.run"] = \
                    local if local.is_file() else resolve_run_file(target["run"])
            except ConfigError:
                pass  # the design reports an unknown target run itself
    return out


def _digest(path: Path) -> str | None:
    h = hashlib.sha256()
    try:
        with open(path, "rb") as f:
            for block in iter(lambda: f.read(1 << 20), b""):
                h.update(block)
    except OSError:
        return None
    return h.hexdigest()


def fingerprint(cfg) -> dict[str, Any]:
    """What the results of ``cfg`` depend on: ``settings`` (a digest of the settings that
    define the results), ``files`` (run-file key -> ``{"path", "sha256"}`` of each named
    file; sha256 None for a file that cannot be read) and ``hydrofold`` (the version)."""
    settings = json.dumps(_settings(cfg), sort_keys=True)
    files = {key: {"path": str(path), "sha256": _digest(path)}
             for key, path in sorted(named_files(cfg).items())}
    return {"settings": hashlib.sha256(settings.encode()).hexdigest()[:16], "files": files,
            "hydrofold": __version__}


def config_hash(cfg) -> str:
    """A digest of :func:`fingerprint`: equal for two runs whose results are the same."""
    text = json.dumps(fingerprint(cfg), sort_keys=True)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _may_change(key: str) -> bool:
    """Keys a resume may change (they do not define the results): ``[output]``, the Newton
    and linear-solver options, the step control, the report's units."""
    top, _, rest = key.partition(".")
    name = rest.split(".")[0].split("[")[0]
    return (top == "output" or (top == "solver" and name != "volumetric_integration")
            or (top == "schedule" and name in STEP_KEYS + PATH_KEYS)
            or (top == "units" and name == "report"))


def what_changed(summary: Mapping[str, Any], cfg, smoke: bool) -> str | None:
    """None if the run recorded in ``summary`` has the fingerprint of ``cfg`` (at ``smoke``
    size); else what differs, in words (one line, without a full stop)."""
    if summary.get("config_hash") == config_hash(cfg) and \
            bool(summary.get("smoke")) == bool(smoke):
        return None
    then, now = summary.get("fingerprint") or {}, fingerprint(cfg)
    if then and then.get("hydrofold") != now["hydrofold"]:
        return (f"it was computed by hydrofold {then.get('hydrofold')}, this is "
                f"{now['hydrofold']}")
    before, after = summary.get("overrides") or {}, cfg.overrides
    changed = [k for k in changed_keys(before, after) if not _may_change(k)]
    if changed:
        def shown(values, key):
            return repr(values[key]) if key in values else "not set"
        diff = "; ".join(f"{k}: {shown(before, k)} then, {shown(after, k)} now"
                         for k in changed)
        return f"other overrides ({diff}); resume with the same overrides"
    if then:
        old, new = then.get("files") or {}, now["files"]
        for key in sorted(set(old) | set(new)):
            a, b = old.get(key), new.get(key)
            if a is None or b is None:
                return (f"{key} is {'new' if a is None else 'gone'}"
                        f" ({(b or a).get('path')})")
            if a.get("sha256") != b.get("sha256"):
                what = "cannot be read now" if b.get("sha256") is None else "has changed"
                return f"the file of {key} ({b.get('path')}) {what} since"
    if bool(summary.get("smoke")) != bool(smoke):
        return ("it is of the smoke size (add --smoke)" if summary.get("smoke")
                else "it is of the full size (drop --smoke)")
    return f"its settings are different ({summary.get('run_file')})"


def check_resume(out_dir: str | Path, cfg, smoke: bool) -> dict[str, Any]:
    """The summary of the run in ``out_dir`` if ``cfg`` may resume it; else a ConfigError
    (field ``resume``) naming what changed. Reads files only: no user code is executed."""
    out = Path(out_dir)
    if not (out / SUMMARY).is_file():
        raise ConfigError("resume", f"nothing to resume in {str(out)!r}: no {SUMMARY}")
    try:
        summary = json.loads((out / SUMMARY).read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise ConfigError("resume", f"cannot read {out / SUMMARY}: {exc}") from None
    change = what_changed(summary, cfg, smoke)
    if change is not None:
        remedy = " or use a new output folder" if "resume with" in change else \
            "; use a new output folder"
        raise ConfigError("resume", f"{str(out)!r} holds a run of different settings: "
                          f"{change}{remedy}")
    return summary
