"""``oc-mod derive --check``: the committed derivation documents against a fresh
regeneration, equal up to the last printed digit of each number (a documented round-off
allowance, nothing else)."""

from __future__ import annotations

import difflib
import re
import tempfile
from dataclasses import dataclass
from pathlib import Path

from oc_mod.verify.checks import CheckResult, run_checks
from oc_mod.verify.derivations import write_documents

__all__ = ["CheckOutcome", "check_documents", "compare_documents"]


@dataclass(frozen=True)
class CheckOutcome:
    """Result of :func:`check_documents`.

    Attributes
    ----------
    ok : bool
        True when every identity behaved as expected and no committed file differs.
    failed_checks : list of CheckResult
        Checks with an unexpected outcome.
    differing : dict
        File name -> unified diff (residual figures masked) for each differing file.
    """

    ok: bool
    failed_checks: list[CheckResult]
    differing: dict[str, str]


#: A number as the documents print it, with the residual's relation sign when it has one.
_NUMBER_RE = re.compile(
    r"(?P<rel>[≤≥] )?(?<![\w.])(?P<num>[-+]?(?:\d+\.?\d*|\.\d+)(?:e[-+]?\d+)?)")


def _last_digit(num: str) -> float:
    """One unit in the last digit printed of ``num`` (``0.0125`` -> ``1e-4``)."""
    mant, _, exp = num.lower().lstrip("+-").partition("e")
    decimals = len(mant.partition(".")[2])
    return 10.0 ** (int(exp or 0) - decimals)


def _numbers_agree(old: re.Match, new: re.Match) -> bool:
    """A stated residual bound holds (new <= old for ``≤``, new >= old for ``≥``); any
    other number agrees within one unit of its last printed digit (rounding on another
    machine's round-off can move it by that much, never more)."""
    if old["rel"] != new["rel"]:
        return False
    a, b = float(old["num"]), float(new["num"])
    if old["rel"] == "≤ ":
        return b <= a
    if old["rel"] == "≥ ":
        return b >= a
    if not any(c in old["num"] + new["num"] for c in ".e"):
        return old["num"] == new["num"]  # counts, dimensions, indices: exact
    return abs(a - b) <= _last_digit(old["num"]) * (1 + 1e-9)


def _lines_agree(old: str, new: str) -> bool:
    """The same text between the numbers, and numbers that agree (:func:`_numbers_agree`)."""
    if old == new:
        return True
    o, n = list(_NUMBER_RE.finditer(old)), list(_NUMBER_RE.finditer(new))
    if len(o) != len(n) or _NUMBER_RE.split(old)[::3] != _NUMBER_RE.split(new)[::3]:
        return False
    return all(_numbers_agree(a, b) for a, b in zip(o, n, strict=True))


def compare_documents(old: str, new: str) -> str:
    """The unified diff of the lines of ``new`` that do not agree with ``old``; empty if all do.

    Parameters
    ----------
    old, new : str
        The committed and the regenerated text of one document.

    Returns
    -------
    str
        A unified diff of the disagreeing lines (empty when the documents agree).
    """
    a, b = old.splitlines(keepends=True), new.splitlines(keepends=True)
    if len(a) == len(b) and all(_lines_agree(x, y) for x, y in zip(a, b, strict=True)):
        return ""
    return "".join(difflib.unified_diff(a, b, "committed", "regenerated")) or "(lengths differ)"


def check_documents(committed: str | Path) -> CheckOutcome:
    """Regenerate into a temporary folder and compare with ``committed``.

    Parameters
    ----------
    committed : str or pathlib.Path
        The folder of committed documents (``derivations/``).

    Returns
    -------
    CheckOutcome
    """
    committed = Path(committed)
    checks = run_checks()
    failed = [c for c in checks if not c.passed]
    differing: dict[str, str] = {}
    with tempfile.TemporaryDirectory(prefix="oc-mod-derive-") as tmp:
        for path in write_documents(tmp, checks):
            theirs = committed / path.name
            old = theirs.read_text(encoding="utf-8") if theirs.exists() else ""
            diff = compare_documents(old, path.read_text(encoding="utf-8"))
            if diff:
                differing[path.name] = diff.replace("--- committed", f"--- committed/{path.name}"
                                                    ).replace("+++ regenerated",
                                                              f"+++ regenerated/{path.name}")
    return CheckOutcome(ok=not failed and not differing, failed_checks=failed,
                        differing=differing)
