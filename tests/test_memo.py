"""The one in-process memo (oc_mod.memo): keyed by the loop's digest, bounded, and the
digest builds no law's Functions."""

import numpy as np

from oc_mod import MRAC, memo, scalar_loop, simulate
from oc_mod.analysis.fast_limit_loop import fast_limit_closed_loop


def test_the_digest_builds_no_law_and_a_run_builds_only_its_own():
    memo.clear()
    loop = scalar_loop(theta_star=0.41)
    loop.digest()
    assert memo.stats()["loops"] == 0  # hashing the loop built and kept nothing
    simulate(loop, MRAC(10.0), tf=1.0)
    laws = {k[1] for k in memo.loop_memo(loop) if isinstance(k, tuple) and len(k) > 1
            and isinstance(k[1], tuple)}
    assert laws == {MRAC(10.0).key}, laws


def test_equal_loops_share_one_memo_and_different_ones_do_not():
    a, b, c = scalar_loop(), scalar_loop(), scalar_loop(theta_star=0.3)
    assert a is not b and a.digest() == b.digest() != c.digest()
    assert memo.loop_memo(a) is memo.loop_memo(b)
    assert memo.loop_memo(a) is not memo.loop_memo(c)
    # a cached analysis of a loop is found again for an equal loop, by digest
    assert fast_limit_closed_loop(a, 0.5) is fast_limit_closed_loop(b, 0.5)


def test_the_memo_is_bounded_and_results_do_not_depend_on_it():
    first = simulate(scalar_loop(), MRAC(10.0), tf=1.0)["x"]
    for i in range(memo.MAX_LOOPS + 3):
        memo.loop_memo(scalar_loop(theta_star=1.0 + i))
    assert memo.stats()["loops"] <= memo.MAX_LOOPS
    memo.clear()
    assert memo.stats() == {"loops": 0, "calls": 0}
    np.testing.assert_array_equal(simulate(scalar_loop(), MRAC(10.0), tf=1.0)["x"], first)
