"""Nothing lost, nothing hung (issue 12): budgets checked before work, one line and a
documented exit status for every failure, outputs checked before computing and written
atomically, Ctrl-C within 2 s."""

import contextlib
import io
import multiprocessing
import os
import resource
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from oc_mod.app.cli import main
from oc_mod.errors import OcModEnvironmentError, OcModInputError
from oc_mod.laws import OCM
from oc_mod.limits import check_run_memory, memory_budget, run_memory
from oc_mod.models import gtm_loop
from oc_mod.outputs import atomic_folder, atomic_write_text, check_writable

GTM = gtm_loop()


def _cli(*args, env=None, timeout=120, preexec_fn=None):
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "oc_mod", *args], capture_output=True,
                          text=True, timeout=timeout, env=env, preexec_fn=preexec_fn)
    return proc, time.perf_counter() - t0


def _ceiling():
    # 6 GiB of address space: enough to import CasADi and numpy, far below what the
    # requests below would take
    resource.setrlimit(resource.RLIMIT_AS, (6 << 30, 6 << 30))


@pytest.mark.parametrize("args, parameter", [
    (["simulate", "--tf", "1e9"], "tf"),
    (["simulate", "--dt", "1e-9"], "dt"),
    (["simulate", "--delay", "1e7"], "delay"),
    (["campaign", "--gamma", "100", "--delay", "1e6", "--tf", "1"], "delay"),
    (["campaign", "--gamma", "1,2,...,1e12"], "gamma"),
])
def test_huge_requests_exit_2_fast_under_a_memory_ceiling(args, parameter):
    proc, wall = _cli(*args, preexec_fn=_ceiling)
    assert proc.returncode == 2, proc.stderr
    lines = [ln for ln in proc.stderr.splitlines() if "error:" in ln]
    assert len(lines) == 1 and f"error: {parameter}:" in lines[0]
    assert "Traceback" not in proc.stderr and "bad_alloc" not in proc.stderr
    assert wall < 30  # measured about 3 s: the import, then the refusal


def test_memory_estimate_and_budget(monkeypatch):
    # the estimate grows linearly with the steps; the budget follows the variable
    assert run_memory(2000, 10, 20) == 2 * run_memory(1000, 10, 20)
    monkeypatch.setenv("OC_MOD_MEMORY_BUDGET", "1M")
    assert memory_budget() == 1 << 20
    with pytest.raises(OcModInputError, match="tf:"):
        check_run_memory(10_000, 10, 20, tf=10.0, dt=1e-3)
    check_run_memory(100, 10, 20, tf=0.1, dt=1e-3)
    monkeypatch.setenv("OC_MOD_MEMORY_BUDGET", "lots")
    with pytest.raises(OcModInputError, match="OC_MOD_MEMORY_BUDGET"):
        memory_budget()


@pytest.mark.parametrize("tf, dt, message", [
    ("1", "0.003", "not a whole number of steps"),
    ("0.01", "0.05", "longer than the horizon"),
])
def test_a_horizon_dt_does_not_divide_is_refused(tf, dt, message):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        assert main(["simulate", "--tf", tf, "--dt", dt]) == 2
    assert message in err.getvalue() and "error: dt:" in err.getvalue()


def test_unwritable_outputs_are_refused_before_computing(tmp_path, capsys):
    # in this process (a command's start-up each would be most of the test's time); the
    # exit status of a process is checked on the last one
    a_file = tmp_path / "a_file"
    a_file.write_text("x")
    for args in (["simulate", "--out", str(a_file / "run.npz")],
                 ["campaign", "--out", str(a_file / "table")],
                 ["theorems", "--out", str(a_file / "rows")],
                 ["codegen", "--out", str(a_file / "c")],
                 ["derive", "--out", str(a_file / "docs")],
                 ["reproduce", "--out", str(a_file / "report")],
                 ["simulate", "--out", "/sys/oc_mod_run.npz"]):
        t0 = time.perf_counter()
        status = main(args)
        wall = time.perf_counter() - t0
        err = capsys.readouterr().err
        assert status in (2, 3), (args, err)
        assert err.strip().splitlines()[-1].startswith(f"oc-mod {args[0]}: error: ")
        assert "Traceback" not in err
        assert wall < 20, args  # refused before the work (measured 0.01 to 2.5 s)
    proc, _ = _cli("simulate", "--out", "/sys/oc_mod_run.npz")
    assert proc.returncode == 3  # the environment: the folder does not take a file
    assert proc.stderr.strip().splitlines()[-1].startswith("oc-mod simulate: error: out:")


def test_check_writable_and_atomic_writes(tmp_path):
    check_writable(tmp_path / "new" / "deeper" / "f.txt", "out")
    assert not (tmp_path / "new").exists()  # the check leaves nothing behind
    with pytest.raises(OcModEnvironmentError, match="out: cannot write"):
        check_writable("/sys/x/y.txt", "out")
    target = tmp_path / "t.txt"
    target.write_text("old")

    class BoomError(Exception):
        pass

    def failing() -> str:
        raise BoomError

    with pytest.raises(BoomError):
        atomic_write_text(target, failing())
    assert target.read_text() == "old" and list(tmp_path.iterdir()) == [target]


def test_an_interrupted_report_leaves_the_old_one(tmp_path):
    from oc_mod.app.report import MARKER

    out = tmp_path / "report"
    out.mkdir()
    (out / MARKER).write_text("x")
    (out / "README.md").write_text("the old report")
    with pytest.raises(KeyboardInterrupt), atomic_folder(out) as tmp:
        (tmp / "README.md").write_text("half of a new one")
        raise KeyboardInterrupt
    assert (out / "README.md").read_text() == "the old report"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report"]  # no partial sibling
    with atomic_folder(out) as tmp:
        (tmp / "README.md").write_text("the new report")
    assert (out / "README.md").read_text() == "the new report"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["report"]


def test_reproduce_interrupted_keeps_the_previous_report(tmp_path, monkeypatch):
    import oc_mod.app.reproduce as rp

    out = tmp_path / "rep"
    out.mkdir()
    from oc_mod.app.report import MARKER

    (out / MARKER).write_text("x")
    (out / "README.md").write_text("previous")

    def interrupted(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(rp, "run_comparison", interrupted)
    with pytest.raises(KeyboardInterrupt):
        rp.reproduce(out)
    assert (out / "README.md").read_text() == "previous"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["rep"]


def test_a_user_folder_written_with_force_keeps_the_users_files(tmp_path):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "notes.txt").write_text("mine")
    with atomic_folder(out, owned=False) as tmp:
        (tmp / "README.md").write_text("report")
    assert (out / "notes.txt").read_text() == "mine"
    assert (out / "README.md").read_text() == "report"


def test_derive_refuses_a_users_folder(tmp_path):
    (tmp_path / "notes.txt").write_text("mine")
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        assert main(["derive", "--out", str(tmp_path)]) == 2
    assert "notes.txt" in err.getvalue()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["notes.txt"]


# SIGTERM 0.3 s into a long CVODES integration, with and without kept_interrupts
_CVODES_SIGTERM = r"""
import os, signal, sys, threading
import casadi as ca
from oc_mod.errors import kept_interrupts, raise_on_sigterm
raise_on_sigterm()
x = ca.SX.sym("x", 2)
grid = [2000.0 * (k + 1) / 100000 for k in range(100000)]
F = ca.integrator("I", "cvodes", {"x": x, "ode": ca.vertcat(x[1], -1e3 * x[0])}, 0.0, grid)
def attempt(kept):
    threading.Timer(0.3, os.kill, (os.getpid(), signal.SIGTERM)).start()
    try:
        if kept:
            with kept_interrupts():
                F(x0=[1.0, 0.0])
        else:
            F(x0=[1.0, 0.0])
    except BaseException as exc:
        return type(exc).__name__
    return "nothing"
print(attempt(False), attempt(True))
"""


def test_an_interruption_inside_casadi_s_solver_stays_an_interruption(tmp_path):
    script = tmp_path / "cvodes_sigterm.py"
    script.write_text(_CVODES_SIGTERM)
    proc = subprocess.run([sys.executable, str(script)], capture_output=True, text=True,
                          timeout=120)
    # CasADi's own conversion (what the block is for), then the block's
    assert proc.stdout.split() == ["RuntimeError", "Terminated"], proc.stdout + proc.stderr


# a pool stopped as Ctrl-C stops it, then the interpreter's exit; the window in which
# CPython 3.11's exit hook writes to the manager thread's pipe while that thread closes it
# is widened to 0.3 s (stop_pool leaving the thread running: alive 5 times in 5 when it
# returned, the traceback at exit 2 times in 5)
_STOPPED_POOL = r"""
import sys, time, concurrent.futures.process as P
def wakeup(self):
    if not self._closed:
        if P._global_shutdown:  # the exit hook's call
            time.sleep(0.3)
        self._writer.send_bytes(b"")
P._ThreadWakeup.wakeup = wakeup
from concurrent.futures import ProcessPoolExecutor
from oc_mod.analysis.sweep import stop_pool, worker_init
if __name__ == "__main__":
    ex = ProcessPoolExecutor(max_workers=2, initializer=worker_init)
    manager = [ex.submit(time.sleep, 30) for _ in range(4)] and ex._executor_manager_thread
    time.sleep(1.0)
    stop_pool(ex)
    print(manager.is_alive())
"""


def test_a_stopped_pool_leaves_no_thread_to_fail_at_exit(tmp_path):
    script = tmp_path / "stopped_pool.py"
    script.write_text(_STOPPED_POOL)
    proc = subprocess.run([sys.executable, str(script)], capture_output=True, text=True,
                          timeout=60)
    assert proc.stdout.strip() == "False"  # the manager thread is gone when stop_pool returns
    assert proc.stderr == "" and proc.returncode == 0  # and nothing fails at exit


def test_sigint_ends_within_two_seconds_with_one_line_and_no_files(tmp_path):
    # the whole theorem grid (about 100 s) on a process pool, interrupted after 6 s
    stem = tmp_path / "rows"
    proc = subprocess.Popen([sys.executable, "-m", "oc_mod", "theorems", "--out", str(stem)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=_sigint_default)
    time.sleep(6.0)
    t0 = time.perf_counter()
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=30)
    wall = time.perf_counter() - t0
    assert proc.returncode == 130
    assert wall < 2.0  # measured 0.17 s
    assert err.strip().splitlines()[-1] == "oc-mod theorems: interrupted"
    assert "Traceback" not in err
    assert not list(tmp_path.iterdir())


def test_a_failing_compiler_is_an_environment_error(tmp_path):
    env = {**os.environ, "CC": "false", "OC_MOD_CACHE": str(tmp_path)}
    proc, _ = _cli("simulate", "--backend", "compiled", "--tf", "1", env=env)
    assert proc.returncode == 3, proc.stderr
    assert proc.stderr.strip().splitlines()[-1].startswith("oc-mod simulate: error: C compiler:")


def test_a_closed_pipe_is_not_an_error():
    proc = subprocess.run(f"{sys.executable} -m oc_mod analyze | head -1", shell=True,
                          capture_output=True, text=True, timeout=120)
    assert "Traceback" not in proc.stderr and "BrokenPipe" not in proc.stderr


# --- the hostile user: random arguments, in and out of range -------------------------------

_NUM = st.sampled_from(["0.1", "1", "60", "0", "-1", "nan", "inf", "1e300", "1e-300", "abc",
                        "", "-2e0", "-.5", "1e-320", "9" * 5000, "-1,0.5"])
_LIGHT = {  # subcommands cheap enough to run with any arguments
    "analyze": {"--nu": _NUM, "--system": st.sampled_from(["/dev/zero", "/dev/null", "/nope",
                                                           "/etc/passwd"])},
    "simulate": {"--law": st.sampled_from(["mrac", "ocm", "baseline", "bogus"]),
                 "--gamma": _NUM, "--nu": _NUM, "--tf": st.sampled_from(["0.2", "0", "-3",
                                                                          "1e9", "x"]),
                 "--dt": st.sampled_from(["0.005", "0.003", "0", "1e-9", "10"]),
                 "--delay": st.sampled_from(["0", "0.05", "5", "-1"]),
                 "--loop": st.sampled_from(["scalar", "two-state", "bogus", "/dev/zero:loop",
                                            "nofile.py:loop"]),
                 "--out": st.sampled_from(["/dev/full", "nodir/sub/x", "", "r/"])},
    "campaign": {"--gamma": st.sampled_from(["100", "1,2,...,1e12", "0", "a,b", ""]),
                 "--tf": st.sampled_from(["0.2", "0", "1e9"]),
                 "--delay": st.sampled_from(["0", "0.01", "1e6", "-1"])},
    "codegen": {"--gamma": _NUM, "--nu": _NUM, "--dt": st.sampled_from(["0.005", "0", "10",
                                                                        "nan"])},
}
_HEAVY_BAD = {  # expensive when valid: always given one argument that must be refused
    "tdm": ("--resolution", st.sampled_from(["0", "-1", "nan", "abc"])),
    "gain-limit": ("--dt", st.sampled_from(["0", "-1", "nan", "abc"])),
    "theorems": ("--gamma", st.sampled_from(["0", "-1", "", "a"])),
    "compare": ("--dt", st.sampled_from(["0", "-1", "nan"])),
    "reproduce": ("--out", st.just("/sys/oc_mod_report")),
    "derive": ("--out", st.just("/sys/oc_mod_docs")),
}


@st.composite
def _command(draw):
    if draw(st.booleans()):
        cmd = draw(st.sampled_from(sorted(_LIGHT)))
        opts = _LIGHT[cmd]
        chosen = draw(st.lists(st.sampled_from(sorted(opts)), unique=True, max_size=4))
        args = [cmd]
        for o in chosen:
            args += [o, draw(opts[o])]
        if cmd == "codegen":
            args += ["--out", "c_out"]
        if cmd in ("simulate", "campaign") and "--out" not in args and draw(st.booleans()):
            args += ["--out", "result"]
        return args
    cmd = draw(st.sampled_from(sorted(_HEAVY_BAD)))
    opt, values = _HEAVY_BAD[cmd]
    args = [cmd, opt, draw(values)]
    if cmd == "gain-limit":
        args += ["--law", "ocm"]
    return args


@given(_command())
@settings(max_examples=150, deadline=None, derandomize=True,
          suppress_health_check=[HealthCheck.too_slow])
def test_random_arguments_never_trace_back(args):
    before = set(multiprocessing.active_children())  # a session's Dask cluster, say
    with tempfile.TemporaryDirectory() as tmp:
        cwd = os.getcwd()
        os.chdir(tmp)
        out, err = io.StringIO(), io.StringIO()
        try:
            with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
                try:
                    code = main(args)
                except SystemExit as exc:  # argparse: a malformed option
                    code = exc.code
            written = sorted(p.name for p in Path(tmp).iterdir())
        finally:
            os.chdir(cwd)
    text = err.getvalue()
    assert set(multiprocessing.active_children()) <= before, args  # the command left none
    assert code in (0, 2, 3), (args, code, text)
    assert "Traceback" not in text, (args, text)
    if code != 0:
        errors = [ln for ln in text.splitlines() if ": error:" in ln]
        assert len(errors) == 1, (args, text)
        assert written == [], (args, written)


def test_json_of_a_refusal_is_not_printed():
    out = io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(io.StringIO()):
        assert main(["simulate", "--tf", "1e9", "--json"]) == 2
    assert out.getvalue() == ""


def test_the_issues_remaining_tracebacks_are_one_line(tmp_path):
    binary = tmp_path / "model.json"
    binary.write_bytes(bytes(range(256)) * 4)
    huge = tmp_path / "huge.json"
    huge.write_text('{"Am": [[-1e308, 1e308], [0, -1e308]], "B": [[0], [1]]}')
    for args, parameter in ((["analyze", "--system", str(binary)], "system"),
                            (["analyze", "--system", str(huge)], "Am"),
                            (["analyze", "--nu", "1e300"], "nu"),
                            (["analyze", "--nu", "1e-300"], "nu"),
                            (["gain-limit", "--law", "mrac", "--nu", "0.5"], "nu"),
                            (["simulate", "--law", "mrac", "--nu", "0.5"], "nu"),
                            (["simulate", "--nu", "1e300"], "nu")):
        err = io.StringIO()
        with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
            assert main(args) == 2, args
        assert err.getvalue().strip().splitlines()[-1].startswith(
            f"oc-mod {args[0]}: error: {parameter}:"), (args, err.getvalue())


def test_api_misuse_names_the_parameter(tmp_path):
    from oc_mod import simulate
    from oc_mod.sim.result import SimulationResult

    with pytest.raises(OcModInputError, match="loop:"):
        simulate(42)
    foreign = tmp_path / "foreign.npz"
    foreign.write_text("not a result")
    with pytest.raises(OcModInputError, match="not a result saved by oc-mod"):
        SimulationResult.load(foreign)


def test_an_interrupted_codegen_leaves_no_folder(tmp_path, monkeypatch):
    import oc_mod.codegen.embed as embed

    def interrupted(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(embed, "_stack_use", interrupted)  # after the source is written
    with pytest.raises(KeyboardInterrupt):
        embed.write_controller(GTM, OCM(), tmp_path / "c")
    assert list(tmp_path.iterdir()) == []


def test_a_saved_result_is_written_whole(tmp_path, monkeypatch):
    from oc_mod import simulate
    from oc_mod.sim.result import SimulationResult

    res = simulate(GTM, None, tf=0.1)
    path = res.save(tmp_path / "run.npz")
    back = SimulationResult.load(path)
    assert back.tf == res.tf and list(tmp_path.iterdir()) == [path]


# --- issue 23, item 1: a folder is oc-mod's only if oc-mod made it ------------------------

_WRITERS = [
    ["simulate", "--loop", "scalar", "--tf", "1", "--plot"],
    ["compare", "--loop", "scalar", "--tf", "1", "--out"],
    ["derive", "--out"],
]


def _two_documents() -> dict[str, str]:
    # derive's folder rules do not depend on what the documents say: two documents as
    # render_documents writes them, without the checks' minute of computing (tested in
    # test_derivation_docs and test_cli)
    head = "<!-- Generated by `oc-mod derive` from the oc_mod symbolic layer. -->\n\n"
    return {"01_a.md": head + "# a\n", "02_b.md": head + "# b\n"}


@pytest.mark.parametrize("argv", _WRITERS, ids=lambda a: a[0])
def test_force_into_a_users_folder_never_marks_it_and_never_deletes_its_files(argv, tmp_path,
                                                                             monkeypatch):
    from oc_mod.app import commands
    from oc_mod.app.cli import main
    from oc_mod.app.report import MARKER

    monkeypatch.setattr(commands, "render_documents", _two_documents)
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "keep.txt").write_text("notes")
    assert main([*argv, str(mine), "--force"]) == 0
    assert (mine / "keep.txt").read_text() == "notes" and not (mine / MARKER).exists()
    assert main([*argv, str(mine)]) == 2  # still the user's: refused without --force
    assert main([*argv, str(mine), "--force"]) == 0
    assert (mine / "keep.txt").read_text() == "notes"


@pytest.mark.parametrize("argv", _WRITERS[:2], ids=lambda a: a[0])
def test_a_file_added_to_oc_mods_folder_survives_a_rewrite(argv, tmp_path):
    # (derive owns a folder by its documents' header and refuses any other file: tested
    # above and in test_derive_refuses_a_users_folder)
    from oc_mod.app.cli import main
    from oc_mod.app.report import MARKER

    out = tmp_path / "out"
    assert main([*argv, str(out)]) == 0
    assert (out / MARKER).exists()
    mode = (out / MARKER).stat().st_mode & 0o777
    (out / "my_notes.txt").write_text("mine")
    assert main([*argv, str(out)]) == 0
    assert (out / "my_notes.txt").read_text() == "mine"
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no leftovers
    assert mode == 0o666 & ~_umask() and (out.stat().st_mode & 0o777) == 0o777 & ~_umask()


def _umask():
    import os

    mask = os.umask(0)
    os.umask(mask)
    return mask


# --- issue 23, item 2: SIGTERM as SIGINT; no compiler, worker or build folder left -------

def _sigint_default() -> None:
    # a child of a shell's background job inherits SIGINT ignored, and Python then installs
    # no KeyboardInterrupt handler: the signal tests would test the shell, not oc_mod
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def _descendants_running(marker: str) -> list[str]:
    out = subprocess.run(["ps", "-ww", "-eo", "pid,args"], capture_output=True, text=True).stdout
    return [ln for ln in out.splitlines() if marker in ln and "ps -eo" not in ln]


@pytest.mark.parametrize(("sig", "status", "word"), [(signal.SIGTERM, 143, "terminated"),
                                                     (signal.SIGINT, 130, "interrupted")])
@pytest.mark.parametrize("workers", ["1", "2"])
def test_a_signal_during_a_compile_leaves_nothing_running_or_written(tmp_path, sig, status,
                                                                    word, workers):
    # a "compiler" that takes a minute, so that the signal arrives while it runs
    cc = tmp_path / f"slowcc-{sig.name}-{workers}"
    cc.write_text("#!/bin/sh\nsleep 60\n")
    cc.chmod(0o755)
    cache = tmp_path / "cache"
    env = {**os.environ, "CC": str(cc), "OC_MOD_CACHE": str(cache)}
    proc = subprocess.Popen([sys.executable, "-m", "oc_mod", "tdm", "--loop", "scalar",
                             "--gamma", "100", "--nu", "0.3,0.5", "--workers", workers,
                             "--out", str(tmp_path / "t")], env=env,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=_sigint_default)
    deadline = time.monotonic() + 60
    while not _descendants_running(str(cc)) and time.monotonic() < deadline \
            and proc.poll() is None:
        time.sleep(0.1)
    assert _descendants_running(str(cc)), proc.poll() is None or proc.communicate()
    proc.send_signal(sig)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == status, err
    assert err.strip().splitlines()[-1] == f"oc-mod tdm: {word}" + (
        " (SIGTERM)" if sig == signal.SIGTERM else "")
    assert "Traceback" not in err
    deadline = time.monotonic() + 5  # the workers stop their compilers as they go
    while _descendants_running(str(cc)) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not _descendants_running(str(cc))
    assert not list(cache.glob("build-*")) and not list(tmp_path.glob("t.*"))


def test_sigterm_during_reproduce_keeps_the_previous_report_and_leaves_nothing(tmp_path):
    from oc_mod.app.report import write_marker

    rep = tmp_path / "rep"
    rep.mkdir()
    (rep / "README.md").write_text("the previous report")
    write_marker(rep, ["README.md"])
    env = {**os.environ, "OC_MOD_CACHE": str(tmp_path / "cache")}  # cold: compiles running
    proc = subprocess.Popen([sys.executable, "-m", "oc_mod", "reproduce", "--out", str(rep)],
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(8.0)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=30)
    assert proc.returncode == 143, err
    assert err.strip().splitlines()[-1] == "oc-mod reproduce: terminated (SIGTERM)"
    assert (rep / "README.md").read_text() == "the previous report"
    # no .partial (the cache is there if a compile had begun by the signal)
    assert sorted(p.name for p in tmp_path.iterdir() if p.name != "cache") == ["rep"]
    deadline = time.monotonic() + 5
    while _descendants_running(str(tmp_path / "cache")) and time.monotonic() < deadline:
        time.sleep(0.1)
    assert not _descendants_running(str(tmp_path / "cache"))  # no compiler left
    assert not list((tmp_path / "cache").glob("build-*"))


# --- issue 23, item 3: a command's outputs appear together or not at all -------------------

def test_a_full_disk_while_plotting_leaves_no_table(tmp_path, monkeypatch, capsys):
    import errno

    import matplotlib.figure

    from oc_mod.app.cli import main

    def full(self, *a, **k):
        raise OSError(errno.ENOSPC, "No space left on device", str(a[0]))

    monkeypatch.setattr(matplotlib.figure.Figure, "savefig", full)
    stem = tmp_path / "t"
    assert main(["tdm", "--loop", "scalar", "--gamma", "100", "--nu", "0.3", "--resolution",
                 "0.05", "--out", str(stem), "--plot", str(tmp_path / "t.png")]) == 3
    assert "No space left on device" in capsys.readouterr().err
    assert not list(tmp_path.iterdir())  # no t.csv, t.json, t.png, nor a partial one


def test_ctrl_c_between_a_tables_two_files_leaves_neither(tmp_path, monkeypatch):
    import oc_mod.jsonout
    from oc_mod.app.cli import main

    real = oc_mod.jsonout.dumps

    def interrupted(obj, **kw):
        if kw.get("indent") == 2 and isinstance(obj, list):
            raise KeyboardInterrupt
        return real(obj, **kw)

    monkeypatch.setattr(oc_mod.jsonout, "dumps", interrupted)
    assert main(["campaign", "--loop", "scalar", "--gamma", "10,20", "--nu", "0.1", "--delay",
                 "0", "--tf", "1", "--out", str(tmp_path / "c")]) == 130
    assert not list(tmp_path.iterdir())


def test_a_grid_product_beyond_the_cap_is_refused_before_it_is_built():
    # 1000 x 1000 x 101 = 1.01e8 runs: oc_mod 0.3 built the grid (910 MB at 60 s)
    proc, _ = _cli("campaign", "--loop", "scalar", "--tf", "1", "--gamma", "1,2,...,1000",
                   "--nu", "0.001,0.002,...,1", "--delay", "0,0.001,...,0.1")
    assert proc.returncode == 2
    assert proc.stderr.strip().splitlines()[-1] == ("oc-mod campaign: error: grid: 1.01e+08 "
                                                    "runs, more than the 100000 one sweep "
                                                    "may have: split it")


# --- issue 23, item 5: silent wrong results and tracebacks, one line each ----------------

@pytest.mark.parametrize(("argv", "env", "line"), [
    (["simulate", "--loop", "scalar", "--tf", "1", "--out", ""], {},
     "oc-mod simulate: error: argument --out: is empty: give a value, or leave the option "
     "out for its default (see --help)"),
    (["simulate", "--loop", "scalar", "--tf", "1", "--out", "{tmp}/dd/"], {},
     "oc-mod simulate: error: out: '{tmp}/dd/' is not a file name: give one, e.g. run.npz"),
    (["tdm", "--linear", "--loop", "scalar", "--nu", "0.5", "--gamma", "5"], {},
     "oc-mod tdm: error: gamma: does not apply to --linear (the Gamma -> inf limit, exact)"),
    (["simulate", "--loop", "scalar", "--dt", "1e-320"], {},
     "oc-mod simulate: error: dt: tf = 20 s at dt = 9.99989e-321 s is inf steps: more than "
     "any run can hold; lengthen dt"),
    (["simulate", "--loop", "scalar", "--tf", "1e308"], {},
     "oc-mod simulate: error: tf: tf = 1e+308 s at dt = 0.001 s is inf steps: more than any "
     "run can hold; shorten tf"),
    (["simulate", "--loop", "scalar", "--tf", "1"], {"OC_MOD_MEMORY_BUDGET": "inf"},
     "oc-mod simulate: error: OC_MOD_MEMORY_BUDGET: must be a finite positive size (e.g. 8G), "
     "got 'inf'"),
    (["simulate", "--loop", "scalar", "--tf", "1"], {"OC_MOD_MEMORY_BUDGET": "1e400"},
     "oc-mod simulate: error: OC_MOD_MEMORY_BUDGET: must be a finite positive size (e.g. 8G), "
     "got '1e400'"),
], ids=["out-empty", "out-folder", "linear-gamma", "dt-tiny", "tf-huge", "budget-inf",
        "budget-1e400"])
def test_bad_input_is_one_line_and_nothing_written(tmp_path, argv, env, line):
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    proc, _ = _cli(*argv, env={**os.environ, **env}, timeout=60)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.strip().splitlines() == [line.replace("{tmp}", str(tmp_path))]
    assert not list(tmp_path.iterdir())


@pytest.mark.parametrize(("argv", "line"), [
    (["campaign", "--loop", "scalar", "--tf", "1", "--gamma", "1,2,...,inf"],
     "oc-mod campaign: error: gamma: a range's ends and step must be finite numbers, got "
     "'1,2,...,inf'"),
    (["campaign", "--loop", "scalar", "--tf", "1", "--gamma", "1,nan,...,5"],
     "oc-mod campaign: error: gamma: a range's ends and step must be finite numbers, got "
     "'1,nan,...,5'"),
    (["codegen", "--dt", "1e-320", "--out", "{tmp}/cg"],
     "oc-mod codegen: error: dt: 9.99989e-321 s is below 1e-9 s: not a sample period a "
     "controller runs at"),
], ids=["range-inf", "range-nan", "codegen-dt"])
def test_ranges_and_sample_periods_out_of_reason_are_one_line(tmp_path, argv, line):
    argv = [a.replace("{tmp}", str(tmp_path)) for a in argv]
    proc, _ = _cli(*argv, timeout=60)
    assert proc.returncode == 2, proc.stderr
    assert proc.stderr.strip().splitlines() == [line]
    assert not list(tmp_path.iterdir())
