"""Strict JSON for every file and listing the toolkit writes.

JSON has no infinity or NaN (Python's ``json`` writes ``Infinity`` and ``NaN``, which other
parsers reject). A number that does not exist (a bound that cannot be derived, a margin
with no failure up to the search's cap) is written ``null``; the row around it says why.
"""

from __future__ import annotations

import json
import math

import numpy as np

__all__ = ["dumps", "strict"]


def strict(obj: object) -> object:
    """``obj`` with every non-finite float replaced by ``None`` and numpy scalars and
    arrays turned into Python numbers and lists.

    Parameters
    ----------
    obj : object
        Nested dicts, lists, tuples, numbers, strings.

    Returns
    -------
    object
    """
    if isinstance(obj, dict):
        return {k: strict(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [strict(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return strict(obj.tolist())
    if isinstance(obj, (np.bool_,)):
        return bool(obj)
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, (float, np.floating)):
        return float(obj) if math.isfinite(obj) else None
    return obj


def dumps(obj: object, **kw: object) -> str:
    """:func:`json.dumps` of :func:`strict` ``(obj)`` with ``allow_nan=False``.

    Parameters
    ----------
    obj : object
        What to write.
    **kw
        Passed to :func:`json.dumps` (``indent``...).

    Returns
    -------
    str
    """
    return json.dumps(strict(obj), allow_nan=False, **kw)  # type: ignore[arg-type]
