"""python-control's ``examples/mrac_siso_lyapunov.py``, posed as an oc_mod loop.

The plant ``x' = -x + 0.5 u``, the reference model ``x_m' = -2 x_m + 2 r``, the command a
0.05 Hz square wave of amplitude 1 over 100 s sampled every 0.1 s (interpolated linearly
between samples, as python-control's ``input_output_response`` does), and the adaptive law
``u = k_x x + k_r r`` with both gains adapted from 0 and only ``sign(b)`` known (Astrom and
Wittenmark, Ex. 5.7):

    k_r' = gamma r e sign(b),   k_x' = gamma x e sign(b),   e = x_m - x.

In oc_mod's terms the designer's ``B`` is ``sign(b) = 1`` and the plant's effectiveness
``Lambda = b = 0.5`` is unknown to the law; there is no baseline (``K_x = K_r = 0``) and
the regressor is ``[x; r]`` (adaptive state and feedforward gains), so ``u = -Theta' [x; r]``:
``k_x = -Theta_x``, ``k_r = -Theta_r``. MRAC's ``Theta' = -Gamma Phi e' P B`` (Table 1) is
python-control's law when ``Gamma P B = gamma sign(b)``: with ``Q = 4``, ``P = 1`` (eq. 12
for ``A_m = -2``) and ``Gamma = gamma``.

    python examples/python_control_mrac.py [--json] [--weight-step exact|coupled] [--laws]

prints, for ``gamma`` = 0.2, 1 and 5, the RMS of ``e`` over the samples of ``t`` in
``[0, 100)`` and the gains at the last of them (``t = 99.9 s``); ``--laws`` prints instead
MRAC, sigma, eps1, OCM and MRAC with projection at ``gamma = 1`` on the plant with
``b = 0.5`` (the example's) and ``b = 1``: the tracking error and the delay margin of each.
"""

from __future__ import annotations

import argparse
import json
import sys

import numpy as np
import scipy.signal as signal

import oc_mod
from oc_mod import MRAC, OCM, AdaptiveLoop, EpsMod, Law, Numerics, Projected, SigmaMod

#: python-control's sample times and the square wave on them.
T = np.arange(0, 100, 0.1)
R = signal.square(2 * np.pi * 0.05 * T)
GAMMAS = (0.2, 1.0, 5.0)


def example_loop(Lambda: float = 0.5) -> AdaptiveLoop:
    """The example's loop: plant ``x' = -x + Lambda u`` (``Lambda = b = 0.5``).

    Parameters
    ----------
    Lambda : float, optional
        The plant's input gain ``b`` (the law knows its sign only).

    Returns
    -------
    AdaptiveLoop
    """
    return AdaptiveLoop.matched(
        A=[[-1.0]], B=[[1.0]], Am=[[-2.0]], Bm=[[2.0]], Q=[[4.0]], Lambda=Lambda,
        baseline=False, adaptive_gains=True, command=(T, R), tf=100.0, dt=0.01,
        state_names=("x",), input_names=("u",), command_names=("r",),
        name="python_control_mrac")


def run(gammas: tuple[float, ...] = GAMMAS, *, weight_step: str = "exact",
        loop: AdaptiveLoop | None = None) -> dict[str, dict[str, float]]:
    """MRAC at each ``gamma``: ``e_rms``, ``kx_final``, ``kr_final``.

    Parameters
    ----------
    gammas : tuple of float, optional
        The adaptive gains.
    weight_step : {"exact", "coupled"}, optional
        How the weights are stepped (``coupled``: RK4 on the whole loop).
    loop : AdaptiveLoop, optional
        The loop (:func:`example_loop` by default).

    Returns
    -------
    dict
        ``{str(gamma): {"e_rms": ..., "kx_final": ..., "kr_final": ...}}``.
    """
    loop = example_loop() if loop is None else loop
    nm = Numerics(weight_step=weight_step)  # type: ignore[arg-type]
    out = {}
    for gamma in gammas:
        res = oc_mod.simulate(loop, MRAC(gamma), numerics=nm, extended=True)
        # the samples of python-control's t: every tenth step, t < 100
        on = (np.arange(res.t.size) % 10 == 0) & (res.t < 100.0 - 1e-9)
        e, theta = res["e"][on, 0], res["Theta"][on]
        out[str(float(gamma))] = {"e_rms": float(np.sqrt(np.mean(e**2))),
                                  "kx_final": float(-theta[-1, 0]),
                                  "kr_final": float(-theta[-1, 1])}
    return out


#: The laws of ``--laws``, at gamma = 1 (projection: |Theta| within 5, band 0.1).
LAWS: tuple[Law, ...] = (MRAC(1.0), SigmaMod(1.0, 0.1), EpsMod(1.0, 0.1), OCM(1.0, 0.5),
                         Projected(MRAC(1.0), 5.0, 0.1))


def law_table(lambdas: tuple[float, ...] = (1.0, 0.5), laws: tuple[Law, ...] = LAWS
              ) -> list[dict[str, object]]:
    """Each law's tracking error and delay margin at each effectiveness ``Lambda = b``.

    Parameters
    ----------
    lambdas : tuple of float, optional
        The plant's input gains (the law's ``B`` is 1 throughout).
    laws : tuple of Law, optional
        The laws.

    Returns
    -------
    list of dict
        ``Lambda``, ``law``, ``e_rms`` (over the samples of ``[0, 100)``), and the margin's
        ``status``, ``tdm_s``, ``upper_s`` (:func:`oc_mod.delay_margin`, its evidence in
        ``margin``).
    """
    rows = []
    for lam in lambdas:
        loop = example_loop(lam)
        for law in laws:
            # projection is a coupled step (no closed-form weight step)
            nm = Numerics(weight_step="coupled") if isinstance(law, Projected) else None
            res = oc_mod.simulate(loop, law, numerics=nm)
            on = (np.arange(res.t.size) % 10 == 0) & (res.t < 100.0 - 1e-9)
            e = res.generic("tracking_error")[on, 0]
            m = oc_mod.delay_margin(loop, law, numerics=nm).to_dict()
            rows.append({"Lambda": lam, "law": law.name, "stable": res.stable,
                         "e_rms": float(np.sqrt(np.mean(e**2))), "status": m["status"],
                         "tdm_s": m["tdm_s"], "upper_s": m["upper_s"], "margin": m})
    return rows


def main(argv: list[str] | None = None) -> int:
    """The command line (see the module's docstring)."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", action="store_true", help="print the figures as JSON")
    ap.add_argument("--weight-step", choices=("exact", "coupled"), default="exact")
    ap.add_argument("--laws", action="store_true", help="the five laws at b = 1 and 0.5")
    args = ap.parse_args(argv)
    if args.laws:
        table = law_table()
        if args.json:
            print(json.dumps([{k: v for k, v in r.items() if k != "margin"} for r in table],
                             indent=2))
            return 0
        print("b      law        e_rms     delay margin, s")
        for r in table:
            tdm = "-" if r["tdm_s"] is None else f"{r['tdm_s']:.4f}"
            print(f"{r['Lambda']:<5}  {r['law']:<9}  {r['e_rms']:.5f}   {tdm} ({r['status']})")
        return 0
    rows = run(weight_step=args.weight_step)
    if args.json:
        print(json.dumps(rows, indent=2))
        return 0
    print("gamma   e_rms      kx_final   kr_final   (ideal kx = -2, kr = 4)")
    for g, r in rows.items():
        print(f"{g:6}  {r['e_rms']:.6f}  {r['kx_final']:+.6f}  {r['kr_final']:+.6f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
