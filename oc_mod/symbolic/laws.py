"""Table 1 of the paper: the rows of the adaptive laws, and the one builder of their
Functions.

Each row is an expression of the loop's symbols

    ``(e[n], Phi[m], Theta[m x p], Gamma[m x m], P[n x n], B[n x p], Am[n x n], param)
    -> Theta_dot``

where ``param`` is the law's own scalar (``sigma``, ``mu`` or ``nu``; unused by MRAC).
MRAC is the gradient law (17) with the adjoint ``p = P e`` (eq. 25 at ``nu = 0``); the
optimal control modification is eq. (11) from :func:`~oc_mod.symbolic.derive_ocm`. The
sigma- and eps1-modifications add their damping terms (Table 1) to MRAC.

A law object (:class:`oc_mod.Law`) gives its row as its ``update``; :func:`law_function`
turns any law's ``update`` into a Function of the common shape, so simulation, analysis,
the weight step and code generation come from that one expression.
"""

from __future__ import annotations

from typing import Any, Protocol

import casadi as ca

from oc_mod.memo import cached
from oc_mod.symbolic._util import sym
from oc_mod.symbolic.optimal_control import derive_ocm

__all__ = ["INPUT_NAMES", "HasUpdate", "LawKey", "eps1_rate", "law_function", "mrac_rate",
           "ocm_rate", "sigma_rate"]

#: The inputs of every law Function, in order.
INPUT_NAMES = ("e", "Phi", "Theta", "Gamma", "P", "B", "Am", "param")


class HasUpdate(Protocol):
    """What :func:`law_function` needs of a law: its row and a key for the memo."""

    @property
    def key(self) -> tuple:
        """What the law's Functions depend on (not its gains)."""

    def update(self, e: Any, Phi: Any, Theta: Any, Gamma: Any, P: Any, B: Any, Am: Any,
               param: Any) -> Any:
        """``Theta_dot`` as an expression of the eight symbols."""


def _dims(e: Any, Phi: Any, Theta: Any) -> tuple[int, int, int]:
    return e.numel(), Phi.numel(), Theta.size2()


def mrac_rate(e: Any, Phi: Any, Theta: Any, Gamma: Any, P: Any, B: Any, Am: Any,
              param: Any) -> Any:
    """MRAC's row: ``-Gamma Phi e' P B``, the gradient law (17) with ``p = P e`` ((11) at
    ``nu = 0``).

    Parameters
    ----------
    e, Phi, Theta, Gamma, P, B, Am, param : casadi.SX
        The loop's symbols (``param`` unused).

    Returns
    -------
    casadi.SX
    """
    return derive_ocm(*_dims(e, Phi, Theta)).law_11(e, Phi, Theta, Gamma, P, B, Am, 0.0)


def sigma_rate(e: Any, Phi: Any, Theta: Any, Gamma: Any, P: Any, B: Any, Am: Any,
               param: Any) -> Any:
    """The sigma-modification's row (Table 1): ``-Gamma (Phi e'PB + sigma Theta)``.

    Parameters
    ----------
    e, Phi, Theta, Gamma, P, B, Am, param : casadi.SX
        The loop's symbols (``param = sigma``).

    Returns
    -------
    casadi.SX
    """
    return mrac_rate(e, Phi, Theta, Gamma, P, B, Am, param) - param * (Gamma @ Theta)


def eps1_rate(e: Any, Phi: Any, Theta: Any, Gamma: Any, P: Any, B: Any, Am: Any,
              param: Any) -> Any:
    """The eps1-modification's row (Table 1, as PAPER_NOTES reads it):
    ``-Gamma (Phi e'PB + mu ||e'PB|| Theta)``.

    Parameters
    ----------
    e, Phi, Theta, Gamma, P, B, Am, param : casadi.SX
        The loop's symbols (``param = mu``).

    Returns
    -------
    casadi.SX
    """
    return mrac_rate(e, Phi, Theta, Gamma, P, B, Am, param) \
        - param * ca.norm_2(B.T @ P.T @ e) * (Gamma @ Theta)


def ocm_rate(e: Any, Phi: Any, Theta: Any, Gamma: Any, P: Any, B: Any, Am: Any,
             param: Any) -> Any:
    """The optimal control modification's row, law (11):
    ``-Gamma (Phi e'PB - nu Phi Phi' Theta B' P A_m^-1 B)``.

    Parameters
    ----------
    e, Phi, Theta, Gamma, P, B, Am, param : casadi.SX
        The loop's symbols (``param = nu``).

    Returns
    -------
    casadi.SX
    """
    return derive_ocm(*_dims(e, Phi, Theta)).law_11(e, Phi, Theta, Gamma, P, B, Am, param)


class LawKey:
    """A law as a memo key: two laws with the same :attr:`key` share their Functions
    (their gains are the Functions' inputs)."""

    __slots__ = ("law",)

    def __init__(self, law: HasUpdate) -> None:
        self.law = law

    def __hash__(self) -> int:
        return hash(self.law.key)

    def __eq__(self, other: object) -> bool:
        return isinstance(other, LawKey) and other.law.key == self.law.key


def law_function(law: HasUpdate, n: int, m: int, p: int) -> ca.Function:
    """The adaptive law ``law`` as a Function of the common shape, built from its ``update``.

    Parameters
    ----------
    law : Law
        The law (:class:`oc_mod.MRAC`, :class:`oc_mod.OCM`, ..., or one of the user's).
    n, m, p : int
        States, basis functions, inputs.

    Returns
    -------
    casadi.Function
        Named ``law_<name>`` with inputs ``e, Phi, Theta, Gamma, P, B, Am, param`` and
        output ``Theta_dot``.

    Examples
    --------
    >>> import oc_mod
    >>> f = oc_mod.law_function(oc_mod.MRAC(), 2, 3, 1)
    >>> f.name_in()
    ['e', 'Phi', 'Theta', 'Gamma', 'P', 'B', 'Am', 'param']
    """
    return _built(LawKey(law), n, m, p)


@cached
def _built(keyed: LawKey, n: int, m: int, p: int) -> ca.Function:
    law = keyed.law
    e, Phi, Theta = sym("e", n), sym("Phi", m), sym("Theta", m, p)
    Gamma, P, B, Am, k = sym("Gamma", m, m), sym("P", n, n), sym("B", n, p), sym("Am", n, n), \
        sym("param")
    out = law.update(e, Phi, Theta, Gamma, P, B, Am, k)
    name = "".join(c if c.isalnum() else "_" for c in str(getattr(law, "name", "user")))
    return ca.Function(f"law_{name}", [e, Phi, Theta, Gamma, P, B, Am, k], [out],
                       list(INPUT_NAMES), ["Theta_dot"])
