"""Atomic file writes: a reader (or a crash) never sees a half-written file.

Every writer here puts the data into a temporary file in the *same directory* as the target
(so that the final rename never crosses a file system), flushes and fsyncs it, and then renames
it over the target with :func:`os.replace`, which is atomic on POSIX and Windows. Afterwards
the directory is fsynced so that the rename itself survives a power loss. A process killed at
any moment leaves either the old file or the new one, plus at worst a stray temporary file
named ``.<name>.<random>.tmp`` (see :func:`stray_temporaries`).
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import tempfile
from pathlib import Path
from typing import Any, Iterator

import numpy as np

__all__ = ["atomic_path", "stray_temporaries", "to_jsonable", "write_bytes_atomic",
           "write_json_atomic", "write_text_atomic"]

_TMP_SUFFIX = ".tmp"


def _fsync_directory(directory: Path) -> None:
    # directories cannot be opened for fsync on every platform (Windows); best effort there
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[Path]:
    """Context manager yielding a temporary path next to ``path``; write the file there.

    On normal exit the temporary file is fsynced and renamed to ``path``; if the block raises,
    the temporary file is removed and ``path`` is left untouched. Use it for libraries that
    write to a file name themselves (h5py, meshio)::

        with atomic_path("out/result.vtu") as tmp:
            meshio.write(tmp, mesh, file_format="vtu")
    """
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp_name = tempfile.mkstemp(prefix=f".{target.name}.", suffix=_TMP_SUFFIX,
                                    dir=target.parent)
    os.close(fd)
    tmp = Path(tmp_name)
    try:
        yield tmp
        with open(tmp, "rb+") as f:
            os.fsync(f.fileno())
        os.chmod(tmp, 0o644)  # mkstemp makes 0600; results are meant to be shared
        os.replace(tmp, target)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            tmp.unlink()
        raise
    _fsync_directory(target.parent)


def write_bytes_atomic(path: str | os.PathLike, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically; returns the path."""
    with atomic_path(path) as tmp:
        with open(tmp, "wb") as f:
            f.write(data)
    return Path(path)


def write_text_atomic(path: str | os.PathLike, text: str, encoding: str = "utf-8") -> Path:
    """Write ``text`` to ``path`` atomically; returns the path."""
    return write_bytes_atomic(path, text.encode(encoding))


def to_jsonable(obj: Any) -> Any:
    """``obj`` with numpy scalars and arrays, paths, tuples and sets turned into plain JSON
    types. Non-finite floats (NaN, inf) become ``None`` (strict JSON has no NaN)."""
    if isinstance(obj, dict):
        return {str(k): to_jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple, set, frozenset)):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return to_jsonable(obj.tolist())
    if isinstance(obj, (np.bool_, bool)):
        return bool(obj)
    if isinstance(obj, (np.integer, int)):
        return int(obj)
    if isinstance(obj, (np.floating, float)):
        value = float(obj)
        return value if math.isfinite(value) else None
    if isinstance(obj, os.PathLike):
        return os.fspath(obj)
    return obj


def write_json_atomic(path: str | os.PathLike, obj: Any, indent: int = 2) -> Path:
    """Write ``obj`` as strict JSON (see :func:`to_jsonable`) to ``path`` atomically."""
    text = json.dumps(to_jsonable(obj), indent=indent, allow_nan=False, sort_keys=False)
    return write_text_atomic(path, text + "\n")


def stray_temporaries(directory: str | os.PathLike, name: str) -> list[Path]:
    """Temporary files left in ``directory`` by an interrupted atomic write of file ``name``."""
    directory = Path(directory)
    if not directory.is_dir():
        return []
    return sorted(directory.glob(f".{name}.*{_TMP_SUFFIX}"))
