"""docs/results.md quotes the comparison table: it must be what compare() measures now."""

import re

import pytest

from oc_mod.app.compare import compare, summary_markdown


def _cells(table: str) -> list[list[str]]:
    return [[c.strip() for c in line.strip().strip("|").split("|")]
            for line in table.strip().splitlines()[2:]]


def test_results_table_is_current(root):
    text = (root / "docs" / "results.md").read_text(encoding="utf-8")
    m = re.search(r"<!-- results-table:begin -->\n(.*?)\n<!-- results-table:end -->", text, re.S)
    assert m, "docs/results.md lost its table markers"
    fresh = summary_markdown([r.metrics() for r in compare()])
    assert m.group(1).splitlines()[0] == fresh.splitlines()[0]  # same columns
    # eps1 at Gamma = 800 is in a chaotic limit cycle: a change of floating-point rounding
    # (e.g. the order CasADi folds constants in) moves its figures by up to 0.4 %; 2 % here.
    for doc_row, new_row in zip(_cells(m.group(1)), _cells(fresh), strict=True):
        for a, b in zip(doc_row, new_row, strict=True):
            try:
                assert float(a) == pytest.approx(float(b), rel=0.02, abs=0.011), (doc_row, b)
            except ValueError:
                assert a == b
