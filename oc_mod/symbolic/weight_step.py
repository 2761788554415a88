"""The weight step: every law of Table 1 integrated exactly over one step, ``e`` and ``Phi``
frozen.

With ``Gamma = gamma I`` and ``e``, ``Phi`` held, every law is affine in ``Theta``:

    ``Theta_dot = -gamma (a Theta + Phi (c0 + L Theta' Phi)')``

with ``c0 = B' P e`` (MRAC's gradient, eq. 17), ``L = -nu (B' P A_m^-1 B)'`` for the
optimal control modification (eq. 11; zero for the others), and the scalar damping
``a = sigma`` (sigma-modification) or ``mu ||e' P B||`` (eps1-modification, Table 1).
:func:`derive_weight_flow` reads ``a``, ``c0`` and ``L`` off the law Functions by
differentiation, and checks that no law mixes the two dampings.

Exact solutions over a step ``h`` (no law has both ``a`` and ``L``):

* ``a = 0`` (MRAC, OCM): ``Theta`` moves only along ``Phi``; ``w = Theta' Phi`` obeys the
  ``p``-dimensional ``w' = -gamma |Phi|^2 (c0 + L w)``, so
  ``Theta(h) = Theta - gamma h Phi [phi1(-s L) (c0 + L w)]'`` with ``s = gamma h |Phi|^2``
  and ``phi1(z) = (e^z - 1) / z``: ``p x p`` work, no division by ``|Phi|``.
* ``L = 0`` (sigma, eps1): ``Theta(h) = e^{-gamma a h} Theta - gamma h phi1(-gamma a h) Phi c0'``.

``phi1(-s L)`` uses the spectral decomposition ``L / nu = sum_i lambda_i R_i`` (constant for
a loop, computed once by :func:`spectral_data`) as ``Re sum_i phi1(-s nu lambda_i) R_i``,
with ``expm1`` where cancellation would lose digits. As ``s -> inf`` the OCM's ``w`` tends
to ``-L^-1 c0``, the fast-adaptation limit (41) for a general ``B``.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from oc_mod.memo import cached
from oc_mod.symbolic._util import sym
from oc_mod.symbolic.laws import HasUpdate, LawKey, law_function

__all__ = ["WeightFlow", "derive_weight_flow", "phi1", "spectral_data", "weight_step_function",
           "weight_step_terms"]

#: Below this ``|z|`` the series of ``phi1`` replaces the quotient (error < 1e-18).
_SERIES = 1e-6


@dataclass(frozen=True)
class WeightFlow:
    """The frozen-``e`` weight dynamics of one law as Functions of ``(e, P, B, Am, param)``.

    Attributes
    ----------
    terms : casadi.Function
        ``(e, P, B, Am, k) -> (a, c0, L)``: ``Theta_dot = -gamma (a Theta + Phi (c0 + L
        Theta' Phi)')``.
    has_damping, has_coupling : bool
        Whether ``a`` (sigma, eps1) or ``L`` (OCM) is structurally non-zero.
    """

    terms: ca.Function
    has_damping: bool
    has_coupling: bool


def derive_weight_flow(law: HasUpdate, n: int, p: int) -> WeightFlow:
    """Read the affine form of ``law`` off its Function (by differentiation).

    With two basis functions, ``Phi = [1; 0]``, ``Gamma = I`` and ``Theta = [w'; v']``, the
    second row of ``Theta_dot`` is ``-a v'`` and the first ``-(a w + c0 + L w)'``.

    Parameters
    ----------
    law : Law
        The law (its ``update``: :func:`oc_mod.symbolic.law_function`).
    n, p : int
        States and inputs.

    Returns
    -------
    WeightFlow

    Raises
    ------
    AssertionError
        The law is not affine in ``Theta`` with one of the two dampings (a derivation
        check, not an input error).
    """
    return _flow(LawKey(law), n, p)


@cached
def _flow(keyed: LawKey, n: int, p: int) -> WeightFlow:
    law = keyed.law
    fn = law_function(law, n, 2, p)
    e, P, B, Am, k = sym("e", n), sym("P", n, n), sym("B", n, p), sym("Am", n, n), sym("param")
    w, v = sym("w", p), sym("v", p)
    Theta = ca.horzcat(w, v).T
    out = fn(e, ca.vertcat(1, 0), Theta, ca.SX.eye(2), P, B, Am, k)
    row1, row2 = out[0, :].T, out[1, :].T
    wv = ca.vertcat(w, v)
    if ca.depends_on(ca.jacobian(ca.vec(out), wv), wv):
        raise AssertionError(f"law {fn.name()}: Theta_dot is not affine in Theta")
    Jv = ca.jacobian(row2, v)
    a = -Jv[0, 0]
    if ca.depends_on(ca.jacobian(row2, w), wv) or not ca.is_equal(
            ca.simplify(Jv + a * ca.SX.eye(p)), ca.SX.zeros(p, p), 3):
        raise AssertionError(f"law {fn.name()}: the damping is not a scalar times Theta")
    c0 = -ca.substitute(row1, wv, ca.DM.zeros(2 * p))
    L = -ca.jacobian(row1, w) - a * ca.SX.eye(p)
    damping = not ca.simplify(a).is_zero()
    coupling = not ca.simplify(L).is_zero()
    if damping and coupling:
        raise AssertionError(f"law {fn.name()}: both a damping and a coupling; no closed "
                             "form here")
    if ca.depends_on(L, e):
        raise AssertionError(f"law {fn.name()}: L depends on e")
    terms = ca.Function(f"weight_flow_{fn.name()[4:]}", [e, P, B, Am, k], [a, c0, L],
                        ["e", "P", "B", "Am", "param"], ["a", "c0", "L"])
    return WeightFlow(terms, damping, coupling)


def phi1(x: ca.SX, y: ca.SX | float = 0.0) -> tuple[ca.SX, ca.SX]:
    """``phi1(z) = (e^z - 1) / z`` of ``z = x + i y``, as ``(re, im)``.

    The numerator is formed with ``expm1`` and ``sin^2`` (no cancellation near 0); below
    ``|z| = 1e-6`` the series ``1 + z/2 + z^2/6`` is used.

    Parameters
    ----------
    x, y : casadi.SX
        Real and imaginary part.

    Returns
    -------
    (casadi.SX, casadi.SX)
    """
    x, y = ca.SX(x), ca.SX(y)
    real = y.is_zero()
    num_re = ca.expm1(x) if real else ca.expm1(x) * ca.cos(y) - 2 * ca.sin(0.5 * y) ** 2
    num_im = ca.SX(0) if real else ca.exp(x) * ca.sin(y)
    r2 = x**2 + y**2
    safe = ca.fmax(r2, _SERIES**2)
    q_re = (num_re * x + num_im * y) / safe
    q_im = (num_im * x - num_re * y) / safe
    s_re = 1 + x / 2 + (x**2 - y**2) / 6
    s_im = y / 2 + x * y / 3
    small = r2 < _SERIES**2
    return ca.if_else(small, s_re, q_re), ca.if_else(small, s_im, q_im)


def spectral_data(L1: np.ndarray, *, max_condition: float = 1e8) -> tuple[np.ndarray, np.ndarray]:
    """Eigenvalues and spectral projectors of ``L1 = sum_i lambda_i R_i``.

    Parameters
    ----------
    L1 : numpy.ndarray, shape (p, p)
        ``L / nu`` of the OCM.
    max_condition : float, optional
        Largest condition number of the eigenvector matrix accepted.

    Returns
    -------
    lam : numpy.ndarray, shape (p, 2)
        Real and imaginary parts of the eigenvalues.
    R : numpy.ndarray, shape (p, 2 p p)
        Row ``i``: ``vec(Re R_i)`` then ``vec(Im R_i)`` (column-major).

    Raises
    ------
    ValueError
        ``L1`` is defective (not diagonalisable to ``max_condition``).
    """
    L1 = np.atleast_2d(np.asarray(L1, dtype=float))
    lam, V = np.linalg.eig(L1)
    cond = np.linalg.cond(V)
    if not np.isfinite(cond) or cond > max_condition:
        raise ValueError(f"B' P A_m^-1 B is not diagonalisable (eigenvector condition {cond:.3g}"
                         "); use the coupled weight step")
    U = np.linalg.inv(V)
    R = np.stack([np.concatenate([np.outer(V[:, i], U[i]).real.ravel(order="F"),
                                  np.outer(V[:, i], U[i]).imag.ravel(order="F")])
                  for i in range(lam.size)])
    return np.column_stack([lam.real, lam.imag]), R


def _phi1_matrix(s: ca.SX, lam: ca.SX | np.ndarray, R: ca.SX | np.ndarray, p: int) -> ca.SX:
    """``phi1(-s L1) = Re sum_i phi1(-s lambda_i) R_i``."""
    out = ca.SX.zeros(p, p)
    for i in range(p):
        re, im = phi1(-s * lam[i, 0], -s * lam[i, 1])
        Rre = ca.reshape(ca.SX(R[i, : p * p]), p, p)
        Rim = ca.reshape(ca.SX(R[i, p * p:]), p, p)
        out += re * Rre - im * Rim
    return out


def weight_step_function(law: HasUpdate, n: int, m: int, p: int,
                         shape: tuple[tuple[float, ...], ...] | None = None) -> ca.Function:
    """The exact weight step of ``law``: ``Theta`` after ``h`` with ``e`` and ``Phi`` held.

    With ``Gamma = gamma G`` the weights of MRAC and the OCM move along ``G Phi`` at the
    rate ``gamma Phi' G Phi``; those of sigma and eps1 decay as ``exp(-gamma a h G)``,
    evaluated on ``G``'s eigenvectors (``G`` is a constant of the Function).

    Parameters
    ----------
    law : Law
        A law whose flow is affine in ``Theta`` (:func:`derive_weight_flow`).
    n, m, p : int
        States, basis functions, inputs.
    shape : tuple of tuple of float, optional
        ``G`` (m x m, symmetric positive definite); ``I`` by default.

    Returns
    -------
    casadi.Function
        ``weight_step_<law>`` with inputs ``e, Phi, Theta, h, gamma, P, B, Am, param, lam, R``
        (``lam``, ``R``: :func:`spectral_data` of ``L / param``; read by the OCM only) and
        output ``Theta_next``.
    """
    return _step(LawKey(law), n, m, p, shape)


@cached
def _step(keyed: LawKey, n: int, m: int, p: int,
          shape: tuple[tuple[float, ...], ...] | None) -> ca.Function:
    flow = derive_weight_flow(keyed.law, n, p)
    e, Phi, Theta = sym("e", n), sym("Phi", m), sym("Theta", m, p)
    h, gamma, P, B, Am, k = sym("h"), sym("gamma"), sym("P", n, n), sym("B", n, p), \
        sym("Am", n, n), sym("param")
    lam, R = sym("lam", p, 2), sym("R", p, 2 * p * p)
    a, c0, L = flow.terms(e, P, B, Am, k)
    G = None if shape is None else np.asarray(shape, dtype=float)
    GPhi = Phi if G is None else ca.DM(G) @ Phi
    if flow.has_damping:  # sigma, eps1: Theta' = -gamma a G Theta - gamma G Phi c0'
        x = -gamma * a * h
        if G is None:
            decay, _ = phi1(x)
            nxt = ca.exp(x) * Theta - gamma * h * decay * (Phi @ c0.T)
        else:  # exp(x G) and phi1(x G) on G's eigenvectors: V diag(f(x d)) V'
            d, V = np.linalg.eigh(G)
            Vd = ca.DM(V)
            ex = ca.vertcat(*[ca.exp(x * di) for di in d])
            ph = ca.vertcat(*[phi1(x * di)[0] for di in d])
            nxt = Vd @ ca.diag(ex) @ (Vd.T @ Theta) \
                - gamma * h * (Vd @ ca.diag(ph) @ (Vd.T @ GPhi)) @ c0.T
    else:  # MRAC, OCM: Theta moves along G Phi only
        y0 = c0 + L @ (Theta.T @ Phi)
        s = gamma * h * (Phi.T @ GPhi)
        F = _phi1_matrix(s * k, lam, R, p) if flow.has_coupling else ca.SX.eye(p)
        nxt = Theta - gamma * h * GPhi @ (F @ y0).T
    name = flow.terms.name()[len("weight_flow_"):]
    return ca.Function(f"weight_step_{name}", [e, Phi, Theta, h, gamma, P, B, Am, k, lam, R],
                       [nxt], ["e", "Phi", "Theta", "h", "gamma", "P", "B", "Am", "param", "lam",
                               "R"], ["Theta_next"])


def weight_step_terms(law: HasUpdate, n: int, m: int, p: int,
                      shape: tuple[tuple[float, ...], ...] | None = None) -> ca.Function | None:
    """:func:`weight_step_function` as ``Theta_next = alpha Theta - g w'``: what a driver
    needs to step the weights as an outer product over arrays.

    The terms are those of :func:`weight_step_function`, with the step's scalar factors
    folded into ``g``. ``Theta`` enters ``w`` only through ``v = Theta' Phi``.

    Parameters
    ----------
    law : Law
        A law whose flow is affine in ``Theta`` (:func:`derive_weight_flow`).
    n, m, p : int
        States, basis functions, inputs.
    shape : tuple of tuple of float, optional
        ``G``; ``I`` by default.

    Returns
    -------
    casadi.Function or None
        ``weight_step_terms_<law>`` with inputs ``e, Phi, v, h, gamma, P, B, Am, param,
        lam, R`` and outputs ``alpha`` (1 x 1), ``g`` (m x 1), ``w`` (p x 1); None where
        ``Theta``'s decay is a matrix (a damped law with a matrix gain).
    """
    return _terms(LawKey(law), n, m, p, shape)


@cached
def _terms(keyed: LawKey, n: int, m: int, p: int,
           shape: tuple[tuple[float, ...], ...] | None) -> ca.Function | None:
    flow = derive_weight_flow(keyed.law, n, p)
    G = None if shape is None else np.asarray(shape, dtype=float)
    if flow.has_damping and G is not None:
        return None
    e, Phi, v = sym("e", n), sym("Phi", m), sym("v", p)
    h, gamma, P, B, Am, k = sym("h"), sym("gamma"), sym("P", n, n), sym("B", n, p), \
        sym("Am", n, n), sym("param")
    lam, R = sym("lam", p, 2), sym("R", p, 2 * p * p)
    a, c0, L = flow.terms(e, P, B, Am, k)
    GPhi = Phi if G is None else ca.DM(G) @ Phi
    if flow.has_damping:  # as weight_step_function: exp(x) Theta - gamma h phi1(x) Phi c0'
        x = -gamma * a * h
        decay, _ = phi1(x)
        alpha, g, w = ca.exp(x), (gamma * h * decay) * Phi, c0
    else:  # Theta - gamma h G Phi (F y0)'
        s = gamma * h * (Phi.T @ GPhi)
        F = _phi1_matrix(s * k, lam, R, p) if flow.has_coupling else ca.SX.eye(p)
        alpha, g, w = ca.SX(1.0), (gamma * h) * GPhi, F @ (c0 + L @ v)
    name = flow.terms.name()[len("weight_flow_"):]
    return ca.Function(f"weight_step_terms_{name}",
                       [e, Phi, v, h, gamma, P, B, Am, k, lam, R], [alpha, g, w],
                       ["e", "Phi", "v", "h", "gamma", "P", "B", "Am", "param", "lam", "R"],
                       ["alpha", "g", "w"])
