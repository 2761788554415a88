"""A thin command line: every default is the library's. An option the user leaves out is
None, and the command passes only what was given, so the library's default stands; the
defaults the help states are the library's own."""

import argparse
import inspect

import oc_mod
from oc_mod.analysis.delay_margin import FIG16_GAMMA
from oc_mod.app.campaign import campaign
from oc_mod.app.cli import _parser
from oc_mod.app.reproduce import reproduce
from oc_mod.laws import DEFAULT_LAW

#: The only options with a default of their own: the law (the registry's) and the names
#: of the folders the commands write (reproduce's is the library's, tested below).
OWN_DEFAULTS = {("derive", "--out"): "derivations", ("compare", "--out"): "oc_mod_compare",
                ("reproduce", "--out"): "oc_mod_report"}


def _subparsers():
    return _parser()._subparsers._group_actions[0].choices


def _default(fn, name):
    return inspect.signature(fn).parameters[name].default


def test_no_option_restates_a_library_default():
    found = {}
    for cmd, sp in _subparsers().items():
        for a in sp._actions:
            if a.dest == "help" or a.default in (None, False, argparse.SUPPRESS):
                continue
            flag = a.option_strings[0]
            if flag == "--law":
                assert a.default == DEFAULT_LAW, cmd
                continue
            found[(cmd, flag)] = a.default
    assert found == OWN_DEFAULTS
    assert OWN_DEFAULTS[("reproduce", "--out")] == _default(reproduce, "out")


def _help(cmd, flag):
    sp = _subparsers()[cmd]
    return next(a.help for a in sp._actions if flag in a.option_strings)


def test_the_defaults_the_help_states_are_the_librarys():
    assert _default(oc_mod.analyze, "nu") == 1.0 and "default 1" in _help("analyze", "--nu")
    assert _default(oc_mod.theorem_grid, "gammas") == (10.0, 100.0, 1000.0)
    assert "default 10,100,1000" in _help("theorems", "--gamma")
    assert _default(oc_mod.theorem_grid, "nus") == (0.1, 0.5, 1.0)
    assert "default 0.1,0.5,1" in _help("theorems", "--nu")
    assert _default(campaign, "delays") == (0.0,) and "default 0" in _help("campaign", "--delay")
    rho = _default(oc_mod.optimal_adaptation, "rho")
    assert rho[:2] == (1e-6, 1e-5) and rho[-2:] == (1.0, 10.0)
    assert "default 1e-6,1e-5,...,1,10" in _help("optimal", "--rho")
    assert _default(oc_mod.write_controller, "temporaries") == "stack"
    assert "stack, the default" in _help("codegen", "--temporaries")
    assert "stability (the default" in _help("gain-limit", "--criterion")
    assert f"{FIG16_GAMMA:g}" in _help("tdm", "--gamma")
    assert oc_mod.Numerics().method == "rk4" and "rk4" in _help("simulate", "--method")
    assert oc_mod.Numerics().weight_step == "exact"
    assert _default(oc_mod.gain_limit, "criterion") is None  # None: "stability"
    assert oc_mod.analysis.gain_criterion.GainCriterion().kind == "stability"


def test_a_margin_curve_prints_one_line_per_value(capsys):
    from oc_mod.app.cli import main

    assert main(["tdm", "--loop", "scalar", "--gamma", "100", "--nu", "0.3,0.6,1",
                 "--resolution", "0.01"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    assert len(lines) == 4 and lines[0].split()[:4] == ["loop", "law", "gamma", "nu"]
    assert all(len(line) <= 100 for line in lines)


def test_the_help_says_each_option_as_it_is():
    tdm = _subparsers()["tdm"]
    helps = {a.option_strings[0]: a.help for a in tdm._actions if a.option_strings}
    assert "(OCM:" not in helps["--mu"] and "default 0.1" in helps["--mu"]
    assert "default 0.1,0.2,...,1" in helps["--nu"]  # the OCM's grid, Fig. 16's
    assert "--method" not in helps["--weight-step"]  # tdm has no --method
    assert "one file" in helps["--plot"] and "a folder" in _help("simulate", "--plot")
