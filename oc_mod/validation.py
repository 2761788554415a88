"""Checks of user-supplied matrices and scalars.

Each check returns the validated value as a float ``numpy`` array (or float) and raises
:class:`~oc_mod.errors.OcModInputError` naming the parameter otherwise.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

from oc_mod.errors import OcModInputError

__all__ = [
    "as_matrix",
    "check_full_column_rank",
    "check_hurwitz",
    "check_positive",
    "check_spd",
    "check_square",
    "frozen",
]

# Relative tolerance for symmetry: a JSON round trip must not make a symmetric matrix fail.
_SYM_RTOL = 1e-10


def as_matrix(name: str, value: object, shape: Sequence[int | None] | None = None) -> np.ndarray:
    """Convert ``value`` to a finite 2-D float array, optionally of a given shape.

    Parameters
    ----------
    name : str
        Parameter name used in the error message.
    value : array_like
        The matrix. A 1-D input is rejected (ambiguous orientation).
    shape : sequence of int or None, optional
        Expected ``(rows, cols)``; ``None`` in either place accepts any size.

    Returns
    -------
    numpy.ndarray
        ``float64`` array of two dimensions.
    """
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise OcModInputError(name, f"is not a numeric matrix ({exc})") from None
    if arr.ndim != 2:
        raise OcModInputError(
            name, f"must be a 2-D matrix, got an array of {arr.ndim} dimension(s)"
        )
    if arr.size == 0:
        raise OcModInputError(name, "is empty")
    if not np.all(np.isfinite(arr)):
        raise OcModInputError(name, "contains NaN or infinite entries")
    if shape is not None:
        for axis, want in enumerate(shape):
            if want is not None and arr.shape[axis] != want:
                raise OcModInputError(
                    name, f"has shape {arr.shape[0]}x{arr.shape[1]}, expected "
                    f"{_fmt_shape(shape, arr.shape)}"
                )
    return arr


def _fmt_shape(shape: Sequence[int | None], got: tuple[int, ...]) -> str:
    return "x".join(str(w) if w is not None else str(g) for w, g in zip(shape, got, strict=True))


def check_square(name: str, value: object) -> np.ndarray:
    """Return ``value`` as a square float matrix or raise naming ``name``.

    Parameters
    ----------
    name : str
        Parameter name used in the error message.
    value : array_like
        The matrix.

    Returns
    -------
    numpy.ndarray
    """
    arr = as_matrix(name, value)
    if arr.shape[0] != arr.shape[1]:
        raise OcModInputError(name, f"must be square, got shape {arr.shape[0]}x{arr.shape[1]}")
    return arr


def check_hurwitz(name: str, value: object) -> np.ndarray:
    """Return ``value`` as a square matrix whose eigenvalues all have negative real part.

    Parameters
    ----------
    name : str
        Parameter name used in the error message.
    value : array_like
        The matrix.

    Returns
    -------
    numpy.ndarray
    """
    arr = check_square(name, value)
    eig = np.linalg.eigvals(arr)
    worst = eig[np.argmax(eig.real)]
    if worst.real >= 0:
        raise OcModInputError(
            name, f"must be Hurwitz, but has eigenvalue {_fmt_complex(worst)} with "
            "non-negative real part"
        )
    return arr


def check_spd(name: str, value: object) -> np.ndarray:
    """Return ``value`` as a symmetric positive-definite matrix or raise naming ``name``.

    Parameters
    ----------
    name : str
        Parameter name used in the error message.
    value : array_like
        The matrix; symmetric to a relative 1e-10 (then symmetrised exactly).

    Returns
    -------
    numpy.ndarray
    """
    arr = check_square(name, value)
    scale = max(1.0, float(np.max(np.abs(arr))))
    asym = float(np.max(np.abs(arr - arr.T)))
    if asym > _SYM_RTOL * scale:
        raise OcModInputError(name, f"must be symmetric (largest |X - X'| entry is {asym:.3g})")
    sym = 0.5 * (arr + arr.T)
    lam_min = float(np.linalg.eigvalsh(sym)[0])
    if lam_min <= 0:
        raise OcModInputError(
            name, f"must be positive definite, but its smallest eigenvalue is {lam_min:.6g}"
        )
    return sym


def check_full_column_rank(name: str, value: object, rows: int | None = None) -> np.ndarray:
    """Return ``value`` as a matrix of full column rank.

    Parameters
    ----------
    name : str
        Parameter name used in the error message.
    value : array_like
        The matrix.
    rows : int, optional
        Required number of rows.

    Returns
    -------
    numpy.ndarray
    """
    arr = as_matrix(name, value, (rows, None))
    n, p = arr.shape
    if p > n:
        raise OcModInputError(name, f"has more columns ({p}) than rows ({n}); it cannot have full "
                              "column rank")
    rank = int(np.linalg.matrix_rank(arr))
    if rank < p:
        raise OcModInputError(name, f"must have full column rank {p}, but its rank is {rank}")
    return arr


def check_positive(name: str, value: object, *, allow_zero: bool = False) -> float:
    """Return ``value`` as a finite float that is positive (or non-negative).

    Parameters
    ----------
    name : str
        Parameter name used in the error message.
    value : float
        The number.
    allow_zero : bool, optional
        Accept 0 (non-negative rather than positive).

    Returns
    -------
    float
    """
    try:
        x = float(value)  # type: ignore[arg-type]
    except (TypeError, ValueError):
        raise OcModInputError(name, f"must be a number, got {value!r}") from None
    if not math.isfinite(x):
        raise OcModInputError(name, f"must be finite, got {x}")
    if allow_zero and x < 0:
        raise OcModInputError(name, f"must be >= 0, got {x:g}")
    if not allow_zero and x <= 0:
        raise OcModInputError(name, f"must be > 0, got {x:g}")
    return x


def _fmt_complex(z: complex) -> str:
    if abs(z.imag) < 1e-12:
        return f"{z.real:.6g}"
    return f"{z.real:.6g}{z.imag:+.6g}j"


def frozen(a: object) -> np.ndarray:
    """A read-only float copy of ``a`` (the arrays of frozen parameter objects).

    Parameters
    ----------
    a : array_like
        The values.

    Returns
    -------
    numpy.ndarray
    """
    arr = np.array(a, dtype=float)
    arr.flags.writeable = False
    return arr
