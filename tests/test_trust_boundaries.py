"""Output folders: oc-mod deletes only what its marker proves it wrote, inside the folder,
one level down by the same rule; a marker that says otherwise is refused, nothing deleted."""

import json
import os
from pathlib import Path

import pytest

import oc_mod
from oc_mod import OcModInputError
from oc_mod.app.cli import main
from oc_mod.app.report import MARKER, output_folder


def _write(folder: Path, files: dict[str, str]) -> None:
    for name, text in files.items():
        (folder / name).parent.mkdir(parents=True, exist_ok=True)
        (folder / name).write_text(text)


def _run(out: Path, files: dict[str, str], **kw) -> None:
    with output_folder(out, **kw) as tmp:
        _write(tmp, files)


@pytest.mark.parametrize("entry", ["..", ".", "/tmp", "../victim", "sub/../..", ""])
def test_a_marker_naming_anything_but_its_own_children_is_refused(tmp_path, entry):
    victim = tmp_path / "victim"
    _write(victim, {"precious.txt": "mine"})
    out = tmp_path / "cmp"
    _run(out, {"a.png": "1"})
    _write(out, {"mine.md": "user"})
    marker = json.loads((out / MARKER).read_text())
    marker["entries"].append(entry)
    (out / MARKER).write_text(json.dumps(marker))
    with pytest.raises(OcModInputError, match=r"^out: .* lists .* not a plain name") as err:
        _run(out, {"b.png": "2"})
    assert "\n" not in str(err.value)
    # nothing deleted: the victim, the user's file, oc-mod's old file; no partial folder
    assert (victim / "precious.txt").read_text() == "mine"
    assert (out / "mine.md").exists() and (out / "a.png").exists()
    assert not (out / "b.png").exists()
    assert not list(tmp_path.glob(".cmp.partial-*"))


def test_a_symlinked_entry_is_never_followed_nor_deleted(tmp_path):
    user = tmp_path / "user_data"
    _write(user, {"keep.txt": "mine"})
    out = tmp_path / "rep"
    _run(out, {"a.png": "1", "old": "x"})
    (out / "old").unlink()
    os.symlink(user, out / "old")  # where oc-mod once wrote "old", a link to a user folder
    _run(out, {"a.png": "2"})  # "old" is stale: oc-mod does not write it any more
    assert (user / "keep.txt").read_text() == "mine"
    assert (out / "old").is_symlink()
    assert (out / "a.png").read_text() == "2"


def test_user_files_one_level_down_stay(tmp_path):
    out = tmp_path / "rep"
    _run(out, {"compare/fig.png": "1", "compare/old.csv": "x", "README.md": "r1"})
    _write(out, {"compare/my_notes.md": "mine"})
    _run(out, {"compare/fig.png": "2", "README.md": "r2"})
    assert (out / "compare" / "my_notes.md").read_text() == "mine"  # was deleted
    assert (out / "compare" / "fig.png").read_text() == "2"
    assert not (out / "compare" / "old.csv").exists()  # oc-mod's own, no longer written
    assert (out / "README.md").read_text() == "r2"
    # without a user's file the folder is oc-mod's alone again and is replaced whole
    (out / "compare" / "my_notes.md").unlink()
    _run(out, {"compare/fig.png": "3"})
    assert sorted(p.name for p in out.iterdir()) == [MARKER, "compare"]


def test_a_user_folder_named_like_an_output_is_refused_not_deleted(tmp_path, capsys):
    plots = tmp_path / "p"
    (plots / "input_u1.png").mkdir(parents=True)
    (plots / "input_u1.png" / "keep").write_text("mine")
    (plots / "other.txt").write_text("mine too")
    code = main(["simulate", "--loop", "scalar", "--tf", "1", "--plot", str(plots), "--force"])
    err = capsys.readouterr().err
    assert code == 2 and "is a folder where oc-mod writes a file" in err
    assert len(err.strip().splitlines()) == 1
    assert (plots / "input_u1.png" / "keep").read_text() == "mine"
    assert not list(tmp_path.glob(".p.partial-*"))


# ------------------------------------------------------------------ the compile cache
def test_a_cache_others_can_write_is_not_used(tmp_path, monkeypatch):
    from oc_mod.sim.backends import compiled as cc

    shared = tmp_path / "shared"
    shared.mkdir()
    os.chmod(shared, 0o777)  # anyone could plant a library here, and it would be loaded
    monkeypatch.setenv("OC_MOD_CACHE", str(shared))
    monkeypatch.setattr(cc, "_FALLBACK", None)
    with pytest.warns(RuntimeWarning, match="can be written by others") as rec:
        first, second = cc.cache_dir(), cc.cache_dir()
    assert first == second != shared and len(rec) == 1
    st = first.stat()
    assert st.st_uid == os.getuid() and not st.st_mode & 0o022
    # a folder of the user's, mode 700, is used as given
    own = tmp_path / "own"
    own.mkdir(mode=0o700)
    monkeypatch.setenv("OC_MOD_CACHE", str(own))
    assert cc.cache_dir() == own


@pytest.mark.skipif(__import__("shutil").which("gcc") is None, reason="gcc not installed")
@pytest.mark.parametrize("damage", ["link_to_dev_zero", "record_is_a_folder"])
def test_a_library_or_record_that_is_not_a_regular_file_is_replaced(damage, tmp_path):
    # a link to /dev/zero was read whole (a MemoryError after 23 s); a record path that is a
    # folder made every compiled run fail naming a deleted build-*/... file
    from test_codegen import _probe

    env = {**os.environ, "OC_MOD_CACHE": str(tmp_path)}
    clean, _first, lib = _probe(env)
    lib = Path(lib)
    record = lib.with_name(lib.name + ".sha256")
    if damage == "link_to_dev_zero":
        lib.unlink()
        os.symlink("/dev/zero", lib)
    else:
        record.unlink()
        record.mkdir()
        (record / "x").write_text("y")
    values, status, _ = _probe(env)
    built, warned, message = status.split("|", 2)
    assert (built, warned) == ("1", "1") and "rebuilding it" in message
    assert values == clean
    assert lib.is_file() and not lib.is_symlink() and record.is_file()
    assert _probe(env)[1] == "0|0|"  # served again, verified


# ------------------------------------------------------------------ signals
_FINALIZER_PROBE = r"""
import os, signal, time, weakref
from oc_mod.errors import Terminated, raise_on_sigterm
raise_on_sigterm()
class Obj:
    pass
def callback(ref):  # the signal lands while the garbage collector's callback runs
    os.kill(os.getpid(), signal.SIGTERM)
    for _ in range(200000):
        pass
try:
    o = Obj()
    r = weakref.ref(o, callback)
    del o
    t0 = time.time()
    while time.time() - t0 < 5:
        pass
    print("went on")
except Terminated:
    print("terminated")
"""


def test_a_sigterm_that_lands_in_a_finalizer_is_not_lost():
    # its exception was 'ignored' there and the command went on (a reproduce that never
    # ended after SIGTERM, seen in CI)
    import subprocess
    import sys

    proc = subprocess.run([sys.executable, "-c", _FINALIZER_PROBE], capture_output=True,
                          text=True, timeout=60)
    assert proc.stdout.strip() == "terminated", proc.stdout + proc.stderr


def _descendants(pid: int) -> set[int]:
    """Every process whose chain of parents leads to ``pid`` (from /proc)."""
    parent = {}
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                stat = Path(f"/proc/{d}/stat").read_text()
                parent[int(d)] = int(stat.rsplit(")", 1)[1].split()[1])
            except (OSError, ValueError, IndexError):
                pass
    out, frontier = set(), {pid}
    while frontier:
        frontier = {p for p, pp in parent.items() if pp in frontier} - out
        out |= frontier
    return out


def _alive(pids: set[int]) -> set[int]:
    alive = set()
    for p in pids:
        try:
            state = Path(f"/proc/{p}/stat").read_text().rsplit(")", 1)[1].split()[0]
        except OSError:
            continue
        if state != "Z":
            alive.add(p)
    return alive


@pytest.mark.skipif(__import__("shutil").which("gcc") is None, reason="gcc not installed")
@pytest.mark.parametrize("sig", ["SIGTERM", "SIGKILL"])
def test_no_compiler_outlives_the_command_nor_leaves_its_objects(tmp_path, sig):
    # a cold compile of the GTM step library (seconds of cc1), then the signal
    import signal
    import subprocess
    import sys
    import time

    tmpdir = tmp_path / "tmp"
    tmpdir.mkdir()
    env = {**os.environ, "OC_MOD_CACHE": str(tmp_path / "cache"), "TMPDIR": str(tmpdir)}
    proc = subprocess.Popen([sys.executable, "-m", "oc_mod", "simulate", "--backend",
                             "compiled", "--tf", "1"], env=env, stdout=subprocess.DEVNULL,
                            stderr=subprocess.DEVNULL)
    seen: set[int] = set()
    t0 = time.time()
    while time.time() - t0 < 60:  # wait until the compiler's own children run
        seen |= _descendants(proc.pid)
        names = {Path(f"/proc/{p}/comm").read_text().strip() for p in _alive(seen)
                 if Path(f"/proc/{p}/comm").exists()}
        if names & {"cc1", "cc1plus", "as", "clang"}:
            break
        time.sleep(0.05)
    else:
        pytest.fail("no compiler was seen running")
    time.sleep(0.3)
    seen |= _descendants(proc.pid)
    proc.send_signal(getattr(signal, sig))
    proc.wait(timeout=30)
    time.sleep(2.5)  # a keeper notices its parent's death within 0.2 s
    assert not _alive(seen), {p: Path(f"/proc/{p}/cmdline").read_bytes()[:80]
                              for p in _alive(seen)}
    assert not list(tmpdir.iterdir())  # the compiler's temporaries went with its folder
    assert not list((tmp_path / "cache").glob("build-*"))


_POOL_PROBE = r"""
import sys, time
from concurrent.futures import ProcessPoolExecutor
from oc_mod.analysis.sweep import worker_init
ex = ProcessPoolExecutor(max_workers=1, initializer=worker_init)
fut = ex.submit(time.sleep, 60)
time.sleep(1.0)
print("ready", flush=True)
time.sleep(60)
"""


def test_a_helper_ends_itself_when_its_command_is_killed():
    # SIGKILL of reproduce left its derivation worker and prewarm process running
    import signal
    import subprocess
    import sys
    import time

    proc = subprocess.Popen([sys.executable, "-c", _POOL_PROBE], stdout=subprocess.PIPE,
                            text=True)
    assert proc.stdout.readline().strip() == "ready"
    helpers = _alive(_descendants(proc.pid))
    assert helpers
    proc.send_signal(signal.SIGKILL)
    proc.wait(timeout=10)
    t0 = time.time()
    while _alive(helpers) and time.time() - t0 < 5:
        time.sleep(0.1)
    assert not _alive(helpers) and time.time() - t0 < 3


def test_two_commands_writing_one_folder_swap_in_turn(tmp_path):
    # two concurrent 'codegen --out cg' both said 'wrote' while one of the folders survived
    import subprocess
    import sys

    for force in ([], ["--force"]):  # into a new folder, then over it
        procs = [subprocess.Popen([sys.executable, "-m", "oc_mod", "codegen", "--loop",
                                   "scalar", "--out", "cg", *force], cwd=tmp_path,
                                  stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
                 for _ in range(2)]
        outs = [p.communicate(timeout=120) for p in procs]
        assert all(p.returncode == 0 for p in procs), outs
        assert all(o.startswith("wrote 7 files") for o, _ in outs), outs
        names = sorted(p.name for p in (tmp_path / "cg").iterdir())
        assert len(names) == 7  # the 7 files, whole
        assert not [p for p in tmp_path.iterdir() if p.name.startswith(".cg.")]


def test_a_folder_left_by_a_killed_command_is_removed_by_the_next(tmp_path):
    out = tmp_path / "rep"
    dead = tmp_path / ".rep.partial-999999999-abc"  # no such process
    dead.mkdir()
    (dead / "half.md").write_text("x")
    live = tmp_path / f".rep.partial-{os.getpid()}-xyz"  # a command still running
    live.mkdir()
    _run(out, {"a.png": "1"})
    assert not dead.exists() and live.exists()


def test_a_full_disk_names_the_file_asked_for(tmp_path, monkeypatch, capsys):
    import errno

    from oc_mod.outputs import staged_outputs

    def full(self, *a, **k):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(Path, "write_text", full)
    with pytest.raises(OSError) as err, staged_outputs() as stage:
        stage.write_text(tmp_path / "rows.csv", "a,b\n")
    assert err.value.filename == str(tmp_path / "rows.csv")
    assert not list(tmp_path.iterdir())  # nothing half-written left
    monkeypatch.undo()

    def full_inside(folder):
        raise OSError(errno.ENOSPC, "No space left on device", str(folder / "README.md"))

    with pytest.raises(OSError) as err, output_folder(tmp_path / "rep") as tmp:
        full_inside(tmp)
    assert err.value.filename == str(tmp_path / "rep" / "README.md")


def test_a_report_with_a_linked_entry_is_refused_whole(tmp_path):
    # rep/derivations replaced by a link to a user folder: the report was half replaced
    user = tmp_path / "mine"
    _write(user, {"keep.md": "mine"})
    out = tmp_path / "rep"
    _run(out, {"derivations/01.md": "old", "analysis.json": "old"})
    import shutil
    shutil.rmtree(out / "derivations")
    os.symlink(user, out / "derivations")
    with pytest.raises(OcModInputError, match="is a link where oc-mod writes a folder"):
        _run(out, {"derivations/01.md": "new", "analysis.json": "new"})
    assert (out / "analysis.json").read_text() == "old"  # nothing replaced
    assert sorted(p.name for p in user.iterdir()) == ["keep.md"]
    assert not list(tmp_path.glob(".rep.partial-*"))


def test_a_generated_controller_is_replaced_and_a_users_file_is_not(tmp_path):
    from oc_mod.codegen.embed import CONTROLLER_FILES

    out = tmp_path / "cg"
    files = oc_mod.write_controller(oc_mod.scalar_loop(), oc_mod.OCM(), out)
    assert sorted(f.name for f in files) == sorted(CONTROLLER_FILES)
    again = oc_mod.write_controller(oc_mod.scalar_loop(), oc_mod.MRAC(), out)  # no force
    assert "law mrac" in (out / "oc_mod_params.h").read_text() and len(again) == 7
    (out / "notes.txt").write_text("mine")
    with pytest.raises(oc_mod.OcModInputError, match="not an empty folder"):
        oc_mod.write_controller(oc_mod.scalar_loop(), oc_mod.OCM(), out)
    assert (out / "notes.txt").read_text() == "mine"
