"""The type of a CasADi expression in signatures.

CasADi's stubs type each operation within one class (``SX @ SX -> SX``, ``DM @ DM -> DM``),
not the mixes this package builds on purpose: a symbolic law fed numeric ``DM`` blocks (the
loop's ``B`` and ``A_m`` once its parameters are known), or a basis given numbers for its trim.
So a parameter that takes either is typed ``Expr`` (documented in its docstring as
``casadi.SX`` or ``casadi.DM``); one that takes only symbols stays ``casadi.SX``.
"""

from __future__ import annotations

from typing import Any, TypeAlias

Expr: TypeAlias = Any
"""A CasADi ``SX`` expression or a ``DM`` constant standing in for one."""
