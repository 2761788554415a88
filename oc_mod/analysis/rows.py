"""What every analysis returns as a table: :class:`Rows`, and :class:`OneRow` for a single
result, both with ``.rows()`` (the JSON and CSV rows :func:`oc_mod.app.tables.write_table`
writes)."""

from __future__ import annotations

from typing import Any

__all__ = ["OneRow", "Rows"]


class Rows(list[dict[str, Any]]):
    """The rows of a curve, a grid or a campaign: a list of dicts (one per result), with
    :meth:`rows` as every analysis result has.

    Examples
    --------
    >>> from oc_mod.analysis.rows import Rows
    >>> t = Rows([{"nu": 0.1, "tdm_s": 0.2}, {"nu": 0.2, "tdm_s": 0.18}])
    >>> t.rows()[1]["tdm_s"], t.columns()
    (0.18, ['nu', 'tdm_s'])
    """

    def rows(self) -> list[dict[str, Any]]:
        """The rows, as plain dicts (a copy: editing them leaves the result alone).

        Returns
        -------
        list of dict
        """
        return [dict(r) for r in self]

    def columns(self) -> list[str]:
        """Every key of the rows, in the order they first appear.

        Returns
        -------
        list of str
        """
        return list(dict.fromkeys(k for r in self for k in r))


class OneRow:
    """A single analysis result (a margin, a gain limit, a theorem row) as a table of one
    row: :meth:`rows` from its ``to_dict()``."""

    def to_dict(self) -> dict[str, Any]:
        """The result as one row.

        Returns
        -------
        dict
        """
        raise NotImplementedError

    def rows(self) -> Rows:
        """The result as a table of one row.

        Returns
        -------
        Rows
        """
        return Rows([self.to_dict()])
