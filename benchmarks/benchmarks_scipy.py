"""solve_ivp (RK45) on the GTM loop without delay, its rhs the loop's CasADi Function."""

import numpy as np
from scipy.integrate import solve_ivp

from oc_mod import OCM
from oc_mod.loops.functions import loop_functions

LAW = OCM(2580.0, 0.1)


def scipy_run(loop, tf: float = 40.0, rtol: float = 1e-3, atol: float = 1e-6):
    fns = loop_functions(loop, OCM())
    f, u_sl, n_state = fns.rhs, fns.states["u_act"], fns.states["J"].stop
    t_eval = np.arange(0.0, tf + 1e-9, 0.005)

    def rhs(t, y):
        return f(y, loop.command(t), y[u_sl], LAW.gamma, LAW.parameter)[0].full().ravel()

    return solve_ivp(rhs, (0.0, tf), np.zeros(n_state), method="RK45", rtol=rtol, atol=atol,
                     t_eval=t_eval)
