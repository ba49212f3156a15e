"""The bundled example run files (package data ``hydrofold/examples/*.toml``).

:func:`examples` lists them by name, :func:`example_description` reads a file's one-line
description (its first comment line), :func:`resolve_run_file` turns what a user typed (a path
or an example name) into a run file, and :func:`copy_examples` writes editable copies.
"""

from __future__ import annotations

import shutil
from importlib import resources
from pathlib import Path

from ..errors import ConfigError, did_you_mean, listing

__all__ = ["copy_examples", "example_description", "examples", "resolve_run_file"]


def examples() -> dict[str, Path]:
    """Example name -> bundled run file, sorted by name."""
    folder = resources.files("hydrofold") / "examples"
    found = {}
    for item in folder.iterdir():
        if item.name.endswith(".toml"):
            found[item.name[:-5]] = Path(str(item))
    return dict(sorted(found.items()))


def example_description(path: str | Path) -> str:
    """The first comment line of a run file, without the ``#`` (its one-line description)."""
    try:
        lines = Path(path).read_text(encoding="utf-8").splitlines()
    except OSError:
        return ""
    for line in lines:
        text = line.strip()
        if text.startswith("#"):
            text = text.lstrip("#").strip()
            if text:
                return text
        elif text:
            break
    return ""


def resolve_run_file(name: str | Path) -> Path:
    """The run file a user named: ``name`` if it is an existing file, else the bundled
    example of that name (a folder of that name does not shadow an example)."""
    path = Path(name)
    if path.is_file():
        return path
    known = examples()
    if str(name) in known:
        return known[str(name)]
    if path.exists():
        raise ConfigError("run_file", f"{str(name)!r} is not a file")
    if path.suffix == ".toml" or len(path.parts) > 1:
        raise ConfigError("run_file", f"no such file: {str(name)!r}")
    raise ConfigError("run_file", f"{str(name)!r} is neither a file nor an example"
                      f"{did_you_mean(name, known)}; examples: {listing(known)}")


def copy_examples(folder: str | Path, names: list[str] | None = None) -> list[Path]:
    """Write editable copies of the bundled run files ``names`` (default: all) into
    ``folder`` (created); an existing file is not overwritten. Returns the files written."""
    known = examples()
    for name in names or ():
        if name not in known:
            raise ConfigError("examples", f"no example {name!r}{did_you_mean(name, known)}; "
                              f"examples: {listing(known)}")
    out = Path(folder)
    if out.exists() and not out.is_dir():
        raise ConfigError("copy", f"{str(out)!r} exists and is not a folder")
    chosen = names or list(known)
    for name in chosen:  # all checked before any is written
        if (out / known[name].name).exists():
            raise ConfigError("copy", f"{str(out / known[name].name)!r} exists; remove it or "
                              "copy elsewhere")
    out.mkdir(parents=True, exist_ok=True)
    written = []
    for name in chosen:
        target = out / known[name].name
        shutil.copyfile(known[name], target)
        written.append(target)
    return written
