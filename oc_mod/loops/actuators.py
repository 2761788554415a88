"""Actuators between the controller and the plant: first-order lags (eq. 84) or any stable,
strictly proper model per input, with rate and position limits."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import casadi as ca
import numpy as np

from oc_mod.errors import OcModInputError
from oc_mod.validation import check_positive, frozen

__all__ = ["ActuatorModel", "Actuators"]


@dataclass(frozen=True, eq=False)
class Actuators:
    """Actuators between the controller and the plant (84): a first-order bandwidth, a rate
    limit and position limits, each named as what it is.

    The actuator state follows ``u_act' = clip(bandwidth (sat(u_c) - u_act), -rate_limit,
    rate_limit)``, ``sat`` the position limits (eq. 84 with a rate limit). The explicit
    Runge-Kutta step combines clipped stage derivatives with positive weights, so a sampled
    actuator never moves faster than its rate limit.

    Parameters
    ----------
    bandwidth : sequence of float or None
        First-order bandwidths ``Lambda`` (1/s), one per input; ``None``: no dynamics (the
        plant receives the saturated command).
    lower, upper : sequence of float or None
        Position limits on the model's input ``u`` (its units); ``None``: unlimited.
    ideal : bool
        The plant receives ``sat(u_c)`` even though the actuator state is integrated (it
        then only feeds a basis that reads actuator positions).
    rate_limit : sequence of float or None
        Largest actuator rate, in the input's units per second, one per input (needs
        ``bandwidth`` or ``dynamics``: a rate-limited actuator has a state); ``None``:
        unlimited.
    dynamics : sequence of control.TransferFunction or control.StateSpace, optional
        Any stable, strictly proper SISO system per input instead of ``bandwidth``: its
        output is the actuator position, its input ``sat(u_c)`` (the position limits act on
        the command, as with ``bandwidth``). An all-pole system ``b0 / (s^k + ... + a0)``
        (the usual second-order actuator ``wn^2 / (s^2 + 2 zeta wn s + wn^2)``) is realised
        in the position and its derivatives, and ``rate_limit`` clips the position's rate;
        a system with zeros takes no rate limit (it has no rate state).

    Examples
    --------
    A second-order actuator, 60 rad/s and damping 0.7, rate limited to 60 deg/s:

    >>> import control as ct
    >>> act = Actuators(dynamics=(ct.tf([3600], [1, 84, 3600]),), rate_limit=(60.0,))
    >>> act.n_states(1)
    2
    """

    bandwidth: tuple[float, ...] | None = None
    lower: tuple[float, ...] | None = None
    upper: tuple[float, ...] | None = None
    ideal: bool = False
    rate_limit: tuple[float, ...] | None = None
    dynamics: tuple[Any, ...] | None = None

    def __post_init__(self) -> None:
        if self.dynamics is not None:
            if self.bandwidth is not None:
                raise OcModInputError("actuators", "give bandwidth= (first order) or "
                                      "dynamics=, not both")
            object.__setattr__(self, "dynamics", tuple(
                _realise(f"dynamics[{i}]", g) for i, g in enumerate(_as_tuple(self.dynamics))))
        elif self.bandwidth is not None and any(not _is_number(b) for b in
                                                 _as_tuple(self.bandwidth)):
            raise OcModInputError("bandwidth", "takes numbers (first-order bandwidths, 1/s); "
                                  "an actuator model goes in dynamics=(G1, G2, ...)")
        for name in ("bandwidth", "lower", "upper", "rate_limit"):
            v = getattr(self, name)
            if v is not None:
                arr = np.ravel(np.asarray(v, dtype=float))
                object.__setattr__(self, name, tuple(float(a) for a in arr))
        for name in ("bandwidth", "rate_limit"):
            for i, r in enumerate(getattr(self, name) or ()):
                check_positive(f"{name}[{i}]", r)
        if self.rate_limit is not None:
            channels = self.bandwidth if self.dynamics is None else self.dynamics
            if channels is None:
                raise OcModInputError("rate_limit", "a rate-limited actuator has a state: give "
                                      "its bandwidth= or dynamics= too (one per input)")
            if len(self.rate_limit) != len(channels):
                raise OcModInputError("rate_limit", f"needs one entry per input "
                                      f"({len(channels)}), got {len(self.rate_limit)}")
            for i, d in enumerate(self.dynamics or ()):
                if not d.all_pole:
                    raise OcModInputError(f"dynamics[{i}]", "has zeros: a rate limit needs the "
                                          "position's rate as a state (an all-pole system)")
        if (self.lower is None) != (self.upper is None):
            raise OcModInputError("actuators", "give both lower and upper limits, or neither")
        if self.lower is not None and self.upper is not None:
            if len(self.lower) != len(self.upper):
                raise OcModInputError("actuators", "lower and upper need one entry per input")
            for i, (lo, hi) in enumerate(zip(self.lower, self.upper, strict=True)):
                if not lo < 0.0 < hi:
                    raise OcModInputError(f"limits[{i}]", f"need lower < 0 < upper (the "
                                          f"model's u is a perturbation), got {lo:g}, {hi:g}")

    def size(self) -> int | None:
        """Inputs described (``None`` if nothing fixes it)."""
        for v in (self.bandwidth, self.dynamics, self.lower):
            if v is not None:
                return len(v)
        return None

    @property
    def dynamic(self) -> bool:
        """Whether the actuators have a state."""
        return self.bandwidth is not None or self.dynamics is not None

    def n_states(self, p: int) -> int:
        """Actuator states of ``p`` inputs (one each with ``bandwidth``, the orders with
        ``dynamics``, none without).

        Parameters
        ----------
        p : int
            Inputs.

        Returns
        -------
        int
        """
        if self.dynamics is not None:
            return sum(d.order for d in self.dynamics)
        return p if self.bandwidth is not None else 0

    def position(self, state: ca.SX) -> ca.SX:
        """The actuator positions from their states (``p x 1``).

        Parameters
        ----------
        state : casadi.SX
            The actuator states.

        Returns
        -------
        casadi.SX
        """
        if self.dynamics is None:
            return state
        out, i = [], 0
        for d in self.dynamics:
            out.append(ca.mtimes(ca.DM(d.C), state[i:i + d.order]))
            i += d.order
        return ca.vertcat(*out)

    def state_rate(self, command: ca.SX, state: ca.SX) -> ca.SX:
        """``u_act'``: the bandwidth toward ``command``, clipped at the rate limit.

        Parameters
        ----------
        command : casadi.SX
            The position-limited command ``sat(u_c)``.
        state : casadi.SX
            The actuator positions.

        Returns
        -------
        casadi.SX
        """
        if self.dynamics is not None:
            return self._model_rate(command, state)
        if self.bandwidth is None:
            raise OcModInputError("actuators", "an actuator without bandwidth= has no state")
        rate = ca.DM(np.diag(self.bandwidth)) @ (command - state)  # eq. (84)
        if self.rate_limit is None:
            return rate
        limit = ca.DM(np.asarray(self.rate_limit, dtype=float))
        return ca.fmin(ca.fmax(rate, -limit), limit)

    def _model_rate(self, command: ca.SX, state: ca.SX) -> ca.SX:
        parts, i = [], 0
        for j, d in enumerate(self.dynamics or ()):
            z = state[i:i + d.order]
            zdot = ca.mtimes(ca.DM(d.A), z) + ca.DM(d.B) * command[j]
            if self.rate_limit is not None:  # all-pole: the first state is the position
                lim = float(self.rate_limit[j])
                zdot = ca.vertcat(ca.fmin(ca.fmax(zdot[0], -lim), lim), zdot[1:])
            parts.append(zdot)
            i += d.order
        return ca.vertcat(*parts)

    def bounds(self, p: int) -> tuple[np.ndarray, np.ndarray]:
        """``(lower, upper)`` as arrays of ``p`` (``-inf``/``inf`` when unlimited).

        Parameters
        ----------
        p : int
            Inputs.

        Returns
        -------
        (numpy.ndarray, numpy.ndarray)
        """
        if self.lower is None:
            return np.full(p, -np.inf), np.full(p, np.inf)
        return frozen(self.lower), frozen(self.upper)


@dataclass(frozen=True)
class ActuatorModel:
    """One actuator's realisation: ``z' = A z + B u``, position ``C z``.

    Attributes
    ----------
    A, B, C : numpy.ndarray
        The realisation (``order x order``, ``order x 1``, ``1 x order``).
    all_pole : bool
        Whether ``z`` is the position and its derivatives (``C = [1 0 ...]``).
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    all_pole: bool

    @property
    def order(self) -> int:
        """States."""
        return int(self.A.shape[0])


def _as_tuple(v: Any) -> tuple:
    return tuple(v) if isinstance(v, (list, tuple)) else (v,)


def _is_number(v: Any) -> bool:
    try:
        float(v)
    except (TypeError, ValueError):
        return False
    return True


def _realise(name: str, g: Any) -> ActuatorModel:
    # an all-pole b0 / (s^k + ... + a0) in the position and its derivatives (the rate is a
    # state, so a rate limit clips it); otherwise the controllable canonical form
    if isinstance(g, ActuatorModel):
        return g
    import control as ct

    if not isinstance(g, (ct.TransferFunction, ct.StateSpace)):
        raise OcModInputError(name, f"must be a control.TransferFunction or StateSpace, got "
                              f"{type(g).__name__}")
    if g.ninputs != 1 or g.noutputs != 1:
        raise OcModInputError(name, f"must be single-input single-output, got {g.ninputs} "
                              f"inputs and {g.noutputs} outputs")
    if not g.isctime(strict=False) or (g.dt not in (0, None) and g.dt is not False):
        raise OcModInputError(name, "must be continuous-time (dt = 0)")
    tf = ct.tf(g) if isinstance(g, ct.StateSpace) else g
    num = np.trim_zeros(np.atleast_1d(np.squeeze(np.asarray(tf.num[0][0], dtype=float))), "f")
    den = np.trim_zeros(np.atleast_1d(np.squeeze(np.asarray(tf.den[0][0], dtype=float))), "f")
    if num.size == 0:
        raise OcModInputError(name, "is zero: no position would follow the command")
    k = den.size - 1
    if num.size > k:
        raise OcModInputError(name, f"is not strictly proper (numerator degree {num.size - 1}, "
                              f"denominator {k}): an actuator's position lags its command")
    num, den = num / den[0], den / den[0]
    if np.any(np.real(np.roots(den)) >= 0):
        raise OcModInputError(name, f"is not stable (poles {np.roots(den).tolist()}): an "
                              "actuator model must be")
    A = np.zeros((k, k))
    A[:-1, 1:] = np.eye(k - 1)
    A[-1, :] = -den[:0:-1]  # z_k' = -a0 z1 - a1 z2 - ...
    B = np.zeros((k, 1))
    all_pole = num.size == 1
    if all_pole:  # z = [y, y', ...]: y^(k) = -sum a_i y^(i) + b0 u
        B[-1, 0] = num[0]
        C = np.zeros((1, k))
        C[0, 0] = 1.0
    else:  # controllable canonical: y = sum b_i z_(i+1)
        B[-1, 0] = 1.0
        C = np.zeros((1, k))
        C[0, :num.size] = num[::-1]
    for M in (A, B, C):
        M.setflags(write=False)
    return ActuatorModel(A=A, B=B, C=C, all_pole=all_pole)
