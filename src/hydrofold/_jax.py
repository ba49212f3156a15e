"""The one place where hydrofold configures JAX.

hydrofold computes in float64 throughout (finite-element Newton solves need it). Importing this
module enables JAX's 64-bit mode; every hydrofold module that uses JAX imports ``jax`` and
``jnp`` from here, so the setting is made exactly once and before any array is created.
"""

from __future__ import annotations

import jax

jax.config.update("jax_enable_x64", True)

import jax.numpy as jnp  # noqa: E402

__all__ = ["jax", "jnp"]
