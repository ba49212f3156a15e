"""``hydrofold info``: versions, the linear solver "auto" picks, which optional packages are
available and, with ``--devices``, the JAX backend and devices.

Without ``--devices`` nothing heavy is imported: the versions come from the installed packages'
metadata and PARDISO's availability from whether the mkl package is installed, so the answer
takes a fraction of a second. ``--devices`` imports JAX (and loads MKL) to ask them (a few
seconds).
"""

from __future__ import annotations

import argparse
import importlib
import importlib.util
import json
import platform
import sys
from importlib.metadata import PackageNotFoundError, version

from .. import __version__
from .. import solvers  # a lazy package: MKL is loaded by --devices only
from . import COMMANDS


def register(subparsers) -> argparse.ArgumentParser:
    """Add the ``info`` subcommand (``func=run``)."""
    p = subparsers.add_parser("info", help=COMMANDS["info"],
                              description="Print the hydrofold, Python, JAX and numba "
                                          "versions, the linear solver that 'auto' resolves "
                                          "to and optional packages; --devices also asks "
                                          "JAX for its backend and devices (imports JAX: a "
                                          "few seconds).")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.add_argument("--devices", action="store_true",
                   help="import JAX and load MKL: the JAX backend and devices, float64, and "
                        "whether PARDISO loads (a few seconds)")
    p.set_defaults(func=run)
    return p


def _version(module: str) -> str | None:
    try:
        return version(module)
    except PackageNotFoundError:
        return None


def collect(devices: bool = False) -> dict:
    """The facts printed by ``hydrofold info``; ``devices``: ask JAX and MKL themselves
    (the JAX entries are None otherwise, and PARDISO counts as available when the mkl
    package is installed)."""
    facts = {"hydrofold": __version__, "python": platform.python_version(),
             "platform": platform.platform(), "jax": _version("jax"),
             "jax_backend": None, "jax_devices": None, "jax_x64": None,
             "linear_solver_auto": "pardiso" if _version("mkl") else "superlu",
             "numba": _version("numba"), "numpy": _version("numpy"), "scipy": _version("scipy"),
             "meshio": _version("meshio"), "ipctk": _version("ipctk"),
             "pyvista": importlib.util.find_spec("pyvista") is not None,
             "pyamg": importlib.util.find_spec("pyamg") is not None}
    if devices:
        # JAX configured as hydrofold uses it, imported by name only when asked for
        jax = importlib.import_module("hydrofold._jax").jax
        facts.update(jax_backend=jax.default_backend(),
                     jax_devices=[str(d) for d in jax.devices()],
                     jax_x64=bool(jax.config.read("jax_enable_x64")),
                     linear_solver_auto="pardiso" if solvers.pardiso_available()
                     else "superlu")
    return facts


def run(args) -> int:
    facts = collect(args.devices)
    if args.json:
        print(json.dumps(facts))
        return 0
    yes = {True: "available", False: "not installed"}
    if facts["jax_backend"] is None:
        jax = f"{facts['jax']} (backend and devices: hydrofold info --devices)"
        devices = []
    else:
        jax = (f"{facts['jax']}, backend {facts['jax_backend']}, float64 "
               f"{'on' if facts['jax_x64'] else 'off'}")
        devices = [("JAX devices", ", ".join(facts["jax_devices"]))]
    rows = [("hydrofold", facts["hydrofold"]), ("Python", f"{facts['python']} "
                                                          f"({sys.executable})"),
            ("platform", facts["platform"]), ("JAX", jax), *devices,
            ("linear solver", f"auto -> {facts['linear_solver_auto']}"),
            ("numba", facts["numba"] or "not installed"),
            ("pyvista", yes[facts["pyvista"]]), ("pyamg", yes[facts["pyamg"]])]
    width = max(len(k) for k, _ in rows)
    for key, value in rows:
        print(f"{key:<{width}}  {value}")
    return 0
