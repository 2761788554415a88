"""Rohrs' counterexample (Rohrs, Valavani, Athans and Stein, 1985): adaptive control designed
on a first-order model, flown on a plant with unmodelled second-order dynamics.

Plant ``y = 2/(s + 1) * 229/(s^2 + 30 s + 229) u``; the law is designed on its first-order
part ``x' = -x + 2 u`` (``x = y``) with the reference model ``3/(s + 3)``. The controller
``u = k_x x + k_r r`` adapts both gains from Rohrs' ``k_x(0) = -0.65``, ``k_r(0) = 1.14``:
here ``baseline=False`` with ``adaptive_gains=True``, ``u = -Theta' [x; r]``, so
``Theta(0) = [0.65; -1.14]``. ``Q = 3`` makes ``P B = 1``, so the law is Rohrs'
``k' = -Gamma e [x; r]`` with ``Gamma`` the gain (``e = x_m - x``). The unmodelled factor is
a :class:`~oc_mod.loops.plant.Truth` with states of its own.

Rohrs' two commands: ``r = 0.3 + 1.85 sin(16.1 t)`` (the sinusoid near the unmodelled
dynamics' phase crossover, under which MRAC's gains drift and the loop bursts) and
``r = 2`` (a constant, under which they converge).
"""

from __future__ import annotations

from typing import Any

import casadi as ca
import numpy as np

from oc_mod.errors import OcModInputError
from oc_mod.loops import AdaptiveLoop, Robustness
from oc_mod.loops.plant import Truth

__all__ = ["ROHRS_COMMANDS", "rohrs_loop", "rohrs_truth"]

#: Rohrs' commands by name.
ROHRS_COMMANDS = ("sine", "step")


class RohrsCommand:
    """``r = bias + amplitude sin(omega t)`` (picklable; ``amplitude = 0``: a constant)."""

    def __init__(self, bias: float, amplitude: float = 0.0, omega: float = 16.1) -> None:
        self.bias, self.amplitude, self.omega = float(bias), float(amplitude), float(omega)

    def __call__(self, t: np.ndarray | float) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        return self.bias + self.amplitude * np.sin(self.omega * t)

    def __eq__(self, other: object) -> bool:
        return isinstance(other, RohrsCommand) and (
            (self.bias, self.amplitude, self.omega) == (other.bias, other.amplitude, other.omega))

    def __hash__(self) -> int:
        return hash((self.bias, self.amplitude, self.omega))


def rohrs_truth() -> Truth:
    """Rohrs' plant ``2/(s + 1) * 229/(s^2 + 30 s + 229)`` with ``x = y``.

    States ``[y, v, v']``: ``v = 229/(s^2 + 30 s + 229) u`` is the unmodelled actuator-like
    factor, ``y' = -y + 2 v``.

    Returns
    -------
    Truth
    """
    def f(z: Any, u: Any) -> Any:
        return ca.vertcat(-z[0] + 2 * z[1], z[2], -229 * z[1] - 30 * z[2] + 229 * u[0])

    return Truth(f=f, h=[[1.0, 0.0, 0.0]], n_states=3, names=("y", "v", "v_dot"))


def rohrs_loop(command: str = "sine", **kw: Any) -> AdaptiveLoop:
    """Rohrs' counterexample: a first-order design flown on a third-order plant.

    Parameters
    ----------
    command : {"sine", "step"}
        ``r = 0.3 + 1.85 sin(16.1 t)`` or ``r = 2``.
    **kw
        Further :class:`~oc_mod.AdaptiveLoop` fields (``delay``, ``tf``, ...).

    Returns
    -------
    AdaptiveLoop

    Examples
    --------
    >>> import oc_mod
    >>> loop = oc_mod.rohrs_loop()
    >>> loop.n, loop.n_plant, loop.theta0.ravel().tolist()
    (1, 3, [0.65, -1.14])
    """
    if command not in ROHRS_COMMANDS:
        raise OcModInputError("command", f"must be one of {', '.join(ROHRS_COMMANDS)}, got "
                              f"{command!r}")
    r = RohrsCommand(0.3, 1.85) if command == "sine" else RohrsCommand(2.0)
    # margins: Rohrs' constant command, judged on its last 15 s
    kw.setdefault("robustness", Robustness(command=RohrsCommand(2.0), tf=60.0))
    kw.setdefault("name", f"rohrs_{command}")
    return AdaptiveLoop.matched(
        [[-1.0]], [[2.0]], [[-3.0]], [[3.0]], [[3.0]], adaptive_gains=True, baseline=False,
        truth=rohrs_truth(), theta0=[[0.65], [-1.14]], command=r, tf=kw.pop("tf", 60.0),
        dt=kw.pop("dt", 1e-3), state_names=("y",), command_names=("r",), **kw)
