"""Advancing a loop's step over a horizon: compiled C or CasADi's virtual machine, from
``t_0`` or from where a run stopped (:class:`Checkpoint`).

Compiled, the driver is C (:mod:`oc_mod.sim.backends.batch`) and takes any number of
steps; on the virtual machine the step is folded over :data:`CHUNK` steps with the delay's
history in its carried state, and the fold called as often as the horizon needs.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import casadi as ca
import numpy as np

from oc_mod.errors import OcModInputError
from oc_mod.sim.backends.batch import batch_stepper
from oc_mod.sim.integrate import Horizon, carried_state

__all__ = ["CHUNK", "Checkpoint", "run_horizon"]

#: Steps per call of the virtual machine's fold (the compiled library takes any count).
CHUNK = 256



def _vm_fold(h: Horizon) -> ca.Function:
    """The step with its delay history in the carried state, folded over :data:`CHUNK`
    steps, for CasADi's virtual machine (built per delay and step; nothing compiles)."""
    st = h.stepper
    _, first, w, nb = h.taps
    key = (nb, tuple(first), tuple(w.ravel()))
    memo = st.folds
    if key in memo:
        return memo[key]
    n_u, ns, nc = st.n_input, len(st.stages), st.n_carried
    H = nb + 1 if nb else 0  # one spare: the second tap of the last node is always there
    s = ca.SX.sym("s", nc + n_u * H)
    R = ca.SX.sym("R", st.step.size1_in(1))
    hist = ca.reshape(s[nc:], n_u, H) if H else ca.SX(n_u, 0)
    cols = []
    for i in range(ns):
        d = ca.SX.zeros(n_u)
        for j in range(2):
            if w[i, j] != 0.0:
                d = d + w[i, j] * hist[:, first[i] + j]
        cols.append(d)
    s_next, sig, u = st.step(s[:nc], R, ca.vertcat(*cols))
    hist_next = ca.horzcat(u, hist[:, :H - 1]) if H else ca.SX(n_u, 0)
    f = ca.Function("vm_step", [s, R], [ca.vertcat(s_next, ca.vec(hist_next)), sig])
    fold = f.mapaccum("vm_fold", CHUNK)
    if len(memo) > 32:
        memo.pop(next(iter(memo)))
    memo[key] = fold
    return fold


@dataclass(frozen=True)
class Checkpoint:
    """Where a run stopped: enough to continue it, step for step as one longer run.

    Attributes
    ----------
    state : numpy.ndarray, shape (n_carried,)
        The carried state after the last step run.
    history : numpy.ndarray, shape (n_buffer + 1, n_input) or (0, n_input)
        The delivered inputs the delay still reads, newest first.
    n_run : int
        Steps run so far (signals recorded at ``t_0 .. t_(n_run - 1)``).
    """

    state: np.ndarray
    history: np.ndarray
    n_run: int


def run_horizon(h: Horizon, y0: np.ndarray | None, R: np.ndarray, gamma: float, param: float, *,
                backend: str = "vm", start: Checkpoint | None = None
                ) -> tuple[np.ndarray, Checkpoint]:
    """Run one horizon, or continue one; return the recorded signals and where it stopped.

    Parameters
    ----------
    h : Horizon
        From :func:`oc_mod.sim.build.build_loop`.
    y0 : numpy.ndarray
        Initial state (the delay history is the delivered input 0); unused with ``start``.
    R : numpy.ndarray, shape (n_command * len(stages), n)
        Command at each stage time of each step to run, stages stacked.
    gamma, param : float
        Adaptive gain and law parameter; unused with ``start`` (they ride in its state).
    backend : {"vm", "compiled"}, optional
        CasADi's virtual machine, or the step compiled to C with its driver loop
        (:func:`oc_mod.sim.backends.batch.batch_stepper` at width 1, cached by its source).
    start : Checkpoint, optional
        Continue the run that stopped there (same step and delay): the result is the one
        a single longer run gives, bit for bit.

    Returns
    -------
    (numpy.ndarray, Checkpoint)
        The signals, shape ``(n_signals, n)``, at the ``n`` steps run, and where it stopped.
    """
    if start is None:
        if y0 is None:
            raise OcModInputError("y0", "a fresh run needs its initial state (or start=)")
        s0 = carried_state(h, y0, gamma, param)
        nb = h.taps[3]
        past = np.zeros((nb + 1 if nb else 0, h.n_input))
        done = 0
    else:
        s0, past, done = start.state, start.history, start.n_run
    R = np.asarray(R, dtype=float)
    n = R.shape[1]
    if backend == "compiled":
        res = batch_stepper(h.stepper, 1).run(s0[:, None], R.T, taps=[h.taps[1:]],
                                           history=[past])
        return res.out[0], Checkpoint(res.state[:, 0].copy(), res.history[0], done + n)
    if backend != "vm":
        raise OcModInputError("backend", f"must be vm or compiled, got {backend!r}")
    fold = _vm_fold(h)
    nc = s0.size
    chunks = -(-n // CHUNK)
    # zero-copy evaluation: numpy buffers in and out (column-major), no DM conversion
    Rc = np.zeros((chunks * CHUNK, fold.size1_in(1)))
    Rc[:n] = R.T
    out = np.empty((chunks * CHUNK, fold.size1_out(1)))
    S = np.empty((CHUNK, fold.size1_out(0)))  # every step's state: the last is carried on
    s = np.concatenate([s0, past.ravel()])  # the fold's history: [u_(k-1); u_(k-2); ...]
    buf, evaluate = fold.buffer()
    # CasADi's typemap reads the size from the buffer (its stub lists it as an argument)
    set_arg: Callable[..., None] = buf.set_arg
    set_res: Callable[..., None] = buf.set_res
    set_res(0, S.data)
    for j in range(chunks):
        blk = slice(j * CHUNK, (j + 1) * CHUNK)
        set_arg(0, s.data)
        set_arg(1, Rc[blk].data)
        set_res(1, out[blk].data)
        evaluate()
        s = S[-1].copy()
    end = S[n - 1 - (chunks - 1) * CHUNK]  # the state after step n, not the padding's
    return out.T[:, :n], Checkpoint(end[:nc].copy(), end[nc:].reshape(past.shape).copy(),
                                    done + n)
