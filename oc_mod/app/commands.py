"""The ``oc-mod`` subcommands: each parses nothing and computes nothing of its own; it calls
the library and prints."""

from __future__ import annotations

import argparse
import os
import sys
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

import oc_mod.analysis.delay_margin as dm
from oc_mod import jsonout
from oc_mod.analysis import analyze
from oc_mod.analysis.divergence import whose_divergence
from oc_mod.analysis.gain_limit import gain_limit
from oc_mod.analysis.lti import fast_limit_curve
from oc_mod.analysis.theorems import theorem_grid
from oc_mod.app.campaign import campaign
from oc_mod.app.cluster import scheduler_executor
from oc_mod.app.law_options import law_from_args as _law_from_args
from oc_mod.app.law_options import law_named
from oc_mod.app.law_options import law_parameter as _law_parameter
from oc_mod.app.law_options import numerics_of as _numerics
from oc_mod.app.loopspec import load_loop
from oc_mod.app.optimal_command import run_optimal as _cmd_optimal  # noqa: F401 (dispatched by name)
from oc_mod.app.out_args import check_plot_format, refuse_overwrite, table_stems
from oc_mod.app.plotting import DPI, plot_tdm_curve, save_figures
from oc_mod.app.report import check_output_dir, output_folder
from oc_mod.app.reproduce import reproduce, run_comparison
from oc_mod.app.tables import parse_grid, print_rows, write_table
from oc_mod.app.vocabulary import PARAMETER_NAMES
from oc_mod.codegen import write_controller
from oc_mod.codegen.fmu import fmu_variables, write_fmu
from oc_mod.errors import OcModInputError, echo
from oc_mod.models import ReferenceModel
from oc_mod.outputs import atomic_write_text, staged_outputs
from oc_mod.sim.run import simulate
from oc_mod.validation import check_positive
from oc_mod.verify.derivations import render_documents
from oc_mod.verify.doc_check import check_documents, is_derivation_document

if TYPE_CHECKING:  # types for signatures only
    from oc_mod.loops.loop import AdaptiveLoop



def _given(**options: Any) -> dict[str, Any]:
    """The options the user gave: the library's defaults stand for the others."""
    return {k: v for k, v in options.items() if v is not None}

def _loop(args: argparse.Namespace) -> AdaptiveLoop:
    return load_loop(getattr(args, "loop", None), a=getattr(args, "a", None),
                     b=getattr(args, "b", None), theta_star=getattr(args, "theta_star", None),
                     am=getattr(args, "am", None))


def _load_model(args: argparse.Namespace) -> object:
    if args.system is not None:
        if args.loop is not None:
            raise OcModInputError("system", "give --system or --loop, not both")
        return ReferenceModel.from_json(args.system)
    loop = _loop(args)
    if args.loop is not None:  # the loop the user named: its error model and the whole loop
        return loop
    rm = loop.reference
    return ReferenceModel(rm.Am, rm.B, rm.Q, name="gtm_rate_loop")


def _fmt_matrix(M: np.ndarray) -> str:
    return np.array2string(np.asarray(M), precision=6, suppress_small=True, max_line_width=100)


def _fmt_eig(pairs: list[list[float]]) -> str:
    return ", ".join(f"{re:.6g}" if abs(im) < 1e-12 else f"{re:.6g}{im:+.6g}j" for re, im in pairs)


def _cmd_analyze(args: argparse.Namespace) -> int:
    result = analyze(_load_model(args), **_given(nu=args.nu))
    data = result.to_dict()
    if args.json:
        print(jsonout.dumps(data, indent=2))
        return 0
    print(f"system: {data['system']} (n = {data['n']}, p = {data['p']}), nu = {result.nu:g}")
    for key, label in (("P", "P (eq. 23)"), ("S", "S = -A_m^-T P B (eq. 24)"),
                       ("Am_inv", "A_m^-1"), ("BtPAinvB", "B' P A_m^-1 B"),
                       ("fast_limit_matrix", f"A_f, fast-adaptation limit at nu = {result.nu:g}")):
        print(f"\n{label}:\n{_fmt_matrix(getattr(result, key))}")
    print(f"\nLyapunov residual max|P A_m + A_m' P + Q|: {result.lyapunov_residual:.3g}")
    print(f"eig(A_f), nu = {result.nu:g}: {_fmt_eig(data['fast_limit_eigenvalues'])}"
          f"  ({'stable' if result.fast_limit_stable else 'NOT stable'})")
    if result.nu != 1.0:  # Theorem 2's weight; at nu = 1 the line above is this one
        print(f"eig(A_f), nu = 1:   {_fmt_eig(data['theorem2_eigenvalues_nu1'])}")
    print(f"Theorem 2 poles -lambda(P^-1 Q): {_fmt_eig(data['theorem2_poles'])}")
    print(f"Theorem 2 pole statement holds: {'yes' if result.theorem2_holds else 'no'}; "
          f"all poles real and negative at nu = 1: "
          f"{'yes' if result.theorem2_real_negative else 'no'}")
    print(f"(sI + P^-1 Q)^-1 strictly positive real: {'yes' if result.spr else 'no'} "
          f"(min eig of P^-1 Q + Q P^-1 = {result.spr_margin:.6g})")
    if result.loop_eigenvalues is not None:  # the loop as written, not only the error model
        tau = result.loop_delay_margin_s
        print(f"whole loop at Gamma -> inf (truth, actuators, controller; no limits): "
              f"eigenvalues {_fmt_eig(data['loop_eigenvalues'][:4])}; linear-theory margin "
              f"beyond its own delay {result.loop_delay_s:g} s: "
              + ("none, unstable without delay" if tau is None else f"{tau:.6g} s"))
    return 0


def _cmd_derive(args: argparse.Namespace) -> int:
    out = Path(args.out)
    if args.check:
        if not out.is_dir():
            raise OcModInputError("out", f"{out} is not a folder of derivation documents")
        outcome = check_documents(out)
        for c in outcome.failed_checks:
            print(f"identity failed: {c.key} {c.equation}: {c.statement} (residual "
                  f"{c.residual:.3g}, tolerance {c.tol:g})")
        for name, diff in outcome.differing.items():
            print(f"differs: {name}\n{diff}")
        print("derive --check: " + ("OK, documents up to date and every identity as expected"
                                     if outcome.ok else "FAILED"))
        return 0 if outcome.ok else 1

    check_output_dir(out, force=args.force, owns=is_derivation_document)
    docs = render_documents()
    out.mkdir(parents=True, exist_ok=True)
    for name, text in docs.items():
        atomic_write_text(out / name, text)
    print(f"wrote {len(docs)} documents to {out}")
    return 0


def _x0(text: str | None) -> list[float] | None:
    if text is None:
        return None
    try:
        return [float(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise OcModInputError("x0", f"must be numbers separated by commas, got {echo(text)}") \
            from None


def _cmd_simulate(args: argparse.Namespace) -> int:

    law = _law_from_args(args)
    out_path = None
    if args.out is not None:
        if not args.out.strip() or args.out.endswith(("/", os.sep)) or Path(args.out).is_dir():
            raise OcModInputError("out", f"{args.out!r} is not a file name: give one, e.g. "
                                  "run.npz")
        given = Path(args.out)
        if given.exists() and not given.is_file():  # /dev/full would become /dev/full.npz
            raise OcModInputError("out", f"{args.out} is not a regular file (a device or a "
                                  "pipe): name a file to write, e.g. run.npz")
        out_path = Path(args.out if args.out.endswith(".npz") else args.out + ".npz")
        refuse_overwrite(args, out_path)
    if args.plot:
        check_output_dir(args.plot, force=args.force, parameter="plot")
    if args.dpi is not None:  # before the run, not after it
        check_positive("dpi", args.dpi)
    # --plot draws the weights one by one: the run records them (extended)
    res = simulate(_loop(args), law, tf=args.tf, delay=args.delay, numerics=_numerics(args),
                   x0=_x0(args.x0), extended=bool(args.plot))
    if out_path is not None:
        res.save(out_path, overwrite=True)
    plot_dir = None
    if args.plot:
        with output_folder(args.plot, force=args.force, parameter="plot") as tmp:
            save_figures([res], tmp, **_given(fmt=args.format, dpi=args.dpi))
        plot_dir = Path(args.plot)
    m = res.metrics()
    if args.json:
        print(jsonout.dumps([m], indent=2))
        return 0
    print_rows([m], [k for k in m if k not in ("build_s", "run_s")])
    status = "stable" if res.stable else \
        f"DIVERGED at {res.diverged_at:g} s ({res.divergence_reason})"
    if not res.stable:
        status += " - " + whose_divergence(res, x0=_x0(args.x0)).text
    elif m["limited_by"] == "integrator":
        status += (f" - NUMERICAL: stiffness ratio {res.stiffness:.3g} past the step's bound "
                   f"{res.stiffness_bound:.3g}; a smaller --dt")
    print(f"\n{status}; build {res.build_s:.3f} s, run {res.run_s:.3f} s"
          + (f"; saved {out_path}" if out_path else "") + (f"; figures in {plot_dir}/"
                                                            if plot_dir else ""))
    return 0


def _cmd_campaign(args: argparse.Namespace) -> int:

    stems = table_stems(args)
    pname, grid = _law_parameter(args)
    law = law_named(args)
    gammas = parse_grid(args.gamma, "gamma") if args.gamma else None
    values = parse_grid(grid, pname) if pname and grid else None
    delays = None if args.delay is None else parse_grid(args.delay, "delay", positive=False)
    _check_workers(args)
    with scheduler_executor(args.scheduler) as cluster:
        rows = campaign(_loop(args), law, gammas=gammas, parameters=values,
                        tf=args.tf, numerics=_numerics(args), workers=args.workers,
                        progress=not args.json, executor=cluster, **_given(delays=delays))
    if args.out:
        write_table(rows, Path(args.out))
    if args.json:
        print(jsonout.dumps(rows, indent=2))
        return 0
    metric_keys: list[str] = [k for k in ("peak_roll_rate_deg_s", "pitch_rate_rms_error_deg_s")
                              if k in rows[0]] or [k for k in rows[0]
                                                   if k.startswith("rms_error_")]
    print_rows(rows, ["law", "gamma", *([pname] if pname else []), "delay", "stable",
                       "diverged_at", *metric_keys, "tracking_error_l2"])
    wall = rows[0]["campaign_wall_s"]
    print(f"\n{len(rows)} runs in {wall:.2f} s ({1e3 * wall / len(rows):.2f} ms per run, "
          f"backend {rows[0]['backend']}, build included)"
          + (f"; table in {stems[0]} and {stems[1]}" if stems else ""))
    return 0


def _cmd_compare(args: argparse.Namespace) -> int:
    rows, out = run_comparison(args.out, loop=_loop(args), tf=args.tf,
                               numerics=_numerics(args), force=args.force)
    if args.json:
        print(jsonout.dumps(rows, indent=2))
    else:
        keys = dict.fromkeys(["law", "gamma", *(k for k in PARAMETER_NAMES
                                                if any(k in r for r in rows))])
        keys.update(dict.fromkeys(k for r in rows for k in r if k not in ("build_s", "run_s")))
        print_rows(rows, list(keys))
        print(f"\nfigures and summary in {out}/")
    return 0


def _check_workers(args: argparse.Namespace) -> None:
    if args.workers is not None and args.workers < 1:
        raise OcModInputError("workers", f"must be at least 1, got {args.workers}")


def _executor(args: argparse.Namespace) -> str:
    _check_workers(args)
    return "serial" if args.workers == 1 else "process"


def _cmd_tdm(args: argparse.Namespace) -> int:
    table_stems(args)
    if args.plot:
        refuse_overwrite(args, Path(args.plot), parameter="plot")
        check_plot_format(args.plot)
    if args.dpi is not None:
        check_positive("dpi", args.dpi)
    loop = _loop(args)
    if args.lockstep and args.linear:
        raise OcModInputError("lockstep", "batches simulations; it does not apply to --linear")
    pname, grid_arg = _law_parameter(args)
    base = law_named(args)  # the law at its defaults: what it is and can do
    grid_default = type(base).parameter_grid
    if args.linear:
        if base.fast_limit() is None:
            raise OcModInputError("linear", f"--law {args.law} has no Gamma -> inf limit the "
                                  "linear theory knows (the optimal control modification's)")
        for name in ("gamma", "dt", "resolution", "tau_max"):
            if getattr(args, name, None) is not None:
                raise OcModInputError(name, "does not apply to --linear (the Gamma -> inf "
                                      "limit, exact)")
        rows: list[dict[str, Any]] = fast_limit_curve(
            loop, parse_grid(grid_default if grid_arg is None else grid_arg, str(pname)))
    else:
        gammas = [None] if not base.adapts else parse_grid(
            f"{dm.FIG16_GAMMA:g}" if args.gamma is None else args.gamma, "gamma")
        values = parse_grid(grid_default if grid_arg is None else grid_arg, pname) if pname \
            else None
        executor = "lockstep" if args.lockstep else _executor(args)
        rows = []
        with scheduler_executor(args.scheduler) as cluster:
            if cluster is not None and args.lockstep:
                raise OcModInputError("lockstep", "advances the searches in this process; with "
                                      "a scheduler each margin is one task")
            for gamma in gammas:
                rows += dm.tdm_curve(loop, law_named(args, gamma), values,
                                     executor=cluster or executor, workers=args.workers,
                                     progress=not args.json, numerics=_numerics(args),
                                     resolution=args.resolution, tau_max=args.tau_max)
        for r in rows:
            r["method"] = "simulation"

    with staged_outputs() as stage:  # the table and the plot appear together, or neither
        if args.out:
            write_table(rows, Path(args.out), stage=stage)
        if args.plot:
            theory = rows if args.linear else None
            if not args.linear and base.fast_limit() is not None:  # the limit beside the runs
                theory = fast_limit_curve(loop, sorted({r[str(pname)] for r in rows}))
            if theory is not None:  # a loop unstable without delay has no point to draw
                theory = [t for t in theory if t["tdm_s"] is not None]
            fig = plot_tdm_curve([] if args.linear else rows, linear=theory)
            fig.savefig(stage.path(args.plot), dpi=check_positive(
                "dpi", DPI if args.dpi is None else args.dpi))
    if args.json:
        print(jsonout.dumps(rows, indent=2))
    else:
        # the long text last, where the table wraps it (one line per value, not a block)
        print_rows(rows, [k for k in ("loop", "law", "gamma", *PARAMETER_NAMES, "status",
                                       "tdm_s", "upper_s", "limited_by", "method",
                                       "verdict_at_upper")
                           if any(k in r for r in rows)])
        built = sorted({r["scenario"] for r in rows if str(r.get("scenario", "")).startswith(
            "built")})
        for note in built:
            print(f"note: the margin runs' command was {note}", file=sys.stderr)
    for r in (r for r in rows if r.get("status") not in (None, "margin")):
        what = {"undecided": f"undecided at {r['upper_s']:g} s"}.get(r["status"], r["status"])
        print(f"note: {r['law']} at gamma {r['gamma']:g}: no margin: {what} ({r['meaning']})",
              file=sys.stderr)
    return 0


def _cmd_gain_limit(args: argparse.Namespace) -> int:
    loop = _loop(args)
    law, nm = _law_from_args(args, gamma=False), _numerics(args)
    with scheduler_executor(args.scheduler) as cluster:
        # a search is sequential (each gain depends on the last verdict): on a cluster it
        # runs as one task, the step library built where it runs, from the verified cache
        kw = {"numerics": nm, "criterion": args.criterion}
        r = gain_limit(loop, law, **kw) if cluster is None else \
            cluster.submit(gain_limit, loop, law, **kw).result()
    row = {"loop": loop.name, **r.to_dict()}
    if args.json:
        print(jsonout.dumps(row, indent=2))
        return 0
    head = (f"{r.law.name} at dt = {r.dt:g} s ({r.method}, {r.weight_step} weight step), criterion "
            f"{r.criterion}:\n ")
    if r.status == "undecided":
        print(f"{head} undecided at {r.gamma_fail:.4g} ({r.reason}); no limit claimed")
    elif r.status == "unstable at every gain tried":
        print(f"{head} {r.status}: the lowest, {r.gamma_fail:.4g}, fails ({r.reason})")
    elif r.gamma_max is None:
        print(f"{head} no limit up to {r.searched_up_to:.4g} (at the largest gain: limited "
              f"by the {r.limited_by}, stiffness ratio {r.stiffness:.3g})")
    else:
        print(f"{head} largest gain {r.gamma_max:.4g} (fails at {r.gamma_fail:.4g}: "
              f"{r.reason}; limited by the {r.limited_by}, stiffness ratio {r.stiffness:.3g})")
    return 0


def _cmd_theorems(args: argparse.Namespace) -> int:
    table_stems(args)
    problems = args.problem or None
    if args.loop is not None:
        if problems:
            raise OcModInputError("loop", "give --loop or --problem, not both")
        problems = [_loop(args)]
    with scheduler_executor(args.scheduler) as cluster:
        step = None if args.step_command is None else tuple(
            parse_grid(args.step_command, "step-command"))
        grid = _given(gammas=None if args.gamma is None else tuple(parse_grid(args.gamma,
                                                                              "gamma")),
                      nus=None if args.nu is None else tuple(parse_grid(args.nu, "nu")))
        rows = theorem_grid(problems, **grid,
                            executor=cluster or _executor(args), workers=args.workers,
                            progress=not args.json, numerics=_numerics(args),
                            step_command=step)
    if args.out:
        write_table([{k: v for k, v in r.items() if k != "constants"} for r in rows],
                    Path(args.out))
    if args.json:
        print(jsonout.dumps(rows, indent=2))
    else:
        print_rows(rows, ["problem", "gamma", "nu", "bound", "observed", "holds", "theorem"])
    return 0


def _cmd_codegen(args: argparse.Namespace) -> int:
    files = write_controller(_loop(args), _law_from_args(args), args.out,
                             numerics=_numerics(args), force=args.force,
                             **_given(temporaries=args.temporaries))
    print(f"wrote {len(files)} files to {args.out}/: " + ", ".join(f.name for f in files))
    print(f"build the example: make -C {args.out} && {args.out}/controller_demo --ramp")
    return 0


def _cmd_fmu(args: argparse.Namespace) -> int:
    loop = _loop(args)
    law = _law_from_args(args)
    path = write_fmu(loop, law, args.out, numerics=_numerics(args), force=args.force)
    variables = fmu_variables(loop, law)
    count = {c: sum(v["causality"] == c for v in variables)
             for c in ("input", "output", "parameter")}
    print(f"wrote {path}: FMI 2.0 co-simulation, {count['input']} inputs, {count['output']} "
          f"outputs, {count['parameter']} parameters; sources and a linux64 binary")
    return 0


def _cmd_reproduce(args: argparse.Namespace) -> int:
    import sys

    summary = reproduce(args.out, force=args.force, progress=sys.stderr)
    print(summary.text)
    return 0 if summary.ok else 1
