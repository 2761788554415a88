"""Generated C: the embeddable controller and the compiled simulation."""

import os
import shutil
import subprocess
import sys
import tempfile
import warnings
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from oc_mod import MRAC, OCM, EpsMod, OcModInputError, SigmaMod, gtm_loop, simulate, simulate_batch
from oc_mod.app.cli import main
from oc_mod.codegen import write_controller
from oc_mod.laws import Projected
from oc_mod.loops.discrete import controller_step
from oc_mod.loops.functions import controller_function, controller_params
from oc_mod.models.gtm import Trim
from oc_mod.numerics import Numerics
from oc_mod.sim.backends import batch as cb
from oc_mod.sim.backends import compiled as cc
from oc_mod.sim.build import build_loop

GTM = gtm_loop()

needs_cc = pytest.mark.skipif(shutil.which("gcc") is None, reason="gcc not installed")
STRICT = "-std=c99 -O2 -Wall -Wextra -Werror -pedantic"


def _python_controller(loop, law, dt, sensors, p, weight_step="exact"):
    f = controller_step(loop, law, dt, weight_step=weight_step)
    xc = np.zeros(f.size1_in(0))
    xc[:loop.xm0.size] = loop.xm0
    ns = f.size1_in(1)
    outs = []
    for s in sensors:
        uc, uc_sat, xn = (np.asarray(v).ravel() for v in f(xc, s[:ns], s[ns:], p))
        outs.append(np.concatenate([uc, uc_sat]))
        xc = xn
    return np.array(outs), xc


@needs_cc
@pytest.mark.parametrize("law", [OCM(2580.0, 0.1), MRAC(60.0), EpsMod(800.0, 0.1), None,
                                 Projected(OCM(60.0, 0.1), bound=0.5),
                                 OCM(np.diag(np.linspace(1000.0, 3000.0, 35)), 0.1)],
                         ids=["ocm", "mrac", "eps1", "baseline", "ocm_proj", "ocm_matrix"])
def test_generated_controller_compiles_strictly_and_matches_python(tmp_path, law):
    out = tmp_path / "ctrl"
    ws = "coupled" if isinstance(law, Projected) else "exact"  # no closed form under Proj
    write_controller(GTM, law, out, numerics=Numerics(dt=0.005, weight_step=ws))
    r = subprocess.run(["make", "-C", str(out), "CC=gcc", f"CFLAGS={STRICT}"],
                       capture_output=True, text=True, check=False)
    assert r.returncode == 0, r.stdout + r.stderr
    rng = np.random.default_rng(4)
    n = 300
    t = 0.005 * np.arange(n)
    sensors = np.zeros((n, 15))
    sensors[:, :3] = 0.05 * np.sin(np.outer(t, [1.0, 1.7, 0.6])) + 0.005 * rng.normal(size=(n, 3))
    sensors[:, 3:9] = 0.02 * np.sin(np.outer(t, [0.3, 0.5, 0.4, 0.2, 0.1, 0.7]))
    sensors[:, 9:12] = 0.03 * np.cos(np.outer(t, [2.0, 1.0, 1.5]))
    sensors[:, 13] = np.radians(3.81) * np.sin(0.5 * t)
    text = "\n".join(" ".join(f"{v:.17g}" for v in row) for row in sensors)
    run = subprocess.run([str(out / "controller_demo"), str(n)], input=text, capture_output=True,
                         text=True, check=True)
    lines = run.stdout.strip().splitlines()
    got = np.array([[float(v) for v in line.split()] for line in lines[:-1]])
    xc_c = np.array([float(v) for v in lines[-1].split()])
    loop = gtm_loop()
    p = controller_params(loop, law)
    want, xc_py = _python_controller(loop, law, 0.005, sensors, p, ws)
    assert got.shape == want.shape == (n, 6)
    np.testing.assert_allclose(got, want, rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(xc_c, xc_py, rtol=1e-12, atol=1e-15)
    if law is not None:
        assert np.max(np.abs(xc_py[9:])) > 0  # the weights moved: the law was exercised
    if isinstance(law, Projected):  # each column of Theta within the bound, in C as well
        cols = np.reshape(xc_c[9:], (loop.m, loop.p), order="F")
        # (unprojected: 1.38; a fixed step overshoots by O(dt^2 |Theta_dot|^2 / bound))
        assert 0.5 * (1 - 1e-3) <= np.max(np.linalg.norm(cols, axis=0)) <= 0.5 * (1 + 1e-6)


def test_codegen_refuses_a_user_folder(tmp_path, capsys):
    (tmp_path / "notes.txt").write_text("mine")
    assert main(["codegen", "--out", str(tmp_path)]) == 2
    assert "--force" in capsys.readouterr().err
    assert main(["codegen", "--out", str(tmp_path), "--force"]) == 0
    assert (tmp_path / "notes.txt").read_text() == "mine"
    assert (tmp_path / "oc_mod_controller.h").exists()
    with pytest.raises(OcModInputError, match="law"):
        write_controller(GTM, "lms", tmp_path / "x")


@needs_cc
@pytest.mark.parametrize("law", [None, MRAC(60.0), SigmaMod(60.0, 0.1),
                                 EpsMod(800.0, 0.1), OCM(2580.0, 0.1)],
                         ids=["baseline", "mrac", "sigma", "eps1", "ocm"])
def test_compiled_simulation_matches_the_virtual_machine(law):
    vm = simulate(GTM, law, tf=10.0, delay=0.02)
    c = simulate(GTM, law, tf=10.0, delay=0.02, numerics=Numerics(backend="compiled"))
    assert c.meta["backend"] == "compiled"
    for name, v in vm.signals.items():
        scale = max(1.0, float(np.max(np.abs(v))))
        assert np.max(np.abs(c[name] - v)) <= 1e-12 * scale, name


@needs_cc
def test_cache_rebuilds_when_the_model_changes_and_not_otherwise():
    # any Function through the CasADi-codegen cache (the exported controller's path)
    f1 = controller_function(gtm_loop(), OCM())
    _, built = cc.compile_function(f1)
    _, again = cc.compile_function(f1)
    f1b = controller_function(gtm_loop(), OCM())  # same model, rebuilt Function
    _, same = cc.compile_function(f1b)
    changed = gtm_loop(trim=Trim(alpha_deg=6.0))
    f2 = controller_function(changed, OCM())
    _, rebuilt = cc.compile_function(f2)
    _, flags = cc.compile_function(f1, flags=(*cc.DEFAULT_FLAGS, "-O1"))
    assert built and not again and not same and rebuilt and flags
    paths = {cc.library_path(f.name(), (f.serialize(),), cc.find_compiler(), cc.DEFAULT_FLAGS)
             for f in (f1, f1b, f2)}
    assert len(paths) == 2

    # the lock-step batch libraries, through the same cache
    def fresh(loop, flags=cb.BATCH_FLAGS):
        # a bare Function keeps no loaded library: only the disk cache remains
        return cb.batch_stepper(build_loop(loop, OCM(), 0.005, 3).step, 4, flags=flags)

    first = fresh(gtm_loop())
    same_b = fresh(gtm_loop())
    changed_b = fresh(changed)
    flagged = fresh(gtm_loop(), (*cb.BATCH_FLAGS, "-O1"))
    assert not same_b.built and same_b.library == first.library
    assert changed_b.built and changed_b.library != first.library
    assert flagged.built and flagged.library not in (first.library, changed_b.library)


def test_missing_compiler_error_and_fallback(monkeypatch):
    monkeypatch.setenv("CC", "no-such-compiler-oc-mod")
    with pytest.raises(cc.CompilerNotFoundError, match="C compiler: none found"):
        cc.find_compiler()
    with pytest.raises(cc.CompilerNotFoundError):
        simulate(GTM, None, tf=1.0, numerics=Numerics(backend="compiled"))
    monkeypatch.setattr(cc, "_WARNED", False)
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        assert cc.resolve_backend("auto") == "vm"
        assert cc.resolve_backend("auto") == "vm"
        res = simulate(GTM, None, tf=1.0, numerics=Numerics(backend="auto"))
    assert res.meta["backend"] == "vm"
    msgs = [str(x.message) for x in w if issubclass(x.category, RuntimeWarning)]
    assert len(msgs) == 1 and "virtual machine" in msgs[0]
    from oc_mod.analysis.gain_limit import gain_limit

    assert gain_limit(GTM, OCM(), gamma_cap=4.0, criterion="oscillation").backend == "vm"
    # the lock-step batches: the same error, and the same single warning on fallback
    law = OCM(60.0, 0.1)
    with pytest.raises(cc.CompilerNotFoundError, match="C compiler: none found"):
        simulate_batch(GTM, [law], tf=1.0, numerics=Numerics(backend="compiled"))
    s = ca.SX.sym("s")
    with pytest.raises(cc.CompilerNotFoundError):
        cb.batch_stepper(ca.Function("toy", [s, ca.SX.sym("R"), ca.SX.sym("D")],
                                     [0.5 * s, s, s]), 4)
    monkeypatch.setattr(cc, "_WARNED", False)
    with warnings.catch_warnings(record=True) as w:
        warnings.simplefilter("always")
        res = simulate_batch(GTM, [law, None], tf=1.0)
    assert [r.meta["backend"] for r in res] == ["vm", "vm"]
    assert sum(issubclass(x.category, RuntimeWarning) for x in w) == 1


_DAMAGE_PROBE = """
import sys, warnings
import casadi as ca, numpy as np
from oc_mod.sim.backends import batch as cb
from oc_mod.sim.backends import compiled as cc
x = ca.SX.sym("x", 3)
f = ca.Function("damage_probe", [x], [ca.sin(x) * 1.5 + x[0] * x[2]])
with warnings.catch_warnings(record=True) as rec:
    warnings.simplefilter("always")
    fn, built = cc.compile_function(f)
lib = cc.library_path(f.name(), (f.serialize(),), cc.find_compiler(), cc.DEFAULT_FLAGS)
print(repr(np.asarray(fn(np.array([0.1, 0.2, 0.3]))).ravel().tolist()))
print(int(built), len(rec), rec[0].message if rec else "", sep="|")
print(lib)
"""


def _probe(env: dict) -> list[str]:
    proc = subprocess.run([sys.executable, "-c", _DAMAGE_PROBE], env=env, capture_output=True,
                          text=True, check=False)
    assert proc.returncode == 0, proc.stderr[-2000:]
    return proc.stdout.strip().splitlines()


@needs_cc
@pytest.mark.parametrize("damage", ["truncate", "tamper", "unrecorded", "swapped"])
def test_damaged_library_is_rebuilt_never_loaded(damage, tmp_path):
    """A truncated library (a bus error if loaded), one with one byte altered (it would
    load and could silently change results), one without its SHA-256 record, and another
    model's library put in its place together with that library's own record (the record
    checks integrity, not what it was built for) are each rebuilt by the next process with
    one warning, with results equal to a clean build. Each process loads the library once
    (dlopen keeps a loaded library by path)."""
    env = {**os.environ, "OC_MOD_CACHE": str(tmp_path)}
    clean, first, lib = _probe(env)
    assert first == "1|0|"
    lib = Path(lib)
    data = lib.read_bytes()
    if damage == "truncate":
        lib.write_bytes(data[: len(data) // 3])
    elif damage == "tamper":
        k = len(data) // 2
        lib.write_bytes(data[:k] + bytes([data[k] ^ 0x01]) + data[k + 1:])
    elif damage == "unrecorded":
        lib.with_name(lib.name + ".sha256").unlink()
    else:  # another Function's library and record, under this one's name
        other_env = {**env, "OC_MOD_CACHE": str(tmp_path / "other")}
        probe = _DAMAGE_PROBE.replace("ca.sin(x) * 1.5", "ca.cos(x) * 2.5")
        out = subprocess.run([sys.executable, "-c", probe], env=other_env,
                             capture_output=True, text=True, check=True).stdout.split()
        other = Path(out[-1])
        shutil.copy(other, lib)
        shutil.copy(other.with_name(other.name + ".sha256"), lib.with_name(lib.name + ".sha256"))
        assert cc._check_file(lib) is None  # its record matches: integrity alone passes
    values, status, _ = _probe(env)
    built, warned, message = status.split("|", 2)
    assert (built, warned) == ("1", "1") and "rebuilding it" in message
    assert values == clean  # exactly the clean build's numbers
    assert lib.read_bytes() == data or cc._check_file(lib) is None
    assert _probe(env)[1] == "0|0|"  # the rebuilt library is served, verified, silently


def test_unwritable_cache_falls_back_with_one_warning(tmp_path, monkeypatch):
    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder")
    monkeypatch.setenv("OC_MOD_CACHE", str(blocker / "cache"))  # cannot be created, even as root
    monkeypatch.setattr(cc, "_FALLBACK", None)
    with pytest.warns(RuntimeWarning, match="cannot be created") as rec:
        first = cc.cache_dir()
        second = cc.cache_dir()
    assert first == second and first.is_dir() and os.access(first, os.W_OK)
    assert len(rec) == 1


def test_the_fallback_cache_is_one_folder_per_user_not_one_per_process(tmp_path, monkeypatch):
    blocker = tmp_path / "a_file"
    blocker.write_text("not a folder")
    monkeypatch.setenv("OC_MOD_CACHE", str(blocker / "cache"))
    monkeypatch.setattr(tempfile, "tempdir", str(tmp_path / "tmp"))
    (tmp_path / "tmp").mkdir()
    folders = []
    for _ in range(3):  # three processes' worth: each starts without a fallback
        monkeypatch.setattr(cc, "_FALLBACK", None)
        with pytest.warns(RuntimeWarning, match="cannot be created"):
            folders.append(cc.cache_dir())
    assert len(set(folders)) == 1 and folders[0].name == f"oc_mod_cache-{os.getuid()}"
    assert sorted(p.name for p in (tmp_path / "tmp").iterdir()) == [folders[0].name]
    # a shared folder others can write to is not trusted: a private one instead
    folders[0].chmod(0o777)
    monkeypatch.setattr(cc, "_FALLBACK", None)
    with pytest.warns(RuntimeWarning):
        private = cc.cache_dir()
    assert private != folders[0] and private.name.startswith("oc_mod_cache_")
    import casadi as ca

    x = ca.SX.sym("x")
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the fallback is announced once, not per library
        fn, built = cc.compile_function(ca.Function("fallback_probe", [x], [2 * x]))
    assert built and float(fn(3.0)) == 6.0
