"""The loops the theorem grid is run on, by name: :func:`theorem_loop`, :func:`theorem_loops`.

A linear basis (it grows with the state) and a bounded one on the scalar and two-state
benchmarks, the wing-rock benchmark (nonlinear basis, ``n = 2 > p = 1``) and the damaged
GTM of Section IV. Each is built when first asked for, not at import (a pool worker that
runs the scalar rows does not build the GTM).
"""

from __future__ import annotations

from collections.abc import Callable

from oc_mod.errors import OcModInputError
from oc_mod.loops.loop import AdaptiveLoop
from oc_mod.memo import cached
from oc_mod.models.benchmarks import scalar_loop, two_state_loop, wing_rock_loop
from oc_mod.models.gtm_loop import gtm_loop

__all__ = ["THEOREM_LOOP_NAMES", "theorem_loop", "theorem_loops"]

_BUILDERS: dict[str, Callable[[], AdaptiveLoop]] = {
    "scalar_linear": lambda: scalar_loop(a=1.0, b=1.0, theta_star=2.0, am=-1.0),
    "scalar_tanh": lambda: scalar_loop(a=1.0, b=1.0, theta_star=2.0, am=-1.0,
                                       basis="tanh_bias", eps_amplitude=0.1),
    "two_state_linear": two_state_loop,
    "two_state_tanh": lambda: two_state_loop(basis="tanh_bias", eps_amplitude=0.1),
    "wing_rock": wing_rock_loop,
    "gtm": gtm_loop,
}
#: The theorem grid's loops by name, in the grid's order.
THEOREM_LOOP_NAMES: tuple[str, ...] = tuple(_BUILDERS)


@cached
def theorem_loop(name: str) -> AdaptiveLoop:
    """One of the theorem grid's loops, by name (built once).

    Parameters
    ----------
    name : str
        One of :data:`THEOREM_LOOP_NAMES`.

    Returns
    -------
    AdaptiveLoop

    Examples
    --------
    >>> from oc_mod.models.theorem_loops import theorem_loop
    >>> theorem_loop("wing_rock").n
    2
    """
    if name not in _BUILDERS:
        raise OcModInputError("problem", f"must be a loop or one of "
                              f"{', '.join(THEOREM_LOOP_NAMES)}, got {name!r}")
    return _BUILDERS[name]()


def theorem_loops() -> dict[str, AdaptiveLoop]:
    """The theorem grid's loops by name, in the grid's order.

    Returns
    -------
    dict of str to AdaptiveLoop

    Examples
    --------
    >>> from oc_mod.models.theorem_loops import theorem_loops
    >>> list(theorem_loops())
    ['scalar_linear', 'scalar_tanh', 'two_state_linear', 'two_state_tanh', 'wing_rock', 'gtm']
    """
    return {name: theorem_loop(name) for name in THEOREM_LOOP_NAMES}
