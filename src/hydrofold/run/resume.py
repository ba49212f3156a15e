"""The resume of a run: ``checkpoint.npz`` (:data:`CHECKPOINT`) holds the summary up to the
last converged step and its :class:`~hydrofold.solvers.ContinuationState`, which is all a run
needs to go on (:func:`write_checkpoint`, :func:`read_resume`); :func:`resumed_summary` is the
summary a resumed run goes on with."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np

from ..errors import ConfigError
from ..io.atomic import atomic_path
from ..solvers import ContinuationState
from .config import RunConfig
from .fingerprint import check_resume

__all__ = ["CHECKPOINT", "read_resume", "resumed_summary", "write_checkpoint"]

CHECKPOINT = "checkpoint.npz"


def write_checkpoint(out: Path, summary: dict[str, Any], state: ContinuationState) -> None:
    """``checkpoint.npz`` in ``out``: the continuation state after the last converged step and
    the summary up to it, written atomically (a kill leaves the previous one)."""
    with atomic_path(out / CHECKPOINT) as tmp, open(tmp, "wb") as f:
        np.savez(f, summary_json=json.dumps(summary), **state.to_arrays())


def read_resume(out: Path, cfg: RunConfig, n_free: int, smoke: bool
                ) -> tuple[dict, ContinuationState | None]:
    """(summary, continuation state) of the run in ``out``; the state is None when nothing
    converged yet (start over) or the run has completed."""
    summary = check_resume(out, cfg, smoke)
    if summary.get("status") == "completed" or not (out / CHECKPOINT).is_file():
        return summary, None
    with np.load(out / CHECKPOINT, allow_pickle=False) as ck:
        arrays = {k: ck[k] for k in ck.files}
    summary = json.loads(str(arrays.pop("summary_json")))
    state = ContinuationState.from_arrays(arrays)
    if state.x.shape != (n_free,):
        raise ConfigError("resume", f"the checkpoint in {str(out)!r} does not fit the model")
    return summary, state


def resumed_summary(summary: dict[str, Any], cfg: RunConfig) -> dict[str, Any]:
    """The summary of a run in a folder as its resume goes on with it: counted as resumed once
    more, with the run file's configuration and overrides of now."""
    summary["resumed"] = int(summary.get("resumed", 0)) + 1
    summary["config"] = cfg.model_dump(mode="json", exclude_unset=True)
    summary["overrides"] = cfg.overrides
    return summary
