"""The Examples sections of the package's docstrings run, and give what they say."""

import doctest
import importlib
import pathlib

import pytest

import oc_mod

ROOT = pathlib.Path(oc_mod.__file__).resolve().parent
MODULES = sorted(".".join(p.relative_to(ROOT.parent).with_suffix("").parts).removesuffix(
    ".__init__") for p in ROOT.rglob("*.py") if "Examples\n" in p.read_text())


def test_the_examples_are_found():
    # the finder itself can fail: the laws' modules carry examples
    assert {"oc_mod.laws.ocm", "oc_mod.laws.mrac", "oc_mod.symbolic.laws"} <= set(MODULES)


@pytest.mark.parametrize("name", MODULES)
def test_the_examples_of_a_module_run(name):
    mod = importlib.import_module(name)
    tests = [t for t in doctest.DocTestFinder().find(mod) if t.examples]
    assert tests, f"{name} says Examples but has none doctest finds"
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS | doctest.NORMALIZE_WHITESPACE)
    for t in tests:
        runner.run(t)
    res = runner.summarize(verbose=False)
    assert res.failed == 0, f"{name}: {res.failed} of {res.attempted} examples failed"


def test_every_public_function_and_class_of_the_api_has_examples():
    import inspect

    api = [n for n in oc_mod.__all__ if inspect.isfunction(getattr(oc_mod, n))
           or inspect.isclass(getattr(oc_mod, n))]
    bare = [n for n in api if "Examples\n" not in (inspect.getdoc(getattr(oc_mod, n)) or "")]
    assert len(api) > 40 and not bare, bare
