"""The subcommands of ``hydrofold``: one module each, defining ``register(subparsers)``.

:data:`COMMANDS` names them with their one-line help, so that ``hydrofold --help`` lists them
without importing any; the command line imports only the module of the command it runs
(:func:`hydrofold.cli.build_parser`), and that module imports the solvers only when they are
needed (after the input is checked). ``tests/test_startup.py`` checks the table against the
modules.
"""

#: command name (= its module) -> its one-line help
COMMANDS: dict[str, str] = {
    "calibrate": "fit the gel to measurements: swelling curves, transients, shapes",
    "demo": "run the 'heart' example",
    "design": "inverse design: optimise a run file's [design] by adjoint gradients",
    "examples": "list the bundled examples (or copy them)",
    "info": "versions, JAX devices, linear solver",
    "plot": "redraw a finished run (another field, another step) without recomputing",
    "run": "run a TOML run file or a bundled example",
    "sweep": "run a design sweep ([sweep] table) on Dask",
    "swell": "free-swelling equilibria of the PNIPAM gel",
    "timoshenko": "Timoshenko bilayer curvature; gel bilayer chart (FE vs formula)",
}
