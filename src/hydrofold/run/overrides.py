"""Overrides of run-file keys: ``hydrofold run FILE --set structure.E_ends=0.1``.

An override is a dotted key (``schedule.stop``, ``materials.centre.E``, with array indices
``constraints[0].region`` or ``schedule.outputs[1]``) and a value, written as TOML
(``0.1``, ``[296, 290]``, ``true``, ``"10 degC"``; text that is not TOML is a string, so
``schedule.stop=10 degC`` and ``structure.clamp=left`` need no quotes). Overrides are applied
to the parsed file before it is validated, so a value is checked exactly as if it had been
written in the file; an error that concerns an overridden key says so.
"""

from __future__ import annotations

import copy
import re
import tomllib
from collections.abc import Mapping
from typing import Any

from ..errors import ConfigError

__all__ = ["apply_overrides", "changed_keys", "override_of", "parse_override", "split_key"]

_SEGMENT = re.compile(r"^([A-Za-z0-9_\-]+)((?:\[\d+\])*)$")


def split_key(key: str, field: str = "overrides") -> list[str | int]:
    """``"constraints[0].region"`` -> ``["constraints", 0, "region"]``; raises ConfigError."""
    out: list[str | int] = []
    for part in str(key).split("."):
        m = _SEGMENT.match(part)
        if not m:
            raise ConfigError(field, f"{key!r} is not a run-file key (dotted names with "
                              "optional [index], e.g. structure.E_ends or schedule.outputs[0])")
        out.append(m.group(1))
        out.extend(int(i) for i in re.findall(r"\[(\d+)\]", m.group(2)))
    return out


def parse_override(text: str, field: str = "overrides") -> tuple[str, Any]:
    """``"KEY=VALUE"`` -> ``(KEY, value)``: VALUE read as TOML, else kept as a string."""
    key, sep, raw = str(text).partition("=")
    key, raw = key.strip(), raw.strip()
    if not sep or not key:
        raise ConfigError(field, f"{text!r} is not KEY=VALUE (e.g. structure.E_ends=0.1)")
    split_key(key, field)
    try:
        value = tomllib.loads(f"v = {raw}")["v"]
    except tomllib.TOMLDecodeError:
        value = raw
    return key, value


def apply_overrides(data: Mapping[str, Any], overrides: Mapping[str, Any],
                    field: str = "overrides") -> dict[str, Any]:
    """A deep copy of the run-file dict ``data`` with each override set (missing tables are
    created; array indices must exist). Raises ConfigError naming the key."""
    out = copy.deepcopy(dict(data))
    for key, value in overrides.items():
        path = split_key(key, field)
        node: Any = out
        for i, step in enumerate(path):
            last = i == len(path) - 1
            here = ".".join(str(p) for p in path[:i]) or "(top level)"
            if isinstance(step, int):
                if not isinstance(node, list):
                    raise ConfigError(key, f"{here} is not an array")
                if not 0 <= step < len(node):
                    raise ConfigError(key, f"index {step} is outside {here}, which has "
                                      f"{len(node)} entries")
            elif not isinstance(node, dict):
                raise ConfigError(key, f"{here} is not a table")
            if last:
                node[step] = copy.deepcopy(value)
            else:
                nxt = path[i + 1]
                if isinstance(step, str) and step not in node:
                    node[step] = [] if isinstance(nxt, int) else {}
                node = node[step]
    return out


def override_of(field: str, keys) -> str | None:
    """The override key that ``field`` (a dotted error location) falls under or contains, or
    that sits in the same table two levels down (``materials.centre.type`` is missing where
    ``materials.centre.E`` made the table)."""
    f = str(field)
    parent = f.rpartition(".")[0]
    keys = [str(k) for k in keys]
    # the key itself, or one above or below it, before a sibling in the same table
    for k in sorted(keys, key=len, reverse=True):
        if f == k or f.startswith((k + ".", k + "[")) or k.startswith((f + ".", f + "[")):
            return k
    for k in keys:
        if parent.count(".") >= 1 and k.startswith(parent + "."):
            return k
    return None


def changed_keys(before: Mapping[str, Any], now: Mapping[str, Any]) -> list[str]:
    """The keys whose override differs between two override sets (given in one, not the
    other, or with another value), sorted."""
    keys = set(before) | set(now)
    return sorted(k for k in keys if k not in before or k not in now or before[k] != now[k])
