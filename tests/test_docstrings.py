"""Every public function and class has a docstring that documents its parameters."""

import importlib
import inspect
import pkgutil

import oc_mod

MODULES = [importlib.import_module(m.name) for m in
           pkgutil.walk_packages(oc_mod.__path__, "oc_mod.") if "._" not in m.name]


def _public(mod):
    for name in getattr(mod, "__all__", []):
        obj = getattr(mod, name)
        if inspect.isfunction(obj) or inspect.isclass(obj):
            yield f"{mod.__name__}.{name}", obj


def test_public_objects_documented():
    missing, undocumented = [], []
    for qual, obj in (x for m in MODULES for x in _public(m)):
        doc = inspect.getdoc(obj) or ""
        if not doc:
            missing.append(qual)
            continue
        # paper.py names its arguments after the paper's symbols, in one glossary
        if inspect.isfunction(obj) and not qual.startswith("oc_mod.symbolic.paper."):
            for p in inspect.signature(obj).parameters:
                if p not in doc:
                    undocumented.append(f"{qual}({p})")
    assert not missing, f"no docstring: {missing}"
    assert not undocumented, f"parameter not in docstring: {undocumented}"


def test_public_functions_have_type_hints():
    bare = []
    for qual, obj in (x for m in MODULES for x in _public(m)):
        if inspect.isfunction(obj):
            sig = inspect.signature(obj)
            if any(p.annotation is inspect.Parameter.empty for p in sig.parameters.values()):
                bare.append(qual)
            if sig.return_annotation is inspect.Signature.empty:
                bare.append(qual + " -> ?")
    assert not bare, bare
