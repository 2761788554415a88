"""Tables: rows of a command's results printed for people (aligned columns, or one record
per block when they would not fit), written as CSV and JSON, and the command line's grids
(``0.1,0.2,...,1``). The analyses return frozen results with ``to_dict()``; formatting
them is the application's.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from oc_mod import jsonout
from oc_mod.errors import OcModInputError
from oc_mod.limits import check_grid_size
from oc_mod.outputs import Staged, staged_outputs

__all__ = ["parse_grid", "print_rows", "write_table"]

WIDTH = 100  # a table wider than this is printed one record per block


def _cell(v: object) -> str:
    if isinstance(v, list | tuple):
        return "[" + ", ".join(map(_cell, v)) + "]"
    return "-" if v is None else (f"{v:.6g}" if isinstance(v, float) else str(v))


def _is_number(text: str) -> bool:
    try:
        float(text)
    except ValueError:
        return text == "-"
    return True


def _aligned(table: list[list[str]]) -> list[str]:
    widths = [max(len(line[i]) for line in table) for i in range(len(table[0]))]
    numeric = [all(_is_number(line[i]) for line in table[1:]) for i in range(len(widths))]
    return ["  ".join(v.rjust(w) if num else v.ljust(w)
                      for v, w, num in zip(line, widths, numeric, strict=True)).rstrip()
            for line in table]


def print_rows(rows: list[dict], keys: list[str]) -> None:
    """Rows as a table that fits :data:`WIDTH` columns (``--json`` is the form for machines).

    In order of preference: one line per row; the same with the last (text) column wrapped;
    one column per row (a few wide rows); one ``key: value`` block per row.

    Parameters
    ----------
    rows : list of dict
        The rows (JSON rows of the analyses' results).
    keys : list of str
        The columns, in order.
    """
    import textwrap

    cells = [[_cell(r.get(k)) for k in keys] for r in rows]
    lines = _aligned([list(keys), *cells])
    if max(map(len, lines)) <= WIDTH:
        print("\n".join(lines))
        return
    head = _aligned([list(keys[:-1]), *(c[:-1] for c in cells)])
    room = WIDTH - max(map(len, head)) - 2
    if room >= 30 and not all(_is_number(c[-1]) for c in cells):
        for first, c in zip(head, [[keys[-1]], *cells], strict=True):
            parts = textwrap.wrap(c[-1], room) or [""]
            print(f"{first.ljust(WIDTH - room - 2)}  {parts[0]}")
            for more in parts[1:]:
                print(" " * (WIDTH - room) + more)
        return
    lines = _aligned([[k, *(c[i] for c in cells)] for i, k in enumerate(keys)])
    if max(map(len, lines)) <= WIDTH:
        print("\n".join(lines))
        return
    pad = max(len(k) for k in keys)
    for i, c in enumerate(cells):
        if i:
            print()
        for k, v in zip(keys, c, strict=True):
            print(f"{k.rjust(pad)}: {v}"[:WIDTH])


def write_table(rows: Sequence[dict[str, Any]], stem: str | Path, *,
                stage: Staged | None = None) -> tuple[Path, Path]:
    """Write ``rows`` as ``stem.csv`` and ``stem.json``, both or neither.

    Parameters
    ----------
    rows : sequence of dict
        One dict per row; the CSV's columns are the union of their keys, in first-seen
        order.
    stem : str or pathlib.Path
        Path without extension.
    stage : oc_mod.outputs.Staged, optional
        Stage them with a command's other outputs (committed with those) instead.

    Returns
    -------
    (csv_path, json_path)
    """
    stem = Path(stem)
    cols: list[str] = []
    for r in rows:
        cols += [k for k in r if k not in cols]
    csv_path, json_path = Path(f"{stem}.csv"), Path(f"{stem}.json")  # stems keep their dots
    buf = io.StringIO(newline="")
    w = csv.DictWriter(buf, fieldnames=cols)
    w.writeheader()
    for r in rows:
        w.writerow({k: r.get(k, "") for k in cols})
    if stage is not None:
        stage.write_text(csv_path, buf.getvalue())
        stage.write_text(json_path, jsonout.dumps(list(rows), indent=2))
        return csv_path, json_path
    with staged_outputs() as own:  # an interrupted write leaves no half table, nor one alone
        own.write_text(csv_path, buf.getvalue())
        own.write_text(json_path, jsonout.dumps(list(rows), indent=2))
    return csv_path, json_path


def parse_grid(text: str, name: str, *, positive: bool = True) -> list[float]:
    """Parse ``"0.1,0.2,0.5"`` or an arithmetic range ``"0.1,0.2,...,1"``.

    Parameters
    ----------
    text : str
        The grid.
    name : str
        Parameter name for errors.
    positive : bool, optional
        Require every value > 0 (else >= 0).

    Returns
    -------
    list of float
    """
    parts = [p.strip() for p in text.split(",") if p.strip()]
    if not parts:
        raise OcModInputError(name, "grid is empty")
    if "..." not in parts:
        check_grid_size(len(parts), name)
    if "..." in parts:
        i = parts.index("...")
        if i != 2 or len(parts) != 4:
            raise OcModInputError(name, f"range must read 'a,b,...,c', got {text!r}")
        try:
            a, b, c = float(parts[0]), float(parts[1]), float(parts[3])
        except ValueError:
            raise OcModInputError(name, f"not numbers in {text[:80]!r}") from None
        if not all(math.isfinite(v) for v in (a, b, c)):
            raise OcModInputError(name, f"a range's ends and step must be finite numbers, got "
                                  f"{text[:80]!r}")
        step = b - a
        if step <= 0 or c < a:
            raise OcModInputError(name, f"range {text!r} must increase")
        n = math.floor((c - a) / step + 1e-9)
        check_grid_size(n + 1, name)
        values = [round(a + j * step, 12) for j in range(n + 1)]
    else:
        try:
            values = [float(p) for p in parts]
        except ValueError:
            raise OcModInputError(name, f"not numbers in {text!r}") from None
    for v in values:
        if not math.isfinite(v) or (v <= 0 if positive else v < 0):
            raise OcModInputError(name, f"every value must be {'> 0' if positive else '>= 0'}, "
                                  f"got {v:g}" + (" (nu = 0 is MRAC: use --law mrac)"
                                                  if name == "nu" and v == 0 else ""))
    return values
