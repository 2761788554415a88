"""Benchmark: the exact weight step against RK4 on the weights, and solve_ivp, side by side.

One run measures, on Section IV's 40 s OCM run of the damaged GTM (compiled backend):

1. cost per step of each weight step at the same dt (the exact step's closed form against
   RK4's four law evaluations);
2. the error of each (max |p, q, r| difference from a reference at dt = 5 ms / 64 with RK4
   on the weights, deg/s) at dt = 5, 2.5, 1.25 ms..., the largest step reaching 1e-4 deg/s,
   and the wall time per simulated second at that step;
3. the same at a large gain (Gamma = 1e5), where RK4 on the weights needs its step for
   stability, not accuracy;
4. scipy's solve_ivp on the same loop (no delay), its right-hand side the loop's CasADi
   Function compiled to C and called through zero-copy buffers (the fastest a SciPy user
   would write without retyping the model), RK45 and LSODA, at the loosest tolerance of
   a decade grid that reaches the same 1e-4 deg/s (``max_step`` 0.01 s: without it LSODA
   steps over the command, which starts after a quiet second, in 4 evaluations).

    python benchmarks/bench_weight_step.py [--repeat N]
"""

from __future__ import annotations

import argparse

import casadi as ca
import numpy as np
from scipy.integrate import solve_ivp
from timing import best_of

from oc_mod import OCM, gtm_loop, simulate
from oc_mod.loops.functions import loop_functions
from oc_mod.numerics import Numerics
from oc_mod.sim.backends.compiled import compile_function

TF = 40.0
TARGET = 1e-4  # deg/s
DT_REF = 0.005 / 64  # every step of the table divides it


def rates(res) -> np.ndarray:
    return np.vstack([res["p"], res["q"], res["r"]])


def err_vs(res, ref, dt_ref) -> float:
    return float(np.max(np.abs(rates(res) - rates(ref)[:, :: round(res.dt / dt_ref)])))


def buffered_rhs(loop, law):
    """The loop's rhs as f(t, y) -> y_dot through CasADi's buffers (compiled C)."""
    fns = loop_functions(loop, law.kind)
    ins = fns.rhs.mx_in()
    # dense outputs: a buffer receives the nonzeros only (y_dot has structural zeros)
    dense = ca.Function("rhs_dense", ins, [ca.densify(o) for o in fns.rhs(*ins)])
    f = compile_function(dense)[0]
    u_sl = fns.states["u_act"]
    buf, ev = f.buffer()
    n = fns.states["J"].stop
    y_in, r_in = np.zeros(n), np.zeros(loop.n_command)
    u_in, g_in, k_in = np.zeros(loop.p), np.array([law.gamma]), np.array([law.parameter])
    out, uc, uo = np.zeros(n), np.zeros(loop.p), np.zeros(loop.p)
    for i, a in enumerate((y_in, r_in, u_in, g_in, k_in)):
        buf.set_arg(i, memoryview(a))
    for i, a in enumerate((out, uc, uo)):
        buf.set_res(i, memoryview(a))

    def rhs(t, y):
        y_in[:] = y
        r_in[:] = loop.command_values(np.array([t]))[:, 0]
        u_in[:] = y[u_sl]
        ev()
        return out.copy()

    # every array a buffer points to lives as long as the closure (gamma and k are not
    # otherwise referenced by it)
    rhs.keep = (f, buf, g_in, k_in, uc, uo)
    return rhs, n


def scipy_row(loop, law, method, ref, repeat):
    rhs, n = buffered_rhs(loop, law)
    t_eval = np.arange(0.0, TF + 1e-9, 0.005)
    y0 = np.zeros(n)
    y0[:loop.n] = loop.x0
    ref_r = rates(ref)[:, :: round(0.005 / ref.dt)]
    for rtol in (1e-4, 1e-5, 1e-6, 1e-7):
        def go(rtol=rtol):
            return solve_ivp(rhs, (0.0, TF), y0, method=method, rtol=rtol, atol=rtol * 1e-3,
                             t_eval=t_eval, max_step=0.01)
        sol = go()
        err = float(np.max(np.abs(np.degrees(sol.y[:3]) - ref_r)))
        if sol.success and err <= TARGET:
            wall, sol = best_of(go, repeat)
            return f"solve_ivp {method} rtol {rtol:g}", None, wall / TF, err, sol.nfev
    return f"solve_ivp {method} (no rtol down to 1e-7 reached {TARGET:g})", None, \
        float("nan"), err, sol.nfev


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    loop = gtm_loop()
    print(f"Section IV's 40 s OCM run of the damaged GTM (nu = 0.1), compiled backend, best of "
          f"{args.repeat}; error = max |p, q, r| from RK4 on the weights at dt {DT_REF:g}, deg/s\n")
    for gamma in (2580.0, 1e5):
        law = OCM(gamma, 0.1)
        ref = simulate(loop, law,
                       numerics=Numerics(dt=DT_REF, weight_step="coupled", backend="compiled"))
        print(f"## Gamma = {gamma:g}\n")
        print("| weight step | dt s | run s | s per simulated s | per step us | error deg/s | "
              "stiffness ratio |")
        print("|---|---|---|---|---|---|---|")
        best = {}
        per_step = {}
        for ws in ("exact", "coupled"):
            dts = [0.005 / 2**i for i in range(5)]
            if gamma > 1e4 and ws == "coupled":  # RK4 on the weights needs its step for
                dts += [0.005 / 32, 0.005 / 64]   # stability here
            for dt in dts:
                runs = [simulate(loop, law,
                                 numerics=Numerics(dt=dt, weight_step=ws, backend="compiled"))
                        for _ in range(args.repeat)]
                res = min(runs, key=lambda r: r.run_s)  # the horizon's evaluation, best of N
                e = err_vs(res, ref, DT_REF) if res.stable else float("inf")
                steps = round(TF / dt)
                per_step.setdefault(dt, {})[ws] = res.run_s / steps
                print(f"| {ws} | {dt:g} | {res.run_s:.3f} | {res.run_s / TF:.2e} | "
                      f"{1e6 * res.run_s / steps:.2f} | {e:.2e} | {res.stiffness:.3g} |")
                if e <= TARGET and ws not in best:
                    best[ws] = (dt, res.run_s / TF, e)
        print()
        for dt, d in per_step.items():
            if len(d) == 2:
                print(f"cost per step at dt {dt:g}: exact / coupled = "
                      f"{d['exact'] / d['coupled']:.2f}")
        print()
        rows = [(f"{ws}, largest dt reaching {TARGET:g}: {b[0]:g} s", b[0], b[1], b[2], None)
                for ws, b in best.items()]
        if gamma == 2580.0:
            rows += [scipy_row(loop, law, m, ref, args.repeat) for m in ("RK45", "LSODA")]
        base = best.get("exact", (None, float("nan")))[1]
        print("| at equal accuracy | s per simulated s | error deg/s | rhs evals | "
              "this / exact |")
        print("|---|---|---|---|---|")
        for name, _, per_s, e, nfev in rows:
            print(f"| {name} | {per_s:.2e} | {e:.2e} | {nfev if nfev else '-'} | "
                  f"{per_s / base:.2f} |")
        print()


if __name__ == "__main__":
    main()
