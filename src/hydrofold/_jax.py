"""The one place where hydrofold configures JAX.

hydrofold computes in float64 throughout (finite-element Newton solves need it). Importing this
module enables JAX's 64-bit mode; every hydrofold module that uses JAX imports ``jax`` and
``jnp`` from here, so the setting is made exactly once and before any array is created.

Compiled kernels are kept in a persistent cache (``~/.cache/hydrofold/jax``, or the folder in
``HYDROFOLD_JAX_CACHE``; ``HYDROFOLD_JAX_CACHE=0`` turns it off), so a second run of the same
model loads its kernels instead of compiling them. A cache folder the user configured for JAX
is left alone.
"""

from __future__ import annotations

import os

import jax

jax.config.update("jax_enable_x64", True)

_cache = os.environ.get("HYDROFOLD_JAX_CACHE",
                        os.path.join(os.path.expanduser("~"), ".cache", "hydrofold", "jax"))
if _cache and _cache != "0" and not jax.config.jax_compilation_cache_dir:
    jax.config.update("jax_compilation_cache_dir", _cache)
    jax.config.update("jax_persistent_cache_min_compile_time_secs", 0.1)

import jax.numpy as jnp  # noqa: E402

__all__ = ["jax", "jnp"]
