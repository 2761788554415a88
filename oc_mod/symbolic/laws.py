"""Table 1 of the paper: the adaptive laws as Functions of one shape.

Every law is a :class:`casadi.Function`

    ``(e[n], Phi[m], Theta[m x p], Gamma[m x m], P[n x n], B[n x p], Am[n x n], param)
    -> Theta_dot``

where ``param`` is the law's own scalar (``sigma``, ``mu`` or ``nu``; unused by MRAC), so
simulation, analysis and code generation can swap laws without changing a call.

MRAC is the gradient law (17) with the adjoint ``p = P e`` (eq. 25 at ``nu = 0``); the
optimal control modification is eq. (11) from :func:`~oc_mod.symbolic.derive_ocm`. The
sigma- and eps1-modifications add their damping terms (Table 1) to MRAC.
"""

from __future__ import annotations

from typing import Literal, get_args

import casadi as ca

from oc_mod.memo import cached
from oc_mod.symbolic._util import sym
from oc_mod.symbolic.optimal_control import derive_ocm

__all__ = ["LAW_NAMES", "LAW_PARAMETER", "LawName", "law_function"]

LawName = Literal["mrac", "sigma", "eps1", "ocm"]
LAW_NAMES: tuple[str, ...] = get_args(LawName)
#: The name of each law's scalar ``param`` (``None`` for MRAC, which has none).
LAW_PARAMETER: dict[str, str | None] = {"mrac": None, "sigma": "sigma", "eps1": "mu",
                                        "ocm": "nu"}

_INPUT_NAMES = ["e", "Phi", "Theta", "Gamma", "P", "B", "Am", "param"]


@cached
def law_function(law: str, n: int, m: int, p: int) -> ca.Function:
    """The Table 1 adaptive law ``law`` as a Function of the common shape.

    Parameters
    ----------
    law : {"mrac", "sigma", "eps1", "ocm"}
        Which row of Table 1 (``"eps1"`` is the eps1-modification).
    n, m, p : int
        States, basis functions, inputs.

    Returns
    -------
    casadi.Function
        Named ``law_<law>`` with inputs ``e, Phi, Theta, Gamma, P, B, Am, param`` and output
        ``Theta_dot``.
    """
    if law not in LAW_NAMES:
        raise ValueError(f"law: must be one of {', '.join(LAW_NAMES)}, got {law!r}")
    d = derive_ocm(n, m, p)
    e, Phi, Theta = sym("e", n), sym("Phi", m), sym("Theta", m, p)
    Gamma, P, B, Am, k = sym("Gamma", m, m), sym("P", n, n), sym("B", n, p), sym("Am", n, n), \
        sym("param")
    mrac = d.law_11(e, Phi, Theta, Gamma, P, B, Am, 0.0)  # nu = 0: p = P e
    if law == "mrac":
        out = mrac
    elif law == "sigma":
        out = mrac - k * (Gamma @ Theta)  # Table 1: -Gamma (Phi e'PB + sigma Theta)
    elif law == "eps1":
        # Table 1 (see PAPER_NOTES): -Gamma (Phi e'PB + mu ||e'PB|| Theta)
        out = mrac - k * ca.norm_2(B.T @ P.T @ e) * (Gamma @ Theta)
    else:
        out = d.law_11(e, Phi, Theta, Gamma, P, B, Am, k)
    return ca.Function(f"law_{law}", [e, Phi, Theta, Gamma, P, B, Am, k], [out], _INPUT_NAMES,
                       ["Theta_dot"])
