"""Progress bars of long sweeps (tqdm), made in one place."""

from __future__ import annotations

import importlib.util
from typing import Any

__all__ = ["progress_bar"]


def progress_bar(total: int, desc: str | None = None, enabled: bool = True) -> Any:
    """A tqdm bar over ``total`` items, left off when ``enabled`` is False.

    In a notebook with ipywidgets, the notebook's widget; otherwise the terminal's bar,
    shown only when stderr is a terminal (``disable=None``: a bar written into a log or a
    notebook's stderr runs into the next line). ``tqdm.auto`` would fall back to the same
    bar without ipywidgets, but it prints a ``TqdmWarning`` into every notebook that
    starts a sweep (three pages of the documentation site showed it).

    Parameters
    ----------
    total : int
        Items the bar counts.
    desc : str, optional
        Its label.
    enabled : bool, optional
        False: no bar (the object still counts, silently).

    Returns
    -------
    tqdm.tqdm
    """
    if importlib.util.find_spec("ipywidgets") is not None:
        from tqdm.auto import tqdm  # heavy (it probes for notebooks): only for a sweep
    else:
        from tqdm import tqdm
    return tqdm(total=total, desc=desc, disable=None if enabled else True, leave=False)
