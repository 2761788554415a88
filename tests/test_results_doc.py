"""docs/results.md quotes the comparison table: it must be what compare() measures now."""

import re

from oc_mod.compare import compare, summary_markdown


def test_results_table_is_current(root):
    text = (root / "docs" / "results.md").read_text(encoding="utf-8")
    m = re.search(r"<!-- results-table:begin -->\n(.*?)\n<!-- results-table:end -->", text, re.S)
    assert m, "docs/results.md lost its table markers"
    fresh = summary_markdown([r.metrics() for r in compare()])
    assert m.group(1).strip() == fresh.strip()
