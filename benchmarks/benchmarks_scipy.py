"""solve_ivp (RK45) on the GTM loop without delay, its rhs the loop's CasADi Function."""

import numpy as np
from scipy.integrate import solve_ivp

from oc_mod import AdaptiveLaw
from oc_mod.loop import N_STATE, STATE_SLICES, GTMLoop, build_loop

LAW = AdaptiveLaw("ocm", 2580.0, 0.1)


def scipy_run(loop: GTMLoop, tf: float = 40.0, rtol: float = 1e-3, atol: float = 1e-6):
    f = build_loop(loop, "ocm", 0.01, 1).rhs
    u_sl = STATE_SLICES["u"]
    t_eval = np.arange(0.0, tf + 1e-9, 0.005)

    def rhs(t, y):
        return f(y, loop.command(t), y[u_sl], LAW.gamma, LAW.k)[0].full().ravel()

    return solve_ivp(rhs, (0.0, tf), np.zeros(N_STATE), method="RK45", rtol=rtol, atol=atol,
                     t_eval=t_eval)
