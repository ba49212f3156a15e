"""A gel from a run file without its structure: ``hydrofold swell --gel RUN.toml[:REGION]``
and ``hydrofold calibrate --gel`` read the ``[materials.REGION]`` table (law, Nv, lambda0,
T_ref, mu) of a run file, e.g. the one ``hydrofold calibrate`` writes."""

from __future__ import annotations

import tomllib
from pathlib import Path

from ..errors import ConfigError
from ..materials.gel import PNIPAMGel
from .config import GelSection, config_from_dict, load_config
from .gel_law import gel_law_overrides

__all__ = ["gel_from_run_file"]


def gel_from_run_file(spec: str, field: str = "--gel") -> PNIPAMGel:
    """The gel of ``spec`` = ``FILE`` or ``FILE:REGION`` (default region: the file's first
    ``type = "gel"`` table). A file that is not a full run file (no ``[structure]`` or
    ``[mesh]``) is fine: only its ``[materials]`` are read."""
    path, _, region = str(spec).partition(":")
    if region and not Path(path).is_file() and Path(spec).is_file():
        path, region = spec, ""
    file = Path(path)
    if not file.is_file():
        raise ConfigError(field, f"no such file: {path!r}")
    cfg = _config(file)
    gels = [r for r, m in cfg.materials.items() if isinstance(m, GelSection)]
    if not gels:
        raise ConfigError(field, f"{path!r} has no [materials.R] table with type = 'gel'")
    region = region or gels[0]
    if region not in gels:
        raise ConfigError(field, f"{path!r}: no gel table [materials.{region}]; gel tables: "
                          + ", ".join(gels))
    sec = cfg.materials[region]
    overrides = {k: v for k, v in sec.model_dump(exclude_unset=True).items()
                 if k != "type" and v is not None}
    try:
        return PNIPAMGel.pnipam(name=region, **gel_law_overrides(cfg, region, overrides))
    except ConfigError as exc:
        where = exc.field if exc.field.startswith("materials.") else f"materials.{exc.field}"
        raise cfg.error(where, exc.message) from None


def _config(file: Path):
    """The run file, validated; a file of ``[materials]`` (and ``[units]``) tables only gets a
    stand-in ``[structure]`` (and ``[units]``) so that the usual checks apply to its tables."""
    try:
        data = tomllib.loads(file.read_text())
    except (OSError, UnicodeDecodeError, tomllib.TOMLDecodeError):
        return load_config(file)  # it reports the problem on one line
    if "structure" not in data and "mesh" not in data:
        data["structure"] = {"builder": "heart"}
        # lengths and times only matter to a diffusivity with a unit, which a gel's swelling
        # does not use: metres and seconds stand in when the file sets none
        data.setdefault("units", {"length": "1 m", "time": "1 s"})
    return config_from_dict(data, source=str(file), base_dir=file.parent)
