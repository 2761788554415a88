"""Fixed-step integration of a closed loop with an input delay: one step Function per loop.

Any loop given as ``rhs(y, r, u_p, gamma, param) -> (y_dot, uc, u_out)`` (continuous
dynamics with the plant input ``u_p`` left open, ``u_out`` what the controller side
delivers) and ``out(y, r, gamma, param) -> signals`` is stepped by an explicit Runge-Kutta
method (:func:`build_stepper`). The step ``dt``, ``Gamma``, the law's parameter and the
delay are run-time inputs of that one Function: a driver loop advances it, keeping the
history of delivered inputs the delay reads (:mod:`oc_mod.sim.advance`). So nothing is
rebuilt or recompiled for a new step, delay, gain or horizon.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cached_property
from typing import Any

import casadi as ca
import numpy as np

from oc_mod.errors import OcModInputError
from oc_mod.sim.step_mirror import mirror_step
from oc_mod.sim.step_parts import StepParts, step_parts, weighted_parts
from oc_mod.symbolic.runge_kutta import METHODS, STABILITY_LIMIT

__all__ = ["METHODS", "STABILITY_LIMIT", "Horizon", "Stepper", "buffer_size", "build_stepper",
           "carried_state", "delay_taps", "delay_weights"]

def delay_weights(tau: float, dt: float, n_buffer: int, stages: tuple[float, ...]) -> np.ndarray:
    """Linear-interpolation weights of the delayed input at each stage time.

    At a stage time ``t_k + c dt`` the plant sees ``u(t_k + c dt - tau)``. The nodes
    available are the stage's own delivered input (offset 0), ``u_k`` (offset ``c dt``)
    and the buffer ``u_{k-1} .. u_{k-n}`` (offsets ``c dt + j dt``); the value at offset
    ``tau`` is interpolated linearly between the two nodes around it, which is second
    order in ``dt``.

    Parameters
    ----------
    tau : float
        Delay, s, ``0 <= tau <= n_buffer dt``.
    dt : float
        Step, s.
    n_buffer : int
        Past samples kept.
    stages : tuple of float
        Distinct stage fractions ``c``.

    Returns
    -------
    numpy.ndarray, shape (n_buffer + 2, len(stages))
        Column ``i`` weighs ``[u_stage, u_k, u_{k-1}, ..., u_{k-n}]`` for stage ``i``.
    """
    W = np.zeros((n_buffer + 2, len(stages)))
    for i, c in enumerate(stages):
        off = np.concatenate([[0.0], c * dt + dt * np.arange(n_buffer + 1)])
        if tau > off[-1] + 1e-12 * dt:
            raise OcModInputError("delay", f"{tau:g} s exceeds the buffer ({off[-1]:g} s)")
        if tau <= 0.0:
            W[0, i] = 1.0
            continue
        j = max(int(np.searchsorted(off, tau, side="left")) - 1, 0)
        while off[j + 1] - off[j] <= 0.0:  # c = 0: u_stage and u_k coincide
            j += 1
        f = min(max((tau - off[j]) / (off[j + 1] - off[j]), 0.0), 1.0)
        W[j, i], W[j + 1, i] = 1.0 - f, f
    return W


@dataclass(frozen=True)
class Stepper:
    """A loop's one-step Function, built once per loop, law and method.

    Everything a run varies is a run-time input: the step ``dt``, ``Gamma`` and the law's
    parameter ride in the carried state, and the delay enters as the delayed plant input
    of each stage, ``u_p = a u_stage + b u_k + D`` (:func:`delay_taps`), with ``D`` read
    from the history of delivered inputs by the driver (a ring buffer of ``ceil(tau/dt)+1``
    samples). So no step, delay or horizon is baked in, and one compiled library serves
    every run of the loop and law.

    Attributes
    ----------
    step : casadi.Function
        ``(s, R, D) -> (s_next, out, u)``: carried state ``s = [y; gamma; param; dt; a; b]``,
        ``R`` the command at each distinct stage time (stages stacked), ``D`` the delayed
        history part of each stage's plant input (stages stacked); ``out`` the signals at
        the start of the step, ``u`` the input delivered at ``t_k`` (the history's next
        sample).
    stages : tuple of float
        Distinct stage fractions.
    n_state, n_input, n_command : int
        Sizes of ``y``, ``u_p`` and ``r``.
    fns : object
        What the loop builder attaches (its Functions and signal layout).
    """

    step: ca.Function
    stages: tuple[float, ...]
    n_state: int
    n_input: int
    n_command: int
    fns: Any = None  # the loop builder's LoopFunctions (this layer knows none)
    #: The virtual machine's folds of this step, one per delay taps
    #: (:func:`oc_mod.sim.advance.run_horizon`).
    folds: dict = field(default_factory=dict, compare=False, repr=False)
    #: Its compiled batch libraries, loaded, by (width, flags, compiler)
    #: (:func:`oc_mod.sim.backends.batch.batch_stepper`).
    libraries: dict = field(default_factory=dict, compare=False, repr=False)
    #: What the step was composed of, ``(rhs, out, method, split, form)``: its parts are
    #: built from them when a compiled library is first emitted (:attr:`parts`).
    pieces: tuple | None = field(default=None, compare=False, repr=False)

    @cached_property
    def parts(self) -> StepParts | None:
        """The step in its parts, which the compiled library is emitted from: with the
        weights' structure where the loop has it (:func:`oc_mod.sim.step_parts
        .weighted_parts`), else :func:`oc_mod.sim.step_parts.step_parts`; None for a step
        given whole."""
        if self.pieces is None:
            return None
        rhs, out, method, split, form = self.pieces
        shaped = form() if form is not None else None
        if shaped is not None and (split is None or shaped.step is not None):
            return weighted_parts(shaped, method, self.stages, split is not None)
        return step_parts(rhs, out, method, split, self.stages)

    @cached_property
    def lockstep_step(self) -> ca.Function:
        """What a lock-step library is emitted from as straight-line code: the one-run
        library's operations in its order (:func:`oc_mod.sim.step_mirror.mirror_step`)
        where the step has the weights' structure, else :attr:`step` (whose operations
        the plain parts perform in the same order)."""
        parts = self.parts
        if parts is None or parts.basis is None:
            return self.step
        return mirror_step(parts, self.step)

    @property
    def n_out(self) -> int:
        """Recorded signals per step."""
        return self.step.size1_out(1)

    @property
    def n_carried(self) -> int:
        """Size of the carried state ``s``."""
        return self.step.size1_in(0)


@dataclass(frozen=True)
class Horizon:
    """One run's settings on a :class:`Stepper`: step, steps and delay.

    Attributes
    ----------
    stepper : Stepper
        The loop's step (shared by every run of the loop and law).
    dt : float
        Step, s.
    n_steps : int
        Steps asked for (``n_steps + 1`` are run: the last records the signals at ``t_N``).
    delay : float
        Input delay, s.
    n_buffer : int
        Past samples the delay reaches (:func:`buffer_size`).
    """

    stepper: Stepper
    dt: float
    n_steps: int
    delay: float
    n_buffer: int

    @property
    def step(self) -> ca.Function:
        """The stepper's Function."""
        return self.stepper.step

    @property
    def stages(self) -> tuple[float, ...]:
        """Distinct stage fractions."""
        return self.stepper.stages

    @property
    def n_state(self) -> int:
        """Size of the loop's state ``y``."""
        return self.stepper.n_state

    @property
    def n_input(self) -> int:
        """Size of the plant input."""
        return self.stepper.n_input

    @property
    def n_command(self) -> int:
        """Size of the command."""
        return self.stepper.n_command

    @property
    def n_run(self) -> int:
        """Steps run: one more than asked, for the signals at ``t_N``."""
        return self.n_steps + 1

    @property
    def fns(self) -> Any:
        """What the loop builder attached."""
        return self.stepper.fns

    @cached_property
    def taps(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
        """:func:`delay_taps` of this run's delay and step."""
        return delay_taps(self.delay, self.dt, self.stages)


def build_stepper(rhs: ca.Function, out: ca.Function, *, method: str = "rk4",
                  name: str = "loop", fns: Any = None,
                  split: tuple[ca.Function, ca.Function] | None = None,
                  form: Callable[[], Any] | None = None) -> Stepper:
    """One step of ``rhs`` by ``method``, every run setting a run-time input.

    Parameters
    ----------
    rhs : casadi.Function
        ``(y, r, u_p, gamma, param) -> (y_dot, uc, u_out)``.
    out : casadi.Function
        ``(y, r, gamma, param) -> signals``, recorded at the start of each step.
    method : {"rk4", "heun", "euler"}, optional
        Explicit Runge-Kutta method.
    name : str, optional
        Function name prefix.
    fns : object, optional
        Attached to the result as ``fns``.
    split : (casadi.Function, casadi.Function), optional
        ``(rhs_held, weights)``: step the weights exactly (``weights(y, r, h, gamma, param) ->
        y_next``) in a Strang splitting around ``method`` on ``rhs_held``, the dynamics
        with the weights held. ``rhs`` still gives the delivered input at ``t_k``.
    form : callable, optional
        Gives the loop's :class:`oc_mod.loops.weight_form.WeightForm` (or None) when the
        compiled step is first emitted: the weights' structure it is emitted with.

    Returns
    -------
    Stepper
    """
    if method not in METHODS:
        raise OcModInputError("method", f"must be one of {', '.join(METHODS)}, got {method!r}")
    c, A, b = METHODS[method]
    # the split's second weight half-step reads the command at t_k + dt
    stages = tuple(sorted(set(c) | ({1.0} if split else set())))
    ns = len(stages)
    n_y, n_r, n_u = rhs.size1_in(0), rhs.size1_in(1), rhs.size1_in(2)
    # gamma, param and dt ride in the carried state: the library's inputs stay three columns
    s = ca.SX.sym("s", n_y + 3 + 2 * ns)
    R = ca.SX.sym("R", n_r, ns)
    D = ca.SX.sym("D", n_u, ns)
    y = s[:n_y]
    params = s[n_y:]
    gamma, param, dt = params[0], params[1], params[2]
    a_w, b_w = params[3:3 + ns], params[3 + ns:3 + 2 * ns]
    zero_u = ca.SX.zeros(n_u)
    u_k = rhs(y, R[:, 0], zero_u, gamma, param)[2]  # delivered input at t_k
    rhs0 = rhs
    y0 = y
    if split:  # Strang: half a weight step, the plant with the weights held, half again
        rhs, weights = split
        y0 = weights(y, R[:, 0], dt / 2, gamma, param)
    ks: list[ca.SX] = []
    # the tableau's weights times dt once per step, then one multiply-add per state and
    # stage (dt * (a k) would cost a multiply more each)
    for i, ci in enumerate(c):
        yi = y0 + sum(((A[i][j] * dt) * ks[j] for j in range(i) if A[i][j] != 0.0),
                      ca.SX.zeros(n_y))
        col = stages.index(ci)
        u_i = rhs(yi, R[:, col], zero_u, gamma, param)[2]
        # the delayed input: the stage's own and t_k's delivered inputs (a delay below one
        # step) and the history's part D, which the driver interpolates (delay_taps)
        u_p = a_w[col] * u_i + b_w[col] * u_k + D[:, col]
        ks.append(rhs(yi, R[:, col], u_p, gamma, param)[0])
    y_next = y0 + sum(((bi * dt) * ki for bi, ki in zip(b, ks, strict=True)), ca.SX.zeros(n_y))
    if split:
        y_next = weights(y_next, R[:, stages.index(1.0)], dt / 2, gamma, param)
    s_next = ca.vertcat(y_next, params)
    sig = out(y, R[:, 0], gamma, param)  # signals at t_k: they share the first stage's work
    # Common subexpressions (Theta' Phi appears in the command and in the law, the basis in
    # every stage's pieces) are shared: 14 % fewer instructions on the GTM step.
    both = ca.cse(ca.vertcat(s_next, sig, u_k))
    n1, n2 = s_next.numel(), s_next.numel() + sig.numel()
    f = ca.Function(f"{name}_step", [s, ca.vec(R), ca.vec(D)],
                    [both[:n1], both[n1:n2], both[n2:]], ["s", "R", "D"],
                    ["s_next", "out", "u"])
    return Stepper(step=f, stages=stages, n_state=n_y, n_input=n_u, n_command=n_r, fns=fns,
                   pieces=(rhs0, out, method, split, form))


def delay_taps(delay: float, dt: float, stages: tuple[float, ...]
               ) -> tuple[np.ndarray, np.ndarray, np.ndarray, int]:
    """How each stage reads the delayed input: :func:`delay_weights` in the step's terms.

    Parameters
    ----------
    delay, dt : float
        Delay and step, s.
    stages : tuple of float
        Distinct stage fractions.

    Returns
    -------
    (ab, first, w, n_buffer)
        ``ab = [a; b]`` (weights of the stage's own and ``t_k``'s delivered inputs, for the
        carried state); ``first[i]`` the history index (0: ``u_{k-1}``) of stage ``i``'s
        first history tap and ``w[i] = (w0, w1)`` the weights of it and the next; and the
        history length the taps reach.
    """
    n_buffer = buffer_size(delay, dt)
    W = delay_weights(delay, dt, n_buffer, stages)
    ns = len(stages)
    first, w = np.zeros(ns, dtype=np.int64), np.zeros((ns, 2))
    for i in range(ns):
        past = np.flatnonzero(W[2:, i])
        if past.size:
            first[i] = past[0]
            w[i, :past.size] = W[2 + past, i]  # adjacent nodes: at most two
    return np.concatenate([W[0], W[1]]), first, w, n_buffer


def carried_state(h: Horizon, y0: np.ndarray, gamma: float, param: float) -> np.ndarray:
    """The step's carried state at ``t_0``: ``[y0; gamma; param; dt; a; b]``.

    Parameters
    ----------
    h : Horizon
        The run (its step and delay).
    y0 : numpy.ndarray
        Initial state.
    gamma, param : float
        Adaptive gain and law parameter.

    Returns
    -------
    numpy.ndarray, shape (h.stepper.n_carried,)
    """
    ab = h.taps[0]
    return np.concatenate([np.asarray(y0, float), [gamma, param, h.dt], ab])


def buffer_size(delay: float, dt: float) -> int:
    """Buffer length for ``delay``: the samples the interpolation can reach.

    Parameters
    ----------
    delay : float
        Delay, s.
    dt : float
        Step, s.

    Returns
    -------
    int
    """
    if delay <= 0:
        return 0
    return math.ceil(delay / dt - 1e-9) + 1
