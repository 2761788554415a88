"""The discrete controller of a loop: what the generated C and the sampled loop run.

* :func:`controller_step` - one sample of the controller as the Function the generated C
  is made from.
* :func:`controller_settings` - the sample time and gains a controller is made for,
  checked.
"""

from __future__ import annotations

from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from oc_mod.errors import OcModInputError
from oc_mod.laws import Law, as_law
from oc_mod.loops.functions import WEIGHT_STEPS, controller_function, weight_step_of
from oc_mod.symbolic.runge_kutta import METHODS, STABILITY_LIMIT
from oc_mod.validation import check_positive

if TYPE_CHECKING:  # the loop type, for signatures only
    from oc_mod.loops.loop import AdaptiveLoop

__all__ = ["controller_settings", "controller_step"]


def controller_step(loop: AdaptiveLoop, law: Law | None, dt: float, method: str = "rk4",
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
    law : Law or None
        The law (its class: the gains are read from ``p``); None: the baseline.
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
    if weight_step not in WEIGHT_STEPS:
        raise OcModInputError("weight_step", f"must be one of {', '.join(WEIGHT_STEPS)}, got "
                              f"{weight_step!r}")
    law = as_law(law)
    f = controller_function(loop, law)
    c, A, b = METHODS[method]
    xc, s, r, p = f.sx_in()
    n_xc = xc.numel()
    nc = loop.controller.n_state
    exact = weight_step == "exact" and law.adapts
    if exact and not law.exact_step:
        raise OcModInputError("weight_step", f"{law.name} has no closed-form weight step: use "
                              "Numerics(weight_step='coupled')")
    x0 = xc
    if exact:  # Strang: half a weight step, the rest with the weights held, half again
        wstep = weight_step_of(loop, law)
        x0 = wstep(xc, s, r, p, dt / 2)[0]
    ks: list[ca.SX] = []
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


def _check_sample_period(loop: AdaptiveLoop, dt: float, method: str) -> None:
    """The controller integrates its reference model with ``method`` at ``dt``: refuse a
    period at which that integration is unstable."""
    lam = float(np.max(np.abs(np.linalg.eigvals(loop.reference.Am))))
    limit = STABILITY_LIMIT.get(method)
    if limit is not None and lam * dt > limit:
        raise OcModInputError("dt", f"{dt:g} s is too long for the controller: {method} on its "
                              f"reference model (fastest mode {lam:.4g} /s) is unstable above "
                              f"{limit / lam:.4g} s")


def controller_settings(loop: AdaptiveLoop, law: Law | None, dt: float | None, method: str
                        ) -> tuple[AdaptiveLoop, Law, float]:
    """The loop, law and sample time a generated controller is made for, checked.

    Parameters
    ----------
    loop : AdaptiveLoop
        The loop.
    law : Law or None
        The law and its gains (None: the baseline); not :class:`~oc_mod.laws.FastLimit`.
    dt : float or None
        Sample time, s (the loop's step by default).
    method : str
        Integrator of the controller state (its stability bounds ``dt``).

    Returns
    -------
    (loop, law, dt) : tuple
    """
    dt = check_positive("dt", loop.dt if dt is None else dt)
    if dt < 1e-9:  # the embedded step's arithmetic would be round-off
        raise OcModInputError("dt", f"{dt:g} s is below 1e-9 s: not a sample period a "
                              "controller runs at")
    _check_sample_period(loop, dt, method)
    law = as_law(law)
    if law.is_limit:
        raise OcModInputError("law", f"the {law.title} is an analysis, not a controller to "
                              "embed: use the law it is the limit of")
    return loop, law, dt
