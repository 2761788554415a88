"""Verification of the derivations: the check harness that re-derives every identity of
the symbolic layer numerically and against the theorems (:mod:`~oc_mod.verify.checks`,
:mod:`~oc_mod.verify.checks_theory`), and the derivation documents' writer
(:mod:`~oc_mod.verify.derivations`)."""
