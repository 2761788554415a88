"""The figure of the optimal control problem (Proposition 1): the penalised L2 optimum's
front and the laws beside it (``oc-mod optimal --plot``, the report)."""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

from oc_mod.analysis.optimal_adaptation import OptimalAdaptation
from oc_mod.app.plotting import DPI, pyplot, symbol
from oc_mod.validation import check_positive

__all__ = ["plot_optimal_front"]


def plot_optimal_front(results: Sequence[tuple[str, OptimalAdaptation]], out: str | Path,
                       *, dpi: float = DPI) -> Path:
    """The penalised L2 optimum's front and the laws beside it, one panel per loop.

    Parameters
    ----------
    results : sequence of (str, OptimalAdaptation)
        A title and :func:`oc_mod.analysis.optimal_adaptation.optimal_adaptation`'s result.
    out : str or pathlib.Path
        The image to write (its suffix sets the format: png, svg, pdf).
    dpi : float, optional
        Resolution, dots per inch.

    Returns
    -------
    pathlib.Path
    """
    fig, axes = pyplot().subplots(1, len(results), figsize=(5.2 * len(results), 4.2),
                                   squeeze=False)
    for ax, (title, r) in zip(axes[0], results, strict=True):
        ok = [p for p in r.front if p.success]  # a failed solve is never plotted
        ax.loglog([p.effort for p in ok], [p.J_e for p in ok], "k-o",
                  label="optimum (knows the command and the truth)")
        kinds = {type(p.law): None for p in r.laws}  # each law of the grid, in its order
        for kind, marker in zip(kinds, ("s", "^", "D", "v", "o"), strict=False):
            pts = [p for p in r.laws if type(p.law) is kind]
            grid = f" ($\\Gamma$, {symbol(kind.parameter_name)} grid)" \
                if kind.parameter_name else " ($\\Gamma$ grid)"
            ax.loglog([p.effort for p in pts], [p.J_e for p in pts], marker, ls="none",
                      label=kind.label + grid)
        ax.set_xlabel("adaptation effort $\\int \\dot\\Theta^\\top \\dot\\Theta\\,dt$")
        ax.set_ylabel("$J_e = \\int e^\\top Q\\, e\\,dt$")
        ax.set_title(f"{title}, {r.tf:g} s")
        ax.grid(True, which="both", alpha=0.3)
        ax.legend(fontsize=8, loc="lower left")  # the front falls to the right: empty there
    fig.tight_layout()
    out = Path(out)
    fig.savefig(out, dpi=check_positive("dpi", dpi))
    pyplot().close(fig)
    return out
