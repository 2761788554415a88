"""The rest of the hostile run (issue 23): one line and exit 2 or 3 for every bad input, or
the right result; budgets that apply to every size; nothing the user owns changed."""

import errno
import json
import os
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

from oc_mod import AdaptiveLoop, simulate
from oc_mod.app.cli import main
from oc_mod.limits import check_symbolic_size
from oc_mod.outputs import atomic_write_bytes


def _run(capsys, *args):
    try:
        status = main(list(args))
    except SystemExit as exc:  # argparse's own errors
        status = exc.code
    out, err = capsys.readouterr()
    return status, out, err.strip().splitlines()


def _one_line(err, status, expected=2):
    assert status == expected, err
    assert len(err) == 1 and "Traceback" not in err[0], err
    return err[0]


@pytest.mark.parametrize("args", [["--am", "-2e0"], ["--am", "-.5"], ["--theta-star", "-1e-1"],
                                  ["--x0", "-1"]])
def test_negative_values_need_no_equals_sign(capsys, args):
    status, _, err = _run(capsys, "simulate", "--loop", "scalar", "--tf", "0.5", *args)
    assert status == 0, err


def test_a_negative_list_is_a_value(capsys):
    status, _, err = _run(capsys, "simulate", "--loop", "two-state", "--tf", "0.5",
                          "--x0", "-1,0.5")
    assert status == 0, err


def test_a_huge_bad_value_is_not_echoed_whole(capsys):
    status, _, err = _run(capsys, "simulate", "--loop", "scalar", "--gamma", "9" * 100_000 + "x")
    line = _one_line(err, status)
    assert len(line) < 300 and "100001 characters" in line


def test_a_device_is_not_an_output_file(capsys):
    status, _, err = _run(capsys, "simulate", "--loop", "scalar", "--tf", "0.5", "--out",
                          "/dev/full")
    assert "not a regular file" in _one_line(err, status)
    assert not Path("/dev/full.npz").exists()


def test_a_missing_folder_is_made_as_for_every_other_output(capsys, tmp_path):
    # it failed after the run, naming a temporary file; check_writable allows the path, and
    # the write now makes the folders as the other outputs do
    status, _, err = _run(capsys, "simulate", "--loop", "scalar", "--tf", "0.5", "--out",
                          str(tmp_path / "nodir" / "sub" / "x"))
    assert status == 0, err
    assert [p.name for p in (tmp_path / "nodir" / "sub").iterdir()] == ["x.npz"]


def test_an_output_under_a_file_is_refused_before_the_run(capsys, tmp_path):
    (tmp_path / "afile").write_text("mine")
    t0 = time.perf_counter()
    status, _, err = _run(capsys, "simulate", "--loop", "scalar", "--tf", "0.5", "--out",
                          str(tmp_path / "afile" / "x"))
    line = _one_line(err, status, 3)
    assert "is not a folder" in line and ".partial" not in line
    assert time.perf_counter() - t0 < 5 and (tmp_path / "afile").read_text() == "mine"


def test_a_write_that_fails_names_the_file_not_its_temporary(tmp_path, monkeypatch):
    target = tmp_path / "run.npz"

    class Full:
        def __init__(self, fd, mode):
            os.close(fd)

        def __enter__(self):
            return self

        def __exit__(self, *exc):
            return False

        def write(self, data):
            raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(os, "fdopen", Full)
    with pytest.raises(OSError) as info:
        atomic_write_bytes(target, b"x" * 10)
    assert info.value.filename == str(target) and info.value.errno == errno.ENOSPC
    monkeypatch.undo()
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("args, says", [
    (["--a", "1e308"], "A: has an entry of magnitude 1e+308"),
    (["--x0=nan"], "x0: must be finite, got [nan]"),
])
def test_messages_say_what_is_wrong(capsys, args, says):
    status, _, err = _run(capsys, "simulate", "--loop", "scalar", "--tf", "0.5", *args)
    assert says in _one_line(err, status)


def test_a_wrong_length_theta_star_is_named_with_its_shape():
    with pytest.raises(Exception, match=r"theta_star: must have 2 entries \(2 basis functions "
                                        r"x 1 inputs"):
        AdaptiveLoop.matched([[0, 1], [0, 0]], [[0], [1]], [[0, 1], [-1, -1.4]], [[0], [1]],
                             basis=lambda x: [x[0], x[1]], theta_star=[1.0, 2.0, 3.0])


def test_a_margin_too_large_for_memory_names_only_the_step(capsys):
    status, _, err = _run(capsys, "tdm", "--loop", "scalar", "--law", "mrac", "--gamma", "100",
                          "--dt", "1e-7", "--json")
    line = _one_line(err, status)
    assert line.endswith("lengthen dt") and "shorten tf" not in line


def test_a_large_system_is_refused_before_its_derivation(capsys, tmp_path):
    n = 200
    f = tmp_path / "big.json"
    f.write_text(json.dumps({"Am": (-np.eye(n)).tolist(), "B": np.ones((n, 1)).tolist()}))
    t0 = time.perf_counter()
    status, _, err = _run(capsys, "analyze", "--system", str(f))
    assert "has 200 states" in _one_line(err, status) and "at most" in err[0]
    assert time.perf_counter() - t0 < 10
    check_symbolic_size(12)  # the sizes the toolkit runs pass


@pytest.mark.parametrize("content, says", [
    ("[" * 100_000 + "]" * 100_000, "nests deeper"),
    ('{"Am": [[-' + "9" * 5001 + ']], "B": [[1]]}', "holds a number Python will not read"),
    ('{"Am": [[-1]], "B": [[1', "is not valid JSON"),
])
def test_system_files_of_every_shape_give_one_line(capsys, tmp_path, content, says):
    f = tmp_path / "s.json"
    f.write_text(content)
    status, _, err = _run(capsys, "analyze", "--system", str(f))
    assert says in _one_line(err, status)


def test_an_endless_system_file_is_read_only_up_to_its_cap(capsys):
    t0 = time.perf_counter()
    status, _, err = _run(capsys, "analyze", "--system", "/dev/zero")
    assert "longer than 16 MiB" in _one_line(err, status) and time.perf_counter() - t0 < 10


def test_a_basis_too_large_to_build_is_refused_first(tmp_path):
    f = tmp_path / "wide.py"
    f.write_text("import casadi as ca\nfrom oc_mod import AdaptiveLoop\n"
                 "loop = AdaptiveLoop.matched([[1.0]], [[1.0]], [[-1.0]], [[1.0]], basis=lambda "
                 "x: [ca.tanh((k + 1) * 1e-3 * x[0]) for k in range(2000)], tf=1.0, dt=0.01)\n")
    t0 = time.perf_counter()
    proc = subprocess.run([sys.executable, "-m", "oc_mod", "simulate", "--loop", f"{f}:loop"],
                          capture_output=True, text=True, timeout=120,
                          env={**os.environ, "OC_MOD_MEMORY_BUDGET": "1K"})
    assert proc.returncode == 2 and "basis: has 2000 functions" in proc.stderr
    assert time.perf_counter() - t0 < 30  # 116 s and 3.4 GB before the check came first


@pytest.mark.parametrize("body, env, says", [
    ("while True:\n    pass\n", {"OC_MOD_LOOP_TIMEOUT": "1.5"},
     "did not finish loading within 1.5 s"),
    ("import sys\nsys.exit(0)\n", {}, "called sys.exit(0) while loading"),
    ("loop = None\n", {"OC_MOD_LOOP_TIMEOUT": "inf"},
     "OC_MOD_LOOP_TIMEOUT: must be a number of seconds in (0, 86400]"),
    ("loop = None\n", {"OC_MOD_LOOP_TIMEOUT": "1e300"}, "must be a number of seconds"),
    ("import os\nos._exit(0)\n", {}, "ended the process while loading (exit status 0"),
    ("class Boom(BaseException):\n    pass\nraise Boom('no')\n", {}, "failed to run (Boom: no)"),
    ("raise KeyboardInterrupt\n", {}, "failed to run (KeyboardInterrupt"),
    # a file that ignores SIGALRM escaped the old in-process limit (killed by hand at 25 s)
    ("import signal, time\nsignal.signal(signal.SIGALRM, signal.SIG_IGN)\ntime.sleep(60)\n",
     {"OC_MOD_LOOP_TIMEOUT": "2"}, "did not finish loading within 2 s"),
])
def test_a_loop_file_that_hangs_or_exits_gives_one_line(tmp_path, body, env, says):
    f = tmp_path / "mine.py"
    f.write_text(body)
    proc = subprocess.run([sys.executable, "-m", "oc_mod", "simulate", "--loop", f"{f}:loop",
                           "--tf", "1"], capture_output=True, text=True, timeout=60,
                          env={**os.environ, **env})
    lines = proc.stderr.strip().splitlines()
    assert proc.returncode == 2 and len(lines) == 1 and says in lines[0], proc.stderr


def test_theorems_take_the_workers_asked_for(monkeypatch):
    from oc_mod.analysis import theorems

    seen = {}

    class StopError(Exception):
        pass

    def fake_sweep(fn, tasks, **kw):
        seen.update(kw)
        raise StopError

    monkeypatch.setattr(theorems, "run_sweep", fake_sweep)
    with pytest.raises(StopError):
        theorems.theorem_grid(["scalar_linear"], (10.0,), (0.5,), workers=6, progress=False)
    assert seen["workers"] == 6


def test_an_output_link_stays_a_link(capsys, tmp_path):
    real = tmp_path / "r1"
    status, _, err = _run(capsys, "simulate", "--loop", "scalar", "--tf", "0.5", "--plot",
                          str(real))
    assert status == 0, err
    link = tmp_path / "latest"
    link.symlink_to(real)
    status, _, err = _run(capsys, "simulate", "--loop", "scalar", "--tf", "0.5", "--plot",
                          str(link))
    assert status == 0, err
    assert link.is_symlink() and link.resolve() == real and any(real.iterdir())
    assert sorted(p.name for p in tmp_path.iterdir()) == ["latest", "r1"]


def test_no_progress_bar_when_stderr_is_not_a_terminal(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "oc_mod", "tdm", "--loop", "scalar", "--law",
                           "ocm", "--gamma", "100", "--nu", "0.5", "--workers", "1"],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert "it/s" not in proc.stderr and "\r" not in proc.stderr


def test_simulate_still_runs_a_plain_loop():
    # the checks above leave a small loop's run alone
    res = simulate(AdaptiveLoop.matched([[1.0]], [[1.0]], [[-1.0]], [[1.0]],
                                        basis=lambda x: [x[0]], tf=1.0, dt=0.01), None)
    assert res.stable


def test_ctrl_c_while_the_command_line_loads_is_one_line(capsys, monkeypatch):
    import builtins

    from oc_mod.app import entry

    real = builtins.__import__

    def interrupted(name, *args, **kwargs):
        if name == "oc_mod.app.cli":  # as if Ctrl-C came while CasADi loads under it
            raise KeyboardInterrupt
        return real(name, *args, **kwargs)

    monkeypatch.setattr(builtins, "__import__", interrupted)
    assert entry.main() == 130
    assert capsys.readouterr().err.strip().splitlines() == ["oc-mod: interrupted"]


# ------------------------------------------------ values mean what they say (issue 34, item 7)
@pytest.mark.parametrize("args, says", [
    (["campaign", "--gamma", ""], "argument --gamma: is empty"),
    (["campaign", "--nu", ""], "argument --nu: is empty"),
    (["campaign", "--out", ""], "argument --out: is empty"),
    (["campaign", "--gamma", "1,,2"], "has an empty item in '1,,2'"),
    (["tdm", "--loop", "scalar", "--resolution", "1e-300"], "resolution: 1e-300 s is below"),
])
def test_an_empty_or_meaningless_value_is_refused(capsys, args, says):
    status, _, err = _run(capsys, *args)
    assert says in _one_line(err, status)


@pytest.mark.parametrize("command", ["campaign", "tdm", "theorems"])
def test_a_folder_given_as_a_table_stem_is_refused(capsys, tmp_path, command):
    folder = tmp_path / "d"
    folder.mkdir()
    for out in (str(folder) + "/", str(folder)):
        status, _, err = _run(capsys, command, "--loop", "scalar", "--out", out)
        assert "is a folder; --out takes a file stem" in _one_line(err, status)
    assert not list(tmp_path.rglob("*.csv")) and not list(folder.iterdir())


def test_a_duplicate_key_in_a_system_file_is_refused(capsys, tmp_path):
    path = tmp_path / "dup.json"
    path.write_text('{"Am": [[-1]], "B": [[1]], "Q": [[1]], "Am": [[-2]]}')
    status, _, err = _run(capsys, "analyze", "--system", str(path))
    assert "gives 'Am' twice" in _one_line(err, status)


@pytest.mark.parametrize("redirect", [">&-", "> /dev/full"])
def test_a_result_that_cannot_be_written_is_exit_3(redirect):
    proc = subprocess.run(f"{sys.executable} -m oc_mod simulate --loop scalar --tf 0.5 --json "
                          f"{redirect}", shell=True, capture_output=True, text=True)
    assert proc.returncode == 3, proc.stderr
    assert "standard output" in proc.stderr and "Traceback" not in proc.stderr


def test_a_loop_file_cannot_move_the_output_nor_spoil_the_json(tmp_path):
    # a file that changes directory and prints, as loop files often do
    f = tmp_path / "lf" / "mine.py"
    f.parent.mkdir()
    f.write_text("import os\nimport oc_mod\nprint('loading my loop')\nos.chdir('/')\n"
                 "loop = oc_mod.scalar_loop().replace(tf=0.5)\n")
    proc = subprocess.run([sys.executable, "-m", "oc_mod", "simulate", "--loop", f"{f}:loop",
                           "--json", "--out", "r.npz"], capture_output=True, text=True,
                          timeout=120, cwd=tmp_path)
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)[0]["tf"] == 0.5  # stdout is the JSON alone
    assert "loading my loop" in proc.stderr
    assert (tmp_path / "r.npz").is_file()  # where the user asked, not in /


def test_a_system_that_fits_in_memory_but_not_in_time_is_refused_first(capsys, tmp_path):
    # 19 states passed the memory budget (8.8 GiB estimated) and ran past 120 s
    n = 19
    am = (-np.eye(n)).tolist()
    path = tmp_path / "s.json"
    path.write_text(json.dumps({"Am": am, "B": np.eye(n)[:, :1].tolist(),
                                "Q": np.eye(n).tolist()}))
    t0 = time.time()
    status, _, err = _run(capsys, "analyze", "--system", str(path))
    line = _one_line(err, status)
    assert "OC_MOD_TIME_BUDGET" in line and "at most 18 states fit" in line, line
    assert time.time() - t0 < 10  # refused before the derivation


def test_messages_of_the_hostile_run(capsys, tmp_path):
    lp = tmp_path / "lp"
    os.symlink(lp, lp)  # a link to itself
    status, _, err = _run(capsys, "simulate", "--loop", "scalar", "--tf", "0.5", "--plot",
                          str(lp))
    assert "is a link that leads nowhere" in _one_line(err, status)
    status, _, err = _run(capsys, "simulate", "--loop", "x" * 100000)
    assert len(_one_line(err, status)) < 400  # not echoed whole
    status, _, err = _run(capsys, "tdm", "--loop", "scalar", "--plot", "/dev/full")
    line = _one_line(err, status)
    assert "not a regular file" in line and "--force" not in line
    fmu = tmp_path / "g.fmu"
    fmu.mkdir()
    status, _, err = _run(capsys, "fmu", "--loop", "scalar", "--out", str(fmu), "--force")
    assert "is a folder" in _one_line(err, status)
    status, _, err = _run(capsys, "simulate", "--loop", "scalar", "--out", "/proc/r.npz")
    assert "/proc does not take a new file" in _one_line(err, status, 3)


@pytest.mark.parametrize("args, env, says", [
    (["--scheduler", "not a url"], {}, "scheduler: 'not a url' is not a scheduler address"),
    (["--scheduler", "tcp://"], {}, "scheduler: 'tcp://' is not a scheduler address"),
    ([], {"DASK_SCHEDULER_ADDRESS": "::::"}, "$DASK_SCHEDULER_ADDRESS: '::::' is not a"),
])
def test_a_scheduler_that_is_no_address_is_one_line(capsys, monkeypatch, args, env, says):
    for k, v in env.items():
        monkeypatch.setenv(k, v)
    status, _, err = _run(capsys, "campaign", "--loop", "scalar", "--tf", "0.5", *args)
    assert says in _one_line(err, status)


def test_a_plant_too_small_for_double_precision_is_named(capsys):
    status, _, err = _run(capsys, "simulate", "--loop", "scalar", "--b=1e-300")
    assert _one_line(err, status).startswith("oc-mod simulate: error: B: the fast-adaptation")


def test_sigterm_while_the_imports_run_says_so():
    import signal

    proc = subprocess.Popen([sys.executable, "-m", "oc_mod", "simulate", "--loop", "gtm"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    time.sleep(0.4)  # inside the imports (casadi, numpy: about a second here)
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 143
    assert err.strip().splitlines()[-1] in ("oc-mod: terminated (SIGTERM)",
                                            "oc-mod simulate: terminated (SIGTERM)"), err
