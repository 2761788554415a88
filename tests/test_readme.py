"""The Python code blocks of the README run as written, in order, in one namespace."""

import re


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
