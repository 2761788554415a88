"""The signals of one run by name: generic (``x``, ``u``, ``e``...) and the loop's
channels, computed on first access (see :mod:`oc_mod.sim.result`)."""

from __future__ import annotations

from collections.abc import Iterator, Mapping

import numpy as np

__all__ = ["GENERIC_PREFIX", "Signals"]

#: Where a saved result keeps a generic signal a channel hides.
GENERIC_PREFIX = "generic."
_VECTORS = ("x", "x_m", "x_m_int", "u", "u_c", "e", "Phi", "Theta", "f", "eps", "w_tilde")
_SCALARS = ("theta_norm", "J")


class Signals(Mapping):
    """The signals of one run, by name, computed on first access (see the module text).

    Parameters
    ----------
    out : numpy.ndarray, shape (n_signals, n_samples)
        The recorded rows.
    layout : dict of str to slice
        Rows of each generic signal.
    r : numpy.ndarray, shape (n_command, n_samples)
        The command.
    channels : sequence of Channel
        The loop's named channels.
    n_tracked : int
        Leading states the reference ``x_m`` tracks.
    """

    def __init__(self, out: np.ndarray, layout: dict[str, slice], r: np.ndarray,
                 channels: tuple = (), n_tracked: int = 0) -> None:
        self._out, self._layout, self._r = out, layout, r
        self._channels = {c.name: c for c in channels}
        self._k = n_tracked
        self._memo: dict[str, np.ndarray] = {}
        names = [n for n in (*_VECTORS, *_SCALARS) if n in layout]
        names += ["r", "command", "tracking_error_l2", "tracking_error"]
        self._names = list(dict.fromkeys([*self._channels, *names]))

    def _generic(self, name: str) -> np.ndarray:
        if name in ("r", "command"):
            return self._r.T
        if name == "tracking_error_l2":
            return np.sqrt(np.maximum(self._out[self._layout["J"]][0], 0.0))
        if name == "tracking_error":
            return self._generic("x_m") - self._generic("x")[:, :self._k]
        rows = self._out[self._layout[name]]
        return rows[0] if name in _SCALARS else rows.T

    def __getitem__(self, name: str) -> np.ndarray:
        hit = self._memo.get(name)
        if hit is not None:
            return hit
        c = self._channels.get(name)
        if c is not None:
            v = c.convert(self._generic(c.source) if c.source in ("tracking_error_l2",)
                          else self._source_row(c.source, c.index))
        elif name in self._names:
            v = self._generic(name)
        else:
            raise KeyError(f"{name!r}: the signals are {', '.join(self._names)}")
        self._memo[name] = v
        return v

    def generic(self, name: str) -> np.ndarray:
        """The generic signal ``name`` (``x``, ``u``, ``e``...), whatever the channels are
        called.

        Parameters
        ----------
        name : str
            A generic signal's name.

        Returns
        -------
        numpy.ndarray
        """
        key = "\0" + name  # kept apart from a channel of the same name
        hit = self._memo.get(key)
        if hit is None:
            if name not in ("r", "command", "tracking_error_l2", "tracking_error") and \
                    name not in self._layout:
                raise KeyError(f"{name!r} is not a generic signal of this run")
            hit = self._memo[key] = self._generic(name)
        return hit

    def shadowed(self) -> list[str]:
        """Generic signals a channel of the same name hides from ``res[name]``."""
        generic = {n for n in (*_VECTORS, *_SCALARS) if n in self._layout} | {
            "command", "tracking_error"}
        return sorted(generic & set(self._channels))

    def _source_row(self, source: str, index: int) -> np.ndarray:
        if source in ("r", "command"):
            return self._r[index]
        return self._out[self._layout[source]][index]

    def __iter__(self) -> Iterator[str]:
        return iter(self._names)

    def __len__(self) -> int:
        return len(self._names)

