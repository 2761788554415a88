"""The registry of law names: the command line's and the saved files' only way to a law.

:data:`LAWS` maps each name to its class (one module of :mod:`oc_mod.laws` each);
:data:`DEFAULT_LAW` is the command line's; :data:`ALIASES`
keeps older names readable (``emod`` is ``eps1``); :func:`law_from_name` and
:func:`law_from_fields` build a law from a name or an output row; :func:`as_law` checks
that a tool was given a law object.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from oc_mod.errors import OcModInputError
from oc_mod.laws.base import Law
from oc_mod.laws.baseline import Baseline
from oc_mod.laws.eps_mod import EpsMod
from oc_mod.laws.fast_limit import FastLimit
from oc_mod.laws.mrac import MRAC
from oc_mod.laws.ocm import OCM
from oc_mod.laws.projected import Projected
from oc_mod.laws.sigma_mod import SigmaMod

__all__ = ["ALIASES", "CONTROLLERS", "DEFAULT_LAW", "KINDS", "LAWS", "PARAMETER_MEANING",
           "as_law", "law_from_fields", "law_from_name", "law_parameter_of",
           "row_law_parameter"]


#: The registry: every law by its name (the command line's and the saved files').
LAWS: dict[str, type[Law]] = {c.name: c for c in (Baseline, MRAC, SigmaMod, EpsMod, OCM,
                                                    FastLimit)}
#: The laws a run, a margin or the generated C can be asked for (not analysis limits).
CONTROLLERS: tuple[str, ...] = tuple(n for n, c in LAWS.items() if not c.is_limit)
#: The command line's law where none is named: the paper's.
DEFAULT_LAW: str = OCM.name
#: Older names still read: ``emod`` is the eps1-modification.
ALIASES: dict[str, str] = {"emod": EpsMod.name}
#: Every law's name and the name of its parameter (None: it has none).
KINDS: dict[str, str | None] = {n: c.parameter_name for n, c in LAWS.items()}
#: What each gain and law parameter is, as the command line's help and the FMU's
#: variables describe it.
PARAMETER_MEANING: dict[str, str] = {"gamma": "adaptive gain Gamma", **{
    c.parameter_name: c.parameter_meaning for c in reversed(LAWS.values())
    if c.parameter_name is not None and not c.is_limit}}


def _law_class(name: str) -> type[Law]:
    cls = LAWS.get(ALIASES.get(name, name)) if isinstance(name, str) else None
    if cls is None:
        raise OcModInputError("law", f"must be one of {', '.join(LAWS)}, got {name!r}")
    return cls


def law_from_name(name: str, gamma: float | None = None, parameter: float | None = None
                  ) -> Law:
    """A law by its name, with Section IV's defaults where a value is omitted.

    Parameters
    ----------
    name : str
        One of :data:`LAWS` (or an alias of :data:`ALIASES`).
    gamma : float, optional
        Adaptive gain (the law's default).
    parameter : float, optional
        Its own parameter, ``nu``, ``mu`` or ``sigma`` (the law's default).

    Returns
    -------
    Law
    """
    cls = _law_class(name)
    kw: dict[str, Any] = {}
    if gamma is not None:
        if "gamma" not in cls.__dataclass_fields__:  # type: ignore[attr-defined]
            raise OcModInputError("gamma", f"does not apply to the {cls.name} law")
        kw["gamma"] = gamma
    if parameter is not None:
        if cls.parameter_name is None:
            raise OcModInputError("parameter", f"{cls.name} has no modification parameter")
        kw[cls.parameter_name] = parameter
    return cls(**kw)


def law_from_fields(row: dict) -> Law:
    """The law an output row or a saved file's metadata describes (:meth:`Law.fields`).

    Files written before the law family (``k`` for the parameter, ``emod``) are read too.

    Parameters
    ----------
    row : dict
        With ``law``, and ``gamma`` and the law's parameter where it has them.

    Returns
    -------
    Law
    """
    cls = _law_class(str(row.get("law")))
    gamma = row.get("gamma") if "gamma" in cls.__dataclass_fields__ else None  # type: ignore
    pname = cls.parameter_name
    value = None if pname is None else row.get(pname, row.get("k"))
    law = law_from_name(cls.name, None if gamma is None else float(gamma),
                        None if value is None else float(value))
    if row.get("gamma_matrix") is not None:  # a matrix gain (its scale is "gamma")
        law = law.with_gamma(np.asarray(row["gamma_matrix"], dtype=float))
    if row.get("projection_bound") is not None:  # a projected law (its fields say so)
        return Projected(law, float(row["projection_bound"]),
                         float(row.get("projection_band", 0.1)))
    return law


def as_law(law: object) -> Law:
    """``law`` checked to be a law object (None: :class:`Baseline`).

    Parameters
    ----------
    law : Law or None
        The law.

    Returns
    -------
    Law
    """
    if law is None:
        return Baseline()
    if isinstance(law, Law):
        return law
    hint = ""
    if isinstance(law, str) and ALIASES.get(law, law) in LAWS:
        hint = f" (e.g. {LAWS[ALIASES.get(law, law)]()!r}; names are for the command line)"
    raise OcModInputError("law", f"must be a law object such as OCM(gamma=2580, nu=0.1), got "
                          f"{law!r}{hint}")


def law_parameter_of(name: str) -> str | None:
    """The name of a law's parameter: ``"nu"`` (OCM), ``"mu"``, ``"sigma"``, or None.

    Parameters
    ----------
    name : str
        A law's name (:data:`LAWS`).

    Returns
    -------
    str or None
    """
    return KINDS.get(ALIASES.get(name, name))


def row_law_parameter(row: dict) -> float | None:
    """The law parameter a row carries, whatever its name (None for MRAC and the baseline).

    Parameters
    ----------
    row : dict
        An output row with a ``law`` key.

    Returns
    -------
    float or None
    """
    pname = law_parameter_of(str(row.get("law")))
    return row.get(pname) if pname else None
