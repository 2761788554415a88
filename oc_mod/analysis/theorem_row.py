"""One row of the theorem checks: a bound of the paper against what a run did."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any

from oc_mod.analysis.rows import OneRow

__all__ = ["TheoremRow"]


@dataclass(frozen=True)
class TheoremRow(OneRow):
    """A theorem's bound against the run's observation, with the evidence.

    Attributes
    ----------
    problem : str
        The loop's name.
    theorem : str
        Which statement (``"1: ultimately |e| <= e_W"``...).
    gamma, nu : float
        The OCM's gains.
    dt : float
        Step of the run, s.
    bound, observed, margin : float or None
        The bound, the observation and ``bound - observed`` (None where not derived).
    holds : bool or None
        Whether it held (None where no bound is derived or its premise fails).
    note : str
        What was measured and how.
    constants : dict
        The constants the bound is made of.
    backend : str or None
        Where the run ran (None for the rows of loops without a known ``Theta*``).
    loop_delay_s : float
        The loop's own input delay, s, which the run carried (the theorems assume none:
        a row of a delayed loop is a check of the loop as written, not of their premise).
    """

    problem: str
    theorem: str
    gamma: float
    nu: float
    dt: float
    bound: float | None
    observed: float | None
    margin: float | None
    holds: bool | None
    note: str
    constants: dict = field(default_factory=dict, compare=False)
    backend: str | None = None
    loop_delay_s: float = 0.0

    @classmethod
    def from_dict(cls, row: dict) -> TheoremRow:
        """The row of a JSON table (:meth:`to_dict`).

        Parameters
        ----------
        row : dict
            With the attributes' keys.

        Returns
        -------
        TheoremRow
        """
        fields: dict[str, Any] = {k: row.get(k) for k in (
            "problem", "theorem", "gamma", "nu", "dt", "bound", "observed", "margin", "holds",
            "note")}
        return cls(**fields, constants=row.get("constants") or {}, backend=row.get("backend"),
                   loop_delay_s=float(row.get("loop_delay_s") or 0.0))

    def to_dict(self) -> dict[str, Any]:
        """The JSON row (the keys in the tables' order).

        Returns
        -------
        dict
        """
        out: dict[str, Any] = {"problem": self.problem, "gamma": self.gamma, "nu": self.nu,
                                  "dt": self.dt, "loop_delay_s": self.loop_delay_s}
        if self.backend is not None:
            out["backend"] = self.backend
        out.update(theorem=self.theorem, bound=self.bound, observed=self.observed,
                   margin=self.margin, holds=self.holds, note=self.note,
                   constants=self.constants)
        return out
