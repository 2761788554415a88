"""Sphinx configuration of the oc_mod documentation site.

Build it from the repository root (warnings are errors, every notebook is executed):

    python -m sphinx -W --keep-going -c docs -b html . docs/_build/html

The source folder is the repository root so that ``derivations/`` and ``notebooks/`` are
read where they are committed; ``include_patterns`` keeps everything else out.
"""

from __future__ import annotations

import os

import oc_mod

project = "oc_mod"
author = "the oc_mod authors"
release = version = oc_mod.__version__
copyright = "2026, the oc_mod authors"

extensions = [
    "myst_nb",  # Markdown (MyST) and notebooks, executed at build time
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",  # the API pages' tables of public names
    "sphinx.ext.napoleon",  # numpydoc-style docstrings
    "sphinx.ext.mathjax",
    "sphinx.ext.viewcode",
]

root_doc = "docs/index"
include_patterns = ["docs/*.md", "docs/*.rst", "docs/figures/*", "derivations/*.md",
                    "notebooks/*.ipynb"]
exclude_patterns = ["docs/_build", "**/.ipynb_checkpoints", "jupyter_execute"]

myst_enable_extensions = ["dollarmath", "amsmath", "colon_fence"]
# Markdown that a notebook cell outputs (IPython.display.Markdown: the comparison tables) is
# parsed as MyST, which has tables; myst-nb's default, CommonMark, has none and printed them
# as a paragraph of '|' text
nb_render_markdown_format = "myst"
myst_heading_anchors = 3

# every notebook runs at build time; an error in a cell fails the build
nb_execution_mode = os.environ.get("OC_MOD_DOCS_EXECUTE", "force")
nb_execution_raise_on_error = True
nb_execution_timeout = 900
nb_execution_in_temp = True
os.environ.setdefault("MPLBACKEND", "Agg")


def _kernel_profile() -> str:
    """An IPython profile of the build's own for the notebooks' kernels: their start-up
    notice (the TCP transport warning, once per notebook) is not the build's to print, and
    the user's profile (start-up files, history) stays out of the build."""
    import pathlib
    import tempfile

    root = pathlib.Path(tempfile.mkdtemp(prefix="oc-mod-docs-ipython-"))
    (root / "profile_default").mkdir()
    (root / "profile_default" / "ipython_kernel_config.py").write_text(
        'c.IPKernelApp.log_level = "ERROR"\n')
    return str(root)


os.environ["IPYTHONDIR"] = _kernel_profile()

autodoc_default_options = {"members": True, "undoc-members": False, "show-inheritance": False}
autodoc_member_order = "bysource"
autodoc_typehints = "description"
autosummary_generate = False  # the tables link to the objects on each area's page
napoleon_google_docstring = False
napoleon_numpy_docstring = True
napoleon_use_rtype = False
napoleon_use_ivar = True  # dataclass attributes once, as fields of their class
# a type such as "shape (n, p)" names n and p, which several classes have as attributes:
# Sphinx warns that the (unintended) cross-reference is ambiguous
suppress_warnings = ["ref.python"]

# the theme of NumPy, SciPy and python-control's sites
html_theme = "pydata_sphinx_theme"
html_title = f"oc_mod {release}"
html_theme_options = {"navigation_with_keys": False, "show_toc_level": 2,
                      "secondary_sidebar_items": ["page-toc"],
                      # the six sections in the header; each one's pages in the left sidebar
                      "header_links_before_dropdown": 6}
# the left sidebar: the section's pages (getting started, user guide, results, examples)
html_sidebars = {"**": ["sidebar-nav-bs"]}
html_static_path: list[str] = []


def _root_index(app: object, exception: Exception | None) -> None:
    """An ``index.html`` at the build's root that opens the front page (the source folder
    is the repository, so Sphinx writes the front page to ``docs/index.html``)."""
    import pathlib

    if exception is None and getattr(app, "builder", None) is not None \
            and app.builder.format == "html":  # type: ignore[attr-defined]
        out = pathlib.Path(app.outdir)  # type: ignore[attr-defined]
        (out / "index.html").write_text(
            '<!DOCTYPE html><html><head><meta charset="utf-8">'
            '<meta http-equiv="refresh" content="0; url=docs/index.html">'
            '<title>oc_mod</title></head><body><a href="docs/index.html">oc_mod</a>'
            "</body></html>\n", encoding="utf-8")


def setup(app: object) -> None:
    """Connect the root index to the end of the build."""
    app.connect("build-finished", _root_index)  # type: ignore[attr-defined]
