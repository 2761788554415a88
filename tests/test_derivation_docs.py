"""The derivation documents print nothing that depends on round-off: regenerated under other
round-off they are byte-identical, and ``derive --check`` compares numbers, not digits."""

from __future__ import annotations

import os
import re
import subprocess
import sys

import pytest

from oc_mod.verify._checktypes import CheckResult
from oc_mod.verify._markdown import _res
from oc_mod.verify.doc_check import compare_documents

REGENERATE = """
import sys
from oc_mod.verify.derivations import write_documents
from oc_mod.verify.checks import run_checks
write_documents(sys.argv[1], run_checks(perturb_ulps={ulps}))
"""

# the tests that read the derivation checks share one worker: they are computed once
pytestmark = pytest.mark.xdist_group("derivation_checks")


@pytest.mark.parametrize("ulps", [1])
def test_documents_are_identical_under_other_round_off(root, tmp_path, ulps):
    # Another machine's round-off: one BLAS thread instead of the default, and every entry of
    # every random instance moved by one unit in the last place. (A different OpenBLAS kernel,
    # OPENBLAS_CORETYPE=Prescott against Haswell, was also found identical by hand; the tests
    # leave that variable alone, as some processors need it set.)
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}
    proc = subprocess.run([sys.executable, "-c", REGENERATE.format(ulps=ulps), str(tmp_path)],
                          env=env, capture_output=True, text=True, timeout=600, check=False)
    assert proc.returncode == 0, proc.stderr[-3000:]
    committed = sorted(p.name for p in (root / "derivations").glob("*.md"))
    assert sorted(p.name for p in tmp_path.glob("*.md")) == committed
    for name in committed:
        assert (tmp_path / name).read_bytes() == (root / "derivations" / name).read_bytes(), name


def test_committed_documents_hold_no_round_off_digits(root):
    # a number of two or more significant digits below 1e-9 is round-off printed as a value
    tiny = re.compile(r"(?<![\w.])[-+]?\d\.\d+e-(?:1\d|[2-9]\d)")
    for doc in sorted((root / "derivations").glob("*.md")):
        found = tiny.findall(doc.read_text(encoding="utf-8"))
        assert not found, (doc.name, found[:5])


def _check(residual: float, expect: bool = True, shown: float = 1e-11) -> CheckResult:
    return CheckResult("k", "g", "(1)", "s", "numeric", residual, 1e-9, expect, 8,
                       ((1, 1, 1),), None, shown)


def test_a_holding_identity_prints_its_bound_not_its_round_off():
    assert _res(_check(3.1e-16)) == _res(_check(0.0)) == _res(_check(9e-12)) == "≤ 1e-11"
    # above the stated bound (but within tolerance) it prints as measured: derive --check sees it
    assert _res(_check(2e-11)) == "≤ 1e-10"
    assert _res(_check(7.7e-5, expect=False)) == "≥ 1e-5"


def test_check_compares_numbers_within_what_round_off_can_move():
    row = "| eq | (15) | numeric | ≤ 1e-11 | 1e-09 | 64 (1,1,1 2,3,1) | holds |\n"
    assert compare_documents(row, row) == ""
    assert compare_documents(row, row.replace("≤ 1e-11", "≤ 1e-12")) == ""  # still within
    assert compare_documents(row, row.replace("≤ 1e-11", "≤ 1e-10"))  # the bound broken
    assert compare_documents(row, row.replace("64 (", "63 ("))  # counts are exact
    assert compare_documents(row, row.replace("holds", "fails"))
    eig = "- eig(A_f) = -9.0118, -4.5876+1.2000j\n"
    assert compare_documents(eig, eig.replace("9.0118", "9.0119")) == ""  # last digit
    assert compare_documents(eig, eig.replace("9.0118", "9.0121"))
    assert compare_documents("Am12 0.5\n", "Am13 0.5\n")  # digits of a name are text
    assert compare_documents(eig, eig + "extra\n")


def test_every_bound_stands_well_above_the_round_off_measured(checks):
    # the margin that makes the documents machine-independent; a bound that round-off
    # approaches would make them depend on the machine again
    for c in checks.values():
        if c.kind == "numeric" and c.expect:
            assert c.residual <= c.shown / 5, (c.key, c.residual, c.shown)
