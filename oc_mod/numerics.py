"""How a run is computed, apart from what is simulated: one frozen settings object.

:class:`Numerics` holds the step, the Runge-Kutta method, how the weights are stepped and
where the run runs. Every tool takes one (``numerics=``) instead of four loose
parameters, so the defaults are stated here once and checked once.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Literal, get_args

from oc_mod.errors import OcModInputError
from oc_mod.validation import check_positive

__all__ = ["BACKENDS", "METHOD_NAMES", "WEIGHT_STEPS", "Backend", "Method", "Numerics",
           "WeightStep", "as_numerics"]

#: Explicit Runge-Kutta methods (their tableaux: :mod:`oc_mod.symbolic.runge_kutta`).
Method = Literal["rk4", "heun", "euler"]
#: ``exact``: the frozen-``e`` weight flow solved in closed form and split with the plant's
#: step (Strang; stable at any gain); ``coupled``: integrated with the plant by the method.
WeightStep = Literal["exact", "coupled"]
#: ``vm``: CasADi's virtual machine; ``compiled``: the step compiled to C (a compiler is
#: needed); ``auto``: compiled when a compiler is present.
Backend = Literal["vm", "compiled", "auto"]

METHOD_NAMES: tuple[str, ...] = get_args(Method)
WEIGHT_STEPS: tuple[str, ...] = get_args(WeightStep)
BACKENDS: tuple[str, ...] = get_args(Backend)


@dataclass(frozen=True)
class Numerics:
    """The numerical settings of a run (or of every run of an analysis).

    Parameters
    ----------
    dt : float, optional
        Fixed step, s; None: the loop's (for margins and gain limits, the loop's robustness
        scenario's).
    method : {"rk4", "heun", "euler"}, optional
        Explicit Runge-Kutta method of the plant and controller states.
    weight_step : {"exact", "coupled"}, optional
        How the weights are stepped (see :data:`WeightStep`).
    backend : {"vm", "compiled", "auto"}, optional
        Where the runs run; None: the tool's own default (:func:`oc_mod.simulate` runs on
        the virtual machine, the margin and gain searches and the batches on compiled C when
        a compiler is present).

    Examples
    --------
    >>> import oc_mod
    >>> nm = oc_mod.Numerics(dt=0.01, weight_step="coupled")
    >>> nm.with_(method="heun").method
    'heun'
    """

    dt: float | None = None
    method: Method = "rk4"
    weight_step: WeightStep = "exact"
    backend: Backend | None = None

    def __post_init__(self) -> None:
        if self.dt is not None:
            object.__setattr__(self, "dt", check_positive("dt", self.dt))
        for name, allowed in (("method", METHOD_NAMES), ("weight_step", WEIGHT_STEPS)):
            value = getattr(self, name)
            if value not in allowed:
                raise OcModInputError(name, f"must be one of {', '.join(allowed)}, got "
                                      f"{value!r}")
        if self.backend is not None and self.backend not in BACKENDS:
            raise OcModInputError("backend", f"must be one of {', '.join(BACKENDS)}, got "
                                  f"{self.backend!r}")

    def step(self, default: float) -> float:
        """``dt``, or ``default`` when it is not set.

        Parameters
        ----------
        default : float
            The loop's (or scenario's) step, s.

        Returns
        -------
        float
        """
        return check_positive("dt", default) if self.dt is None else float(self.dt)

    def backend_or(self, default: Backend) -> Backend:
        """``backend``, or the tool's ``default`` when it is not set.

        Parameters
        ----------
        default : {"vm", "compiled", "auto"}
            The tool's own default.

        Returns
        -------
        str
        """
        return default if self.backend is None else self.backend

    def with_(self, **changes: object) -> Numerics:
        """These settings with some changed (checked again).

        Parameters
        ----------
        **changes
            ``dt``, ``method``, ``weight_step`` or ``backend``.

        Returns
        -------
        Numerics
        """
        return replace(self, **changes)  # type: ignore[arg-type]


def as_numerics(numerics: object) -> Numerics:
    """``numerics`` checked to be :class:`Numerics` (None: the defaults).

    Parameters
    ----------
    numerics : Numerics or None
        The settings.

    Returns
    -------
    Numerics
    """
    if numerics is None:
        return Numerics()
    if not isinstance(numerics, Numerics):
        raise OcModInputError("numerics", f"must be oc_mod.Numerics(dt=..., method=..., "
                              f"weight_step=..., backend=...), got {numerics!r}")
    return numerics
