"""CasADi's SX operations as C over a vector type ``vd`` (a GCC vector of runs, or a
plain double for one run): the translation shared by the step libraries' emitters
(:mod:`oc_mod.sim.backends.emit`, :mod:`oc_mod.sim.backends.emit_parts`)."""

from __future__ import annotations

from collections.abc import Callable

import casadi as ca

from oc_mod.errors import OcModInputError

__all__ = ["Place", "c_function", "c_statements"]

#: Where an input is read or an output written: a template of ``j`` or a callable of it.
Place = str | Callable[[int], str]

# element-wise through libm (few in a step: the vector ops dominate)
_LANE1 = {ca.OP_SQRT: "sqrt", ca.OP_TANH: "tanh", ca.OP_SIN: "sin", ca.OP_COS: "cos",
          ca.OP_TAN: "tan", ca.OP_EXP: "exp", ca.OP_LOG: "log", ca.OP_FABS: "fabs",
          ca.OP_ATAN: "atan", ca.OP_ASIN: "asin", ca.OP_ACOS: "acos", ca.OP_SINH: "sinh",
          ca.OP_COSH: "cosh", ca.OP_FLOOR: "floor", ca.OP_CEIL: "ceil", ca.OP_ERF: "erf",
          ca.OP_EXPM1: "expm1", ca.OP_LOG1P: "log1p"}
_LANE2 = {ca.OP_POW: "pow", ca.OP_CONSTPOW: "pow", ca.OP_ATAN2: "atan2", ca.OP_FMOD: "fmod"}
_NZ = "!= splat(0.0)"
#: Vector C of each operation on its arguments {0}, {1} (CasADi's meaning of each).
_TEMPLATES = {
    ca.OP_ADD: "{0} + {1}", ca.OP_SUB: "{0} - {1}", ca.OP_MUL: "{0} * {1}",
    ca.OP_DIV: "{0} / {1}", ca.OP_SQ: "{0} * {0}", ca.OP_NEG: "-{0}", ca.OP_ASSIGN: "{0}",
    ca.OP_INV: "splat(1.0) / {0}", ca.OP_TWICE: "{0} + {0}",
    ca.OP_FMIN: "vmin({0}, {1})", ca.OP_FMAX: "vmax({0}, {1})",
    ca.OP_LT: "truth({0} < {1})", ca.OP_LE: "truth({0} <= {1})",
    ca.OP_EQ: "truth({0} == {1})", ca.OP_NE: "truth({0} != {1})",
    ca.OP_NOT: "truth({0} == splat(0.0))",
    ca.OP_AND: f"truth(({{0}} {_NZ}) & ({{1}} {_NZ}))",
    ca.OP_OR: f"truth(({{0}} {_NZ}) | ({{1}} {_NZ}))",
    ca.OP_IF_ELSE_ZERO: f"sel({{0}} {_NZ}, {{1}}, splat(0.0))",
    # CasADi's sign: -1, 1, and the argument itself at 0 and NaN (from d|x|/dx in a basis's
    # Jacobian, which a law may ask for)
    ca.OP_SIGN: "sel({0} < splat(0.0), splat(-1.0), sel({0} > splat(0.0), splat(1.0), {0}))",
    **{op: f"v_{fn}({{0}})" for op, fn in _LANE1.items()},
    **{op: f"v_{fn}({{0}}, {{1}})" for op, fn in _LANE2.items()},
}


def c_statements(f: ca.Function, reads: tuple[Place, ...], writes: tuple[Place, ...],
                  helpers: dict[str, int]) -> tuple[list[str], int]:
    """The C statements of ``f``'s SX algorithm over work variables ``a0, a1, ...``.

    Parameters
    ----------
    f : casadi.Function
        An SX Function.
    reads, writes : tuple of str or callable
        How input ``i``'s element ``j`` is read and output ``o``'s element ``j`` written:
        a template formatted with ``j``, or a callable of ``j``.
    helpers : dict of str to int
        The libm helpers used are added here (name: arguments).

    Returns
    -------
    (list of str, int)
        The statements and the number of work variables.

    Raises
    ------
    OcModInputError
        An operation with no translation.
    """
    lines = []
    for k in range(f.n_instructions()):
        op, i, o = f.instruction_id(k), f.instruction_input(k), f.instruction_output(k)
        if op == ca.OP_INPUT:
            lines.append(f"a{o[0]} = {_at(reads[i[0]], i[1])};")
        elif op == ca.OP_OUTPUT:
            lines.append(f"{_at(writes[o[0]], o[1])} = a{i[0]};")
        elif op == ca.OP_CONST:
            lines.append(f"a{o[0]} = splat({float(f.instruction_constant(k))!r});")
        elif op in _TEMPLATES:
            if op in _LANE1 or op in _LANE2:
                helpers[(_LANE1 | _LANE2)[op]] = 1 if op in _LANE1 else 2
            args = [f"a{j}" for j in i]
            lines.append(f"a{o[0]} = {_TEMPLATES[op].format(*args)};")
        else:
            name = next((n for n, v in vars(ca).items() if n.startswith("OP_") and v == op), op)
            raise OcModInputError("step", f"operation {name} has no batch translation")
    return lines, f.sz_w()


def c_function(f: ca.Function, name: str, params: list[str], reads: tuple[Place, ...],
               writes: tuple[Place, ...], helpers: dict[str, int],
               qualifier: str = "static") -> str:
    """A static C function ``name(params)`` computing ``f`` (see :func:`c_statements`).

    Parameters
    ----------
    f : casadi.Function
        An SX Function.
    name : str
        The C function's name.
    params : list of str
        Its parameter declarations.
    reads, writes : tuple of str or callable
        As :func:`c_statements`.
    helpers : dict of str to int
        As :func:`c_statements`.
    qualifier : str, optional
        What precedes the declaration (``static``, or a macro of the caller's).

    Returns
    -------
    str
    """
    lines, n_w = c_statements(f, reads, writes, helpers)
    decl = ", ".join(f"a{j}" for j in range(n_w))
    body = "\n  ".join(lines)
    return (f"/* {f.name()}: {f.n_instructions()} instructions, {n_w} work vectors */\n"
            f"{qualifier} void {name}({', '.join(params)}) {{\n  vd {decl};\n  {body}\n}}\n\n")


def _at(place: Place, j: int) -> str:
    return place(j) if callable(place) else place.format(j=j)
