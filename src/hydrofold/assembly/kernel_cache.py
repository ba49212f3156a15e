"""Whether numba's on-disk cache already holds hydrofold's kernels (the first run compiles
them, about half a minute on 2 cores; later runs load them in about a second).

numba writes an index file (``*.nbi``) per compiled kernel next to :mod:`.cpu` (in its
``__pycache__``, or under ``NUMBA_CACHE_DIR``); hydrofold writes a marker there after a run
whose kernels compiled, stamped with the numba and Python versions and the size and time of
``cpu.py`` (numba recompiles when any of them changes, so the marker goes stale with it).
"""

from __future__ import annotations

import hashlib
import sys
from pathlib import Path

import numba

from . import cpu

__all__ = ["kernels_cached", "mark_kernels_cached"]


def _cache_dir() -> Path:
    configured = getattr(numba.config, "CACHE_DIR", "") or ""
    source = Path(cpu.__file__)
    if configured:
        # numba mirrors the package path under the configured folder
        return Path(configured) / source.parent.relative_to(source.anchor)
    return source.parent / "__pycache__"


def _marker() -> Path:
    source = Path(cpu.__file__)
    stat = source.stat()
    stamp = f"{numba.__version__} {sys.version_info[:2]} {stat.st_size} {stat.st_mtime_ns}"
    digest = hashlib.sha1(stamp.encode()).hexdigest()[:12]
    return _cache_dir() / f"hydrofold-kernels-{digest}.ok"


def kernels_cached() -> bool:
    """True when the kernels were compiled into the cache by this installation already."""
    try:
        return _marker().is_file() and any(_cache_dir().glob("cpu.*.nbi"))
    except OSError:
        return False


def mark_kernels_cached() -> None:
    """Record that the kernels are in the cache (after a run that used them); a folder that
    cannot be written (numba's cache is then not there either) is left alone."""
    try:
        if any(_cache_dir().glob("cpu.*.nbi")):
            _marker().touch()
    except OSError:
        pass
