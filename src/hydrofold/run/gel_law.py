"""The mixing law of a run file's gel (``[materials.R] chi = ...``, ``docs/gel.md``, "Chi
laws"): a user's ``chi(T, phi, params)`` loaded from its Python file when the structure is
built (once per process, like a user energy: :mod:`hydrofold.run.usercode`),
and the keys of the table routed to :meth:`hydrofold.materials.gel.PNIPAMGel.pnipam`.

A user law::

    [materials.gel]
    type = "gel"
    chi = "user"
    chi_module = "my_chi.py"          # relative to the run file
    chi_function = "chi"              # chi(T, phi, params), written with jax.numpy
    chi_params = {c0 = -0.2, c1 = 0.002}
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

from ..errors import ConfigError, did_you_mean, listing
from ..materials.chi_laws import user_chi_law
from .config import GelSection, RunConfig, check_user_chi
from .usercode import user_module

__all__ = ["gel_law_overrides", "load_user_chi"]

_USER_KEYS = ("chi_module", "chi_function", "chi_params")


def load_user_chi(cfg: RunConfig, region: str, section: GelSection) -> Any:
    """The :class:`~hydrofold.materials.chi_laws.ChiLaw` of a gel table with ``chi = "user"``
    (``cfg`` the run file being built, for its folder and its one-line errors): its module
    executed once per process and content (:func:`hydrofold.run.usercode.user_module`)."""
    check_user_chi(cfg, region, section)
    field = f"materials.{region}"
    file = Path(cfg.base_dir) / section.chi_module
    module, _ = user_module(cfg, file, f"{field}.chi_module")
    fn = getattr(module, section.chi_function, None)
    if not callable(fn):
        functions = sorted(n for n, v in vars(module).items()
                           if callable(v) and not n.startswith("_"))
        raise cfg.error(f"{field}.chi_function", f"{str(file)!r} has no function "
                        f"{section.chi_function!r}{did_you_mean(section.chi_function, functions)}"
                        f"; functions: {listing(functions)}")
    try:
        return user_chi_law(fn, section.chi_params or {}, f"user:{section.chi_function}",
                            (str(file.resolve()), section.chi_function))
    except ConfigError as exc:
        raise cfg.error(f"{field}.{exc.field}", exc.message) from None


def gel_law_overrides(cfg: RunConfig, region: str, overrides: dict[str, Any]
                      ) -> dict[str, Any]:
    """The keyword arguments of ``PNIPAMGel.pnipam`` for a gel table's keys: the loaded user
    law in place of its module, function and parameters."""
    out = dict(overrides)
    user = {k: out.pop(k) for k in _USER_KEYS if k in out}
    if out.get("chi") == "user":
        out["chi"] = load_user_chi(cfg, region, cfg.materials[region])
        out["chi_parameters"] = dict(user.get("chi_params") or {})
    elif user:
        key = next(iter(user))
        raise ConfigError(f"materials.{region}.{key}", "only with chi = 'user'")
    return out


def gel_table(material) -> dict[str, Any]:
    """A ``[materials.R]`` table that builds the gel ``material`` (a
    :class:`~hydrofold.materials.gel.PNIPAMGel`) with its chi law: what ``best.toml`` and
    ``hydrofold calibrate`` write."""
    out: dict[str, Any] = {"type": "gel"}
    law = material.chi
    for key in ("nv", "lambda0"):
        out[key] = float(getattr(material, key))
    if law.name != "cai-suo":
        out["chi"] = "user" if law.source is not None else law.name
    if law.source is not None:
        out["chi_module"], out["chi_function"] = law.source
        out["chi_params"] = dict(material.chi_values)
    else:
        out.update(material.chi_values)
    for key in ("reference_temperature", "density", "diffusivity"):
        out[key] = float(getattr(material, key))
    out["entropic_factor"] = bool(material.entropic_factor)
    if material.mu is not None:
        out["mu"] = float(material.mu)
    return out
