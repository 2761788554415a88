"""The CasADi expressions of a loop: its basis, true uncertainty and truth plant, built
once from the user's callables on the loop's own symbols."""

from __future__ import annotations

from collections.abc import Callable
from functools import cached_property
from typing import TYPE_CHECKING, Any

import casadi as ca
import numpy as np

from oc_mod.errors import OcModInputError
from oc_mod.loops._inputs import as_sx, call_on_symbols, column, finite_somewhere
from oc_mod.loops.plant import Truth

__all__ = ["LoopExpressions"]


class LoopExpressions:
    """The expression half of :class:`~oc_mod.loops.loop.AdaptiveLoop` (a mixin)."""

    if TYPE_CHECKING:  # what the loop provides
        A: np.ndarray
        B: np.ndarray
        basis: Callable
        basis_inputs: str
        truth: Any
        uncertainty: Callable | None
        theta_star: np.ndarray | None
        Lambda: np.ndarray | None
        @property
        def x0(self) -> np.ndarray: ...

        @property
        def n(self) -> int: ...

        @property
        def p(self) -> int: ...

        @property
        def n_command(self) -> int: ...

    @cached_property
    def _symbols(self) -> tuple[ca.SX, ca.SX]:
        return ca.SX.sym("x", self.n), ca.SX.sym("u", self.p)

    def basis_expression(self) -> tuple[ca.SX, ca.SX, ca.SX]:
        """``(Phi, x, u)``: the basis on this loop's symbols (cached per loop)."""
        return self._basis

    @cached_property
    def _basis(self) -> tuple[ca.SX, ca.SX, ca.SX]:
        x, u = self._symbols
        r = ca.SX.sym("r", self.n_command)  # "x,r": the command enters the regressor
        args = {"x": (x,), "x,u": (x, u), "x,r": (x, r)}[self.basis_inputs]
        Phi = as_sx("basis", call_on_symbols("basis", self.basis, *args), 0)
        free = set(ca.symvar(Phi)) if Phi.numel() else set()
        allowed = {str(s) for s in ca.symvar(ca.vertcat(*args))}
        if any(str(s) not in allowed for s in free):
            raise OcModInputError("basis", "depends on symbols other than its argument")
        finite_somewhere("basis", Phi, ca.vertcat(*args), self._probe_points(args))
        return Phi, x, args[1] if len(args) > 1 else u

    def _probe_points(self, args: tuple) -> list[np.ndarray]:
        # the loop's initial state (a basis may be defined only where the loop flies, as
        # log(x - 0.5) is), with zero inputs
        x0 = getattr(self, "x0", None)
        if x0 is None or np.size(x0) != self.n:
            return []
        return [np.concatenate([np.ravel(np.asarray(x0, dtype=float)),
                                np.zeros(sum(a.numel() for a in args[1:]))])]

    def basis_at(self, x: ca.SX, u: ca.SX | None = None, r: ca.SX | None = None) -> ca.SX:
        """``Phi`` at the expressions ``x`` (and ``u`` or ``r``).

        Parameters
        ----------
        x : casadi.SX
            Plant state.
        u : casadi.SX, optional
            Actuator positions (``basis_inputs="x,u"``).
        r : casadi.SX, optional
            The command (``basis_inputs="x,r"``: adaptive feedforward).

        Returns
        -------
        casadi.SX
        """
        Phi, xs, second = self.basis_expression()
        if self.basis_inputs == "x":
            return ca.substitute(Phi, xs, x)
        other = r if self.basis_inputs == "x,r" else u
        if other is None:
            raise OcModInputError("basis", f"reads {self.basis_inputs[2:]}: give it")
        return ca.substitute(Phi, ca.vertcat(xs, second), ca.vertcat(x, other))

    def uncertainty_at(self, x: ca.SX) -> ca.SX:
        """The true ``f(x)`` (p x 1) of the plant form ``A x + B (u + f(x))``.

        Parameters
        ----------
        x : casadi.SX
            Plant state.

        Returns
        -------
        casadi.SX
        """
        return ca.substitute(self._uncertainty, self._symbols[0], x)

    @cached_property
    def _uncertainty(self) -> ca.SX:
        x = self._symbols[0]
        if self.uncertainty is not None:
            return as_sx("uncertainty", call_on_symbols("uncertainty", self.uncertainty, x), self.p)
        if self.theta_star is not None:
            return ca.DM(self.theta_star).T @ self.basis_at(x)  # eq. (2), eps = 0
        return ca.SX.zeros(self.p)

    def truth_expression(self) -> tuple[ca.SX, ca.SX, ca.SX]:
        """``(x_dot, x, u)``: the truth plant on this loop's symbols."""
        return self._truth

    @cached_property
    def _truth(self) -> tuple[ca.SX, ca.SX, ca.SX]:
        x, u = self._symbols
        if isinstance(self.truth, Truth):
            raise OcModInputError("truth", "has states of its own: use plant_expression()")
        if self.truth is not None:
            xdot = as_sx("truth", call_on_symbols("truth", self.truth, x, u), self.n)
        else:
            # eq. (1), with the effectiveness the law does not know (loops.effectiveness)
            BL = self.B if self.Lambda is None else self.B @ self.Lambda
            xdot = self.A @ x + BL @ (u + self._uncertainty)
        finite_somewhere("truth" if self.truth is not None else "uncertainty", xdot,
                          ca.vertcat(x, u))
        return xdot, x, u

    @property
    def n_plant(self) -> int:
        """States of the truth plant (``n``, or its own :class:`~oc_mod.loops.plant.Truth`'s)."""
        return self.truth.n_states if isinstance(self.truth, Truth) else self.n

    @property
    def truth_has_states(self) -> bool:
        """Whether the truth plant has a state of its own (a :class:`~oc_mod.loops.plant.Truth`)."""
        return isinstance(self.truth, Truth)

    def plant_expression(self) -> tuple[ca.SX, ca.SX, ca.SX, ca.SX]:
        """``(x_t_dot, x_t, u, x)``: the truth plant's state equation and the design state it
        shows the controller (``x = x_t`` unless the truth has states of its own)."""
        return self._plant

    @cached_property
    def _plant(self) -> tuple[ca.SX, ca.SX, ca.SX, ca.SX]:
        if isinstance(self.truth, Truth):
            xdot, xt, u, x = self.truth.expressions(self.n, self.p)
            finite_somewhere("truth", xdot, ca.vertcat(xt, u))
            return xdot, xt, u, x
        xdot, x, u = self._truth
        return xdot, x, u, x

    def plant_at(self, xt: ca.SX, u: ca.SX) -> tuple[ca.SX, ca.SX]:
        """``(x_t_dot, x)`` at the expressions ``x_t`` (truth state) and ``u`` (plant input).

        Parameters
        ----------
        xt : casadi.SX
            The truth plant's state (``n_plant``).
        u : casadi.SX
            What the plant receives (after actuators and delay).

        Returns
        -------
        (casadi.SX, casadi.SX)
        """
        xdot, xs, us, x = self.plant_expression()
        both = ca.substitute([xdot, x], [ca.vertcat(xs, us)], [ca.vertcat(xt, u)])
        return both[0], both[1]

    def plant_initial_state(self, x0: Any = None) -> np.ndarray:
        """The truth plant's state at t = 0 for the design state ``x0`` (the loop's).

        Parameters
        ----------
        x0 : array_like, optional
            The design state; the loop's ``x0`` by default.

        Returns
        -------
        numpy.ndarray, shape (n_plant,)
        """
        if not isinstance(self.truth, Truth):
            return self.x0 if x0 is None else column("x0", x0, self.n)
        if x0 is None:
            return self._plant_x0
        return self.truth.initial_state(column("x0", x0, self.n), self.n, self.p)

    @cached_property
    def _plant_x0(self) -> np.ndarray:
        assert isinstance(self.truth, Truth)
        return self.truth.initial_state(self.x0, self.n, self.p)

    @property
    def known_uncertainty(self) -> bool:
        """Whether ``Theta*`` is known and the law's ``B`` is the plant's (the theorem
        checks need both)."""
        return self.theta_star is not None and self.Lambda is None

