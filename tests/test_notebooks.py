"""The notebooks: each is executed when the documentation site is built
(``tests/test_docs.py``, an error in a cell fails the build); here, that they exist and
are committed without outputs of a stale run."""

import json
from pathlib import Path

import nbformat

NOTEBOOKS = sorted((Path(__file__).resolve().parents[1] / "notebooks").glob("*.ipynb"))


def test_there_are_notebooks():
    assert NOTEBOOKS


def test_notebooks_are_valid():
    for path in NOTEBOOKS:
        # every cell has its id in the file (nbformat 4.5 asks it; reading fills a missing
        # one in with a warning, and a later nbformat refuses the file)
        text = path.read_text()
        assert all("id" in c for c in json.loads(text)["cells"]), path.name
        nb = nbformat.reads(text, as_version=4)
        nbformat.validate(nb)
        stale = [c for c in nb.cells if c.cell_type == "code" and c.get("outputs")]
        assert not stale, path.name  # the site shows fresh outputs, executed when built


#: The packages whose ``__all__`` is public: what a notebook may import from.
PUBLIC_PACKAGES = ("oc_mod", "oc_mod.analysis", "oc_mod.app", "oc_mod.codegen", "oc_mod.laws",
                   "oc_mod.models", "oc_mod.symbolic", "oc_mod.verify")


def test_notebooks_use_public_names_and_no_checkout_paths():
    # a notebook runs from an installed package: no path into the repository, and only the
    # names the packages export (internals change without notice)
    import ast
    import importlib

    for path in NOTEBOOKS:
        for cell in nbformat.read(path, as_version=4).cells:
            if cell.cell_type != "code":
                continue
            src = "\n".join(ln for ln in cell.source.splitlines()
                            if not ln.lstrip().startswith(("%", "!")))
            assert "parents[" not in src and "examples/" not in src, path.name
            for node in ast.walk(ast.parse(src)):
                if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("oc_mod"):
                    assert node.module in PUBLIC_PACKAGES, (path.name, node.module)
                    public = importlib.import_module(node.module).__all__
                    for alias in node.names:
                        assert alias.name in public, (path.name, node.module, alias.name)
                elif isinstance(node, ast.Import):
                    for alias in node.names:
                        if alias.name.startswith("oc_mod"):
                            assert alias.name in PUBLIC_PACKAGES, (path.name, alias.name)
                elif isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) \
                        and node.value.id == "oc_mod":
                    assert node.attr in importlib.import_module("oc_mod").__all__ \
                        or node.attr in {p.split(".")[1] for p in PUBLIC_PACKAGES[1:]}, \
                        (path.name, node.attr)


def test_every_notebook_is_numbered_as_its_file():
    # the examples read in order: each title starts with the file's number (01-05 had none)
    for path in NOTEBOOKS:
        first = nbformat.read(path, as_version=4).cells[0]
        assert first.cell_type == "markdown", path.name
        assert first.source.startswith(f"# {path.name[:2]} - "), path.name
