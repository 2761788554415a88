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
