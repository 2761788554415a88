"""``oc-mod reproduce``: the paper's analysis on the built-in defaults, into one folder."""

from __future__ import annotations

import logging
import os
import subprocess
import sys
import time
from collections.abc import Callable, Iterator
from concurrent.futures import Executor, Future, ProcessPoolExecutor
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any, TextIO

from oc_mod import jsonout
from oc_mod.analysis import analyze
from oc_mod.analysis.delay_margin import tdm_curve
from oc_mod.analysis.gain_limit import gain_limit
from oc_mod.analysis.lti import fast_limit_margin
from oc_mod.analysis.sweep import stop_pool, worker_init
from oc_mod.analysis.theorems import theorem_grid
from oc_mod.app.compare import compare, summary_markdown
from oc_mod.app.loopspec import default_loop
from oc_mod.app.plotting import DPI, plot_tdm_curve, save_figures
from oc_mod.app.provenance import StageTimer, provenance
from oc_mod.app.report import check_output_dir, output_folder, prepare_output_dir
from oc_mod.app.tables import write_table
from oc_mod.laws import MRAC, OCM, EpsMod, SigmaMod
from oc_mod.models import gtm_rate_loop
from oc_mod.numerics import Numerics
from oc_mod.sim.backends.batch import batch_stepper
from oc_mod.sim.build import loop_stepper
from oc_mod.verify.checks import run_checks
from oc_mod.verify.derivations import write_documents

if TYPE_CHECKING:  # the loop type, for signatures only
    from oc_mod.loops.loop import AdaptiveLoop

__all__ = ["ReproduceSummary", "derivation_stage", "prewarm", "reproduce", "run_comparison"]

_LOG = logging.getLogger("oc_mod.compile")

#: Modification weights analysed: Theorem 2's nu = 1 and Section IV's nu = 0.1.
ANALYSIS_NUS = (1.0, 0.1)


@dataclass(frozen=True)
class ReproduceSummary:
    """What :func:`reproduce` did.

    Attributes
    ----------
    ok : bool
        Every derivation identity behaved as expected.
    out : pathlib.Path
        The report folder.
    text : str
        A human-readable summary (also written as ``README.md``).
    """

    ok: bool
    out: Path
    text: str


def run_comparison(out: str | Path, *, loop: AdaptiveLoop | None = None, tf: float | None = None,
                   numerics: Numerics | None = None, force: bool = False
                   ) -> tuple[list[dict[str, Any]], Path]:
    """Section IV's comparison: four runs, the Figs. 5-15 analogues and a summary table.

    Parameters
    ----------
    out : str or pathlib.Path
        Folder (created, or rewritten if oc-mod made it).
    loop : AdaptiveLoop, optional
        The loop; the damaged GTM by default.
    tf : float, optional
        Horizon, s (the loop's by default).
    numerics : Numerics, optional
        Step and method of the runs (:func:`oc_mod.simulate`'s by default).
    force : bool, optional
        Write into a non-empty folder oc-mod did not make.

    Returns
    -------
    (rows, out) : tuple of (list of dict, pathlib.Path)
        The metrics of each run and the folder.
    """

    check_output_dir(out, force=force)  # before the runs; the folder is made after them
    results = compare(loop=loop, tf=tf, numerics=numerics)
    tf, dt = results[0].tf, results[0].dt
    rows = [r.metrics() for r in results]
    final = Path(out)
    with output_folder(final, force=force) as out:
        save_figures(results, out)
        (out / "summary.json").write_text(jsonout.dumps(rows, indent=2))
        (out / "summary.md").write_text(
            f"# Section IV comparison (tf = {tf:g} s, dt = {dt:g} s, RK4)\n\n"
            + summary_markdown(rows) + "\n")
    return rows, final


def run_robustness(out: Path, *, executor: Executor | str = "process",
                   timer: StageTimer | None = None,
                   prewarm: subprocess.Popen | None = None) -> list[str]:
    """Fig. 16 (simulation and linear theory), the gain limits and the theorem table.

    Parameters
    ----------
    out : pathlib.Path
        Folder (created or rewritten).
    executor : Executor, "process" or "serial", optional
        Where the sweeps run.
    timer : StageTimer, optional
        Times (and reports) its three stages: Fig. 16, gain limits, theorem checks.
    prewarm : subprocess.Popen, optional
        A process building the Fig. 16 library (:func:`prewarm`): waited for before Fig. 16,
        so that the library is not compiled twice.

    Returns
    -------
    list of str
        Markdown lines summarising what was written.
    """

    timer = timer or StageTimer(3)
    out = prepare_output_dir(out, force=True)
    gtm = default_loop()
    nus = [round(0.1 * i, 10) for i in range(1, 11)]
    bars = timer.stream is not None
    with timer.stage("Fig. 16: delay margins by simulation and linear theory"):
        if prewarm is not None and prewarm.poll() is None:
            _LOG.info("waiting for the Fig. 16 library, compiling since the start")
            prewarm.wait()
        # lock-step batches: the same margins as a process pool, in half the time (measured)
        fig16 = tdm_curve(gtm, OCM(60.0), nus, executor="lockstep" if executor == "process"
                          else executor, progress=bars)
        mrac = tdm_curve(gtm, MRAC(60.0), executor="serial", progress=False)
        linear = [{"law": OCM.name, "nu": nu, "tdm_s": fast_limit_margin(gtm, nu).tau}
                  for nu in nus]
        write_table(fig16 + mrac, out / "fig16_tdm")
        write_table(linear, out / "fig16_linear_theory")
        plot_tdm_curve(fig16, linear=linear, points=mrac).savefig(out / "fig16_tdm.png",
                                                                  dpi=DPI)
    limits = []
    with timer.stage("gain limits of the four laws"):
        for kind in ("stability", "oscillation"):
            for law in (MRAC(), SigmaMod(), EpsMod(), OCM()):  # Section IV's parameters
                limits.append(gain_limit(gtm, law, criterion=kind).to_dict())
        write_table(limits, out / "gain_limits")
    with timer.stage("Theorems 1-3 against simulation"):
        thm = theorem_grid(executor=executor, progress=bars)
    write_table([{k: v for k, v in r.items() if k != "constants"} for r in thm],
                out / "theorems")
    judged = [r for r in thm if r["holds"] is not None]
    def limit(r: dict) -> str:
        if r["status"] == "limit":
            return f"{r['law']} {r['gamma_max']:.4g}"
        if r["status"] == "undecided":
            return f"{r['law']} undecided at {r['gamma_fail']:.4g}"
        if r["status"] == "unstable at every gain tried":
            return f"{r['law']} unstable at every gain tried (from {r['gamma_fail']:.4g})"
        return f"{r['law']} none up to {r['searched_up_to']:.3g}"

    lines = ["## Robustness (files in robustness/)", "",
             "Fig. 16, OCM at Gamma = 60 (RK4 with the exact weight step, dt = 0.005 s): "
             + ", ".join(f"nu {r['nu']:g}: {margin_text(r)}" for r in fig16)
             + f"; MRAC at Gamma = 60: {margin_text(mrac[0])}.", "",
             "Linear theory (Gamma -> inf): "
             + ", ".join(f"nu {r['nu']:g}: {r['tdm_s']:.4f} s" for r in linear) + ".", "",
             "Gain limits at dt = 0.005 s (RK4 with the exact weight step), stable without "
             "delay (criterion stability): "
             + ", ".join(limit(r) for r in limits if r["criterion"] == "stability") + "; "
             "high-frequency share of the tracking error at most 0.25 (criterion "
             "oscillation): "
             + ", ".join(limit(r) for r in limits if r["criterion"] == "oscillation") + ".",
             "",
             f"Theorem checks: {len(thm)} rows, {sum(bool(r['holds']) for r in judged)} hold, "
             f"{sum(r['holds'] is False for r in judged)} violated, "
             f"{len(thm) - len(judged)} without a verdict (no bound derived, or its premise "
             "fails: the rows of robustness/theorems.json say which and why).", ""]
    return lines


def margin_text(row: dict) -> str:
    """A margin row in words: the margin, or why there is none.

    Parameters
    ----------
    row : dict
        A row of :func:`oc_mod.analysis.delay_margin.tdm_task`.

    Returns
    -------
    str
    """
    if row["status"] == "margin":
        return f"{row['tdm_s']:.4f} s"
    if row["status"] == "stable up to the cap":
        return f"stable up to the cap {row['lower_s']:.4g} s"
    if row["status"] == "unstable without delay":
        return f"unstable without delay ({row['verdict_at_upper']})"
    lo = row.get("lower_s")
    return f"undecided at {row['upper_s']:.4f} s" + (f" (stable at {lo:.4f} s)" if lo else "")


def reproduce(out: str | Path = "oc_mod_report", *, force: bool = False,
              progress: TextIO | None = None) -> ReproduceSummary:
    """Check the derivation, analyse the GTM rate loop, and write a report folder.

    Parameters
    ----------
    out : str or pathlib.Path, optional
        Report folder; created, or rewritten if oc-mod made it.
    force : bool, optional
        Write into a non-empty folder oc-mod did not make.
    progress : file-like, optional
        Where each stage is reported as it starts and ends (with progress bars for the
        sweeps); silent by default.

    Returns
    -------
    ReproduceSummary
    """
    final = Path(out)
    timer = StageTimer(STAGES, progress)
    started = provenance()
    t_start = time.perf_counter()
    # an interrupted run leaves the old report (output_folder); the derivation checks (one
    # core, a third of the work) run in another process while this one runs the rest
    with output_folder(final, force=force) as out, _prewarmed() as building, \
            _in_background(derivation_stage, str(out)) as derivation:
        timer.background(_DERIVATION)
        with timer.stage("fast-adaptation analysis of the GTM rate loop"):
            analyses = [analyze(gtm_rate_loop(), nu=nu).to_dict() for nu in ANALYSIS_NUS]
            (out / "analysis.json").write_text(jsonout.dumps(analyses, indent=2))
        lines = []
        for a in analyses:
            eig = ", ".join(f"{re:.4f}" if abs(im) < 1e-9 else f"{re:.4f}{im:+.4f}j"
                            for re, im in a["fast_limit_eigenvalues"])
            lines.append(f"- GTM rate loop, nu = {a['nu']:g}: fast-adaptation poles {eig} "
                         f"({'stable' if a['fast_limit_stable'] else 'unstable'})")
        a1 = analyses[0]
        lines += ["", "Theorem 2 at nu = 1 on the GTM loop (n = 6, p = 3): poles real and "
                  f"negative: {'yes' if a1['theorem2_real_negative'] else 'no'}; equal to "
                  f"-lambda(P^-1 Q): {'yes' if a1['theorem2_holds'] else 'no'}; "
                  f"(sI + P^-1 Q)^-1 SPR: {'yes' if a1['spr'] else 'no'}.", ""]
        with timer.stage("Section IV comparison: four runs, Figs. 5-15"):
            rows, _ = run_comparison(out / "compare", force=True)

        lines += ["## Section IV comparison (figures in compare/)", "", summary_markdown(rows),
                  ""]
        lines += run_robustness(out / "robustness", timer=timer, prewarm=building)
        n_checks, n_failed, seconds = derivation.result()
        timer.finish(_DERIVATION, seconds)
        lines = ["# oc-mod reproduce", "",
                 f"Derivation: {n_checks} checks, {n_checks - n_failed} as expected, "
                 f"{n_failed} unexpected (details: derivations/, derivation_checks.json).",
                 "", *lines]
        # the stages overlap (the derivation runs beside the others): the total is the wall
        # time, not their sum
        record = {**started, "stages_s": timer.times, "total_s": time.perf_counter() - t_start}
        (out / "provenance.json").write_text(jsonout.dumps(record, indent=2))
        lines += _figure_lines(out) + _provenance_lines(record)
        text = "\n".join(lines)
        (out / "README.md").write_text(text + "\n")
    return ReproduceSummary(ok=not n_failed, out=final,
                            text=text + f"\nReport written to {final}/")


_DERIVATION = "derivation: identities checked, documents written"


def derivation_stage(out: str) -> tuple[int, int, float]:
    """Check every identity and write ``out/derivations/`` and ``out/derivation_checks.json``.

    Parameters
    ----------
    out : str
        The report folder.

    Returns
    -------
    (int, int, float)
        Checks run, checks with an unexpected outcome, and the wall time, s.
    """
    t0 = time.perf_counter()
    checks = run_checks()
    write_documents(Path(out) / "derivations", checks)
    (Path(out) / "derivation_checks.json").write_text(jsonout.dumps(
        [{"key": c.key, "equation": c.equation, "statement": c.statement,
          "kind": c.kind, "residual": c.residual, "tol": c.tol, "expect": c.expect,
          "passed": c.passed, "instances": c.instances} for c in checks], indent=2))
    return len(checks), sum(not c.passed for c in checks), time.perf_counter() - t0


@contextmanager
def _in_background(fn: Callable[..., Any], *args: Any) -> Iterator[Future]:
    """``fn(*args)`` in a process of its own; stopped at once if the body fails or is
    interrupted (its worker ignores Ctrl-C, see :func:`oc_mod.analysis.sweep.worker_init`)."""
    ex = ProcessPoolExecutor(max_workers=1, initializer=worker_init)
    fut = ex.submit(fn, *args)
    try:
        yield fut
    finally:
        if fut.done():
            ex.shutdown()
        else:
            stop_pool(ex)


def prewarm() -> None:
    """Build the Fig. 16 lock-step library into the compile cache (the GTM's OCM step at
    the width of ten searches, the library the curve uses)."""

    batch_stepper(loop_stepper(default_loop(), OCM()), 8)


@contextmanager
def _prewarmed() -> Iterator[subprocess.Popen]:
    """Compile the Fig. 16 library in another process while the first stages run.

    Its compile is the longest of the report with a cold cache, and the first stages leave a
    core free. Stage 4 waits for it (a second compile of the same library would waste the
    core); any failure there only means that stage 4 compiles it itself.
    """
    env = {**os.environ, "OPENBLAS_NUM_THREADS": "1", "OMP_NUM_THREADS": "1"}  # one core
    # SIGTERM (from the finally below) stops its compile and removes the compile's files
    proc = subprocess.Popen([sys.executable, "-c", "from oc_mod.errors import "
                             "raise_on_sigterm, exit_with_parent; raise_on_sigterm(); "
                             "exit_with_parent(); from oc_mod.app.reproduce import prewarm; "
                             "prewarm()"], stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL, env=env)
    try:
        yield proc
    finally:
        if proc.poll() is None:
            proc.terminate()
        proc.wait()


#: The stages of :func:`reproduce`, for its ``[i/N]`` progress lines.
STAGES = 6


def _figure_lines(out: Path) -> list[str]:
    """The report's figures, embedded by relative links (the folder shows itself)."""
    lines = ["## Figures", ""]
    for png in sorted(out.rglob("*.png")):
        rel = png.relative_to(out).as_posix()
        lines += [f"![{png.stem.replace('_', ' ')}]({rel})", ""]
    return lines if len(lines) > 2 else []


def _provenance_lines(record: dict) -> list[str]:
    commit = record["git_commit"] or "none (not a checkout)"
    lines = ["## Provenance (provenance.json)", "",
             f"oc_mod {record['oc_mod']}, git commit {commit}; Python {record['python']}, "
             f"CasADi {record['casadi']}, NumPy "
             f"{record['numpy']}, SciPy {record['scipy']}, python-control {record['control']}; "
             f"compiler {record['compiler'] or 'none (CasADi virtual machine)'}; "
             f"{record['platform']}.", "", "| stage | wall time (s) |", "|---|---|"]
    lines += [f"| {name} | {t:.1f} |" for name, t in record["stages_s"].items()]
    return [*lines, f"| total (wall time) | {record['total_s']:.1f} |", "",
            "The stages overlap: the derivation runs in a process of its own beside the others, "
            "so the stage times add up to more than the total, which is the wall time.", ""]
