"""Probing a loop at a delay: the run of its robustness scenario and the verdict on it.

A :class:`LoopProbe` runs the loop's robustness scenario (``loop.robustness``: a command
that ends, checked or cut by :func:`margin_command`, a horizon, a step) at a delay and
judges its quiet tail with :class:`~oc_mod.analysis.stability.OscillationCriterion`,
extending the run (continued, not simulated again) while the verdict is undecided, and
confirming a failure near the step's stability bound at smaller steps. The searches of
:mod:`oc_mod.analysis.delay_margin` and :mod:`oc_mod.analysis.gain_limit` call it.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from oc_mod.analysis.stability import OscillationCriterion, Verdict
from oc_mod.errors import OcModInputError
from oc_mod.laws import Law
from oc_mod.loops._inputs import CommandLike, as_command, evaluate_command
from oc_mod.numerics import Numerics, as_numerics
from oc_mod.sim.batch import extend_batch, simulate_batch
from oc_mod.sim.plan import default_backend
from oc_mod.sim.run import check_loop, extend, simulate
from oc_mod.sim.stiffness import confirm_many

if TYPE_CHECKING:  # the loop type, for signatures only
    from oc_mod.loops.loop import AdaptiveLoop
    from oc_mod.sim.result import SimulationResult

__all__ = ["LoopProbe", "QuietAfter", "margin_command", "saturated"]


@dataclass(frozen=True)
class LoopProbe:
    """Run a loop's robustness scenario at a delay and judge its quiet tail (picklable).

    A delay ``tau`` is tried beyond the loop's own ``loop.delay`` (part of its plant): a
    margin is what the loop tolerates on top of what it already carries.

    Parameters
    ----------
    loop : AdaptiveLoop
        The loop; ``loop.robustness`` sets the command, horizon, step and criterion.
    law : Law or None
        The law (``None``: baseline).
    numerics : Numerics, optional
        Step (the scenario's by default), method, weight step and backend (by default
        compiled C when a compiler is present: one library per loop and law serves every
        delay and step of a search).
    tf : float, optional
        Horizon instead of the scenario's.
    cap : float, optional
        The longest horizon an undecided run is extended to, as a multiple of the
        scenario's, instead of the scenario's ``cap`` (gain limits look further).

    Examples
    --------
    >>> import oc_mod
    >>> probe = oc_mod.LoopProbe(oc_mod.scalar_loop(), oc_mod.OCM(100.0, 0.5))
    >>> probe(0.05).stable, probe(0.6).stable
    (True, False)
    """

    loop: AdaptiveLoop
    law: Law | None = None
    numerics: Numerics = field(default_factory=Numerics)
    tf: float | None = None
    cap: float | None = None

    def __post_init__(self) -> None:
        check_loop(self.loop)
        nm = as_numerics(self.numerics)
        backend = nm.backend_or(default_backend(batch=True))  # many runs: sim.plan's rule
        object.__setattr__(self, "numerics", nm.with_(backend=backend))

    @property
    def scenario(self) -> tuple[float, float]:
        """``(dt, tf)`` of the runs (the first horizon; undecided runs are extended)."""
        loop = self.loop
        rb = loop.robustness
        dt = self.numerics.dt or loop.dt  # one step: the tool's, else the loop's
        tf = self.tf or rb.tf or loop.tf
        return dt, tf

    @property
    def criterion(self) -> OscillationCriterion:
        """The instability test of the scenario."""
        crit = OscillationCriterion.of(self.loop.robustness)
        return crit if self.cap is None else replace(crit, cap=self.cap)

    @property
    def command(self) -> tuple[CommandLike, str]:
        """The margin runs' command and how it was chosen (:func:`margin_command`), built
        once per probe (an attribute of the probe, as ``cached_property`` keeps one: the
        one memo keys a loop by what it builds, which its scenario is not)."""
        key = "_command"
        hit = self.__dict__.get(key)
        if hit is None:
            hit = margin_command(self.loop, self.scenario[1], self.criterion)
            object.__setattr__(self, key, hit)
        return hit

    def total_delay(self, tau: float) -> float:
        """The delay a run at ``tau`` has: the loop's own (part of its plant) plus ``tau``.

        Parameters
        ----------
        tau : float
            The delay tried beyond the loop's own, s.

        Returns
        -------
        float
        """
        return self.loop.delay + tau

    def __call__(self, tau: float) -> Verdict:
        """Judge the run at delay ``tau``; a failure near the step's stability bound is
        confirmed at smaller steps first (:func:`oc_mod.sim.stiffness.confirm_many`)."""
        return self.verdicts([self.law], [tau])[0]

    def run_at(self, tau: float, dt: float) -> Verdict:
        """Judge the run at delay ``tau`` and step ``dt`` (no confirmation), its horizon
        extended while the verdict is undecided (:meth:`OscillationCriterion.horizons`).

        Parameters
        ----------
        tau, dt : float
            Delay and step, s.

        Returns
        -------
        Verdict
        """
        return self._judged([self.law], [tau], [dt], _Single(self))[0]

    def verdicts(self, laws: Sequence[Law | None], taus: Sequence[float], *,
                 batched: bool = False, workers: int | None = None, width: int = 8
                 ) -> list[Verdict]:
        """Judge run ``i`` under ``laws[i]`` at delay ``taus[i]``: every run's horizon
        extended while undecided and its doubtful failures confirmed at smaller steps, by
        one policy whoever runs them.

        Parameters
        ----------
        laws : sequence of Law or None
            One law per run.
        taus : sequence of float
            One delay per run, s.
        batched : bool, optional
            Run them lock-step through :func:`oc_mod.simulate_batch` (one library, lanes
            equal to the single compiled runs) instead of one by one.
        workers : int, optional
            Groups run at once (all CPUs by default; batched only).
        width : int, optional
            Runs per lock-step group (a power of two; batched only).

        Returns
        -------
        list of Verdict
        """
        laws, taus = list(laws), list(taus)
        runner: _Single | _Batched = _Batched(self, workers, width) if batched \
            else _Single(self)
        return confirm_many(lambda ids, steps: self._judged(
            [laws[i] for i in ids], [taus[i] for i in ids], steps, runner), len(taus),
            self.scenario[0])

    def many(self, laws: Sequence[Law | None], taus: Sequence[float], *,
             workers: int | None = None, width: int = 8) -> list[Verdict]:
        """:meth:`verdicts`, lock-step batched: the first horizon's runs together, then the
        undecided ones at each longer horizon, then the confirmations at smaller steps, so
        each verdict is the one :meth:`__call__` gives, and no other library is built.

        Parameters
        ----------
        laws : sequence of Law or None
            One law per run.
        taus : sequence of float
            One delay per run, s.
        workers : int, optional
            Groups run at once (all CPUs by default).
        width : int, optional
            Runs per lock-step group (a power of two).

        Returns
        -------
        list of Verdict
        """
        return self.verdicts(laws, taus, batched=True, workers=workers, width=width)

    def _judged(self, laws: list, taus: list[float], steps: list[float],
                runner: _Single | _Batched) -> list[Verdict]:
        """Each run judged at its step, undecided runs continued at each longer horizon
        (the same samples as a run from t = 0, bit for bit) unless there is none to
        continue: the horizon policy, once."""
        verdicts: list[Verdict | None] = [None] * len(taus)
        kept: dict[int, SimulationResult] = {}
        for T in self.criterion.horizons(self.scenario[1]):
            open_ = [i for i, v in enumerate(verdicts) if v is None or v.stable is None]
            for h in sorted({steps[i] for i in open_}):  # runs at one step share a batch
                at_h = [i for i in open_ if steps[i] == h]
                go_on = [i for i in at_h if i in kept]
                anew = [i for i in at_h if i not in kept]
                done: list[tuple[int, SimulationResult]] = []
                if go_on:
                    done += zip(go_on, runner.extend([kept.pop(i) for i in go_on], T),
                                strict=True)
                if anew:
                    done += zip(anew, runner.start([laws[i] for i in anew],
                                                   [taus[i] for i in anew], T, h), strict=True)
                for i, res in done:
                    verdicts[i] = v = self.judge(res)
                    if v.stable is None and res.resume is not None:
                        kept[i] = res
        judged = [v for v in verdicts if v is not None]
        assert len(judged) == len(verdicts)  # every run is judged at the first horizon
        return judged

    def judge(self, res: SimulationResult) -> Verdict:
        """The verdict on one result: tracking error on the quiet tail, saturation.

        Parameters
        ----------
        res : SimulationResult
            A run of the loop.

        Returns
        -------
        Verdict
        """
        loop = self.loop
        err, _ = res.tracking_channels()
        crit = self.criterion
        tf0 = self.scenario[1]
        final = res.tf >= crit.horizons(tf0)[-1] - 1e-9
        v = crit.assess(res.t, err, res.tf, res.diverged_at, saturated(res, loop),
                        final=final, quiet_from=tf0 - crit.tail)
        # a divergence's evidence is the ratio before its blow-up, not at it (divergence.py)
        ratio = res.stiffness if res.stiffness_before is None else res.stiffness_before
        return replace(v, stiffness=ratio, bound=res.stiffness_bound, dt=res.dt)


class _Single:
    """A probe's runs one by one: :func:`oc_mod.simulate` and :func:`oc_mod.sim.run.extend`
    on the probe's backend."""

    def __init__(self, probe: LoopProbe) -> None:
        self.probe = probe

    def start(self, laws: list, taus: list[float], T: float, h: float
              ) -> list[SimulationResult]:
        p = self.probe
        return [simulate(p.loop, law, tf=T, delay=p.total_delay(tau), command=p.command[0],
                         numerics=p.numerics.with_(dt=h)) for law, tau in zip(laws, taus,
                                                                              strict=True)]

    def extend(self, results: list[SimulationResult], T: float) -> list[SimulationResult]:
        return [extend(r, T) for r in results]


class _Batched:
    """A probe's runs lock-step: :func:`oc_mod.simulate_batch` and
    :func:`oc_mod.sim.batch.extend_batch` on the compiled step."""

    def __init__(self, probe: LoopProbe, threads: int | None, width: int) -> None:
        self.probe, self.threads, self.width = probe, threads, width

    def start(self, laws: list, taus: list[float], T: float, h: float
              ) -> list[SimulationResult]:
        p = self.probe
        return simulate_batch(p.loop, laws, tf=T, delay=[p.total_delay(t) for t in taus],
                              workers=self.threads, width=self.width,
                              numerics=p.numerics.with_(dt=h, backend="compiled"),
                              command=p.command[0])

    def extend(self, results: list[SimulationResult], T: float) -> list[SimulationResult]:
        return extend_batch(results, T, workers=self.threads, width=self.width)


class QuietAfter:
    """A command that ends: ``command`` up to ``t_end``, 0 after (picklable).

    Parameters
    ----------
    command : callable
        The loop's command.
    t_end : float
        When it ends, s.
    """

    def __init__(self, command: CommandLike, t_end: float) -> None:
        fn = as_command(command)
        if fn is None:
            raise OcModInputError("command", "QuietAfter needs a command to cut")
        self.command, self.t_end = fn, float(t_end)

    def __call__(self, t: npt.ArrayLike) -> np.ndarray:
        ts = np.asarray(t, dtype=float)
        return np.where(ts < self.t_end, np.asarray(self.command(ts), dtype=float), 0.0)

    def __repr__(self) -> str:
        return f"QuietAfter({self.command!r}, t_end={self.t_end:g})"


def margin_command(loop: AdaptiveLoop, tf: float, criterion: OscillationCriterion
                   ) -> tuple[CommandLike, str]:
    """The command of the margin runs, checked to end before the judged tail.

    A margin judges the quiet tail ``[tf - tail, cap * tf]``, so the command must
    be constant there. The scenario's own command (``loop.robustness.command``) that does not end
    is refused; the loop's command, used when the scenario gives none, is cut at
    ``tf - tail`` when it does not end (and the rows say so).

    Parameters
    ----------
    loop : AdaptiveLoop
        The loop.
    tf : float
        The first horizon, s.
    criterion : OscillationCriterion
        Its tail and extensions.

    Returns
    -------
    (callable, str)
        The command, and ``"scenario"``, ``"loop"`` or a sentence saying how it was built.

    Raises
    ------
    OcModInputError
        Naming ``command``: the scenario's command does not end before the tail.
    """
    t_end = tf - criterion.tail
    if t_end <= 0:
        raise OcModInputError("tail", f"{criterion.tail:g} s leaves no time for the command "
                              f"in a horizon of {tf:g} s")
    rb = loop.robustness
    own = rb.command is not None
    cmd = rb.command if own else loop.command
    last = criterion.horizons(tf)[-1]
    ts = np.linspace(t_end, last, max(2001, int(20 * (last - t_end)) + 1))
    values = evaluate_command(cmd, ts, loop.n_command, "command")
    moving = np.flatnonzero(np.any(values != values[:, :1], axis=0))  # held: not moving
    if moving.size == 0:
        return cmd, "scenario" if own else "loop"
    if own:
        raise OcModInputError(
            "command", f"the margin scenario's command is not over before the judged tail: it "
            f"still moves at t = {ts[moving[0]]:g} s, after tf - tail = {t_end:g} s; give "
            "Robustness(command=...) one that is constant from then on (e.g. "
            "oc_mod.analysis.delay_margin.QuietAfter(command, t_end)), or a longer tf")
    return QuietAfter(cmd, t_end), (f"built: the loop's command up to {t_end:g} s, then 0 "
                                    "(it does not end by itself)")


def saturated(res: SimulationResult, loop: AdaptiveLoop) -> np.ndarray | None:
    """Per sample: an input command at or beyond a position limit (``None``: no limits).

    Compared in the command channels' units (``u_c`` channels) with a 1e-9 tolerance.

    Parameters
    ----------
    res : SimulationResult
        The run.
    loop : AdaptiveLoop
        Its loop.

    Returns
    -------
    numpy.ndarray of bool or None
    """
    lo, hi = loop.bounds
    if not (np.any(np.isfinite(lo)) or np.any(np.isfinite(hi))):
        return None
    by_input = {c.index: c for c in loop.channels if c.source == "u_c"}
    sat = np.zeros(res.t.size, dtype=bool)
    for j in range(loop.p):
        c = by_input.get(j)
        if c is not None:
            cmd, l, h = res[c.name], c.convert(np.array(lo[j])), c.convert(np.array(hi[j]))
        else:
            cmd, l, h = res.generic("u_c")[:, j], lo[j], hi[j]
        sat |= (cmd <= l + 1e-9) | (cmd >= h - 1e-9)
    return sat
