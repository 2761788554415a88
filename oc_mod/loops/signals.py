"""Names, units and channels of a loop's signals, completed from the sizes when omitted."""

from __future__ import annotations

from dataclasses import replace
from typing import TYPE_CHECKING

from oc_mod.errors import OcModInputError
from oc_mod.loops.parts import Channel, Limit

if TYPE_CHECKING:
    from oc_mod.loops.loop import AdaptiveLoop

__all__ = ["RESERVED", "complete_signals", "default_channels"]

#: Generic signal names of every result. A channel may take one (the GTM's yaw rate ``r``,
#: a user's state ``x``): it then hides the generic signal from ``res[name]``, and
#: ``res.generic(name)`` reads it (:class:`oc_mod.sim.result.Signals`).
RESERVED = frozenset({"x", "x_m", "x_m_int", "u", "u_c", "command", "theta_norm", "J", "e",
                      "Phi", "Theta", "f", "eps", "w_tilde", "tracking_error", "x_truth"})


def complete_signals(loop: AdaptiveLoop) -> None:
    """Fill in and check the names, units, channels, tracking pairs and limits of ``loop``.

    Parameters
    ----------
    loop : AdaptiveLoop
        A loop in its ``__post_init__`` (frozen fields are set in place).

    Raises
    ------
    OcModInputError
        Names of the wrong count, a channel named twice or after a generic signal, a
        tracking pair that names no channel.
    """
    set_ = object.__setattr__
    n, p = loop.n, loop.p
    q = loop.controller.n_command
    given = loop.names
    names = {"state": (n, given.state_names, given.state_units, "x"),
             "input": (p, given.input_names, given.input_units, "u"),
             "command": (q, given.command_names, given.command_units, "r")}
    done: dict[str, tuple[str, ...]] = {}
    for kind, (size, nm, un, stem) in names.items():
        nm = tuple(f"{stem}{i + 1}" for i in range(size)) if nm is None else tuple(nm)
        un = ("-",) * size if un is None else tuple(un)
        if len(nm) != size or len(un) != size:
            raise OcModInputError(f"{kind}_names", f"need {size} names and units, got "
                                  f"{len(nm)} and {len(un)}")
        done[f"{kind}_names"], done[f"{kind}_units"] = nm, un
    set_(loop, "names", replace(given, **done))
    view = loop.view
    channels = default_channels(loop) if view.channels is None else tuple(view.channels)
    seen: set[str] = set()
    for c in channels:
        if c.name in seen:
            raise OcModInputError("channels", f"name {c.name!r} is used twice")
        seen.add(c.name)
    tracking = view.tracking
    if tracking is None:
        k = loop.controller.n_tracked
        tracking = tuple((f"{s}_m", s) for s in loop.state_names[:k])
    for ref, out in tracking:
        for name in (ref, out):
            if name not in seen:
                raise OcModInputError("tracking", f"{name!r} is not a channel of the loop")
    limits = view.limits
    if limits is None:
        limits = (Limit("|x| beyond 1e+06", "x", tuple(range(n)), 1e6),)
    set_(loop, "view", replace(view, channels=channels, tracking=tuple(tracking),
                               limits=tuple(limits)))


def default_channels(loop: AdaptiveLoop) -> tuple[Channel, ...]:
    """The channels of a loop without its own: states, reference states, inputs, commands.

    Parameters
    ----------
    loop : AdaptiveLoop

    Returns
    -------
    tuple of Channel
    """
    k = loop.controller.n_tracked
    ch = [Channel(s, u, "x", i) for i, (s, u) in
          enumerate(zip(loop.state_names, loop.state_units, strict=True))]
    ch += [Channel(f"{s}_m", u, "x_m", i) for i, (s, u) in
           enumerate(zip(loop.state_names[:k], loop.state_units[:k], strict=True))]
    for j, (s, u) in enumerate(zip(loop.input_names, loop.input_units, strict=True)):
        ch += [Channel(s, u, "u", j), Channel(f"{s}_cmd", u, "u_c", j)]
    ch += [Channel(s, u, "r", j) for j, (s, u) in
           enumerate(zip(loop.command_names, loop.command_units, strict=True))]
    return tuple(ch)

