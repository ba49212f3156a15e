"""User code named by a run file (a ``[materials.R] type = "user"`` module): executed only
when a structure is built from the file, once per process and file content, and said so on
the console.

A run file's Python module is code like any other the user runs: it is executed when a
command needs its energy (``hydrofold run``, ``design``, each worker of a ``sweep``), never by
a command that only reads results (``plot``, ``examples``) or checks a resume's fingerprint
(:mod:`hydrofold.run.fingerprint` hashes the file instead). Every later build in the same
process (a design's evaluations, a sweep's cases on one worker) takes the loaded module, so
its functions, and the JAX kernels compiled from them, are the same objects: nothing is
executed or compiled twice. A module whose file changed is loaded again.
"""

from __future__ import annotations

import hashlib
import importlib.util
import logging
import math
from pathlib import Path
from types import ModuleType
from typing import Any, Callable

from .._jax import jnp
from ..errors import did_you_mean, listing
from .config import RunConfig, UserSection

log = logging.getLogger(__name__)

__all__ = ["LOADED", "user_energy", "user_module"]

#: (resolved path, SHA-256 of the content) -> the executed module, for this process
LOADED: dict[tuple[str, str], ModuleType] = {}
#: the energies already checked at F = I: (module key, function, params) -> value
_CHECKED: dict[tuple, float] = {}


def _first_line(exc: BaseException) -> str:
    text = str(exc).strip().splitlines()
    return text[0] if text else ""


def user_module(cfg: RunConfig, file: Path, field: str) -> tuple[ModuleType, tuple]:
    """The module in ``file`` (``field``: the run-file key naming it, for errors), executed
    on first use in this process (console: ``running user code from FILE``)."""
    try:
        content = file.read_bytes()
    except OSError as exc:
        raise cfg.error(field, f"cannot read {str(file)!r}: {exc.strerror or exc}") from None
    key = (str(file.resolve()), hashlib.sha256(content).hexdigest())
    if key in LOADED:
        return LOADED[key], key
    name = f"hydrofold_user_{hashlib.sha1(key[0].encode()).hexdigest()[:12]}"
    spec = importlib.util.spec_from_file_location(name, file)
    if spec is None or spec.loader is None:
        raise cfg.error(field, f"cannot load {str(file)!r} as a Python module")
    module = importlib.util.module_from_spec(spec)
    log.warning("running user code from %s", file)
    try:
        spec.loader.exec_module(module)
    except Exception as exc:  # noqa: BLE001 (any error in user code is an input error)
        raise cfg.error(field, f"importing {str(file)!r} failed: "
                        f"{type(exc).__name__}: {_first_line(exc)}") from None
    LOADED[key] = module
    return module, key


def user_energy(cfg: RunConfig, region: str, mat: UserSection
                ) -> tuple[Callable[..., Any], Callable[..., Any] | None]:
    """``(energy, admissible)`` of region ``region``'s user material, checked once: the
    functions exist and the energy is finite at F = I, T = 300 K."""
    field = f"materials.{region}"
    file = cfg.base_dir / mat.module
    if not file.is_file():
        raise cfg.error(f"{field}.module", f"no such file: {str(file)!r}")
    module, key = user_module(cfg, file, f"{field}.module")
    functions = [n for n, v in vars(module).items() if callable(v) and not n.startswith("_")]

    def get(k: str, name: str):
        fn = getattr(module, name, None)
        if not callable(fn):
            raise cfg.error(f"{field}.{k}", f"{str(file)!r} has no function {name!r}"
                            f"{did_you_mean(name, functions)}; functions: "
                            f"{listing(functions)}")
        return fn

    energy = get("function", mat.function)
    admissible = get("admissible", mat.admissible) if mat.admissible else None
    params = {k: v if not isinstance(v, list) else v[0] for k, v in mat.params.items()}
    check = (key, mat.function, tuple(sorted(params.items())))
    if check not in _CHECKED:
        # one evaluation at F = I so that a broken energy fails here, not in the solver
        try:
            value = float(energy(jnp.eye(3), 300.0, {k: jnp.asarray(v)
                                                     for k, v in params.items()}))
        except Exception as exc:  # noqa: BLE001
            raise cfg.error(f"{field}.function", f"{mat.function}(F=I, T=300, params) "
                            f"failed: {type(exc).__name__}: {_first_line(exc)}") from None
        if not math.isfinite(value):
            raise cfg.error(f"{field}.function", f"{mat.function}(F=I, T=300, params) = "
                            f"{value}; the energy must be finite at the reference")
        _CHECKED[check] = value
    return energy, admissible
