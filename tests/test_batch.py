"""Lock-step batches of compiled runs (issue 5's throughput path)."""

import shutil

import casadi as ca
import numpy as np
import pytest

from oc_mod import MRAC, OCM, EpsMod, OcModInputError, SigmaMod, gtm_loop, simulate, simulate_batch
from oc_mod.numerics import Numerics
from oc_mod.sim.backends import batch as cb
from oc_mod.sim.build import build_loop

GTM = gtm_loop()

needs_cc = pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc not installed")

LAWS = [None, MRAC(60.0), SigmaMod(60.0, 0.1),
        EpsMod(800.0, 0.1), OCM(2580.0, 0.1)]


def _same(a, b, rtol=1e-12):
    """Every signal of two results equal to ``rtol`` of its scale (measured: 0.0)."""
    assert a.t.shape == b.t.shape and a.stable == b.stable
    assert a.diverged_at == b.diverged_at and a.divergence_reason == b.divergence_reason
    for name, v in a.signals.items():
        scale = max(1.0, float(np.max(np.abs(v)))) if v.size else 1.0
        assert np.max(np.abs(b[name] - v), initial=0.0) <= rtol * scale, name


@needs_cc
def test_every_lane_equals_its_single_compiled_run():
    # 5 kinds mixed in one call, 11 OCM runs: a full group of 8 and a padded one of 3
    gammas = np.linspace(400.0, 2580.0, 11)
    laws = LAWS + [OCM(float(g), 0.1 + 0.05 * i) for i, g in enumerate(gammas)]
    batch = simulate_batch(GTM, laws, tf=8.0, delay=0.02)
    assert all(r.meta["backend"] == "batch" for r in batch)
    for law, res in zip(laws, batch, strict=True):
        _same(simulate(GTM, law, tf=8.0, delay=0.02, numerics=Numerics(backend="compiled")), res)


@needs_cc
def test_per_run_delays_and_initial_states():
    delays = [0.0, 0.013, 0.05, 0.1, 0.1205]
    x0 = np.array([[0.01 * i, 0.0, -0.005 * i] + [0.0] * 6 for i in range(5)])
    law = OCM(60.0, 0.5)
    batch = simulate_batch(GTM, [law] * 5, tf=6.0, delay=delays, x0=x0, width=4)
    for i, res in enumerate(batch):
        # each lane its own delay history, as simulate keeps it
        ref = simulate(GTM, law, tf=6.0, delay=delays[i], x0=x0[i],
                       numerics=Numerics(backend="compiled"))
        _same(ref, res)
        assert res.delay == delays[i]
    assert batch[1]["p"][0] == pytest.approx(np.degrees(0.01))


@needs_cc
def test_a_diverging_lane_is_cut_and_leaves_the_others_alone():
    # without position limits MRAC at Gamma = 1e5 leaves the model's range at 1.2 s
    loop = gtm_loop(saturation=False)
    laws = [MRAC(100.0), MRAC(1e5), MRAC(30.0)]
    batch = simulate_batch(loop, laws, tf=20.0, width=4)
    assert batch[0].stable and batch[2].stable
    assert not batch[1].stable and 1.0 < batch[1].diverged_at < 1.5
    for law, res in zip(laws, batch, strict=True):
        _same(simulate(loop, law, tf=20.0, numerics=Numerics(backend="compiled")), res)
        for v in res.signals.values():
            assert np.all(np.isfinite(v))


@needs_cc
def test_summaries_reuse_buffers_without_mixing_runs():
    laws = [OCM(float(g), 0.1) for g in np.linspace(300.0, 3000.0, 10)]

    def summary(res):
        return float(np.max(np.abs(res["p"]))), float(res["tracking_error_l2"][-1])

    full = simulate_batch(GTM, laws, tf=5.0, width=4, workers=2)
    short = simulate_batch(GTM, laws, tf=5.0, width=4, workers=2, summarize=summary)
    assert short == [summary(r) for r in full]
    assert len(set(short)) == len(laws)


def test_bad_batch_inputs_are_named():
    law = OCM(60.0, 0.1)
    with pytest.raises(OcModInputError, match="delay"):
        simulate_batch(GTM, [law] * 3, delay=[0.0, 0.1])
    with pytest.raises(OcModInputError, match=r"x0\[1\]"):
        simulate_batch(GTM, [law] * 2, x0=[[0.0] * 9, [0.0, np.nan] + [0.0] * 7])
    with pytest.raises(OcModInputError, match="laws"):
        simulate_batch(GTM, [])
    with pytest.raises(OcModInputError, match="workers"):
        simulate_batch(GTM, [law], workers=0)
    with pytest.raises(OcModInputError, match="backend"):
        simulate_batch(GTM, [law], numerics=Numerics(backend="gpu"))
    f = build_loop(gtm_loop(), OCM(), 0.005, 2).step
    with pytest.raises(OcModInputError, match="width"):
        cb.batch_source(f, 6)
    with pytest.raises(OcModInputError, match="step"):
        cb.batch_source(ca.Function("two", [ca.SX.sym("s"), ca.SX.sym("R")],
                                    [ca.SX(1), ca.SX(1)]), 8)


def _toy_step():
    """A step using every kind of operation the emitter translates."""
    s, R, D = ca.SX.sym("s", 3), ca.SX.sym("R", 2), ca.SX.sym("D", 2)
    a, b, c = s[0], s[1], s[2] + D[0] - 0.5 * D[1]
    nxt = ca.vertcat(
        0.5 * a + ca.sin(b) * R[0] - ca.fmin(c, 0.3) / (2 + ca.cos(a)),
        ca.fmax(b, -0.2) * ca.tanh(c) + ca.sqrt(1 + a ** 2) - ca.exp(-ca.fabs(c)) + a ** 3,
        ca.if_else(ca.logic_and(a < b, ca.logic_or(c > 0.1, R[0] != 0)), 0.9 * c + R[1], -0.5 * c)
        + ca.log(2 + b ** 2) + (b <= c) + ca.logic_not(a == b)
        + ca.atan2(a, 1 + c ** 2) + ca.power(1.5 + ca.sin(a), b),
    )
    return ca.Function("toy", [s, R, D], [nxt, ca.vertcat(a * b, -c), 0.3 * a - 0.1 * b],
                       ["s", "R", "D"], ["s_next", "out", "u"])


@needs_cc
@pytest.mark.parametrize("width", [1, 2, 4, 8, 16])
def test_emitted_c_matches_the_function_on_every_operation(width):
    f = _toy_step()
    stepper = cb.batch_stepper(f, width)
    rng = np.random.default_rng(width)
    S = rng.uniform(-1.0, 1.0, (3, width))
    R = rng.uniform(-1.0, 1.0, (7, 2))
    # each lane its own delay history: taps into the last n_buffer delivered inputs
    # (a tap reaches history index n_buffer at most, as delay_taps makes them)
    taps = [(rng.integers(0, max(nb, 1), 2), rng.uniform(0.0, 1.0, (2, 2)) * (nb > 0), int(nb))
            for nb in rng.integers(0, 5, width)]
    s_end, out, peak, total, _ = stepper.run(S, R, taps=taps)
    np.testing.assert_array_equal(peak, np.max(np.abs(out), axis=2))
    np.testing.assert_allclose(total, np.sum(out, axis=2), rtol=1e-13, atol=1e-13)
    for lane in range(width):
        s = S[:, lane]
        first, w, nb = taps[lane]
        hist = np.zeros(nb + 3)  # hist[j] = u_(k-1-j)
        for k in range(R.shape[0]):
            D = [w[i, 0] * hist[first[i]] + w[i, 1] * hist[first[i] + 1] for i in range(2)]
            sn, o, u = (np.asarray(v).ravel() for v in f(s, R[k], D))
            np.testing.assert_allclose(out[lane, :, k], o, rtol=1e-15, atol=1e-15)
            if nb:
                hist = np.concatenate([u, hist[:-1]])
            s = sn
        np.testing.assert_allclose(s_end[:, lane], s, rtol=1e-13, atol=1e-13)


@needs_cc
def test_lockstep_searches_equal_one_at_a_time_searches():
    from oc_mod.analysis.delay_search import delay_search, lockstep_delay_margins, search_margin
    from oc_mod.analysis.stability import Verdict

    thresholds = [0.0, 0.0137, 0.05, 0.3, 1.7, 5.0]  # unstable at tau >= threshold

    def verdict(i, tau):
        return Verdict(tau < thresholds[i], float("nan"), "settled" if tau < thresholds[i]
                       else "growing oscillation")

    calls = []

    def many(ids, taus):
        calls.append(len(ids))
        return [verdict(i, tau) for i, tau in zip(ids, taus, strict=True)]

    searches = [delay_search(resolution=1e-3, tau_max=2.0) for _ in thresholds]
    together = lockstep_delay_margins(searches, many)
    alone = [search_margin(lambda tau, i=i: verdict(i, tau), resolution=1e-3, tau_max=2.0)
             for i in range(len(thresholds))]
    assert together == alone
    assert sum(calls) == sum(r.evaluations for r in alone) and calls[0] == len(thresholds)
    for th, r in zip(thresholds, together, strict=True):
        if th == 0.0:  # unstable without delay: no margin, not a margin of 0
            assert r.tdm_s is None and r.status == "unstable without delay"
            assert r.lower_s is None and r.upper_s == 0.0
        elif th > 2.0:  # the cap: no margin claimed, the largest stable delay said
            assert r.tdm_s is None and r.status == "stable up to the cap"
            assert r.lower_s == 2.0 and r.upper_s == float("inf")
        else:
            assert r.tdm_s < th <= r.upper_s and r.upper_s - r.tdm_s <= 1e-3


@needs_cc
def test_lockstep_fig16_curve_equals_the_serial_compiled_curve():
    from oc_mod.analysis.delay_margin import tdm_curve

    kw = {"resolution": 4e-3, "progress": False}
    lock = tdm_curve(GTM, OCM(60.0), [0.2, 0.6, 1.0], executor="lockstep", **kw)
    serial = tdm_curve(GTM, OCM(60.0), [0.2, 0.6, 1.0], executor="serial",
                       numerics=Numerics(backend="compiled"), **kw)
    assert [r["backend"] for r in lock] == ["batch"] * 3
    for a, b in zip(lock, serial, strict=True):
        assert {k: v for k, v in a.items() if k != "backend"} == \
            {k: v for k, v in b.items() if k != "backend"}
    assert lock[0]["tdm_s"] < lock[1]["tdm_s"] < lock[2]["tdm_s"]


def test_campaign_command_rows_match_single_runs(tmp_path, capsys):
    import json

    from oc_mod.app.cli import main

    stem = tmp_path / "grid"
    assert main(["campaign", "--gamma", "500,1000", "--nu", "0.1", "--delay", "0,0.02",
                 "--tf", "3", "--out", str(stem), "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert [(r["gamma"], r["delay"]) for r in rows] == [(500.0, 0.0), (500.0, 0.02),
                                                        (1000.0, 0.0), (1000.0, 0.02)]
    for r in rows:
        ref = simulate(GTM, OCM(r["gamma"], 0.1), tf=3.0, delay=r["delay"],
                       numerics=Numerics(backend="compiled" if shutil.which("gcc") else "vm")
                       ).metrics()
        for key in ("peak_roll_rate_deg_s", "pitch_rate_rms_error_deg_s", "tracking_error_l2",
                    "stable"):
            assert r[key] == pytest.approx(ref[key], rel=1e-12, abs=1e-12), key
    assert stem.with_suffix(".csv").exists() and stem.with_suffix(".json").exists()
    assert main(["campaign", "--gamma", "500", "--tf", "1", "--out", str(stem)]) == 2
    assert "--force" in capsys.readouterr().err
    assert main(["campaign", "--gamma", "500,-1", "--tf", "1"]) == 2
    assert "gamma" in capsys.readouterr().err
