"""The discrete controller and the exact weight step of a loop.

* :func:`weight_step_of` - the weights over ``h`` with ``e`` and ``Phi`` held, in closed
  form (:func:`oc_mod.symbolic.weight_step.weight_step_function`), on the controller's
  state; the simulation's Strang splitting and the embedded C use it.
* :func:`controller_step` - one sample of the controller as the Function the generated C
  is made from.
* :func:`weight_spectrum` - the spectral data of the OCM's coupling that the exact step
  reads from the parameter vector.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from oc_mod.errors import OcModInputError
from oc_mod.spec.build import WEIGHT_STEPS, _cache, controller_function
from oc_mod.symbolic.weight_step import derive_weight_flow, spectral_data

__all__ = ["controller_step", "weight_spectrum", "weight_step_of", "weight_step_of_rates"]


def weight_spectrum(loop: object) -> tuple[np.ndarray, np.ndarray] | None:
    """:func:`~oc_mod.symbolic.weight_step.spectral_data` of the OCM's ``L / nu`` for
    ``loop`` (``None`` when it is not diagonalisable: the exact OCM step is then refused).

    Parameters
    ----------
    loop : AdaptiveLoop
        The loop.

    Returns
    -------
    (numpy.ndarray, numpy.ndarray) or None
    """
    memo = _cache(loop)
    if "spectrum" not in memo:
        rm = loop.reference
        L1 = np.asarray(derive_weight_flow("ocm", rm.n, rm.p).terms(
            np.zeros(rm.n), rm.P, rm.B, rm.Am, 1.0)[2], dtype=float)
        try:
            memo["spectrum"] = spectral_data(L1)
        except ValueError:
            memo["spectrum"] = None
    return memo["spectrum"]


def weight_step_of_rates(loop: object, law: str) -> ca.Function:
    """``(xc, sensors, r, p) -> [gamma a, gamma |Phi|^2]`` of a law with weights.

    Parameters
    ----------
    loop : AdaptiveLoop
        The loop.
    law : {"mrac", "sigma", "emod", "ocm"}
        A law with weights.

    Returns
    -------
    casadi.Function
    """
    memo = _cache(loop)
    if ("rates", law) not in memo:
        controller_function(loop, law)
        f = memo[("wstep", law)]
        xc, sens, r, pv, _ = f.sx_in()
        memo[("rates", law)] = ca.Function("weight_rates", [xc, sens, r, pv],
                                           [f(xc, sens, r, pv, 0.0)[1]])
    return memo[("rates", law)]


def weight_step_of(loop: object, law: str) -> ca.Function:
    """The exact weight step of the controller: ``(xc, sensors, r, p, h) -> (xc_next, rates)``.

    Only ``vec(Theta)`` of ``xc`` moves, by the closed-form step of
    :func:`~oc_mod.symbolic.weight_step.weight_step_function` with ``e`` and ``Phi`` at
    ``(xc, sensors, r)``; ``rates = [gamma a, gamma |Phi|^2]`` feed the stiffness estimate.

    Parameters
    ----------
    loop : AdaptiveLoop
        The loop.
    law : {"mrac", "sigma", "emod", "ocm"}
        A law with weights.

    Returns
    -------
    casadi.Function

    Raises
    ------
    OcModInputError
        The OCM on a loop whose ``B' P A_m^-1 B`` is not diagonalisable.
    """
    if law in ("baseline", "fast_limit"):
        raise OcModInputError("weight_step", f"law {law} has no weights to step")
    if law == "ocm" and weight_spectrum(loop) is None:
        raise OcModInputError("weight_step", "exact needs B' P A_m^-1 B diagonalisable; it is "
                              "not on this loop: use weight_step='coupled'")
    controller_function(loop, law)
    return _cache(loop)[("wstep", law)]


def controller_step(loop: object, law: str, dt: float, method: str = "rk4",
                    weight_step: str = "exact") -> ca.Function:
    """One sample of the discrete controller: ``(xc, sensors, r, p) -> (uc, uc_sat, xc_next)``.

    The command is computed at the start of the sample; ``xc`` is then integrated over
    ``dt`` with the sensors and the command held (zero-order hold): by ``method``, with the
    weights either stepped exactly in a Strang splitting (``weight_step="exact"``) or
    integrated together (``"coupled"``).

    Parameters
    ----------
    loop : AdaptiveLoop
        The loop.
    law : str
        The law.
    dt : float
        Sample time, s.
    method : {"rk4", "heun", "euler"}, optional
        Integrator of the controller state.
    weight_step : {"exact", "coupled"}, optional
        See :data:`WEIGHT_STEPS`.

    Returns
    -------
    casadi.Function
        Named ``oc_mod_ctrl_step``.
    """
    from oc_mod.sim.integrate import METHODS

    if weight_step not in WEIGHT_STEPS:
        raise OcModInputError("weight_step", f"must be one of {', '.join(WEIGHT_STEPS)}, got "
                              f"{weight_step!r}")
    f = controller_function(loop, law)
    c, A, b = METHODS[method]
    xc, s, r, p = f.sx_in()
    n_xc = xc.numel()
    nc = loop.controller.n_state
    exact = weight_step == "exact" and law not in ("baseline", "fast_limit")
    x0 = xc
    if exact:  # Strang: half a weight step, the rest with the weights held, half again
        wstep = weight_step_of(loop, law)
        x0 = wstep(xc, s, r, p, dt / 2)[0]
    ks = []
    for i in range(len(c)):
        xi = x0 + dt * sum((A[i][j] * ks[j] for j in range(i)), ca.SX.zeros(n_xc))
        kd = f(xi, s, r, p)[2]
        ks.append(ca.vertcat(kd[:nc], ca.SX.zeros(n_xc - nc)) if exact else kd)
    xc_next = x0 + dt * sum((bi * ki for bi, ki in zip(b, ks, strict=True)), ca.SX.zeros(n_xc))
    if exact:
        xc_next = wstep(xc_next, s, r, p, dt / 2)[0]
    uc, uc_sat, _ = f(xc, s, r, p)
    return ca.Function("oc_mod_ctrl_step", [xc, s, r, p], [uc, uc_sat, xc_next],
                       ["xc", "sensors", "r", "p"], ["uc", "uc_sat", "xc_next"])
