"""The Python code blocks of the README run as written, in order, in one namespace."""

import re

import pytest


def test_readme_python_blocks_run(root):
    text = (root / "README.md").read_text(encoding="utf-8")
    blocks = re.findall(r"```python\n(.*?)```", text, re.S)
    assert len(blocks) >= 3
    ns: dict = {}
    for block in blocks:
        exec(compile(block, "README.md", "exec"), ns)
    assert ns["res"]["x"].shape == (60001, 2)
    # the unknown-effectiveness block's gains, as its comment says (ideal -2 and 4)
    assert abs(ns["k_x"] - -1.92) < 0.01 and abs(ns["k_r"] - 3.92) < 0.01
    # the rate limit holds (to round-off) and is reached, under a matrix gain
    assert 2.0 * (1 - 1e-9) <= ns["peak"] <= 2.0 * (1 + 1e-12)
    assert ns["run2"].law.gain == 5.0 and ns["run2"].stable
    assert ns["resp"].outputs.shape == (2, 501)


def test_the_getting_started_page_runs_and_says_what_it_shows(root, capsys):
    text = (root / "docs" / "getting_started.md").read_text(encoding="utf-8")
    blocks = re.findall(r"```python\n(.*?)```", text, re.S)
    assert len(blocks) == 1 and len(blocks[0].strip().splitlines()) <= 10
    ns: dict = {}
    exec(compile(blocks[0], "getting_started.md", "exec"), ns)
    assert ns["res"].stable and ns["margin"].status == "margin"
    # the margin the page's loop has (the scalar benchmark's, docs/robustness.md)
    assert 0.2 < ns["margin"].tdm_s < 0.5
    # the page's two commands are the README's
    readme = (root / "README.md").read_text(encoding="utf-8")
    for cmd in ("python -m pip install -e . && oc-mod reproduce",
                'python -m pip install -e ".[dev]" && python -m pytest -q'):
        assert cmd in text and cmd in readme


def test_the_readme_set_up_is_at_most_30_lines(root):
    text = (root / "README.md").read_text(encoding="utf-8")
    setup = text.split("## Set-up on a fresh machine\n", 1)[1].split("\n## ", 1)[0]
    assert len(setup.strip().splitlines()) <= 30
    assert "python3 -m venv .venv" in setup and " s " not in setup  # no timings in it


GUIDE = ["your_own_loop", "laws", "simulation", "optimal_control", "codegen", "clusters"]


@pytest.mark.parametrize("page", GUIDE)
def test_each_user_guide_page_runs_and_checks_what_it_says(root, page):
    # each page's Python, run as a reader would paste it: its asserts are its claims
    text = (root / "docs" / f"{page}.md").read_text(encoding="utf-8")
    blocks = re.findall(r"```python\n(.*?)```", text, re.S)
    assert blocks and all("assert " in b for b in blocks), page
    ns: dict = {}
    for block in blocks:
        exec(compile(block, f"{page}.md", "exec"), ns)
