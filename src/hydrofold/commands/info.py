"""``hydrofold info``: versions, the JAX backend and devices, the linear solver "auto" picks,
and which optional packages are available."""

from __future__ import annotations

import argparse
import importlib.util
import json
import platform
import sys
from importlib.metadata import PackageNotFoundError, version

from .. import __version__
from .._jax import jax
from ..solvers import pardiso_available


def register(subparsers) -> argparse.ArgumentParser:
    """Add the ``info`` subcommand (``func=run``)."""
    p = subparsers.add_parser("info", help="versions, JAX devices, linear solver",
                              description="Print the hydrofold, Python, JAX (backend, "
                                          "devices), numba versions, the linear solver that "
                                          "'auto' resolves to and optional packages.")
    p.add_argument("--json", action="store_true", help="print one JSON object")
    p.set_defaults(func=run)
    return p


def _version(module: str) -> str | None:
    try:
        return version(module)
    except PackageNotFoundError:
        return None


def collect() -> dict:
    """The facts printed by ``hydrofold info``."""
    devices = [str(d) for d in jax.devices()]
    return {"hydrofold": __version__, "python": platform.python_version(),
            "platform": platform.platform(), "jax": jax.__version__,
            "jax_backend": jax.default_backend(), "jax_devices": devices,
            "jax_x64": bool(jax.config.read("jax_enable_x64")),
            "linear_solver_auto": "pardiso" if pardiso_available() else "superlu",
            "numba": _version("numba"), "numpy": _version("numpy"), "scipy": _version("scipy"),
            "meshio": _version("meshio"), "ipctk": _version("ipctk"),
            "pyvista": importlib.util.find_spec("pyvista") is not None,
            "pyamg": importlib.util.find_spec("pyamg") is not None}


def run(args) -> int:
    facts = collect()
    if args.json:
        print(json.dumps(facts))
        return 0
    yes = {True: "available", False: "not installed"}
    rows = [("hydrofold", facts["hydrofold"]), ("Python", f"{facts['python']} "
                                                          f"({sys.executable})"),
            ("platform", facts["platform"]),
            ("JAX", f"{facts['jax']}, backend {facts['jax_backend']}, float64 "
                    f"{'on' if facts['jax_x64'] else 'off'}"),
            ("JAX devices", ", ".join(facts["jax_devices"])),
            ("linear solver", f"auto -> {facts['linear_solver_auto']}"),
            ("numba", facts["numba"] or "not installed"),
            ("pyvista", yes[facts["pyvista"]]), ("pyamg", yes[facts["pyamg"]])]
    width = max(len(k) for k, _ in rows)
    for key, value in rows:
        print(f"{key:<{width}}  {value}")
    return 0
