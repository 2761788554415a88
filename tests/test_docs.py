"""The documentation site builds with warnings as errors, every notebook executed into it
with its figures, the API reference covering every public module."""

from __future__ import annotations

import pkgutil
import re
import subprocess
import sys
from pathlib import Path

import nbformat
import pytest

import oc_mod

ROOT = Path(__file__).resolve().parents[1]
#: The README's build command, with the output folder left to the test.
DOCS_COMMAND = "python -m sphinx -W --keep-going -c docs -b html . docs/_build/html"
NOTEBOOKS = sorted((ROOT / "notebooks").glob("*.ipynb"))

pytest.importorskip("myst_nb")  # in the [dev] extras: CI always has it
# one worker builds the site once for every test of this module (two built it twice)
pytestmark = pytest.mark.xdist_group("docs_site")


def test_the_readme_names_the_build_command():
    assert DOCS_COMMAND in (ROOT / "README.md").read_text()


def test_every_notebook_and_derivation_is_in_the_site():
    # the front page's sections, and each section's pages
    index = "".join(p.read_text() for p in sorted((ROOT / "docs").glob("*.md")))
    assert NOTEBOOKS
    for nb in NOTEBOOKS:
        assert f"../notebooks/{nb.stem}\n" in index, nb.name
    for doc in sorted((ROOT / "derivations").glob("*.md")):
        assert f"../derivations/{doc.stem}\n" in index, doc.name
    for doc in sorted((ROOT / "docs").glob("*.md")):
        assert doc.stem == "index" or f"\n{doc.stem}\n" in index, doc.name


def test_the_api_reference_covers_every_public_module():
    api = (ROOT / "docs" / "api_internals.rst").read_text()
    listed = set(re.findall(r"automodule:: (\S+)", api))
    public = {m.name for m in pkgutil.walk_packages(oc_mod.__path__, "oc_mod.")
              if "._" not in m.name and not m.ispkg} - {"oc_mod.app.commands"}
    assert public <= listed, sorted(public - listed)


@pytest.fixture(scope="module")
def site(tmp_path_factory):
    out = tmp_path_factory.mktemp("site") / "html"
    cmd = [sys.executable, *DOCS_COMMAND.split()[1:-1], str(out)]
    proc = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=1200)
    assert proc.returncode == 0, (proc.stdout + proc.stderr)[-4000:]
    (out / "build.log").write_text(proc.stdout + proc.stderr)
    return out


def test_docs_build_with_warnings_as_errors(site):
    assert (site / "docs" / "index.html").exists()
    log = (site / "build.log").read_text()
    assert "WARNING" not in log and "IPKernelApp" not in log, log[-2000:]
    api = (site / "docs" / "api_internals.html").read_text()
    for name in ("simulate_sampled", "write_fmu", "add_option", "provenance",
                 "fast_limit_closed_loop"):
        assert name in api, name
    for doc in sorted((ROOT / "derivations").glob("*.md")):
        assert (site / "derivations" / f"{doc.stem}.html").exists(), doc.name


def test_notebooks_are_executed_into_the_site_with_their_figures(site):
    # the build executes every notebook (an error in a cell fails it): their outputs are here
    for nb in NOTEBOOKS:
        html = (site / "notebooks" / f"{nb.stem}.html").read_text()
        assert "cell_output" in html, nb.name
    figures = {nb.stem: len(re.findall(r"<img [^>]*src=\"\.\./_images/", (
        site / "notebooks" / f"{nb.stem}.html").read_text())) for nb in NOTEBOOKS}
    assert figures["02_gtm_damaged_aircraft"] >= 4 and figures["03_time_delay_margin"] >= 1
    assert figures["06_your_own_plant"] >= 1
    assert figures["09_rohrs"] >= 1  # the gains of Rohrs' burst, drawn inline
    # 07 and 08 draw figures too (they showed none: MPLBACKEND=Agg and no inline backend)
    assert figures["07_python_control_mrac"] >= 1 and figures["08_optimal_adaptation"] >= 1
    # every notebook that draws shows what it draws
    for nb in NOTEBOOKS:
        draws = any(c.cell_type == "code" and re.search(r"\bplt\.|\.plot\(|\bplot_\w+\(",
                                                        c.source)
                    for c in nbformat.read(nb, as_version=4).cells)
        assert not draws or figures[nb.stem] >= 1, nb.name
    for img in (site / "_images").glob("*.png"):
        assert img.stat().st_size > 5000, img.name
    # nothing on stderr shown to the reader (a warning in a cell's output: tqdm's
    # "IProgress not found" was on three pages)
    for nb in NOTEBOOKS:
        html = (site / "notebooks" / f"{nb.stem}.html").read_text()
        assert 'class="output stderr' not in html, nb.name


def test_the_figures_page_shows_figs_5_13_16(site):
    html = (site / "docs" / "figures.html").read_text()
    for name in ("fig05_pitch_rate.png", "fig13_aileron.png", "fig16_tdm.png"):
        assert name in html and (site / "_images" / name).stat().st_size > 10000, name


def test_notebook_tables_and_figures_render_as_a_reader_sees_them(site):
    # a Markdown or HTML table a cell outputs is a <table> on its page, never '|' text;
    # every <img> of every page points at a file of the site
    for nb in NOTEBOOKS:
        page = site / "notebooks" / f"{nb.stem}.html"
        html = page.read_text()
        prints_table = any(c.cell_type == "code" and re.search(r"\b(Markdown|HTML)\(", c.source)
                           and "summary_markdown" in c.source
                           for c in nbformat.read(nb, as_version=4).cells)
        if prints_table:
            assert "<table" in html, nb.name
        assert not re.search(r"\|\s*---\s*\|", html), f"{nb.name}: a table printed as text"
    for page in site.rglob("*.html"):
        for src in re.findall(r"<img [^>]*src=\"([^\"]+)\"", page.read_text()):
            if src.startswith(("http:", "https:", "data:")):
                continue
            assert (page.parent / src.split("#")[0]).resolve().is_file(), (page.name, src)


def test_the_api_is_under_the_names_a_user_imports(site):
    # oc_mod.simulate, oc_mod.AdaptiveLoop, ...: each public name has its entry on an area
    # page; the modules behind them are on the internals page, which defines no targets
    pages = {p.name: p.read_text() for p in (site / "docs").glob("api_*.html")}
    internals = pages.pop("api_internals.html")
    public = [n for n in oc_mod.__all__ if n != "__version__"]
    for name in public:
        assert any(f'id="oc_mod.{name}"' in html for html in pages.values()), name
    assert 'id="oc_mod.sim.run.simulate"' not in internals
    # documented there, out of the way: module path, then name
    assert re.search(r'oc_mod\.sim\.run\.</span></span><span class="sig-name descname">'
                     r'<span class="pre">simulate<', internals)
    index = (site / "docs" / "api.html").read_text()
    for page in pages:
        assert page in index, page


def test_the_site_uses_the_scientific_python_theme(site):
    assert "pydata-sphinx-theme" in (site / "docs" / "index.html").read_text()


def test_the_site_has_a_path_in(site):
    # an index.html at the build's root opens the front page
    root = (site / "index.html").read_text()
    assert 'url=docs/index.html' in root and (site / "docs" / "index.html").exists()
    index = (site / "docs" / "index.html").read_text()
    for section in ("Getting started", "User guide", "The paper", "Examples", "Derivations",
                    "API reference"):
        assert section in index, section
    start = (site / "docs" / "getting_started.html").read_text()
    assert "A first loop in ten lines" in start and "reproduce" in start
    # a left sidebar lists the section's pages (it was empty while every page was a
    # section of its own)
    def section_nav(html: str) -> str:  # the sidebar's section navigation
        return html.split('<nav class="bd-docs-nav', 1)[1].split("</nav>", 1)[0]

    side = section_nav((site / "docs" / "robustness.html").read_text())
    for sibling in ("laws.html", "simulation.html", "theorems.html", "codegen.html"):
        assert sibling in side, sibling
    assert "01_derivation.html" in section_nav((site / "notebooks" / "09_rohrs.html"
                                                ).read_text())


def test_no_table_cell_shows_a_code_mark(site):
    # a `|` inside inline code split the theorems table's cells and left stray backticks:
    # every cell of every table on the site renders its code
    bad = []
    for page in sorted(site.rglob("*.html")):
        if "_modules" in page.parts or page.name in ("genindex.html", "search.html"):
            continue
        for cell in re.findall(r"<t[dh][^>]*>(.*?)</t[dh]>", page.read_text(), re.S):
            text = re.sub(r"<[^>]+>", "", cell)
            if "`" in text:
                bad.append(f"{page.relative_to(site)}: {text.strip()[:80]}")
    assert not bad, "\n".join(bad[:20])
