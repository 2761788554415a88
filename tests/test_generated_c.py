"""The generated C for a flight computer (issue 12, item 6): non-finite samples refused and
recovered from, C++ linkage, strict warnings with gcc and clang, sanitizers and valgrind,
the stack use stated, the demo's arguments validated."""

import contextlib
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

import oc_mod
from oc_mod.app.cli import main
from oc_mod.laws import OCM
from oc_mod.models import gtm_loop

GTM = gtm_loop()

STRICT = ["-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-pedantic", "-Wmissing-prototypes",
          "-Wmissing-declarations", "-Wconversion", "-Wshadow", "-Wdouble-promotion"]
SOURCES = ["main.c", "oc_mod_controller.c", "oc_mod_ctrl.c"]


@pytest.fixture(scope="module")
def generated(tmp_path_factory):
    out = tmp_path_factory.mktemp("ctrl") / "c"
    oc_mod.write_controller(GTM, OCM(), out)
    return out


def _build(src: Path, cc: str, flags: list[str], exe: str = "demo") -> Path:
    proc = subprocess.run([cc, *flags, *SOURCES, "-o", exe, "-lm"], cwd=src,
                          capture_output=True, text=True)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return src / exe


def _samples(n: int, seed: int = 3) -> np.ndarray:
    # sensors of the GTM (9 states + 3 actuator positions) and the command (3)
    rng = np.random.default_rng(seed)
    return np.hstack([0.01 * rng.normal(size=(n, 12)), 0.02 * rng.normal(size=(n, 3))])


def _run(exe: Path, rows: np.ndarray, *prefix: str) -> subprocess.CompletedProcess:
    text = "\n".join(" ".join(f"{v:.17g}" for v in row) for row in rows) + "\n"
    return subprocess.run([*prefix, str(exe), str(len(rows))], input=text, capture_output=True,
                          text=True, timeout=300)


def _parse(stdout: str) -> tuple[np.ndarray, np.ndarray]:
    lines = stdout.strip().splitlines()
    return (np.array([[float(v) for v in ln.split()] for ln in lines[:-1]]),
            np.array([float(v) for v in lines[-1].split()]))


@pytest.mark.parametrize("cc", ["gcc", "clang"])
def test_strict_warnings_with_gcc_and_clang(generated, cc, tmp_path):
    assert shutil.which(cc), f"{cc} is installed by .ci/run"
    src = tmp_path / cc
    shutil.copytree(generated, src)
    _build(src, cc, STRICT)


@pytest.mark.parametrize("flag", ["-Ofast", "-ffast-math", "-ffinite-math-only"])
def test_fast_math_is_refused_at_compile_time(generated, flag, tmp_path):
    # under fast-math every NaN or infinite input returned status 0 and the state was lost
    src = tmp_path / "fast"
    shutil.copytree(generated, src)
    proc = subprocess.run(["gcc", flag, "-c", "oc_mod_controller.c"], cwd=src,
                          capture_output=True, text=True)
    assert proc.returncode != 0 and "compiled with fast-math" in proc.stderr
    assert "IEEE 754 semantics are required" in (src / "oc_mod_controller.h").read_text()


def test_the_header_links_from_cpp(generated, tmp_path):
    src = tmp_path / "cpp"
    shutil.copytree(generated, src)
    (src / "use.cpp").write_text(
        '#include "oc_mod_controller.h"\n#include "oc_mod_params.h"\n'
        "int main() {\n  static oc_mod_workspace ws;\n  static double xc[OC_MOD_NXC], "
        "xn[OC_MOD_NXC];\n  double s[OC_MOD_NSENSOR] = {0}, r[OC_MOD_NR] = {0}, "
        "uc[OC_MOD_NU], us[OC_MOD_NU];\n  oc_mod_controller_init(&ws, xc);\n"
        "  return oc_mod_controller_step(&ws, xc, s, r, oc_mod_params, uc, us, xn);\n}\n")
    for c in ("oc_mod_controller.c", "oc_mod_ctrl.c"):
        subprocess.run(["gcc", *STRICT, "-c", c], cwd=src, check=True, capture_output=True)
    proc = subprocess.run(["g++", "-Wall", "-Wextra", "-Werror", "use.cpp", "oc_mod_controller.o",
                           "oc_mod_ctrl.o", "-o", "use", "-lm"], cwd=src, capture_output=True,
                          text=True)
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert subprocess.run([str(src / "use")]).returncode == 0


def test_a_non_finite_sample_is_refused_and_the_next_recovers(generated, tmp_path):
    src = tmp_path / "nan"
    shutil.copytree(generated, src)
    exe = _build(src, "gcc", STRICT)
    rows = _samples(40)
    bad = rows.copy()
    bad[20, 0] = np.nan  # a NaN roll-rate sample
    bad[25, 13] = np.inf  # an infinite command
    clean = np.delete(rows, [20, 25], axis=0)
    got = _run(exe, bad)
    ref = _run(exe, clean)
    assert got.returncode == 0 and ref.returncode == 0
    assert "sample 21 not taken (status 1)" in got.stderr
    assert "sample 26 not taken (status 1)" in got.stderr
    u, xc = _parse(got.stdout)
    u_ref, xc_ref = _parse(ref.stdout)
    assert np.all(np.isfinite(u)) and np.all(np.isfinite(xc))
    # a refused sample repeats the last good command ...
    np.testing.assert_array_equal(u[20], u[19])
    np.testing.assert_array_equal(u[25], u[24])
    # ... and keeps the state: the run equals the run without the bad samples
    np.testing.assert_array_equal(np.delete(u, [20, 25], axis=0), u_ref)
    np.testing.assert_array_equal(xc, xc_ref)


def test_sanitizers_and_valgrind_find_nothing(generated, tmp_path):
    src = tmp_path / "san"
    shutil.copytree(generated, src)
    exe = _build(src, "gcc", ["-std=c99", "-O1", "-g", "-fno-omit-frame-pointer",
                              "-fsanitize=address,undefined", "-fno-sanitize-recover=all"],
                 "demo_san")
    rows = _samples(30)
    rows[10, 2] = np.nan
    san = _run(exe, rows)
    assert san.returncode == 0, san.stderr[-2000:]
    assert "runtime error" not in san.stderr and "AddressSanitizer" not in san.stderr
    assert shutil.which("valgrind"), "valgrind is installed by .ci/run"
    plain = _build(src, "gcc", ["-std=c99", "-O1", "-g"], "demo_vg")
    vg = _run(plain, rows, "valgrind", "--error-exitcode=99", "--leak-check=full", "-q")
    assert vg.returncode == 0, vg.stderr[-2000:]


def test_the_stack_use_is_measured_and_the_workspace_option_moves_temporaries(tmp_path):
    a, b = tmp_path / "stack", tmp_path / "ws"
    oc_mod.write_controller(GTM, OCM(), a)
    oc_mod.write_controller(GTM, OCM(), b, temporaries="workspace")
    ha, hb = (p / "oc_mod_controller.h" for p in (a, b))
    assert "Stack: at most" in ha.read_text() and "bytes per call" in ha.read_text()
    assert "caller's workspace" in hb.read_text()

    def sz_w(folder: Path) -> int:
        text = (folder / "oc_mod_ctrl.h").read_text()
        return int(text.split("oc_mod_ctrl_step_SZ_W ")[1].split()[0])

    assert sz_w(a) == 0 and sz_w(b) > 0


@pytest.mark.parametrize("args", [["abc"], ["-1"], ["3", "4"], ["1.5"]])
def test_the_demo_validates_its_arguments(generated, tmp_path, args):
    src = tmp_path / "args"
    shutil.copytree(generated, src)
    exe = _build(src, "gcc", STRICT)
    proc = subprocess.run([str(exe), *args], input="", capture_output=True, text=True)
    assert proc.returncode == 2 and proc.stderr.startswith("controller_demo: ")


def test_the_demo_refuses_malformed_input(generated, tmp_path):
    src = tmp_path / "input"
    shutil.copytree(generated, src)
    exe = _build(src, "gcc", STRICT)
    proc = subprocess.run([str(exe)], input="0.1 0.2 zebra\n", capture_output=True, text=True)
    assert proc.returncode == 2 and "not a number" in proc.stderr
    ramp = subprocess.run([str(exe), "--ramp"], capture_output=True, text=True)
    assert ramp.returncode == 0 and len(ramp.stdout.splitlines()) == 201


@pytest.mark.parametrize("args", [["--gamma", "-1"], ["--gamma", "nan"], ["--nu", "0"],
                                  ["--dt", "10"], ["--temporaries", "heap"]])
def test_codegen_validates_every_parameter(tmp_path, args, capsys):
    out = tmp_path / "c"
    with pytest.raises(SystemExit) if args[0] == "--temporaries" else contextlib.nullcontext():
        assert main(["codegen", "--out", str(out), *args]) == 2
    assert not out.exists()
