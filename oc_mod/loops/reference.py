"""Reference models ``(A_m, B, Q)`` of the tracking-error dynamics (10).

The default is the GTM rate loop of Section III, eqs. (86)-(87): the tracking error
``e = [int(x_m - x); x_m - x]`` of three rate axes with the second-order reference
model (79)-(82), and ``Q = 2 I`` as in eq. (88).
"""

from __future__ import annotations

import json
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from oc_mod._np import to_np
from oc_mod.errors import OcModInputError
from oc_mod.limits import check_symbolic_size
from oc_mod.symbolic import derive_ocm
from oc_mod.validation import (
    check_full_column_rank,
    check_hurwitz,
    check_positive,
    check_spd,
    frozen,
)

__all__ = ["GTM_OMEGA", "GTM_ZETA", "ReferenceModel", "gtm_rate_loop", "rate_loop_gains"]

#: Section IV: natural frequencies (rad/s) of the roll, pitch and yaw reference models.
GTM_OMEGA: tuple[float, float, float] = (2.0, 1.5, 1.0)
#: Section IV: damping ratios of the roll, pitch and yaw reference models.
GTM_ZETA: tuple[float, float, float] = (2**-0.5, 2**-0.5, 2**-0.5)


#: Longest system description read (a 40-state model in JSON is about 60 kB).
MAX_SYSTEM_BYTES = 16 * 2**20


@dataclass(frozen=True)
class ReferenceModel:
    """Tracking-error model ``e_dot = A_m e + B (Theta~' Phi - eps)`` with weight ``Q``.

    Parameters
    ----------
    Am : array_like, shape (n, n)
        Hurwitz reference-model matrix ``A_m``.
    B : array_like, shape (n, p)
        Input matrix of full column rank.
    Q : array_like, shape (n, n), optional
        Symmetric positive-definite weight of eq. (12); default ``2 I`` (eq. 88).
    name : str, optional
        Label used in reports.

    Raises
    ------
    OcModInputError
        Naming ``Am``, ``B`` or ``Q`` when one is malformed (shape, not Hurwitz, rank, not
        symmetric positive definite).

    Examples
    --------
    >>> import numpy as np, oc_mod
    >>> rm = oc_mod.ReferenceModel(np.array([[-2.0]]), np.array([[1.0]]))
    >>> float(rm.P[0, 0])  # A_m' P + P A_m = -Q, Q = 2 I by default
    0.5
    """

    Am: np.ndarray
    B: np.ndarray
    Q: np.ndarray = None  # type: ignore[assignment]  # 2 I when not given (__post_init__)
    name: str = "custom"

    def __post_init__(self) -> None:
        Am = check_hurwitz("Am", self.Am)
        n = Am.shape[0]
        B = check_full_column_rank("B", self.B, rows=n)
        Q = 2.0 * np.eye(n) if self.Q is None else check_spd("Q", self.Q)
        if Q.shape != (n, n):
            raise OcModInputError("Q", f"has shape {Q.shape[0]}x{Q.shape[1]}, expected {n}x{n} "
                                  "to match Am")
        object.__setattr__(self, "Am", frozen(Am))
        object.__setattr__(self, "B", frozen(B))
        object.__setattr__(self, "Q", frozen(Q))

    @cached_property
    def P(self) -> np.ndarray:
        """``P`` of eq. (12)/(23), from the derived steady state (symmetrised round-off)."""

        check_symbolic_size(self.n)  # before the derivation, which would take it all
        P = to_np(derive_ocm(self.n, 1, self.p).steady_P(self.Am, self.Q))
        if not np.all(np.isfinite(P)):
            raise OcModInputError("Am", "eq. (12) P A_m + A_m' P = -Q has no finite solution in "
                                  "double precision (entries of A_m or Q too large or too "
                                  "small?)")
        return frozen(0.5 * (P + P.T))

    @property
    def n(self) -> int:
        """Number of error states."""
        return int(self.Am.shape[0])

    @property
    def p(self) -> int:
        """Number of inputs (columns of ``B``)."""
        return int(self.B.shape[1])

    @classmethod
    def from_dict(cls, data: object, name: str = "custom") -> ReferenceModel:
        """Build from a mapping ``{"Am": [[...]], "B": [[...]], "Q": [[...]]}`` (``Q`` optional).

        Parameters
        ----------
        data : dict
            The matrices as nested lists.
        name : str, optional
            Label used in reports.

        Returns
        -------
        ReferenceModel
        """
        if not isinstance(data, dict):
            raise OcModInputError("system", "must be a JSON object with keys Am, B and Q")
        unknown = set(data) - {"Am", "B", "Q", "name"}
        if unknown:
            raise OcModInputError("system", f"unknown key(s) {sorted(unknown)}; expected Am, B, Q")
        for key in ("Am", "B"):
            if key not in data:
                raise OcModInputError(key, "is missing from the system description")
        Q = {"Q": data["Q"]} if data.get("Q") is not None else {}
        return cls(Am=data["Am"], B=data["B"], name=str(data.get("name", name)), **Q)

    @classmethod
    def from_json(cls, path: str | Path) -> ReferenceModel:
        """Read a model from a JSON file holding ``{"Am": ..., "B": ..., "Q": ...}``.

        Parameters
        ----------
        path : str or pathlib.Path
            The file.

        Returns
        -------
        ReferenceModel
        """
        path = Path(path)
        try:
            with open(path, "rb") as fh:  # at most the cap: /dev/zero is endless
                raw = fh.read(MAX_SYSTEM_BYTES + 1)
            if len(raw) > MAX_SYSTEM_BYTES:
                raise OcModInputError("system", f"{path} is longer than "
                                      f"{MAX_SYSTEM_BYTES // 2**20} MiB: not a system "
                                      "description")
            text = raw.decode("utf-8")
        except OSError as exc:
            raise OcModInputError("system", f"cannot read {path}: {exc.strerror}") from None
        except UnicodeDecodeError:
            raise OcModInputError("system", f"{path} is not a text (JSON) file") from None
        try:
            data = json.loads(text, object_pairs_hook=_unique_keys)
        except _DuplicateKeyError as exc:
            raise OcModInputError("system", f"{path} gives {exc.args[0]!r} twice: which one "
                                  "is meant? (JSON keeps the last silently)") from None
        except RecursionError:
            raise OcModInputError("system", f"{path} nests deeper than a system description "
                                  "does (Am, B and Q are matrices: two levels)") from None
        except ValueError as exc:  # an integer of thousands of digits, not JSONDecodeError
            if isinstance(exc, json.JSONDecodeError):
                raise OcModInputError(
                    "system", f"{path} is not valid JSON ({exc.msg} at line {exc.lineno}, "
                    f"column {exc.colno})") from None
            raise OcModInputError("system", f"{path} holds a number Python will not read "
                                  f"({str(exc).split(':')[0]})") from None
        return cls.from_dict(data, name=path.stem)

    def to_dict(self) -> dict[str, Any]:
        """The model as JSON-ready nested lists."""
        return {"name": self.name, "Am": self.Am.tolist(), "B": self.B.tolist(),
                "Q": self.Q.tolist()}


def rate_loop_gains(
    omega: Sequence[float] | np.ndarray = GTM_OMEGA, zeta: Sequence[float] | np.ndarray = GTM_ZETA
) -> tuple[np.ndarray, np.ndarray]:
    """Reference-model gains of eq. (82): ``K_p = diag(2 zeta omega)``, ``K_i = diag(omega^2)``.

    Parameters
    ----------
    omega : sequence of float
        Natural frequencies (rad/s), one per axis, each > 0.
    zeta : sequence of float
        Damping ratios, one per axis, each > 0.

    Returns
    -------
    (Kp, Ki) : tuple of numpy.ndarray
        Diagonal gain matrices.

    Examples
    --------
    >>> import oc_mod
    >>> Kp, Ki = oc_mod.rate_loop_gains()
    >>> Kp.shape, Ki.shape
    ((3, 3), (3, 3))
    """
    if len(omega) != len(zeta) or len(omega) == 0:
        raise OcModInputError("zeta", f"needs one entry per axis: got {len(zeta)} damping "
                              f"ratio(s) for {len(omega)} frequency(ies)")
    w = np.array([check_positive(f"omega[{i}]", v) for i, v in enumerate(omega)])
    z = np.array([check_positive(f"zeta[{i}]", v) for i, v in enumerate(zeta)])
    return np.diag(2.0 * z * w), np.diag(w**2)


def gtm_rate_loop(
    omega: Sequence[float] | np.ndarray = GTM_OMEGA, zeta: Sequence[float] | np.ndarray = GTM_ZETA,
    q: float = 2.0
) -> ReferenceModel:
    """The GTM rate-loop error model, eqs. (86)-(87), with ``Q = q I``.

    Parameters
    ----------
    omega : sequence of float, optional
        Roll, pitch, yaw natural frequencies (rad/s); Section IV's by default.
    zeta : sequence of float, optional
        Damping ratios; ``1/sqrt(2)`` on every axis by default.
    q : float, optional
        ``Q = q I``; 2 as in eq. (88).

    Returns
    -------
    ReferenceModel
        ``A_m = [[0, I], [-K_i, -K_p]]``, ``B = [0; I]``.

    Examples
    --------
    >>> import oc_mod
    >>> rm = oc_mod.gtm_rate_loop()
    >>> rm.n, rm.p
    (6, 3)
    """
    Kp, Ki = rate_loop_gains(omega, zeta)
    k = Kp.shape[0]
    Am = np.block([[np.zeros((k, k)), np.eye(k)], [-Ki, -Kp]])  # eq. (86)
    B = np.vstack([np.zeros((k, k)), np.eye(k)])  # eq. (87)
    q = check_positive("q", q)
    return ReferenceModel(Am=Am, B=B, Q=q * np.eye(2 * k), name="gtm_rate_loop")


class _DuplicateKeyError(ValueError):
    pass


def _unique_keys(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in pairs:
        if k in out:
            raise _DuplicateKeyError(k)
        out[k] = v
    return out
