"""The structured step as one SX Function: the operations of the C that
:mod:`oc_mod.sim.backends.emit_parts` emits for one run, in the same order.

Lock-step libraries (several runs per vector instruction) are emitted from this Function
as straight-line code: there every operation is already a vector over the runs, and the
loops of the one-run C cost more than they save (measured on the GTM at 8 lanes: the loops
17 % slower on the coupled step). Both compute the same operations on the same operands
in the same order, with contraction off, so each lane equals its single run bit for bit.
"""

from __future__ import annotations

import casadi as ca

from oc_mod.sim.step_parts import StepParts

__all__ = ["mirror_step", "theta_products"]


def theta_products(T: list, Phi: list, m: int, p: int, sq: bool) -> tuple[list, ca.SX | None]:
    """``Theta' Phi`` and (``sq``) the sum of the weights' squares, as the C adds them.

    Each column's product in four partial sums over the rows ``i mod 4`` (the rows past
    the last four into the first), combined as ``(a0 + a1) + (a2 + a3)``; the squares in
    four partial sums over every column in turn. Fewer than four rows: one chain each.

    Parameters
    ----------
    T : list of casadi.SX
        ``vec(Theta)`` (column-major), ``m p`` entries.
    Phi : list of casadi.SX
        The basis, ``m`` entries.
    m, p : int
        Rows and columns of ``Theta``.
    sq : bool
        Whether to form the sum of squares.

    Returns
    -------
    (list of casadi.SX, casadi.SX or None)
    """
    v = []
    q: list | None = None
    for j in range(p):
        t = T[m * j:m * (j + 1)]
        if m >= 4:
            a = [t[lane] * Phi[lane] for lane in range(4)]
            if sq:
                q = [t[lane] * t[lane] if q is None else q[lane] + t[lane] * t[lane]
                     for lane in range(4)]
            i = 4
            while i + 4 <= m:
                a = [a[lane] + t[i + lane] * Phi[i + lane] for lane in range(4)]
                if sq:
                    assert q is not None
                    q = [q[lane] + t[i + lane] * t[i + lane] for lane in range(4)]
                i += 4
            for r in range(i, m):
                a[0] = a[0] + t[r] * Phi[r]
                if sq:
                    assert q is not None
                    q[0] = q[0] + t[r] * t[r]
            v.append((a[0] + a[1]) + (a[2] + a[3]))
        else:
            acc = t[0] * Phi[0]
            for r in range(1, m):
                acc = acc + t[r] * Phi[r]
            v.append(acc)
            if sq:
                for r in range(m):
                    q = [t[r] * t[r]] if q is None else [q[0] + t[r] * t[r]]
    if not sq or q is None:
        return v, None
    return v, ((q[0] + q[1]) + (q[2] + q[3]) if len(q) == 4 else q[0])


def _flow(T: list, g: list, c: list, d: ca.SX, m: int, p: int, damped: bool) -> list:
    return [d * T[i + m * j] + g[i] * c[j] if damped else g[i] * c[j]
            for j in range(p) for i in range(m)]


def _wstep(T: list, alpha: ca.SX, g: list, w: list, m: int, p: int, damped: bool) -> list:
    return [alpha * T[i + m * j] - g[i] * w[j] if damped else T[i + m * j] - g[i] * w[j]
            for j in range(p) for i in range(m)]


def mirror_step(parts: StepParts, step: ca.Function) -> ca.Function:
    """The one-run C of weighted ``parts`` as an SX Function of ``step``'s signature.

    Parameters
    ----------
    parts : StepParts
        Parts with the weights' structure (:func:`oc_mod.sim.step_parts.weighted_parts`).
    step : casadi.Function
        The composed step ``(s, R, D) -> (s_next, out, u)`` (its sizes and names).

    Returns
    -------
    casadi.Function
    """
    assert parts.basis is not None and parts.weights is not None
    t0, m, p = parts.weights
    ns_s, n_rall, n_d = step.size1_in(0), step.size1_in(1), step.size1_in(2)
    n_u = step.size1_out(2)
    nst = n_d // n_u
    ny, nr = ns_s - 3 - 2 * nst, n_rall // nst
    s, R, D = ca.SX.sym("s", ns_s), ca.SX.sym("R", n_rall), ca.SX.sym("D", n_d)
    sv = [s[i] for i in range(ns_s)]
    gamma, param, dt = sv[ny], sv[ny + 1], sv[ny + 2]
    def col(X: ca.SX, c: int, n: int) -> ca.SX:
        return X[c * n:(c + 1) * n]

    def listed(x: ca.SX) -> list:
        return [x[i] for i in range(x.numel())]

    fbasis = parts.basis

    def basis(y: list, r: ca.SX) -> list:
        return listed(fbasis(ca.vertcat(*y), r))

    def sums(y0: list, k: list, weights: list[tuple[int, float]], dest: list) -> None:
        for a_, b_ in parts.moving:
            for e in range(a_, b_):
                j0, w0 = weights[0]
                terms = (w0 * dt) * k[j0][e]
                for j, w in weights[1:]:
                    terms = terms + (w * dt) * k[j][e]
                dest[e] = y0[e] + terms

    ab = [(sv[ny + 3 + c], sv[ny + 3 + nst + c]) for c in range(nst)]
    rows = parts.rows
    nk = len(parts.columns)
    k: list[list] = [[None] * ny for _ in range(nk)]
    y = sv[:ny]
    R0 = col(R, 0, nr)
    Phi = basis(y, R0)
    v, tsq = theta_products(y[t0:t0 + m * p], Phi, m, p, True)
    assert tsq is not None
    if parts.tail is not None:  # the exact weight step around RK4 on the rest
        out, uk, alpha, g, w = parts.first(s, R0, ca.vertcat(*Phi), ca.vertcat(*v), tsq)
        T0 = _wstep(y[t0:t0 + m * p], alpha, listed(g), listed(w), m, p, parts.damped)
        v, _ = theta_products(T0, Phi, m, p, False)
        kk = parts.stage(s[:ny], R0, col(D, parts.columns[0], n_u), uk, gamma, param,
                         *ab[parts.columns[0]], ca.vertcat(*Phi), ca.vertcat(*v))
        for i, r in enumerate(rows):
            k[0][r] = kk[i]
        yi = list(y)
        for i in range(1, nk):
            c = parts.columns[i]
            sums(y, k, [(j, a) for j, a in enumerate(parts.A[i]) if a != 0.0], yi)
            Rc = col(R, c, nr)
            Phi = basis(yi, Rc)
            v, _ = theta_products(T0, Phi, m, p, False)
            kk = parts.stage(ca.vertcat(*yi), Rc, col(D, c, n_u), uk, gamma, param, *ab[c],
                             ca.vertcat(*Phi), ca.vertcat(*v))
            for j, r in enumerate(rows):
                k[i][r] = kk[j]
        sn = list(y)
        sums(y, k, [(j, b) for j, b in enumerate(parts.b) if b != 0.0], sn)
        Rt = col(R, parts.tail_column, nr)
        Phi = basis(sn, Rt)
        v, _ = theta_products(T0, Phi, m, p, False)
        assert parts.tail is not None
        alpha, g, w = parts.tail(ca.vertcat(*sn), Rt, gamma, param, dt, ca.vertcat(*Phi),
                                 ca.vertcat(*v))
        sn[t0:t0 + m * p] = _wstep(T0, alpha, listed(g), listed(w), m, p, parts.damped)
    else:  # RK4 on the weights too: their flow d Theta + g c'
        kk, g, c_, d, out, uk = parts.first(s, R0, col(D, 0, n_u), ca.vertcat(*Phi),
                                            ca.vertcat(*v), tsq)
        for i, r in enumerate(rows):
            k[0][r] = kk[i]
        k[0][t0:t0 + m * p] = _flow(y[t0:t0 + m * p], listed(g), listed(c_), d, m, p,
                                    parts.damped)
        yi = list(y)
        for i in range(1, nk):
            c = parts.columns[i]
            sums(y, k, [(j, a) for j, a in enumerate(parts.A[i]) if a != 0.0], yi)
            Rc = col(R, c, nr)
            Phi = basis(yi, Rc)
            v, _ = theta_products(yi[t0:t0 + m * p], Phi, m, p, False)
            kk, g, c_, d = parts.stage(ca.vertcat(*yi), Rc, col(D, c, n_u), uk, gamma, param,
                                       *ab[c], ca.vertcat(*Phi), ca.vertcat(*v))
            for j, r in enumerate(rows):
                k[i][r] = kk[j]
            k[i][t0:t0 + m * p] = _flow(yi[t0:t0 + m * p], listed(g), listed(c_), d, m, p,
                                        parts.damped)
        sn = list(y)
        sums(y, k, [(j, b) for j, b in enumerate(parts.b) if b != 0.0], sn)
    s_next = ca.vertcat(*sn, *sv[ny:])
    both = ca.cse(ca.vertcat(s_next, ca.densify(out), uk))
    n1, n2 = s_next.numel(), s_next.numel() + out.numel()
    return ca.Function(f"{step.name()}_mirror", [s, R, D], [both[:n1], both[n1:n2], both[n2:]],
                       ["s", "R", "D"], ["s_next", "out", "u"])
