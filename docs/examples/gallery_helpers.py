"""Helpers of the gallery scripts (not an example): run a bundled example at smoke size and
hand its pictures to the documentation build."""

from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

from hydrofold.run import examples, run

_SHOWN: list[Path] = []
_ROOT = Path(tempfile.mkdtemp(prefix="hydrofold-gallery-"))


def run_example(name: str, **output):
    """Run the bundled example ``name`` at smoke size into a fresh folder; returns the
    :class:`~hydrofold.run.summary.RunSummary`. Raises if the run does not complete."""
    summary = run(examples()[name], _ROOT / name, smoke=True)
    if summary.status != "completed":
        raise RuntimeError(f"{name}: {summary.status}: {summary.message}")
    return summary


def show(*paths) -> None:
    """Put the pictures ``paths`` (PNG or GIF files) on the page, in this order."""
    _SHOWN.extend(Path(p) for p in paths)


def take_shown() -> list[Path]:
    """The pictures shown since the last call (for the documentation's scraper)."""
    out = list(_SHOWN)
    _SHOWN.clear()
    return out


def picture_path(name: str) -> Path:
    """A fresh path for a picture drawn by a gallery script."""
    return _ROOT / "pictures" / name


def scrape(block, block_vars, gallery_conf):
    """sphinx-gallery image scraper (``docs/conf.py``): the pictures handed to :func:`show`
    since the last code block, copied next to the page."""
    from sphinx_gallery.scrapers import figure_rst

    names = []
    for path in take_shown():
        target = Path(next(block_vars["image_path_iterator"])).with_suffix(path.suffix)
        shutil.copyfile(path, target)
        names.append(str(target))
    return figure_rst(names, gallery_conf["src_dir"])
