"""A law oc_mod does not define, written outside the package as a user would: the
normalised gradient law."""

from dataclasses import dataclass

import casadi as ca

import oc_mod


@dataclass(frozen=True)
class NormalizedMRAC(oc_mod.Law):
    gamma: float = 10.0
    kappa: float = 1.0
    name = "nmrac"
    parameter_name = "kappa"
    title = "normalised MRAC"
    exact_step = False

    def update(self, e, Phi, Theta, Gamma, P, B, Am, param):
        return -ca.mtimes(Gamma, ca.mtimes(Phi, ca.mtimes(ca.mtimes(e.T, P), B))) / (
            1 + param * ca.dot(Phi, Phi))
