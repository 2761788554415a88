"""A loop's step in its parts: the right-hand side once per Runge-Kutta stage, the stage
combination left to the driver.

:func:`oc_mod.sim.integrate.build_stepper` composes the whole step into one SX Function,
which the virtual machine folds. Emitted as C, that Function is thousands of operations of
straight-line code that no compiler vectorises. The compiled step is emitted instead from
these parts, built from the same ``rhs``, ``out`` and weight step and the same tableau:
the per-stage work as Functions, and the sums ``y0 + (a_ij dt) k_j`` as loops over the
state (which gcc and clang vectorise), in the order the composed Function adds them, so
that both give the same numbers.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import casadi as ca

from oc_mod.symbolic.runge_kutta import METHODS

if TYPE_CHECKING:  # the weights' structure, for signatures only
    from oc_mod.loops.weight_form import WeightForm

__all__ = ["StepParts", "row_ranges", "step_parts", "weighted_parts"]


@dataclass(frozen=True)
class StepParts:
    """What the structured step is emitted from.

    Attributes
    ----------
    first : casadi.Function
        ``(s, r, d) -> (y0, k, out, u)``: the first stage from the carried state ``s``
        (:class:`oc_mod.sim.integrate.Stepper`), the command and delayed history part at
        ``t_k``: ``y0`` the state the stages start from (after the first weight half-step;
        empty without one), ``k`` the first slope's moving rows, ``out`` the signals at
        ``t_k`` and ``u`` the input delivered at ``t_k``.
    stage : casadi.Function
        ``(y, r, d, u, gamma, param, a, b) -> k``: a later stage's slope (moving rows only)
        at ``y``, the stage's command ``r`` and history part ``d``, ``u`` the input
        delivered at ``t_k`` and ``a``, ``b`` the stage's delay weights.
    tail : casadi.Function or None
        ``(y, r, gamma, param, dt) -> y_next``: the second weight half-step, at ``t_k + dt``.
    moving : tuple of (int, int)
        Ranges ``[start, stop)`` of the rows of ``y`` the slopes move (the others are
        ``y0``'s: the weights, where the weight step moves them).
    A, b : tuple
        The tableau (:data:`oc_mod.symbolic.runge_kutta.METHODS`).
    columns : tuple of int
        Each stage's column of the command and history (its distinct stage time).
    tail_column : int
        The command's column at ``t_k + dt``, which ``tail`` reads (-1: no tail).
    basis : casadi.Function or None
        With the weights' structure (:func:`weighted_parts`): ``(y, r) -> Phi``, and the
        Functions above take ``Phi`` and ``v = Theta' Phi`` (and ``first`` the weights'
        sum of squares) computed by the driver; None: the plain parts above.
    weights : (int, int, int) or None
        ``vec(Theta)``'s first row in ``y``, ``m`` and ``p``.
    damped : bool
        Whether the weight flow has its own decay (``d``, ``alpha``).
    rows : tuple of int
        The rows of ``y`` the slopes' first output gives, in order.
    """

    first: ca.Function
    stage: ca.Function
    tail: ca.Function | None
    moving: tuple[tuple[int, int], ...]
    A: tuple[tuple[float, ...], ...]
    b: tuple[float, ...]
    columns: tuple[int, ...]
    tail_column: int = -1
    basis: ca.Function | None = None
    weights: tuple[int, int, int] | None = None
    damped: bool = False
    rows: tuple[int, ...] = ()



def row_ranges(rows: list[int]) -> tuple[tuple[int, int], ...]:
    """Sorted rows as ranges ``[start, stop)`` of consecutive rows.

    Parameters
    ----------
    rows : list of int
        Row indices, ascending.

    Returns
    -------
    tuple of (int, int)
    """
    out: list[tuple[int, int]] = []
    for r in rows:
        if out and out[-1][1] == r:
            out[-1] = (out[-1][0], r + 1)
        else:
            out.append((r, r + 1))
    return tuple(out)


def step_parts(rhs: ca.Function, out: ca.Function, method: str,
               split: tuple[ca.Function, ca.Function] | None,
               stages: tuple[float, ...]) -> StepParts:
    """The parts of :func:`oc_mod.sim.integrate.build_stepper`'s step.

    Parameters
    ----------
    rhs, out, method, split
        As :func:`oc_mod.sim.integrate.build_stepper` takes them.
    stages : tuple of float
        The step's distinct stage fractions.

    Returns
    -------
    StepParts
    """
    c, A, b = METHODS[method]
    ns = len(stages)
    n_y, n_r, n_u = rhs.size1_in(0), rhs.size1_in(1), rhs.size1_in(2)
    s = ca.SX.sym("s", n_y + 3 + 2 * ns)
    y, gamma, param, dt = s[:n_y], s[n_y], s[n_y + 1], s[n_y + 2]
    r, d = ca.SX.sym("r", n_r), ca.SX.sym("d", n_u)
    zero_u = ca.SX.zeros(n_u)
    slope = split[0] if split else rhs
    # the slope's rows that can move: the held weights' are constant zeros
    yk, rk, uk = ca.SX.sym("y", n_y), ca.SX.sym("r", n_r), ca.SX.sym("u", n_u)
    probe = slope(yk, rk, uk, gamma, param)[0]
    rows = [i for i in range(n_y) if not probe[i].is_zero()]
    u_k = rhs(y, r, zero_u, gamma, param)[2]
    y0 = split[1](y, r, dt / 2, gamma, param) if split else y
    col0 = stages.index(c[0])
    u_1 = rhs(y0, r, zero_u, gamma, param)[2]
    u_p = s[n_y + 3 + col0] * u_1 + s[n_y + 3 + ns + col0] * u_k + d
    k1 = slope(y0, r, u_p, gamma, param)[0][rows]
    sig = out(y, r, gamma, param)
    parts = [y0 if split else ca.SX(0, 1), k1, sig, u_k]
    both = ca.cse(ca.vertcat(*parts))
    cuts = [0]
    for p in parts:
        cuts.append(cuts[-1] + p.numel())
    first = ca.Function("step_first", [s, r, d], [both[cuts[i]:cuts[i + 1]] for i in range(4)],
                        ["s", "r", "d"], ["y0", "k", "out", "u"])
    yi, u0, a, bw = ca.SX.sym("y", n_y), ca.SX.sym("u", n_u), ca.SX.sym("a"), ca.SX.sym("b")
    u_i = rhs(yi, r, zero_u, gamma, param)[2]
    k = ca.cse(slope(yi, r, a * u_i + bw * u0 + d, gamma, param)[0][rows])
    stage = ca.Function("step_stage", [yi, r, d, u0, gamma, param, a, bw], [k],
                        ["y", "r", "d", "u", "gamma", "param", "a", "b"], ["k"])
    tail = None
    if split:
        yt = ca.SX.sym("y", n_y)
        gt, pt, ht = ca.SX.sym("gamma"), ca.SX.sym("param"), ca.SX.sym("dt")
        tail = ca.Function("step_tail", [yt, r, gt, pt, ht],
                           [ca.cse(split[1](yt, r, ht / 2, gt, pt))],
                           ["y", "r", "gamma", "param", "dt"], ["y_next"])
    return StepParts(first=first, stage=stage, tail=tail, moving=row_ranges(rows), A=A, b=b,
                     columns=tuple(stages.index(ci) for ci in c),
                     tail_column=stages.index(1.0) if split else -1, rows=tuple(rows))


def weighted_parts(form: WeightForm, method: str, stages: tuple[float, ...],
                   split: bool) -> StepParts:
    """The parts of the step of a loop with its weights' structure
    (:func:`oc_mod.loops.weight_form.weight_form`): the same step as :func:`step_parts`',
    with ``Theta' Phi``, the weights' norm and their outer products left to the driver.

    Parameters
    ----------
    form : WeightForm
        The loop's Functions with the weights' structure.
    method : str
        The Runge-Kutta method.
    stages : tuple of float
        The step's distinct stage fractions.
    split : bool
        Whether the weights are stepped exactly around the Runge-Kutta step (Strang).

    Returns
    -------
    StepParts
    """
    c, A, b = METHODS[method]
    ns = len(stages)
    core = form.core
    n_y, n_r, n_u = core.size1_in(0), core.size1_in(1), core.size1_in(2)
    th, m, p = form.theta, form.m, form.p
    s = ca.SX.sym("s", n_y + 3 + 2 * ns)
    y, gamma, param, dt = s[:n_y], s[n_y], s[n_y + 1], s[n_y + 2]
    r, d, Phi, v = ca.SX.sym("r", n_r), ca.SX.sym("d", n_u), ca.SX.sym("Phi", m), \
        ca.SX.sym("v", p)
    tsq = ca.SX.sym("tsq")
    zero_u = ca.SX.zeros(n_u)
    probe = core(ca.SX.sym("y", n_y), ca.SX.sym("r", n_r), ca.SX.sym("u", n_u), gamma, param,
                 ca.SX.sym("v", p), ca.SX.sym("Phi", m))[0]
    rows = [i for i in range(n_y) if not (th.start <= i < th.stop) and not probe[i].is_zero()]
    moving = rows if split else sorted(rows + list(range(th.start, th.stop)))
    u_k = core(y, r, zero_u, gamma, param, v, Phi)[2]
    sig = form.record(y, r, gamma, param, v, Phi, tsq)
    col0 = stages.index(c[0])
    if split:
        assert form.step is not None
        first_out = [sig, u_k, *form.step(y, r, dt / 2, gamma, param, Phi, v)]
        names = ["out", "u", "alpha", "g", "w"]
        first_in, first_names = [s, r, Phi, v, tsq], ["s", "r", "Phi", "v", "tsq"]
    else:
        u_p = s[n_y + 3 + col0] * u_k + s[n_y + 3 + ns + col0] * u_k + d
        k1, _, _, g, cc, dd = core(y, r, u_p, gamma, param, v, Phi)
        first_out = [k1[rows], g, cc, dd, sig, u_k]
        names = ["k", "g", "c", "decay", "out", "u"]
        first_in, first_names = [s, r, d, Phi, v, tsq], ["s", "r", "d", "Phi", "v", "tsq"]
    first = _cse_function("step_first", first_in, first_out, first_names, names)
    yi, u0, a, bw = ca.SX.sym("y", n_y), ca.SX.sym("u", n_u), ca.SX.sym("a"), ca.SX.sym("b")
    u_i = core(yi, r, zero_u, gamma, param, v, Phi)[2]
    k, _, _, g, cc, dd = core(yi, r, a * u_i + bw * u0 + d, gamma, param, v, Phi)
    stage_out, stage_names = ([k[rows]], ["k"]) if split else ([k[rows], g, cc, dd],
                                                              ["k", "g", "c", "decay"])
    stage = _cse_function("step_stage", [yi, r, d, u0, gamma, param, a, bw, Phi, v],
                          stage_out, ["y", "r", "d", "u", "gamma", "param", "a", "b", "Phi", "v"],
                          stage_names)
    tail = None
    if split:
        assert form.step is not None
        yt, gt, pt, ht = ca.SX.sym("y", n_y), ca.SX.sym("gamma"), ca.SX.sym("param"), \
            ca.SX.sym("dt")
        tail = _cse_function("step_tail", [yt, r, gt, pt, ht, Phi, v],
                             list(form.step(yt, r, ht / 2, gt, pt, Phi, v)),
                             ["y", "r", "gamma", "param", "dt", "Phi", "v"],
                             ["alpha", "g", "w"])
    return StepParts(first=first, stage=stage, tail=tail, moving=row_ranges(moving), A=A, b=b,
                     columns=tuple(stages.index(ci) for ci in c),
                     tail_column=stages.index(1.0) if split else -1, basis=form.basis,
                     weights=(th.start, m, p), damped=form.damped, rows=tuple(rows))


def _cse_function(name: str, ins: list[ca.SX], outs: list[ca.SX], in_names: list[str],
                  out_names: list[str]) -> ca.Function:
    """A Function of ``outs`` with their common subexpressions shared."""
    both = ca.cse(ca.vertcat(*[ca.densify(o) for o in outs]))
    cuts = [0]
    for o in outs:
        cuts.append(cuts[-1] + o.numel())
    return ca.Function(name, ins, [both[cuts[i]:cuts[i + 1]] for i in range(len(outs))],
                       in_names, out_names)
