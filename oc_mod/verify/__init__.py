"""Verification of the derivations: the check harness that re-derives every identity of
the symbolic layer numerically and against the theorems (:mod:`~oc_mod.verify.checks`,
:mod:`~oc_mod.verify.checks_theory`), and the derivation documents' writer
(:mod:`~oc_mod.verify.derivations`)."""

#: What the package offers by name (imported when first asked for: the command line's
#: start-up does not import them).
_EXPORTS = {"run_checks": "oc_mod.verify.checks"}
__all__ = sorted(_EXPORTS)


def __getattr__(name: str) -> object:
    if name in _EXPORTS:
        import importlib

        value = getattr(importlib.import_module(_EXPORTS[name]), name)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")

