"""The adaptive-loop spec: one frozen description of a closed loop of the paper's form.

A loop is the truth plant, the baseline controller (matching gains, or PI + dynamic
inversion on a design model), the reference and error model ``(A_m, B, Q)`` the law
uses, the basis ``Phi`` (any callable on a CasADi SX vector), optional actuators, the
command, initial states, where known the true uncertainty, and the names and units of its
signals. Every tool of the toolkit takes one (``simulate``, batches, margins, gain
limits, theorem checks, the fast-adaptation analysis, the generated C, plots).

Nothing of the user's is pickled for hashing: :meth:`AdaptiveLoop.digest` hashes the
CasADi expressions the callables produce.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, fields
from functools import cached_property
from typing import Any

import numpy as np

from oc_mod.laws import Law
from oc_mod.loops._inputs import (
    CommandLike,
    evaluate_command,
    ss_labels,
)
from oc_mod.loops.baseline import inversion_baseline, matched_baseline
from oc_mod.loops.control_io import closed_loop_x0, to_nlsys
from oc_mod.loops.controller import DynamicInversion, MatchedController
from oc_mod.loops.digest import loop_digest
from oc_mod.loops.effectiveness import regressor_parts
from oc_mod.loops.expressions import LoopExpressions
from oc_mod.loops.parts import Actuators
from oc_mod.loops.reference import ReferenceModel
from oc_mod.loops.settings import (
    FlatFields,
    Presentation,
    RunDefaults,
    SignalNames,
    split_legacy,
)
from oc_mod.loops.signals import RESERVED
from oc_mod.loops.validate import validate_loop

__all__ = ["RESERVED", "AdaptiveLoop"]

@dataclass(frozen=True, eq=False, init=False)
class AdaptiveLoop(FlatFields, LoopExpressions):
    """A closed loop of the paper's form, consumed by every tool.

    Build one with :meth:`matched` (Section II) or :meth:`dynamic_inversion`
    (Section III); the fields below are what those fill in.

    Parameters
    ----------
    controller : MatchedController or DynamicInversion
        The baseline controller and reference model.
    reference : ReferenceModel
        The error model ``(A_m, B, Q)`` of the adaptive law (``P`` from eq. 23).
    basis : callable
        ``Phi(x)`` (or ``Phi(x, u)`` with ``basis_inputs="x,u"``, ``Phi(x, r)`` with
        ``"x,r"``: adaptive feedforward, the command in the regressor) on CasADi SX vectors,
        returning an ``m x 1`` expression; ``m`` is inferred.
    A, B : numpy.ndarray
        The nominal plant of ``x' = A x + B (u + f(x))`` (n x n, n x p).
    truth : callable, control.StateSpace or Truth, optional
        The plant the loop flies when it is not the design model: ``x' = F(x, u)`` (SX in,
        SX out) on the design state; or a plant with unmodelled states of its own, a
        ``control.StateSpace`` whose ``C`` (``n x n_t``) gives the design state, or a
        :class:`~oc_mod.loops.plant.Truth` ``x_t' = f(x_t, u)``, ``x = h(x_t)``
        (:mod:`oc_mod.loops.plant`). ``A, B`` then describe the model the controller is
        designed on.
    uncertainty : callable, optional
        ``f(x)``, p x 1; with ``theta_star`` alone ``f = Theta*' Phi(x)``; with neither the
        plant has none.
    theta_star : array_like, shape (m, p), optional
        The ideal weights, where known (the theorem checks need them).
    theta0 : array_like, shape (m, p), optional
        The weights at t = 0 (zero by default). The sigma- and eps1-modifications leak
        towards ``Theta = 0`` whatever ``theta0`` is (Table 1); with
        ``adaptive_gains=True`` and ``baseline=False`` the first ``n`` rows are ``-K_x'``
        and the next ``q`` rows ``-K_r'`` (``u = -Theta' [x; r; Phi]``), so initial gains
        are given here (Rohrs' ``k_x(0) = -0.65``: ``theta0[0] = 0.65``).
    Lambda : float, sequence or array_like (p, p), optional
        The control effectiveness of the plant ``x' = A x + B Lambda (u + f(x))``:
        diagonal and positive, unknown to the law (which uses ``B``); ``I`` by default
        (:mod:`oc_mod.loops.effectiveness`).
    basis_inputs : {"x", "x,u", "x,r"}
        What the basis reads: the plant state, or also the actuator positions, or also
        the command (adaptive feedforward: ``K_r`` adapted through ``Theta``).
    actuators : Actuators, optional
        Actuator dynamics, rate and position limits.
    delay : float
        The input delay, s: part of the plant, carried by every tool (a margin is the
        delay tolerated beyond it).
    names : SignalNames, optional
        Names and units of the signals (``x1``..., ``u1``..., ``r1``... and ``-``).
    run : RunDefaults, optional
        The nominal run: command, initial states, horizon, step, robustness scenario.
    view : Presentation, optional
        Label, channels, tracking pairs, divergence limits, weight limit, metrics.
    **flat
        The parts' fields by name, as before they were grouped (:mod:`oc_mod.loops.settings`):
        ``command`` (``r(t)`` or a ``(T, U)`` table interpolated as python-control does),
        ``x0``, ``xm0`` (``x_m(0) = x_0`` for matched loops), ``tf``, ``dt``,
        ``robustness``, ``state_names``..., ``channels``, ``tracking``, ``limits``,
        ``weight_limit``, ``metrics``, ``name``; each is read back as an attribute
        (``loop.tf``).

    Examples
    --------
    >>> import numpy as np, oc_mod
    >>> loop = oc_mod.AdaptiveLoop.matched([[1.0]], [[1.0]], [[-1.0]], [[1.0]],
    ...                                    basis=lambda x: x, theta_star=np.array([[0.5]]))
    >>> loop.n, loop.m, loop.p
    (1, 1, 1)
    >>> oc_mod.simulate(loop, oc_mod.MRAC(10.0), tf=2.0).stable
    True
    """

    controller: MatchedController | DynamicInversion
    reference: ReferenceModel
    basis: Callable
    A: np.ndarray
    B: np.ndarray
    truth: Any = None  # callable, control.StateSpace or Truth (Truth after __post_init__)
    uncertainty: Callable | None = None
    theta_star: np.ndarray | None = None
    theta0: np.ndarray = None  # type: ignore[assignment]  # zeros (m, p) after __post_init__
    Lambda: np.ndarray | None = None
    basis_inputs: str = "x"
    actuators: Actuators | None = None
    delay: float = 0.0
    names: SignalNames = field(default_factory=SignalNames)
    run: RunDefaults = field(default_factory=RunDefaults)
    view: Presentation = field(default_factory=Presentation)

    def __init__(self, controller: MatchedController | DynamicInversion,
                 reference: ReferenceModel, basis: Callable, A: Any, B: Any, *,
                 truth: Any = None, uncertainty: Callable | None = None,
                 theta_star: Any = None, theta0: Any = None, Lambda: Any = None,
                 basis_inputs: str = "x", actuators: Actuators | None = None,
                 delay: float = 0.0, names: SignalNames | None = None,
                 run: RunDefaults | None = None, view: Presentation | None = None,
                 **flat: Any) -> None:
        # the flat keywords (x0=, tf=, state_names=, channels=...) go to their parts
        n_kw, r_kw, v_kw, rest = split_legacy(dict(flat))
        if rest:
            raise TypeError(f"AdaptiveLoop() got an unexpected keyword argument "
                            f"{next(iter(rest))!r}")
        set_ = object.__setattr__
        for k, v in (("controller", controller), ("reference", reference), ("basis", basis),
                     ("A", A), ("B", B), ("truth", truth), ("uncertainty", uncertainty),
                     ("theta_star", theta_star), ("theta0", theta0), ("Lambda", Lambda),
                     ("basis_inputs", basis_inputs), ("actuators", actuators),
                     ("delay", delay)):
            set_(self, k, v)
        for k, part, kw in (("names", names or SignalNames(), n_kw),
                            ("run", run or RunDefaults(), r_kw),
                            ("view", view or Presentation(), v_kw)):
            set_(self, k, dataclasses.replace(part, **kw) if kw else part)
        self.__post_init__()

    # ---------------------------------------------------------------- validation
    def __post_init__(self) -> None:
        validate_loop(self)  # checked and completed in place (oc_mod.loops.validate)

    # ---------------------------------------------------------------- sizes
    @property
    def n(self) -> int:
        """Plant states."""
        return int(self.A.shape[0])

    @property
    def p(self) -> int:
        """Plant inputs."""
        return int(self.B.shape[1])

    @property
    def m(self) -> int:
        """Basis functions."""
        return int(self.basis_expression()[0].size1())

    @property
    def n_command(self) -> int:
        """Command channels."""
        return self.controller.n_command

    @property
    def n_actuator_states(self) -> int:
        """Actuator states (``p`` first-order ones, the orders of ``dynamics``, else 0)."""
        return 0 if self.actuators is None else self.actuators.n_states(self.p)

    @property
    def n_positions(self) -> int:
        """Actuator positions the controller reads (``p`` when the basis reads them,
        ``basis_inputs="x,u"``, else 0): its sensors are ``[x; positions]``."""
        return self.p if self.basis_inputs == "x,u" else 0

    @property
    def P(self) -> np.ndarray:
        """``P`` of eq. (23) for the error model."""
        return self.reference.P

    @property
    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Position limits of ``u`` (``-inf``/``inf`` when unlimited)."""
        return (self.actuators or Actuators()).bounds(self.p)

    # ---------------------------------------------------------------- command
    def command_values(self, t: np.ndarray) -> np.ndarray:
        """The command at the times ``t``, shape ``(n_command, len(t))``.

        Parameters
        ----------
        t : numpy.ndarray
            Times, s.

        Returns
        -------
        numpy.ndarray
        """
        return evaluate_command(self.command, np.atleast_1d(np.asarray(t, dtype=float)),
                                 self.n_command, "command")

    # ---------------------------------------------------------------- identity
    def digest(self) -> str:
        """A hash of what the loop builds: its CasADi expressions and numbers.

        User callables are not pickled: the Functions they produce are serialised.

        Returns
        -------
        str
        """
        return self._digest

    @cached_property
    def _digest(self) -> str:
        return loop_digest(self)

    def __hash__(self) -> int:
        return hash(self._digest)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, AdaptiveLoop):
            return NotImplemented
        same_cmd = self.command is other.command or self.command == other.command
        return bool(self._digest == other._digest and same_cmd
                    and np.array_equal(self.x0, other.x0) and np.array_equal(self.xm0, other.xm0)
                    and np.array_equal(self.theta0, other.theta0)
                    and np.array_equal(self.plant_initial_state(), other.plant_initial_state())
                    and (self.delay, self.tf, self.dt) == (other.delay, other.tf, other.dt))

    def __reduce__(self) -> tuple:
        # user callables (lambdas) reach worker processes by value
        import cloudpickle

        state = {f.name: getattr(self, f.name) for f in fields(self)}
        return (_restore, (cloudpickle.dumps(state),))

    def replace(self, **changes: Any) -> AdaptiveLoop:
        """A copy with some fields changed (``dataclasses.replace``).

        Parameters
        ----------
        **changes
            Fields and their new values.

        Returns
        -------
        AdaptiveLoop
        """
        if "channels" not in changes and any(k.endswith(("_names", "_units")) for k in changes):
            changes["channels"] = None
        if "names" in changes and "channels" not in changes:
            changes["channels"] = None
        return dataclasses.replace(self, **changes)

    def to_nlsys(self, law: Law | None = None) -> Any:
        """This loop under ``law`` as a ``control.NonlinearIOSystem`` (a delayed loop is refused).

        Parameters
        ----------
        law : Law or None, optional
            The law (``None``: baseline).

        Returns
        -------
        control.NonlinearIOSystem
            Start it from :meth:`closed_loop_x0`.
        """
        return to_nlsys(self, law)

    def closed_loop_x0(self) -> np.ndarray:
        """The closed loop's initial state (for :meth:`to_nlsys`)."""
        return closed_loop_x0(self)

    def __repr__(self) -> str:
        return (f"AdaptiveLoop({self.name!r}, n={self.n}, p={self.p}, m={self.m}, "
                f"{type(self.controller).__name__})")

    # ---------------------------------------------------------------- constructors
    @classmethod
    def matched(cls, A: Any = None, B: Any = None, Am: Any = None, Bm: Any = None,
                Q: Any = None, *, basis: Callable | None = None, plant: Any = None,
                reference: Any = None, theta_star: Any = None, Lambda: Any = None,
                baseline: bool = True, adaptive_gains: bool = False,
                uncertainty: Callable | None = None, truth: Any = None,
                actuators: Actuators | None = None, x0: Any = None, xm0: Any = None,
                command: CommandLike = None, delay: float = 0.0, tf: float = 20.0,
                dt: float = 1e-3, **kw: Any) -> AdaptiveLoop:
        """A Section II loop: ``x' = A x + B (u + f(x))``, ``u = K_x x + K_r r - Theta' Phi``.

        ``K_x`` and ``K_r`` solve the matching conditions ``A + B K_x = A_m`` and
        ``B K_r = B_m`` (eq. 8).

        Parameters
        ----------
        A, B : array_like
            The plant (or ``plant=``, a ``control.StateSpace`` with ``D = 0``).
        Am, Bm : array_like
            The reference model (or ``reference=``, a ``control.StateSpace``).
        Q : array_like, optional
            Weight of eq. (12); identity by default.
        basis : callable, optional
            ``Phi(x)`` on CasADi symbols (optional with ``adaptive_gains``).
        plant, reference : control.StateSpace, optional
            python-control systems instead of the matrices.
        Lambda : float, sequence or array_like, optional
            The plant's unknown control effectiveness: ``x' = A x + B Lambda (u + f)``.
        baseline : bool, optional
            ``False``: no baseline gains (``K_x = K_r = 0``, ``u = -Theta' Phi`` from the
            start), for a plant only ``sign(B)`` of which is known.
        adaptive_gains : bool, optional
            Adapt the state and feedforward gains too: the regressor is ``[x; r; Phi(x)]``
            (:class:`~oc_mod.loops.effectiveness.GainRegressor`), the law's ``Theta`` their
            corrections, and ``theta_star`` (of ``Phi``) is extended to the regressor's
            ideal weights when the matching conditions have a solution.
        theta_star, uncertainty, truth, actuators, x0, xm0, command, delay, tf, dt
            As for :class:`AdaptiveLoop`.
        **kw
            Further :class:`AdaptiveLoop` fields (names, units, robustness, name...).

        Returns
        -------
        AdaptiveLoop
        """
        ctrl, rm, A = matched_baseline(A, B, Am, Bm, Q, plant, reference, baseline=baseline)
        basis, theta_star, uncertainty = regressor_parts(
            ctrl, A, basis, theta_star, uncertainty, truth, Lambda, adaptive_gains, kw)
        kw = {**ss_labels(plant, reference), **{k: v for k, v in kw.items() if v is not None}}
        return cls(controller=ctrl, reference=rm, basis=basis, A=A, B=rm.B, truth=truth,
                   uncertainty=uncertainty, theta_star=theta_star, Lambda=Lambda,
                   actuators=actuators, command=command, x0=x0, xm0=xm0, delay=delay, tf=tf,
                   dt=dt, **kw)

    @classmethod
    def dynamic_inversion(cls, A: Any, B: Any, *, basis: Callable, rates: int,
                          omega: Sequence[float], zeta: Sequence[float],
                          design: tuple[Any, Any] | None = None, G: Any = None,
                          q: float = 2.0, **kw: Any) -> AdaptiveLoop:
        """A Section III loop: rate reference (82), PI + dynamic inversion (83).

        Parameters
        ----------
        A, B : array_like
            The truth plant ``x' = A x + B u`` in ``[rates; z]`` (n x n, n x p).
        basis : callable
            ``Phi`` on CasADi symbols (``basis_inputs="x,u"`` to read actuator positions).
        rates : int
            How many leading states are the controlled rates (``p`` of them).
        omega, zeta : sequence of float
            Reference-model frequencies (rad/s) and damping ratios, one per rate.
        design : (A, B), optional
            The model the inversion uses; the truth by default.
        G : array_like, optional
            Diagonal of the reference input gain; ``K_i`` by default (PAPER_NOTES).
        q : float
            ``Q = q I`` (eq. 88 uses 2).
        **kw
            Further :class:`AdaptiveLoop` fields.

        Returns
        -------
        AdaptiveLoop
        """
        ctrl, ref, A, B = inversion_baseline(A, B, rates, omega, zeta, design, G, q)
        return cls(controller=ctrl, reference=ref, basis=basis, A=A, B=B, **kw)


def _restore(blob: bytes) -> AdaptiveLoop:
    import cloudpickle

    return AdaptiveLoop(**cloudpickle.loads(blob))
