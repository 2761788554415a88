"""The command line: analyze --json, derive --check, reproduce."""

import json
import re
import shutil
import subprocess
import sys

import numpy as np
import pytest

from oc_mod.app.cli import main
from oc_mod.app.report import MARKER


def test_analyze_json_keys_default(capsys):
    assert main(["analyze", "--nu", "0.1", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    for key in ("P", "S", "Am_inv", "BtPAinvB", "nu", "fast_limit_matrix",
                "fast_limit_eigenvalues", "theorem2_poles", "theorem2_holds"):
        assert key in d, key
    assert d["nu"] == 0.1 and d["system"] == "gtm_rate_loop"
    assert np.shape(d["P"]) == (6, 6) and np.shape(d["S"]) == (6, 3)
    assert np.shape(d["fast_limit_eigenvalues"]) == (6, 2)
    assert d["theorem2_holds"] is False


def test_analyze_readable(capsys):
    assert main(["analyze"]) == 0
    out = capsys.readouterr().out
    assert "Theorem 2 pole statement holds: no" in out and "P (eq. 23)" in out


def test_console_script_entry_point():
    r = subprocess.run([sys.executable, "-m", "oc_mod", "analyze", "--json"],
                       capture_output=True, text=True, check=False)
    assert r.returncode == 0, r.stderr
    assert "theorem2_poles" in json.loads(r.stdout)


@pytest.mark.xdist_group("derivation_checks")
def test_derive_check_passes_on_committed_documents(root, capsys):
    rc = main(["derive", "--check", "--out", str(root / "derivations")])
    out = capsys.readouterr().out
    assert rc == 0, out


@pytest.mark.xdist_group("derivation_checks")
def test_derive_check_detects_an_edit(root, tmp_path, capsys):
    import shutil

    d = tmp_path / "derivations"
    shutil.copytree(root / "derivations", d)
    f = d / "01_proposition1.md"
    f.write_text(f.read_text().replace("adjoint equation", "adjoint equaton"))
    assert main(["derive", "--check", "--out", str(d)]) == 1
    assert "differs: 01_proposition1.md" in capsys.readouterr().out
    (d / "05_gtm_rate_loop.md").unlink()
    assert main(["derive", "--check", "--out", str(d)]) == 1


@pytest.mark.xdist_group("derivation_checks")
def test_derive_refuses_to_overwrite_foreign_files(tmp_path, capsys):
    (tmp_path / "README.md").write_text("my notes")
    assert main(["derive", "--out", str(tmp_path)]) == 2
    assert "--force" in capsys.readouterr().err
    assert (tmp_path / "README.md").read_text() == "my notes"
    assert main(["derive", "--out", str(tmp_path), "--force"]) == 0
    assert main(["derive", "--check", "--out", str(tmp_path)]) == 0


@pytest.mark.xdist_group("derivation_checks")
def test_reproduce_writes_report_and_respects_user_folders(tmp_path, capsys):
    out = tmp_path / "report"
    assert main(["reproduce", "--out", str(out)]) == 0
    assert (out / MARKER).exists()
    a = json.loads((out / "analysis.json").read_text())
    assert [x["nu"] for x in a] == [1.0, 0.1]
    assert (out / "derivations" / "README.md").exists()
    for f in ("fig16_tdm.csv", "fig16_tdm.json", "fig16_tdm.png", "gain_limits.json",
              "theorems.csv", "theorems.json", "fig16_linear_theory.json"):
        assert (out / "robustness" / f).exists(), f
    fig16 = json.loads((out / "robustness" / "fig16_tdm.json").read_text())
    ocm = [r for r in fig16 if r["law"] == "ocm"]
    assert [round(r["nu"], 6) for r in ocm] == [round(0.1 * i, 6) for i in range(1, 11)]
    assert ocm[-1]["tdm_s"] > ocm[0]["tdm_s"]  # Fig. 16: the margin grows with nu
    # docs/theorems.md's counts of the OCM equilibrium rows (step: each loop's command peak)
    thm = json.loads((out / "robustness" / "theorems.json").read_text())
    bias = [r for r in thm if r["theorem"] == "OCM: Theta' Phi -> Theta*' Phi / (1 + nu)"]
    scale = [r for r in thm if r["theorem"] == "OCM: limsup |e| scales with nu / (1 + nu)"]
    assert len(bias) == len(scale) == 45 and all(r["holds"] for r in bias)
    assert [(r["problem"], r["gamma"], r["nu"]) for r in scale if not r["holds"]] == \
        [("wing_rock", 10.0, 0.1)]
    assert (out / "compare" / "summary.json").exists()
    text = (out / "README.md").read_text()
    assert "Fig. 16" in text and "Gain limits" in text and "Theorem checks" in text
    # progress per stage on stderr, and where the report came from
    err = capsys.readouterr().err
    starts = [ln for ln in err.splitlines() if ln.startswith("[") and ln.endswith("...")]
    assert [ln.split("]")[0] for ln in starts] == [f"[{i}/6" for i in range(1, 7)]
    prov = json.loads((out / "provenance.json").read_text())
    import casadi

    import oc_mod

    assert prov["oc_mod"] == oc_mod.__version__ and prov["casadi"] == casadi.__version__
    assert prov["platform"] and "compiler" in prov and "git_commit" in prov
    assert len(prov["stages_s"]) == 6 and all(t > 0 for t in prov["stages_s"].values())
    # the derivation runs beside the other stages: the total is wall time, at most their sum
    stages = prov["stages_s"].values()
    assert max(stages) <= prov["total_s"] <= sum(stages) + 1.0
    assert "## Provenance" in text and f"CasADi {casadi.__version__}" in text
    # the report shows itself: every figure embedded by a relative link that exists, and
    # it says why its stage times add up to more than the total
    links = re.findall(r"!\[[^]]*\]\(([^)]+)\)", text)
    pngs = sorted(p.relative_to(out).as_posix() for p in out.rglob("*.png"))
    assert sorted(links) == pngs and len(pngs) >= 12
    assert "docs/" not in text and "stage times add up to more than the total" in text
    # its own folder may be rewritten; a user's is not
    from oc_mod.app.report import prepare_output_dir

    assert prepare_output_dir(out) == out
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "thesis.tex").write_text("x")
    assert main(["reproduce", "--out", str(mine)]) == 2
    assert not (mine / "analysis.json").exists()
    capsys.readouterr()


SIM_KEYS = ("law", "gamma", "stable", "peak_roll_rate_deg_s", "peak_yaw_rate_deg_s",
            "pitch_rate_rms_error_deg_s", "tracking_error_l2", "bank_angle_min_deg",
            "bank_angle_max_deg", "peak_sideslip_deg", "aileron_saturated_fraction",
            "build_s", "run_s")


def test_simulate_json_save_and_plot(tmp_path, capsys):
    out = tmp_path / "run.npz"
    assert main(["simulate", "--law", "ocm", "--tf", "5", "--json", "--out", str(out),
                 "--plot", str(tmp_path / "figs")]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert isinstance(rows, list) and len(rows) == 1
    for key in SIM_KEYS:
        assert key in rows[0], key
    assert rows[0]["law"] == "ocm" and rows[0]["gamma"] == 2580.0 and rows[0]["nu"] == 0.1
    assert "k" not in rows[0]
    assert out.exists() and len(list((tmp_path / "figs").glob("fig*.png"))) == 11
    assert (tmp_path / "figs" / "weights.png").is_file()  # the weights' norm (105 of them)
    assert main(["simulate", "--tf", "1", "--out", str(out)]) == 2  # exists: not overwritten
    assert "--force" in capsys.readouterr().err


def test_simulate_bad_arguments(capsys):
    for argv in (["simulate", "--law", "lms"], ["simulate", "--delay", "-1"],
                 ["simulate", "--dt", "0.1", "--tf", "1"], ["simulate", "--nu", "0", "--tf", "1"]):
        try:
            rc = main(argv)
        except SystemExit as exc:  # argparse's own errors
            rc = exc.code
        assert rc == 2, argv
        err = capsys.readouterr().err
        assert len(err.strip().splitlines()) == 1 and "Traceback" not in err


def test_compare_json_and_files(tmp_path, capsys):
    assert main(["compare", "--out", str(tmp_path / "c"), "--tf", "4", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert [r["law"] for r in rows] == ["baseline", "mrac", "eps1", "ocm"]
    assert [r["gamma"] for r in rows] == [0.0, 60.0, 800.0, 2580.0]
    for r in rows:
        for key in SIM_KEYS:
            assert key in r
    files = {p.name for p in (tmp_path / "c").iterdir()}
    assert {"summary.md", "summary.json", "fig05_pitch_rate.png", "fig15_rudder.png"} <= files


def test_tdm_scalar_linear_json(capsys):
    from oc_mod.analysis.lti import scalar_delay_margin

    assert main(["tdm", "--loop", "scalar", "--a", "1", "--b", "1", "--theta-star", "0.5",
                 "--am", "-1", "--nu", "0.5", "--linear", "--json"]) == 0
    (d,) = json.loads(capsys.readouterr().out)
    assert d["loop"] == "scalar"
    assert d["tdm_s"] == pytest.approx(scalar_delay_margin(1.5, -2.0 - 2.0), rel=1e-9)


def test_tdm_gtm_curve_json(capsys):
    assert main(["tdm", "--law", "ocm", "--gamma", "60", "--nu", "0.5,1", "--workers", "1",
                 "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    assert [r["nu"] for r in rows] == [0.5, 1.0]
    for r in rows:
        assert {"law", "gamma", "nu", "tdm_s"} <= set(r)
    assert 0 < rows[0]["tdm_s"] < rows[1]["tdm_s"]
    if shutil.which("gcc"):
        assert main(["tdm", "--law", "ocm", "--gamma", "60", "--nu", "0.5,1", "--lockstep",
                     "--json"]) == 0
        lock = json.loads(capsys.readouterr().out)
        keys = ("nu", "tdm_s", "upper_s", "evaluations", "verdict_at_upper")
        assert [[r[k] for k in keys] for r in lock] == [[r[k] for k in keys] for r in rows]
        assert {r["backend"] for r in lock} == {"batch"}


def test_gain_limit_and_theorems_json(capsys):
    assert main(["gain-limit", "--law", "mrac", "--json"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert {"law", "dt", "gamma_max"} <= set(d) and d["law"] == "mrac" and d["dt"] == 0.005
    assert main(["theorems", "--problem", "scalar_tanh", "--gamma", "100", "--nu", "1",
                 "--workers", "1", "--json"]) == 0
    rows = json.loads(capsys.readouterr().out)
    for r in rows:
        assert {"problem", "theorem", "gamma", "nu", "bound", "observed", "holds"} <= set(r)


@pytest.mark.parametrize("argv", [["tdm", "--nu", ""], ["tdm", "--nu", "0,0.5"],
                                  ["tdm", "--nu", "-1"], ["tdm", "--tau-max", "-1"],
                                  ["theorems", "--gamma", ""],
                                  ["tdm", "--loop", "gtm", "--a", "2"],
                                  ["tdm", "--loop", "nowhere.py:LOOP"],
                                  ["tdm", "--linear", "--lockstep"]])
def test_tdm_bad_grids(capsys, argv):
    try:
        rc = main(argv)
    except SystemExit as exc:
        rc = exc.code
    assert rc == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "Traceback" not in err


def test_tdm_does_not_overwrite_user_files(tmp_path, capsys):
    plot = tmp_path / "fig.png"
    plot.write_text("mine")
    args = ["tdm", "--linear", "--nu", "0.5", "--plot", str(plot)]
    assert main(args) == 2
    assert plot.read_text() == "mine" and "--force" in capsys.readouterr().err
    assert main([*args, "--force"]) == 0
    assert plot.read_bytes()[:4] == b"\x89PNG"


@pytest.mark.parametrize("workers", ["0", "-1", "-2"])
def test_workers_below_one_are_refused(workers, capsys):
    assert main(["theorems", "--problem", "scalar_linear", "--workers", workers]) == 2
    assert "workers: must be at least 1" in capsys.readouterr().err


def test_theorems_json_is_strict(capsys):
    """No Infinity or NaN in the JSON (a bound that does not exist is null)."""
    assert main(["theorems", "--problem", "two_state_linear", "--gamma", "10", "--nu", "1",
                 "--workers", "1", "--json"]) == 0
    out = capsys.readouterr().out

    def refuse(name):
        raise AssertionError(f"non-JSON constant {name}")

    rows = json.loads(out, parse_constant=refuse)
    assert rows and any(r["bound"] is None for r in rows)


def test_version(capsys):
    import oc_mod

    with pytest.raises(SystemExit) as stop:
        main(["--version"])
    assert stop.value.code == 0
    assert capsys.readouterr().out.strip() == f"oc-mod {oc_mod.__version__}"
