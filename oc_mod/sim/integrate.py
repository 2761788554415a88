"""Fixed-step integration of a closed loop with an input delay, as one CasADi Function.

Any loop given as ``rhs(y, r, u_p, gamma, k) -> (y_dot, uc, u_out)`` (continuous
dynamics with the plant input ``u_p`` left open, ``u_out`` what the controller side
delivers) and ``out(y, r, gamma, k) -> signals`` is stepped by an explicit Runge-Kutta
method, its delivered input passed to the plant through a delay buffer, and the step
folded over the whole horizon: an inner ``mapaccum`` of about ``sqrt(N)`` steps chained
about ``sqrt(N)`` times, which keeps build time and memory small.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi as ca
import numpy as np

from oc_mod.errors import OcModInputError

__all__ = ["METHODS", "STABILITY_LIMIT", "Horizon", "buffer_size", "build_horizon",
           "carried_state", "delay_weights", "run_horizon"]

#: Butcher tableaux (c, A, b) of the explicit methods offered.
METHODS: dict[str, tuple[tuple[float, ...], tuple[tuple[float, ...], ...], tuple[float, ...]]] = {
    "rk4": ((0.0, 0.5, 0.5, 1.0), ((), (0.5,), (0.0, 0.5), (0.0, 0.0, 1.0)),
            (1 / 6, 1 / 3, 1 / 3, 1 / 6)),
    "heun": ((0.0, 1.0), ((), (1.0,)), (0.5, 0.5)),
    "euler": ((0.0,), ((),), (1.0,)),
}
#: Real-axis stability limit ``|lambda dt|`` of each method.
STABILITY_LIMIT = {"rk4": 2.785, "heun": 2.0, "euler": 2.0}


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
class Horizon:
    """A loop's step and its whole-horizon fold.

    Attributes
    ----------
    step : casadi.Function
        ``(s, R) -> (s_next, out)`` on the carried state ``s = [y; vec(buffer); gamma;
        k]``; ``R`` stacks the command at each distinct stage time; ``out`` holds the
        signals at the start of the step.
    horizon : casadi.Function
        ``step`` folded over ``n_padded`` steps: ``(s0, R[all]) -> (s_final, OUT)``.
    n_steps, n_padded : int
        Steps asked for and steps the fold runs (at least one more: the tail is
        discarded).
    delay : float
        The input delay built in, s (``delay_max`` is not None: set at run time).
    delay_max : float or None
        Largest run-time delay, for a Function built with run-time delay weights.
    n_buffer : int
        Delay samples kept.
    stages : tuple of float
        Distinct stage fractions.
    n_state, n_input, n_command : int
        Sizes of ``y``, ``u_p`` and ``r``.
    fns : object
        What the loop builder attaches (its Functions and signal layout).
    """

    step: ca.Function
    horizon: ca.Function
    n_steps: int
    n_padded: int
    delay: float
    delay_max: float | None
    n_buffer: int
    stages: tuple[float, ...]
    n_state: int
    n_input: int
    n_command: int
    fns: object = None


def _step(rhs: ca.Function, out: ca.Function, dt: float, delay: float, method: str,
          delay_max: float | None = None, split: tuple[ca.Function, ca.Function] | None = None
          ) -> tuple[ca.Function, tuple[float, ...], int]:
    c, A, b = METHODS[method]
    # the split's second weight half-step reads the command at t_k + dt
    stages = tuple(sorted(set(c) | ({1.0} if split else set())))
    n_y, n_r, n_u = rhs.size1_in(0), rhs.size1_in(1), rhs.size1_in(2)
    runtime = delay_max is not None
    n_buffer = buffer_size(delay_max if runtime else delay, dt)
    n_w = (n_buffer + 2) * len(stages) if runtime else 0
    # Fixed delay: each stage reads two buffer nodes with constant weights. Runtime delay
    # (delay_max given): the weights ride in the carried state and every node is weighed,
    # a dot product over the buffer that compiled code does cheaply; one Function then
    # serves every delay up to delay_max (a delay-margin bisection).
    # gamma and k ride in the carried state too: the folded Function's inputs stay one
    # column, with no per-step broadcast copies.
    s = ca.SX.sym("s", n_y + n_u * n_buffer + 2 + n_w)
    R = ca.SX.sym("R", n_r, len(stages))
    y = s[:n_y]
    buf = ca.reshape(s[n_y:n_y + n_u * n_buffer], n_u, n_buffer) if n_buffer \
        else ca.SX(n_u, 0)
    params = s[n_y + n_u * n_buffer:]
    gamma, k = params[0], params[1]
    if runtime:
        W = ca.reshape(params[2:], n_buffer + 2, len(stages))
    else:
        W = delay_weights(delay, dt, n_buffer, stages)
    zero_u = ca.SX.zeros(n_u)
    u_k = rhs(y, R[:, 0], zero_u, gamma, k)[2]  # delivered input at t_k
    y0 = y
    if split:  # Strang: half a weight step, the plant with the weights held, half again
        rhs, weights = split
        y0 = weights(y, R[:, 0], dt / 2, gamma, k)
    ks = []
    for i, ci in enumerate(c):
        yi = y0 + dt * sum((A[i][j] * ks[j] for j in range(i)), ca.SX.zeros(n_y))
        col = stages.index(ci)
        u_i = rhs(yi, R[:, col], zero_u, gamma, k)[2]
        if runtime:
            u_p = ca.horzcat(u_i, u_k, buf) @ W[:, col]
        else:
            nodes = [u_i, u_k] + [buf[:, j] for j in range(n_buffer)]
            u_p = sum((W[j, col] * nodes[j] for j in np.flatnonzero(W[:, col])),
                      ca.SX.zeros(n_u))
        ks.append(rhs(yi, R[:, col], u_p, gamma, k)[0])
    y_next = y0 + dt * sum((bi * ki for bi, ki in zip(b, ks, strict=True)), ca.SX.zeros(n_y))
    if split:
        y_next = weights(y_next, R[:, stages.index(1.0)], dt / 2, gamma, k)
    buf_next = ca.horzcat(u_k, buf[:, : n_buffer - 1]) if n_buffer else ca.SX(n_u, 0)
    s_next = ca.vertcat(y_next, ca.vec(buf_next), params)
    sig = out(y, R[:, 0], gamma, k)  # signals at t_k: they share the first stage's work
    # Common subexpressions (Theta' Phi appears in the command and in the law, the basis in
    # every stage's pieces) are shared: 14 % fewer instructions on the GTM step.
    both = ca.cse(ca.vertcat(s_next, sig))
    s_next, sig = both[:s_next.numel()], both[s_next.numel():]
    f = ca.Function("step", [s, ca.vec(R)], [s_next, sig], ["s", "R"], ["s_next", "out"])
    return f, stages, n_buffer


def _fold_last(f: ca.Function, n: int, name: str) -> ca.Function:
    """``f`` folded ``n`` times, returning the last carried state and every step's output."""
    acc = f.mapaccum(f"{name}_acc", n)
    s = ca.MX.sym("s", f.size1_in(0))
    R = ca.MX.sym("R", f.size1_in(1), f.size2_in(1) * n)
    S, O = acc(s, R)
    return ca.Function(name, [s, R], [S[:, -1], O], ["s", "R"], ["s_next", "out"])


def _chain(f: ca.Function, n: int, name: str) -> ca.Function:
    """``n`` calls of ``f`` in sequence. For a Function that is itself a fold, an explicit
    chain builds several times faster and in a fifth of the memory of ``mapaccum``
    (measured: 0.12 s and 39 MB against 0.6 s and 224 MB for 200 x 200 steps)."""
    s0 = ca.MX.sym("s", f.size1_in(0))
    w = f.size2_in(1)
    R = ca.MX.sym("R", f.size1_in(1), w * n)
    s, outs = s0, []
    for j in range(n):
        s, o = f(s, R[:, j * w:(j + 1) * w])
        outs.append(o)
    return ca.Function(name, [s0, R], [s, ca.horzcat(*outs)], ["s", "R"], ["s_next", "out"])


def build_horizon(rhs: ca.Function, out: ca.Function, dt: float, n_steps: int, *,
                  delay: float = 0.0, method: str = "rk4", name: str = "loop",
                  delay_max: float | None = None, fns: object = None,
                  split: tuple[ca.Function, ca.Function] | None = None) -> Horizon:
    """Step ``rhs`` with ``method`` and fold it over ``n_steps`` steps.

    Parameters
    ----------
    rhs : casadi.Function
        ``(y, r, u_p, gamma, k) -> (y_dot, uc, u_out)``.
    out : casadi.Function
        ``(y, r, gamma, k) -> signals``, recorded after each step.
    dt : float
        Step, s.
    n_steps : int
        Steps.
    delay : float, optional
        Input delay, s (any value >= 0; the buffer holds ``ceil(delay/dt) + 1`` samples).
    method : {"rk4", "heun", "euler"}, optional
        Explicit Runge-Kutta method.
    name : str, optional
        Function name prefix.
    delay_max : float, optional
        Build with run-time delay weights for any delay up to this (``delay`` ignored).
    fns : object, optional
        Attached to the result as ``fns``.
    split : (casadi.Function, casadi.Function), optional
        ``(rhs_held, weights)``: step the weights exactly (``weights(y, r, h, gamma, k) ->
        y_next``) in a Strang splitting around ``method`` on ``rhs_held``, the dynamics
        with the weights held. ``rhs`` still gives the delivered input at ``t_k``.

    Returns
    -------
    Horizon
    """
    if method not in METHODS:
        raise OcModInputError("method", f"must be one of {', '.join(METHODS)}, got {method!r}")
    step, stages, n_buffer = _step(rhs, out, dt, delay, method, delay_max, split)
    # one step more than asked: its recorded signals are those of the final sample t_N
    n1 = max(1, math.isqrt(n_steps + 1))
    n2 = -(-(n_steps + 1) // n1)
    inner = _fold_last(step, n1, f"{name}_inner")
    horizon = _chain(inner, n2, f"{name}_horizon")
    return Horizon(step=step, horizon=horizon, n_steps=n_steps, n_padded=n1 * n2,
                   delay=delay, delay_max=delay_max, n_buffer=n_buffer, stages=stages,
                   n_state=rhs.size1_in(0), n_input=rhs.size1_in(2),
                   n_command=rhs.size1_in(1), fns=fns)


def run_horizon(h: Horizon, y0: np.ndarray, R: np.ndarray, gamma: float, k: float, *,
                delay: float | None = None, dt: float | None = None,
                backend: str = "vm") -> np.ndarray:
    """Run a whole horizon; return the recorded signals of the ``n_steps`` steps.

    Parameters
    ----------
    h : Horizon
        From :func:`build_horizon`.
    y0 : numpy.ndarray
        Initial state (the delay history is the delivered input 0).
    R : numpy.ndarray, shape (n_command * len(stages), n_padded)
        Command at each stage time of each step, stages stacked.
    gamma, k : float
        Adaptive gain and law parameter.
    delay, dt : float, optional
        The delay and step, for a Horizon built with run-time delay weights.
    backend : {"vm", "compiled"}, optional
        CasADi's virtual machine, or the Function compiled to C (cached by its hash).

    Returns
    -------
    numpy.ndarray, shape (n_signals, n_steps + 1)
        The signals at ``t_0 .. t_N``.
    """
    s0 = carried_state(h, y0, gamma, k, delay=delay, dt=dt)
    f = h.horizon
    if backend == "compiled":
        from oc_mod.codegen.compiled import compiled_cached

        f = compiled_cached(f)
    elif backend != "vm":
        raise OcModInputError("backend", f"must be vm or compiled, got {backend!r}")
    # Zero-copy evaluation: numpy buffers in and out (column-major), no DM conversion,
    # which costs more than the compiled simulation itself (0.08 s of DM -> numpy against
    # 0.05 s of evaluation for 40 000 steps).
    buf, evaluate = f.buffer()
    s0 = np.ascontiguousarray(s0, dtype=float)
    Rc = np.ascontiguousarray(np.asarray(R, dtype=float).T)
    s_end = np.empty(f.size1_out(0))
    out = np.empty((f.size2_out(1), f.size1_out(1)))
    buf.set_arg(0, memoryview(s0))
    buf.set_arg(1, memoryview(Rc))
    buf.set_res(0, memoryview(s_end))
    buf.set_res(1, memoryview(out))
    evaluate()
    return out.T[:, : h.n_steps + 1]


def carried_state(h: Horizon, y0: np.ndarray, gamma: float, k: float, *,
                  delay: float | None = None, dt: float | None = None) -> np.ndarray:
    """The step's carried state at ``t_0``: ``[y0; delay history 0; gamma; k; weights]``.

    Parameters
    ----------
    h : Horizon
        From :func:`build_horizon`.
    y0 : numpy.ndarray
        Initial state.
    gamma, k : float
        Adaptive gain and law parameter.
    delay, dt : float, optional
        The delay and step, for a Horizon built with run-time delay weights.

    Returns
    -------
    numpy.ndarray, shape (h.step.size1_in(0),)
    """
    parts = [np.asarray(y0, float), np.zeros(h.n_input * h.n_buffer), np.array([gamma, k])]
    if h.delay_max is not None:
        if delay is None or dt is None:
            raise OcModInputError("delay", "a run-time-delay Function needs delay and dt")
        parts.append(delay_weights(delay, dt, h.n_buffer, h.stages).ravel(order="F"))
    return np.concatenate(parts)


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
