"""Tables for people: rows of a command's results as aligned columns, or one record per
block when they would not fit."""

from __future__ import annotations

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
