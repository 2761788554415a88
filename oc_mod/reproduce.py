"""``oc-mod reproduce``: the paper's analysis on the built-in defaults, into one folder."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path

from oc_mod.analysis import analyze
from oc_mod.derivations import write_documents
from oc_mod.report import prepare_output_dir
from oc_mod.symbolic.checks import run_checks

__all__ = ["ReproduceSummary", "reproduce"]

#: Modification weights analysed: Theorem 2's nu = 1 and Section IV's nu = 0.1.
ANALYSIS_NUS = (1.0, 0.1)


@dataclass(frozen=True)
class ReproduceSummary:
    """What :func:`reproduce` did.

    Attributes
    ----------
    ok : bool
        Every derivation identity behaved as expected.
    out : pathlib.Path
        The report folder.
    text : str
        A human-readable summary (also written as ``README.md``).
    """

    ok: bool
    out: Path
    text: str


def reproduce(out: str | Path = "oc_mod_report", *, force: bool = False) -> ReproduceSummary:
    """Check the derivation, analyse the GTM rate loop, and write a report folder.

    Parameters
    ----------
    out : str or pathlib.Path, optional
        Report folder; created, or rewritten if oc-mod made it.
    force : bool, optional
        Write into a non-empty folder oc-mod did not make.

    Returns
    -------
    ReproduceSummary
    """
    out = prepare_output_dir(out, force=force)
    checks = run_checks()
    write_documents(out / "derivations", checks)
    failed = [c for c in checks if not c.passed]
    (out / "derivation_checks.json").write_text(json.dumps(
        [{"key": c.key, "equation": c.equation, "statement": c.statement, "kind": c.kind,
          "residual": c.residual, "tol": c.tol, "expect": c.expect, "passed": c.passed,
          "instances": c.instances} for c in checks], indent=2))
    analyses = [analyze(nu=nu).to_dict() for nu in ANALYSIS_NUS]
    (out / "analysis.json").write_text(json.dumps(analyses, indent=2))
    lines = ["# oc-mod reproduce", "",
             f"Derivation: {len(checks)} checks, {len(checks) - len(failed)} as expected, "
             f"{len(failed)} unexpected (details: derivations/, derivation_checks.json).", ""]
    for a in analyses:
        eig = ", ".join(f"{re:.4f}" if abs(im) < 1e-9 else f"{re:.4f}{im:+.4f}j"
                        for re, im in a["fast_limit_eigenvalues"])
        lines.append(f"- GTM rate loop, nu = {a['nu']:g}: fast-adaptation poles {eig} "
                     f"({'stable' if a['fast_limit_stable'] else 'unstable'})")
    a1 = analyses[0]
    lines += ["", f"Theorem 2 at nu = 1 on the GTM loop (n = 6, p = 3): poles real and negative: "
              f"{'yes' if a1['theorem2_real_negative'] else 'no'}; equal to -lambda(P^-1 Q): "
              f"{'yes' if a1['theorem2_holds'] else 'no'}; (sI + P^-1 Q)^-1 SPR: "
              f"{'yes' if a1['spr'] else 'no'}.", ""]
    text = "\n".join(lines)
    (out / "README.md").write_text(text + "\n")
    return ReproduceSummary(ok=not failed, out=out, text=text + f"\nReport written to {out}/")
