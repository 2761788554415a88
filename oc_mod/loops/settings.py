"""The parts of a loop that are not its system: the names and units of its signals, the
defaults of its nominal run, and how its results are shown and judged.

:class:`~oc_mod.loops.loop.AdaptiveLoop` holds the system (plant, reference, basis,
actuators, delay, weights) in fields of its own and these three parts, one field each
(``names``, ``run``, ``view``). Every keyword of the flat form (``x0=``, ``tf=``,
``state_names=``, ``channels=``...) is still taken by the constructor, ``replace`` and
:meth:`~oc_mod.loops.loop.AdaptiveLoop.matched`, and read back as an attribute of the loop
(``loop.tf``): loop files written against it run unchanged.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from oc_mod.loops.parts import Channel, Limit, Robustness

__all__ = ["NAME_KEYS", "RUN_KEYS", "VIEW_KEYS", "FlatFields", "Presentation", "RunDefaults",
           "SignalNames", "split_legacy"]


@dataclass(frozen=True, eq=False)
class SignalNames:
    """Names and units of a loop's states, inputs and commands (``None``: ``x1``...,
    ``u1``..., ``r1``... and ``-``, filled in by the loop).

    Parameters
    ----------
    state_names, state_units, input_names, input_units, command_names, command_units
        : tuple of str or None
    """

    state_names: tuple[str, ...] | None = None
    state_units: tuple[str, ...] | None = None
    input_names: tuple[str, ...] | None = None
    input_units: tuple[str, ...] | None = None
    command_names: tuple[str, ...] | None = None
    command_units: tuple[str, ...] | None = None


@dataclass(frozen=True, eq=False)
class RunDefaults:
    """What a run of the loop does when a tool is told nothing else: its command, initial
    states, horizon and step, and the scenario of its delay margins and gain limits.

    The step is the default of :class:`~oc_mod.numerics.Numerics` for this loop: a
    ``Numerics(dt=...)`` given to any tool replaces it, margin runs included (the scenario
    has no step of its own).

    Parameters
    ----------
    command : callable, tuple (T, U) or None
        ``r(t)`` (zero when omitted).
    x0, xm0 : array_like or None
        Initial plant and controller states.
    tf, dt : float
        Horizon and step, s.
    robustness : Robustness
        The delay-margin and gain-limit scenario.
    """

    command: Any = None
    x0: Any = None
    xm0: Any = None
    tf: float = 20.0
    dt: float = 1e-3
    robustness: Robustness = field(default_factory=Robustness)


@dataclass(frozen=True, eq=False)
class Presentation:
    """How a loop's results are named, shown and cut: its label, named channels, tracking
    pairs, divergence limits and metrics.

    Parameters
    ----------
    name : str
        Label.
    channels : tuple of Channel or None
        Named signals of results (built from the names when omitted).
    tracking : tuple of (str, str) or None
        ``(reference channel, tracked channel)`` pairs.
    limits : tuple of Limit or None
        Where a run counts as diverged (default ``|x| > 1e6``).
    weight_limit : float
        Largest ``||Theta||_F`` of a run in range.
    metrics : callable or None
        ``metrics(result) -> dict`` of this loop.
    """

    name: str = "custom"
    channels: tuple | None = None
    tracking: tuple | None = None
    limits: tuple | None = None
    weight_limit: float = 1e6
    metrics: Callable | None = None


#: The flat keywords each part takes.
NAME_KEYS = ("state_names", "state_units", "input_names", "input_units", "command_names",
             "command_units")
RUN_KEYS = ("command", "x0", "xm0", "tf", "dt", "robustness")
VIEW_KEYS = ("name", "channels", "tracking", "limits", "weight_limit", "metrics")


def split_legacy(kw: dict[str, Any]) -> tuple[dict, dict, dict, dict]:
    """``kw`` split into ``(names, run, view, rest)`` keywords.

    Parameters
    ----------
    kw : dict
        Keywords of the flat form and of the system.

    Returns
    -------
    tuple of dict
    """
    names = {k: kw.pop(k) for k in NAME_KEYS if k in kw}
    run = {k: kw.pop(k) for k in RUN_KEYS if k in kw}
    view = {k: kw.pop(k) for k in VIEW_KEYS if k in kw}
    return names, run, view, kw


class FlatFields:
    """The parts' fields read as attributes of the loop (``loop.tf`` is ``loop.run.tf``),
    as loop files and every tool read them (a mixin of
    :class:`~oc_mod.loops.loop.AdaptiveLoop`; completed by its ``__post_init__``)."""

    names: SignalNames
    run: RunDefaults
    view: Presentation

    @property
    def state_names(self) -> tuple[str, ...]:
        """Names of the states."""
        return self.names.state_names  # type: ignore[return-value]  # completed

    @property
    def state_units(self) -> tuple[str, ...]:
        """Units of the states."""
        return self.names.state_units  # type: ignore[return-value]

    @property
    def input_names(self) -> tuple[str, ...]:
        """Names of the inputs."""
        return self.names.input_names  # type: ignore[return-value]

    @property
    def input_units(self) -> tuple[str, ...]:
        """Units of the inputs."""
        return self.names.input_units  # type: ignore[return-value]

    @property
    def command_names(self) -> tuple[str, ...]:
        """Names of the command channels."""
        return self.names.command_names  # type: ignore[return-value]

    @property
    def command_units(self) -> tuple[str, ...]:
        """Units of the command channels."""
        return self.names.command_units  # type: ignore[return-value]

    @property
    def command(self) -> Callable[..., Any] | None:
        """The command ``r(t)`` (a table interpolated; ``None``: zero)."""
        return self.run.command

    @property
    def x0(self) -> np.ndarray:
        """Initial design state."""
        return self.run.x0

    @property
    def xm0(self) -> np.ndarray:
        """Initial controller state."""
        return self.run.xm0

    @property
    def tf(self) -> float:
        """Horizon of a run, s."""
        return self.run.tf

    @property
    def dt(self) -> float:
        """Default step of a run, s (what ``Numerics().step`` falls back on)."""
        return self.run.dt

    @property
    def robustness(self) -> Robustness:
        """The delay-margin and gain-limit scenario."""
        return self.run.robustness

    @property
    def name(self) -> str:
        """Label."""
        return self.view.name

    @property
    def channels(self) -> tuple[Channel, ...]:
        """Named signals of results."""
        return self.view.channels  # type: ignore[return-value]

    @property
    def tracking(self) -> tuple[tuple[str, str], ...]:
        """``(reference channel, tracked channel)`` pairs."""
        return self.view.tracking  # type: ignore[return-value]

    @property
    def limits(self) -> tuple[Limit, ...]:
        """Where a run counts as diverged."""
        return self.view.limits  # type: ignore[return-value]

    @property
    def weight_limit(self) -> float:
        """Largest ``||Theta||_F`` of a run in range."""
        return self.view.weight_limit

    @property
    def metrics(self) -> Callable | None:
        """``metrics(result) -> dict`` of this loop, or ``None``."""
        return self.view.metrics
