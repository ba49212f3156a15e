"""Sphinx configuration of the hydrofold documentation.

Why Sphinx: the API reference comes from the docstrings (autodoc, numpy style through
napoleon), the existing markdown pages are read as they are (myst-parser), and sphinx-gallery
runs the bundled examples as scripts, so a broken example fails the build (``-W``). Build:
``pip install -e ".[docs]" && sphinx-build -W docs docs/_build/html``.
"""

from __future__ import annotations

import os
import re
import sys
from pathlib import Path

os.environ.setdefault("MPLBACKEND", "Agg")
os.environ.setdefault("VTK_DEFAULT_OPENGL_WINDOW", "vtkEGLRenderWindow")
HERE = Path(__file__).parent
sys.path.insert(0, str(HERE / "examples"))  # gallery_helpers, for the picture scraper

import hydrofold  # noqa: E402

project = "hydrofold"
author = "the hydrofold developers"
copyright = "2026, the hydrofold developers"
release = version = hydrofold.__version__

extensions = ["myst_parser", "sphinx.ext.autodoc", "sphinx.ext.mathjax",
              "sphinx_gallery.gen_gallery"]
source_suffix = {".rst": "restructuredtext", ".md": "markdown"}
exclude_patterns = ["_build", "examples/README.rst", "auto_examples/*.ipynb", "auto_examples/*.py",
                    "auto_examples/*.zip", "auto_examples/*.json", "auto_examples/*.md5",
                    "auto_examples/*.pickle"]
myst_heading_anchors = 3
myst_enable_extensions = ["dollarmath"]
suppress_warnings = ["myst.xref_missing"]  # GitHub-style anchors of headings in other pages

autodoc_default_options = {"members": True, "imported-members": True,
                           "undoc-members": False, "show-inheritance": False}
autodoc_member_order = "bysource"
autodoc_typehints = "none"  # the docstrings state types, units and shapes

html_theme = "furo"
html_title = f"hydrofold {release}"
html_static_path: list[str] = []


_ITEM = re.compile(r"^([A-Za-z_*][\w*]*(?:\s*,\s*[A-Za-z_*][\w*]*)*) : (.*)$")
_SECTIONS = ("Parameters", "Returns", "Attributes", "Raises", "Yields", "Notes", "Examples")


def _name_lists(app, what, name, obj, options, lines):
    """hydrofold's docstrings list inputs, outputs and fields as ``name : text`` lines
    (continued by indented lines), under a numpy-style header (``Parameters`` over a dashed
    line) or not; the text is a description, not a type (so napoleon does not fit). Make each
    header a rubric and each item a bullet ``name: text``, so that docutils reads a list."""
    out, inside = [], False
    for k, line in enumerate(lines):
        nxt = lines[k + 1] if k + 1 < len(lines) else ""
        if line.strip() in _SECTIONS and set(nxt.strip()) == {"-"}:
            out += ["", f".. rubric:: {line.strip()}", ""]
            inside = False
            continue
        if set(line.strip()) == {"-"} and k and lines[k - 1].strip() in _SECTIONS:
            continue
        match = _ITEM.match(line)
        if match:
            if not inside and out and out[-1].strip():
                out.append("")
            out.append(f"* ``{match.group(1)}``: {match.group(2)}")
            inside = True
        elif inside and line.startswith(" ") and line.strip():
            out.append("  " + line.strip())
        else:
            if inside and line.strip():
                out.append("")
            inside = False
            out.append(line)
    lines[:] = out


def setup(app):
    app.connect("autodoc-process-docstring", _name_lists)


sphinx_gallery_conf = {
    "examples_dirs": "examples",
    "gallery_dirs": "auto_examples",
    "filename_pattern": r"/plot_",
    "ignore_pattern": r"gallery_helpers\.py",
    "image_scrapers": ("gallery_helpers.scrape",),
    "download_all_examples": False,
    "abort_on_example_error": True,
    "only_warn_on_example_error": False,
    "remove_config_comments": True,
    "within_subsection_order": "FileNameSortKey",
    "show_memory": False,
    "plot_gallery": "True",
}
