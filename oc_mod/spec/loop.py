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
import hashlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, fields
from functools import cached_property

import casadi as ca
import numpy as np

from oc_mod.errors import OcModInputError
from oc_mod.models.reference import ReferenceModel
from oc_mod.spec.controller import DynamicInversion, MatchedController
from oc_mod.spec.parts import Actuators, Channel, Limit, Robustness
from oc_mod.validation import as_matrix, check_positive, frozen

__all__ = ["RESERVED", "AdaptiveLoop"]

#: Generic signal names of every result; a channel may not take one (``r`` and
#: ``tracking_error_l2`` excepted: a loop may name its own, as the GTM's yaw rate).
RESERVED = frozenset({"x", "x_m", "x_m_int", "u", "u_c", "command", "theta_norm", "J", "e",
                      "Phi", "Theta", "f", "eps", "w_tilde", "tracking_error"})


def _column(name: str, value: object, size: int | None = None) -> np.ndarray:
    try:
        arr = np.ravel(np.asarray(value, dtype=float))
    except (TypeError, ValueError):
        raise OcModInputError(name, f"must be numbers, got {value!r}") from None
    if size is not None and arr.size != size:
        raise OcModInputError(name, f"must have {size} entries, got {arr.size}")
    if not np.all(np.isfinite(arr)):
        raise OcModInputError(name, "contains NaN or infinite entries")
    return frozen(arr)


def _as_sx(name: str, value: object, rows: int) -> ca.SX:
    """A callable's result as an SX column of ``rows``, or a clear error."""
    if isinstance(value, (list, tuple)) or (isinstance(value, np.ndarray)
                                            and value.dtype == object):
        try:
            value = ca.vertcat(*[ca.SX(v) if not isinstance(v, ca.SX) else v
                                 for v in np.ravel(np.asarray(value, dtype=object))])
        except Exception as exc:
            raise OcModInputError(name, f"returned something that is not a CasADi expression "
                                  f"({exc})") from None
    try:
        sx = ca.SX(value)
    except Exception:
        raise OcModInputError(name, f"must return a CasADi expression, got "
                              f"{type(value).__name__}") from None
    if sx.size2() != 1 or (rows and sx.size1() != rows):
        want = f"{rows} x 1" if rows else "a column (m x 1)"
        raise OcModInputError(name, f"must return {want}, got {sx.size1()} x {sx.size2()}")
    return sx


def _call(name: str, fn: Callable, *args: ca.SX) -> object:
    try:
        return fn(*args)
    except OcModInputError:
        raise
    except Exception as exc:
        raise OcModInputError(name, f"cannot take a CasADi symbol ({type(exc).__name__}: "
                              f"{exc}); write it with casadi functions (ca.fabs, ca.tanh, ...)"
                              ) from None


def _ss_matrices(name: str, sys: object, rows: int | None = None) -> tuple[np.ndarray, np.ndarray]:
    """``(A, B)`` of a python-control ``StateSpace`` without feedthrough."""
    if not all(hasattr(sys, k) for k in ("A", "B", "C", "D")):
        raise OcModInputError(name, f"must be a control.StateSpace, got {type(sys).__name__}")
    A, B, D = (np.atleast_2d(np.asarray(getattr(sys, k), dtype=float)) for k in "ABD")
    if D.size and np.any(D != 0):
        raise OcModInputError(name, "has a feedthrough D != 0; the loop's plant and reference "
                              "are strictly proper")
    if rows is not None and A.shape[0] != rows:
        raise OcModInputError(name, f"has {A.shape[0]} states, expected {rows}")
    return A, B


@dataclass(frozen=True, eq=False)
class AdaptiveLoop:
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
        ``Phi(x)`` (or ``Phi(x, u)`` with ``basis_inputs="x,u"``) on CasADi SX vectors,
        returning an ``m x 1`` expression; ``m`` is inferred.
    A, B : numpy.ndarray
        The nominal plant of ``x' = A x + B (u + f(x))`` (n x n, n x p).
    truth : callable, optional
        A general truth ``x' = F(x, u)`` (SX in, SX out); ``A, B`` then describe the model
        the controller is designed on.
    uncertainty : callable, optional
        ``f(x)``, p x 1; with ``theta_star`` alone ``f = Theta*' Phi(x)``; with neither the
        plant has none.
    theta_star : array_like, shape (m, p), optional
        The ideal weights, where known (the theorem checks need them).
    basis_inputs : {"x", "x,u"}
        What the basis reads: the plant state, or also the actuator positions.
    actuators : Actuators, optional
        Rate and position limits.
    command : callable, optional
        ``r(t)`` for an array of times (a scalar-time callable works too, more slowly);
        zero when omitted.
    x0, xm0 : array_like, optional
        Initial plant state (zero) and controller state (``x_m(0) = x_0`` for matched
        loops, rest for dynamic inversion).
    delay, tf, dt : float
        Default input delay, horizon and step of a run, s.
    state_names, state_units, input_names, input_units, command_names, command_units
        Names and units of the signals (``x1``..., ``u1``..., ``r1``... and ``-``).
    channels : tuple of Channel, optional
        Named signals of results (built from the names when omitted).
    tracking : tuple of (str, str), optional
        ``(reference channel, tracked channel)`` pairs: the tracking error of the gain
        limit, the delay margin and the plots.
    limits : tuple of Limit, optional
        Where a run counts as diverged (default ``|x| > 1e6``).
    weight_limit : float
        Largest ``||Theta||_F`` of a run in range.
    robustness : Robustness
        The delay-margin and gain-limit scenario.
    metrics : callable, optional
        ``metrics(result) -> dict`` of this loop (generic figures by default).
    name : str
        Label.
    """

    controller: MatchedController | DynamicInversion
    reference: ReferenceModel
    basis: Callable
    A: np.ndarray
    B: np.ndarray
    truth: Callable | None = None
    uncertainty: Callable | None = None
    theta_star: np.ndarray | None = None
    basis_inputs: str = "x"
    actuators: Actuators | None = None
    command: Callable | None = None
    x0: np.ndarray | None = None
    xm0: np.ndarray | None = None
    delay: float = 0.0
    tf: float = 20.0
    dt: float = 1e-3
    state_names: tuple[str, ...] | None = None
    state_units: tuple[str, ...] | None = None
    input_names: tuple[str, ...] | None = None
    input_units: tuple[str, ...] | None = None
    command_names: tuple[str, ...] | None = None
    command_units: tuple[str, ...] | None = None
    channels: tuple[Channel, ...] | None = None
    tracking: tuple[tuple[str, str], ...] | None = None
    limits: tuple[Limit, ...] | None = None
    weight_limit: float = 1e6
    robustness: Robustness = field(default_factory=Robustness)
    metrics: Callable | None = None
    name: str = "custom"

    # ---------------------------------------------------------------- validation
    def __post_init__(self) -> None:
        set_ = object.__setattr__
        A = as_matrix("A", self.A)
        if A.shape[0] != A.shape[1]:
            raise OcModInputError("A", f"must be square, got {A.shape[0]}x{A.shape[1]}")
        n = A.shape[0]
        B = as_matrix("B", self.B, (n, None))
        set_(self, "A", frozen(A))
        set_(self, "B", frozen(B))
        p = B.shape[1]
        if not isinstance(self.controller, (MatchedController, DynamicInversion)):
            raise OcModInputError("controller", "must be a MatchedController or a "
                                  "DynamicInversion")
        if not isinstance(self.reference, ReferenceModel):
            raise OcModInputError("reference", "must be a ReferenceModel (A_m, B, Q)")
        if self.reference.p != p:
            raise OcModInputError("reference", f"its B has {self.reference.p} columns, the "
                                  f"plant has {p} inputs")
        if self.basis_inputs not in ("x", "x,u"):
            raise OcModInputError("basis_inputs", f"must be 'x' or 'x,u', got "
                                  f"{self.basis_inputs!r}")
        if self.actuators is not None:
            if not isinstance(self.actuators, Actuators):
                raise OcModInputError("actuators", "must be an oc_mod.Actuators")
            size = self.actuators.size()
            if size is not None and size != p:
                raise OcModInputError("actuators", f"describe {size} inputs, the plant has {p}")
        if self.basis_inputs == "x,u" and not (self.actuators and self.actuators.dynamic):
            raise OcModInputError("basis_inputs", "'x,u' reads actuator positions: give "
                                  "actuators with a rate")
        if not callable(self.basis):
            raise OcModInputError("basis", "must be a callable Phi(x) returning a CasADi "
                                  "expression")
        m = self.basis_expression()[0].size1()
        if m == 0:
            raise OcModInputError("basis", "returned an empty vector")
        if self.theta_star is not None:
            ts = as_matrix("theta_star", np.reshape(np.asarray(self.theta_star, dtype=float),
                                                    (m, -1)) if np.size(self.theta_star) == m * p
                           else self.theta_star, (m, p))
            set_(self, "theta_star", frozen(ts))
            if self.basis_inputs != "x" and self.uncertainty is None:
                raise OcModInputError("theta_star", "f = Theta*' Phi needs a basis of x only; "
                                      "give uncertainty=")
        for name in ("truth", "uncertainty", "command", "metrics"):
            v = getattr(self, name)
            if v is not None and not callable(v):
                raise OcModInputError(name, f"must be callable, got {type(v).__name__}")
        self.truth_expression()  # validates truth and uncertainty
        set_(self, "x0", _column("x0", np.zeros(n) if self.x0 is None else self.x0, n))
        nc = self.controller.n_state
        xm0 = self.controller.initial_state(self.x0) if self.xm0 is None else self.xm0
        set_(self, "xm0", _column("xm0", xm0, nc))
        for name in ("delay", "tf", "dt"):
            check_positive(name, getattr(self, name), allow_zero=name == "delay")
        q = self.controller.n_command
        names = {"state": (n, self.state_names, self.state_units, "x"),
                 "input": (p, self.input_names, self.input_units, "u"),
                 "command": (q, self.command_names, self.command_units, "r")}
        for kind, (size, nm, un, stem) in names.items():
            nm = tuple(f"{stem}{i + 1}" for i in range(size)) if nm is None else tuple(nm)
            un = ("-",) * size if un is None else tuple(un)
            if len(nm) != size or len(un) != size:
                raise OcModInputError(f"{kind}_names", f"need {size} names and units, got "
                                      f"{len(nm)} and {len(un)}")
            set_(self, f"{kind}_names", nm)
            set_(self, f"{kind}_units", un)
        if self.channels is None:
            set_(self, "channels", self._default_channels())
        seen: set[str] = set()
        for c in self.channels:  # type: ignore[union-attr]
            if c.name in RESERVED or c.name in seen:
                raise OcModInputError("channels", f"name {c.name!r} is "
                                      + ("taken by a generic signal" if c.name in RESERVED
                                         else "used twice"))
            seen.add(c.name)
        if self.tracking is None:
            k = self.controller.n_tracked
            set_(self, "tracking", tuple((f"{s}_m", s) for s in self.state_names[:k]))  # type: ignore[index]
        for ref, out in self.tracking:  # type: ignore[union-attr]
            for c in (ref, out):
                if c not in seen:
                    raise OcModInputError("tracking", f"{c!r} is not a channel of the loop")
        if self.limits is None:
            set_(self, "limits", (Limit("|x| beyond 1e+06", "x", tuple(range(n)), 1e6),))
        check_positive("weight_limit", self.weight_limit)
        self.command_values(np.array([0.0, self.dt]))  # validates the command

    def _default_channels(self) -> tuple[Channel, ...]:
        k = self.controller.n_tracked
        ch = [Channel(s, u, "x", i) for i, (s, u) in
              enumerate(zip(self.state_names, self.state_units, strict=True))]  # type: ignore[arg-type]
        ch += [Channel(f"{s}_m", u, "x_m", i) for i, (s, u) in
               enumerate(zip(self.state_names[:k], self.state_units[:k], strict=True))]  # type: ignore[index]
        for j, (s, u) in enumerate(zip(self.input_names, self.input_units, strict=True)):  # type: ignore[arg-type]
            ch += [Channel(s, u, "u", j), Channel(f"{s}_cmd", u, "u_c", j)]
        ch += [Channel(s, u, "r", j) for j, (s, u) in
               enumerate(zip(self.command_names, self.command_units, strict=True))]  # type: ignore[arg-type]
        return tuple(ch)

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
        """Actuator states (``p`` with rate dynamics, else 0)."""
        return self.p if self.actuators is not None and self.actuators.dynamic else 0

    @property
    def P(self) -> np.ndarray:
        """``P`` of eq. (23) for the error model."""
        return self.reference.P

    @property
    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """Position limits of ``u`` (``-inf``/``inf`` when unlimited)."""
        return (self.actuators or Actuators()).bounds(self.p)

    # ---------------------------------------------------------------- expressions
    @cached_property
    def _symbols(self) -> tuple[ca.SX, ca.SX]:
        return ca.SX.sym("x", self.n), ca.SX.sym("u", self.p)

    def basis_expression(self) -> tuple[ca.SX, ca.SX, ca.SX]:
        """``(Phi, x, u)``: the basis on this loop's symbols (cached per loop)."""
        return self._basis

    @cached_property
    def _basis(self) -> tuple[ca.SX, ca.SX, ca.SX]:
        x, u = self._symbols
        args = (x,) if self.basis_inputs == "x" else (x, u)
        Phi = _as_sx("basis", _call("basis", self.basis, *args), 0)
        free = set(ca.symvar(Phi)) if Phi.numel() else set()
        allowed = {str(s) for s in ca.symvar(ca.vertcat(*args))}
        if any(str(s) not in allowed for s in free):
            raise OcModInputError("basis", "depends on symbols other than its argument")
        _finite_somewhere("basis", Phi, ca.vertcat(*args))
        return Phi, x, u

    def basis_at(self, x: ca.SX, u: ca.SX | None = None) -> ca.SX:
        """``Phi`` at the expressions ``x`` (and ``u``).

        Parameters
        ----------
        x : casadi.SX
            Plant state.
        u : casadi.SX, optional
            Actuator positions (``basis_inputs="x,u"``).

        Returns
        -------
        casadi.SX
        """
        Phi, xs, us = self.basis_expression()
        if self.basis_inputs == "x":
            return ca.substitute(Phi, xs, x)
        return ca.substitute(Phi, ca.vertcat(xs, us), ca.vertcat(x, u))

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
            return _as_sx("uncertainty", _call("uncertainty", self.uncertainty, x), self.p)
        if self.theta_star is not None:
            return ca.DM(self.theta_star).T @ self.basis_at(x)  # eq. (2), eps = 0
        return ca.SX.zeros(self.p)

    def truth_expression(self) -> tuple[ca.SX, ca.SX, ca.SX]:
        """``(x_dot, x, u)``: the truth plant on this loop's symbols."""
        return self._truth

    @cached_property
    def _truth(self) -> tuple[ca.SX, ca.SX, ca.SX]:
        x, u = self._symbols
        if self.truth is not None:
            xdot = _as_sx("truth", _call("truth", self.truth, x, u), self.n)
        else:
            xdot = self.A @ x + self.B @ (u + self._uncertainty)  # eq. (1)
        _finite_somewhere("truth" if self.truth is not None else "uncertainty", xdot,
                          ca.vertcat(x, u))
        return xdot, x, u

    @property
    def known_uncertainty(self) -> bool:
        """Whether ``Theta*`` is known (the theorem checks need it)."""
        return self.theta_star is not None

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
        return _evaluate_command(self.command, np.atleast_1d(np.asarray(t, dtype=float)),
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
        from oc_mod.spec.build import loop_functions

        # The OCM loop holds the plant, the truth f, the controller, the basis, the law's
        # P, B and A_m, and the actuators; of the extended recording only Theta* is not in
        # it. Its Functions are memoised on the loop, so a later OCM run reuses them.
        fns = loop_functions(self, "ocm")
        h = hashlib.sha256()
        for f in (fns.rhs, fns.out):
            h.update(f.serialize().encode())
        h.update(np.asarray(self.reference.Q).tobytes())
        h.update(b"none" if self.theta_star is None else np.asarray(self.theta_star).tobytes())
        return h.hexdigest()[:20]

    def __hash__(self) -> int:
        return hash(self._digest)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, AdaptiveLoop):
            return NotImplemented
        same_cmd = self.command is other.command or self.command == other.command
        return bool(self._digest == other._digest and same_cmd
                    and np.array_equal(self.x0, other.x0) and np.array_equal(self.xm0, other.xm0)
                    and (self.delay, self.tf, self.dt) == (other.delay, other.tf, other.dt))

    def __reduce__(self) -> tuple:
        # user callables (lambdas) reach worker processes by value
        import cloudpickle

        state = {f.name: getattr(self, f.name) for f in fields(self)}
        return (_restore, (cloudpickle.dumps(state),))

    def replace(self, **changes: object) -> AdaptiveLoop:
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
        return dataclasses.replace(self, **changes)

    def to_nlsys(self, law: object = None) -> object:
        """This loop under ``law`` as a ``control.NonlinearIOSystem`` (no input delay).

        Parameters
        ----------
        law : AdaptiveLaw or None, optional
            The law (``None``: baseline).

        Returns
        -------
        control.NonlinearIOSystem
            Start it from :meth:`closed_loop_x0`.
        """
        from oc_mod.spec.control_io import to_nlsys

        return to_nlsys(self, law)

    def closed_loop_x0(self) -> np.ndarray:
        """The closed loop's initial state (for :meth:`to_nlsys`)."""
        from oc_mod.spec.control_io import closed_loop_x0

        return closed_loop_x0(self)

    def __repr__(self) -> str:
        return (f"AdaptiveLoop({self.name!r}, n={self.n}, p={self.p}, m={self.m}, "
                f"{type(self.controller).__name__})")

    # ---------------------------------------------------------------- constructors
    @classmethod
    def matched(cls, A: object = None, B: object = None, Am: object = None, Bm: object = None,
                Q: object = None, *, basis: Callable, plant: object = None,
                reference: object = None, theta_star: object = None,
                uncertainty: Callable | None = None, truth: Callable | None = None,
                actuators: Actuators | None = None, x0: object = None, xm0: object = None,
                command: Callable | None = None, delay: float = 0.0, tf: float = 20.0,
                dt: float = 1e-3, **kw: object) -> AdaptiveLoop:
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
        basis : callable
            ``Phi(x)`` on CasADi symbols.
        plant, reference : control.StateSpace, optional
            python-control systems instead of the matrices.
        theta_star, uncertainty, truth, actuators, x0, xm0, command, delay, tf, dt
            As for :class:`AdaptiveLoop`.
        **kw
            Further :class:`AdaptiveLoop` fields (names, units, robustness, name...).

        Returns
        -------
        AdaptiveLoop
        """
        if plant is not None:
            if A is not None or B is not None:
                raise OcModInputError("plant", "give plant= or A and B, not both")
            A, B = _ss_matrices("plant", plant)
        if A is None or B is None:
            raise OcModInputError("A", "the plant is missing: give A and B, or plant=")
        A = as_matrix("A", A)
        n = A.shape[0]
        if reference is not None:
            if Am is not None or Bm is not None:
                raise OcModInputError("reference", "give reference= or Am and Bm, not both")
            Am, Bm = _ss_matrices("reference", reference, rows=n)
        if Am is None:
            raise OcModInputError("Am", "the reference model is missing: give Am and Bm, or "
                                  "reference=")
        rm = ReferenceModel(Am, B, np.eye(n) if Q is None else Q)
        A = as_matrix("A", A, (rm.n, rm.n))
        Bm = rm.B if Bm is None else as_matrix("Bm", Bm, (rm.n, None))
        Kx, *_ = np.linalg.lstsq(rm.B, rm.Am - A, rcond=None)
        if np.max(np.abs(A + rm.B @ Kx - rm.Am)) > 1e-9 * max(1.0, np.max(np.abs(rm.Am))):
            raise OcModInputError("A", "does not satisfy the matching condition A + B Kx = Am "
                                  "for any Kx (Am - A is not in the range of B)")
        Kr, *_ = np.linalg.lstsq(rm.B, Bm, rcond=None)
        if np.max(np.abs(rm.B @ Kr - Bm)) > 1e-9 * max(1.0, np.max(np.abs(Bm))):
            raise OcModInputError("Bm", "B Kr = Bm has no solution (Bm is not in the range "
                                  "of B)")
        ctrl = MatchedController(Kx, Kr, rm.Am, Bm, rm.B)
        return cls(controller=ctrl, reference=rm, basis=basis, A=A, B=rm.B, truth=truth,
                   uncertainty=uncertainty, theta_star=theta_star, actuators=actuators,
                   command=command, x0=x0, xm0=xm0, delay=delay, tf=tf, dt=dt, **kw)

    @classmethod
    def dynamic_inversion(cls, A: object, B: object, *, basis: Callable, rates: int,
                          omega: Sequence[float], zeta: Sequence[float],
                          design: tuple[object, object] | None = None, G: object = None,
                          q: float = 2.0, **kw: object) -> AdaptiveLoop:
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
        from oc_mod.models.reference import gtm_rate_loop, rate_loop_gains

        A = as_matrix("A", A)
        B = as_matrix("B", B, (A.shape[0], None))
        dA, dB = (A, B) if design is None else (as_matrix("design A", design[0], A.shape),
                                                as_matrix("design B", design[1], B.shape))
        k = int(rates)
        if not 1 <= k <= A.shape[0] or B.shape[1] != k:
            raise OcModInputError("rates", f"must equal the number of inputs ({B.shape[1]}) "
                                  f"and not exceed the states ({A.shape[0]}), got {rates}")
        Kp, Ki = rate_loop_gains(omega, zeta)
        if Kp.shape[0] != k:
            raise OcModInputError("omega", f"needs one frequency per rate ({k})")
        G = np.diag(Ki) if G is None else _column("G", G, k)
        ctrl = DynamicInversion(dA[:k, :k], dA[:k, k:], dB[:k], np.diag(Kp), np.diag(Ki), G)
        return cls(controller=ctrl, reference=gtm_rate_loop(omega, zeta, q), basis=basis,
                   A=A, B=B, **kw)


def _finite_somewhere(name: str, expr: ca.SX, args: ca.SX) -> None:
    """Refuse an expression that is NaN or infinite at every one of a few points: what a
    callable gives when it converts a CasADi symbol with float() or math (NaN, silently)."""
    f = ca.Function("probe", [args], [expr])
    rng = np.random.default_rng(0)
    points = [np.zeros(args.numel())] + [0.3 * rng.normal(size=args.numel()) for _ in range(3)]
    if not any(np.all(np.isfinite(np.asarray(f(pt), dtype=float))) for pt in points):
        raise OcModInputError(name, "is NaN or infinite at every point tried (float() or math "
                              "on a CasADi symbol gives NaN: use casadi functions such as "
                              "ca.sin, ca.fabs)")


def _restore(blob: bytes) -> AdaptiveLoop:
    import cloudpickle

    return AdaptiveLoop(**cloudpickle.loads(blob))


def _evaluate_command(command: Callable | None, t: np.ndarray, q: int, name: str) -> np.ndarray:
    """``command(t)`` as a finite ``(q, len(t))`` array, vectorised when it can be."""
    N = t.size
    if command is None:
        return np.zeros((q, N))
    arr = None
    try:
        arr = _shape(np.asarray(command(t), dtype=float), q, N)
    except Exception:
        arr = None
    if arr is None:
        try:
            cols = [np.ravel(np.asarray(command(float(tk)), dtype=float)) for tk in t]
        except Exception as exc:
            raise OcModInputError(name, f"r(t) failed at a time ({type(exc).__name__}: {exc})"
                                  ) from None
        if any(c.size != q for c in cols):
            raise OcModInputError(name, f"must give {q} value(s) per time, got "
                                  f"{next(c.size for c in cols if c.size != q)}")
        arr = np.stack(cols, axis=1)
    if not np.all(np.isfinite(arr)):
        raise OcModInputError(name, "r(t) is NaN or infinite somewhere")
    return arr


def _shape(arr: np.ndarray, q: int, N: int) -> np.ndarray | None:
    if arr.shape == (q, N):
        return arr
    if arr.shape == (N, q):
        return arr.T
    if arr.ndim == 1 and q == 1 and arr.size == N:
        return arr[None, :]
    if arr.size == q:  # a constant command
        return np.repeat(arr.reshape(q, 1), N, axis=1)
    if arr.ndim >= 1 and arr.shape[0] != q and (arr.ndim == 1 or arr.shape[-1] == N):
        raise OcModInputError("command", f"must give {q} value(s) per time, got shape "
                              f"{arr.shape} for {N} times")
    return None
