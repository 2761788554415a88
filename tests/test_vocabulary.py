"""One vocabulary: every subcommand's options come from one table, every JSON row names an
input as its option does (``--nu`` is ``"nu"``), and tables fit 100 columns."""

from __future__ import annotations

import argparse
import contextlib
import io
import json
import re

import pytest

from oc_mod.app.cli import _parser, main
from oc_mod.app.vocabulary import OPTIONS


def _subparsers() -> dict[str, argparse.ArgumentParser]:
    p = _parser()
    (sub,) = (a for a in p._actions if isinstance(a, argparse._SubParsersAction))
    return dict(sub.choices)


def _run(args: list[str]) -> tuple[int, str]:
    out = io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(io.StringIO()):
        try:
            status = main(args)
        except SystemExit as exc:  # --help
            status = int(exc.code or 0)
    return status, out.getvalue()


def _flat(text: str) -> str:
    return re.sub(r"\s+", " ", text)


@pytest.mark.parametrize("command", sorted(_subparsers()))
def test_every_help_uses_the_shared_names(command):
    sp = _subparsers()[command]
    status, text = _run([command, "--help"])
    assert status == 0
    flat = _flat(text)
    for action in sp._actions:
        if isinstance(action, argparse._HelpAction):
            continue
        (flag,) = [s for s in action.option_strings if s.startswith("--")]
        assert flag in OPTIONS, f"{command} {flag} is not in oc_mod.app.vocabulary.OPTIONS"
        assert action.help.startswith(OPTIONS[flag].meaning), (command, flag)
        # argparse wraps help text: compare with whitespace folded
        assert _flat(OPTIONS[flag].meaning) in flat, (command, flag)
    flags = {s for a in sp._actions for s in a.option_strings}
    assert not flags & {"--k", "--threads"}, command
    if "--law" in flags:
        assert {"--nu", "--mu", "--sigma"} <= flags, command
    if command in ("campaign", "tdm", "theorems"):
        assert "--workers" in flags, command


def test_the_table_names_no_unused_option():
    used = {s for sp in _subparsers().values() for a in sp._actions for s in a.option_strings}
    assert set(OPTIONS) <= used, set(OPTIONS) - used


_JSON_RUNS = [
    ["analyze", "--nu", "0.5", "--loop", "scalar"],
    ["simulate", "--loop", "scalar", "--law", "eps1", "--gamma", "50", "--mu", "0.2",
     "--delay", "0.01", "--tf", "1", "--dt", "0.002", "--method", "heun"],
    ["campaign", "--loop", "scalar", "--law", "sigma", "--gamma", "10", "--sigma", "0.3",
     "--tf", "1", "--workers", "1"],
    ["tdm", "--loop", "scalar", "--linear", "--nu", "0.5"],
    ["tdm", "--loop", "scalar", "--law", "ocm", "--gamma", "10", "--nu", "0.2",
     "--resolution", "0.05", "--tau-max", "0.5", "--workers", "1"],
    ["gain-limit", "--loop", "scalar", "--law", "eps1", "--mu", "0.3", "--method", "heun"],
    ["gain-limit", "--loop", "scalar", "--law", "ocm"],
    ["theorems", "--problem", "scalar_linear", "--gamma", "10", "--nu", "0.5", "--workers", "1"],
]


@pytest.mark.parametrize("args", _JSON_RUNS, ids=lambda a: " ".join(a[:3]))
def test_json_keys_are_the_option_names(args):
    status, text = _run([*args, "--json"])
    assert status == 0, args
    data = json.loads(text)
    rows = data if isinstance(data, list) else [data]
    assert rows
    given = dict(zip(args[1::2], args[2::2], strict=False))
    for row in rows:
        assert "k" not in row
        for flag, value in given.items():
            key = OPTIONS[flag].key if flag in OPTIONS else None
            if key is None or flag in ("--loop", "--problem"):
                continue
            try:
                assert row[key] == pytest.approx(float(value)), (flag, row)
            except ValueError:
                assert row[key] == value, (flag, row)
        law = row.get("law")
        if law in ("ocm", "eps1", "sigma"):  # the parameter by its own name, never null
            pname = {"ocm": "nu", "eps1": "mu", "sigma": "sigma"}[law]
            assert row[pname] is not None and row[pname] > 0, row
    if args[0] == "gain-limit" and "ocm" in args and "--nu" not in args:
        assert rows[0]["nu"] == 0.1  # the default it used, not null


def test_compare_rows_name_each_law_parameter(tmp_path):
    status, text = _run(["compare", "--loop", "scalar", "--tf", "1", "--out",
                         str(tmp_path / "c"), "--json"])
    assert status == 0
    rows = {r["law"]: r for r in json.loads(text)}
    assert rows["ocm"]["nu"] == 0.1 and rows["eps1"]["mu"] == 0.1
    assert "nu" not in rows["mrac"] and "mu" not in rows["ocm"]


@pytest.mark.parametrize("args", [
    ["simulate", "--tf", "1"],
    ["simulate", "--loop", "scalar", "--tf", "1"],
    ["campaign", "--gamma", "500,1000", "--tf", "1"],
    ["campaign", "--loop", "scalar", "--gamma", "10,100", "--tf", "1"],
    ["compare", "--loop", "two-state", "--tf", "1", "--force"],
    ["theorems", "--problem", "scalar_linear", "--gamma", "10", "--nu", "0.5", "--workers", "1"],
    ["tdm", "--loop", "scalar", "--linear", "--nu", "0.1,1"],
    ["analyze"],
    ["gain-limit", "--loop", "scalar", "--law", "mrac"],
], ids=lambda a: " ".join(a[:3]))
def test_tables_fit_100_columns(args, tmp_path):
    if args[0] == "compare":
        args = [*args, "--out", str(tmp_path / "c")]
    status, text = _run(args)
    assert status == 0, args
    lines = text.splitlines()
    assert lines
    assert max(map(len, lines)) <= 100, max(lines, key=len)


def test_analyze_prints_each_line_once():
    for nu in ("1", "0.3"):
        status, text = _run(["analyze", "--nu", nu])
        assert status == 0
        lines = [ln for ln in text.splitlines() if ln.strip() and "[" not in ln[:2]]
        assert len(lines) == len(set(lines)), nu
