"""Small helpers shared by the symbolic modules (no paper content here)."""

from __future__ import annotations

import casadi as ca

__all__ = ["quad", "solve_linear", "sym"]


def sym(name: str, rows: int = 1, cols: int = 1) -> ca.SX:
    """A dense SX matrix of distinct symbols named after their 1-based position.

    Scalars print as ``name``, vectors as ``name1, name2...``, matrices as ``name12``
    (row 1, column 2; ``name_12_3`` once an index exceeds 9), so derived expressions read
    like the paper's component form.
    """
    if rows == 1 and cols == 1:
        return ca.SX.sym(name)
    if cols == 1:
        return ca.vertcat(*[ca.SX.sym(f"{name}{i + 1}") for i in range(rows)])
    wide = rows > 9 or cols > 9

    def label(i: int, j: int) -> str:
        return f"{name}_{i + 1}_{j + 1}" if wide else f"{name}{i + 1}{j + 1}"

    return ca.vertcat(*[ca.horzcat(*[ca.SX.sym(label(i, j)) for j in range(cols)])
                        for i in range(rows)])


def quad(x: ca.SX, M: ca.SX) -> ca.SX:
    """The quadratic form ``x' M x``."""
    return ca.mtimes([x.T, M, x])


def solve_linear(residual: ca.SX, unknown: ca.SX) -> ca.SX:
    """Solve ``residual(unknown) = 0`` for ``unknown`` when the residual is affine in it.

    The coefficient matrix is CasADi's Jacobian, the constant term the residual at zero,
    so the equation is never re-typed: ``J vec(X) + c = 0``.

    Parameters
    ----------
    residual : casadi.SX
        Expression affine in ``unknown`` (checked: its Jacobian must not depend on it).
    unknown : casadi.SX
        Purely symbolic matrix to solve for.

    Returns
    -------
    casadi.SX
        The solution, with the shape of ``unknown``.
    """
    r = ca.vec(residual)
    u = ca.vec(unknown)
    J = ca.jacobian(r, u)
    if ca.depends_on(J, u):
        raise ValueError("solve_linear: the residual is not affine in the unknown")
    c = ca.substitute(r, u, ca.SX.zeros(u.shape))
    return ca.reshape(-ca.solve(J, c), unknown.shape[0], unknown.shape[1])
