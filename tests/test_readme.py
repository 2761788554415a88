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
    assert ns["resp"].outputs.shape == (2, 501)
