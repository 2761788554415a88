"""Bad input gets an error naming the parameter, in the API and on the command line."""

import json

import numpy as np
import pytest

from oc_mod import OcModInputError, ReferenceModel, analyze, gtm_rate_loop
from oc_mod.app.cli import main
from oc_mod.laws import (
    MRAC,
    OCM,
    Baseline,
    EpsMod,
    FastLimit,
    SigmaMod,
    as_law,
    law_from_fields,
    law_from_name,
)
from oc_mod.numerics import Numerics, as_numerics

AM = [[0.0, 1.0], [-2.0, -3.0]]
B = [[0.0], [1.0]]


@pytest.mark.parametrize(
    ("kwargs", "param", "words"),
    [
        ({"Am": [[0.0, 1.0, 2.0], [1.0, 2.0, 3.0]], "B": B}, "Am", "square"),
        ({"Am": [[0.0, 1.0], [2.0, 3.0]], "B": B}, "Am", "Hurwitz"),
        ({"Am": [[1.0, 0.0], [0.0, -1.0]], "B": B}, "Am", "Hurwitz"),
        ({"Am": AM, "B": [[1.0, 2.0], [2.0, 4.0]]}, "B", "rank"),
        ({"Am": AM, "B": [[0.0], [1.0], [2.0]]}, "B", "shape"),
        ({"Am": AM, "B": B, "Q": [[1.0, 0.5], [0.0, 1.0]]}, "Q", "symmetric"),
        ({"Am": AM, "B": B, "Q": [[1.0, 0.0], [0.0, -1.0]]}, "Q", "positive definite"),
        ({"Am": AM, "B": B, "Q": np.eye(3)}, "Q", "shape"),
        ({"Am": [[np.nan, 0.0], [0.0, -1.0]], "B": B}, "Am", "NaN"),
        ({"Am": [1.0, 2.0], "B": B}, "Am", "2-D"),
    ],
)
def test_reference_model_errors(kwargs, param, words):
    with pytest.raises(OcModInputError) as info:
        ReferenceModel(**kwargs)
    assert info.value.parameter == param
    assert words in str(info.value)


@pytest.mark.parametrize("nu", [0.0, -1.0, float("nan"), float("inf")])
def test_nu_must_be_positive(nu):
    with pytest.raises(OcModInputError, match=r"^nu: "):
        analyze(gtm_rate_loop(), nu=nu)


@pytest.mark.parametrize(
    ("make", "param"),
    [
        (lambda: OCM([[1.0, 2.0], [0.0, 1.0]], 0.1), "Gamma"),
        (lambda: OCM([[1.0, 0.0], [0.0, -1.0]], 0.1), "Gamma"),
        (lambda: OCM(-5.0, 0.1), "Gamma"),
        (lambda: OCM(5.0, 0.0), "nu"),
        (lambda: SigmaMod(5.0, -1.0), "sigma"),
        (lambda: EpsMod(5.0, 0.0), "mu"),
        (lambda: FastLimit(float("nan")), "nu"),
        (lambda: law_from_name("mrac", 5.0, 1.0), "parameter"),
        (lambda: law_from_name("baseline", 5.0), "gamma"),
        (lambda: law_from_name("lms", 5.0), "law"),
        (lambda: as_law("ocm"), "law"),
        (lambda: MRAC(5.0).with_parameter(0.1), "parameter"),
    ],
)
def test_adaptive_law_errors(make, param):
    with pytest.raises(OcModInputError) as info:
        make()
    assert info.value.parameter == param


@pytest.mark.parametrize(("kw", "param"), [({"dt": 0.0}, "dt"), ({"dt": float("nan")}, "dt"),
                                           ({"method": "rk45"}, "method"),
                                           ({"weight_step": "split"}, "weight_step"),
                                           ({"backend": "gpu"}, "backend")])
def test_numerics_names_what_is_wrong(kw, param):
    with pytest.raises(OcModInputError) as info:
        Numerics(**kw)
    assert info.value.parameter == param


def test_numerics_is_the_one_list_of_methods_weight_steps_and_backends():
    from oc_mod.loops.functions import WEIGHT_STEPS
    from oc_mod.numerics import METHOD_NAMES
    from oc_mod.symbolic.runge_kutta import METHODS

    assert set(METHOD_NAMES) == set(METHODS) and WEIGHT_STEPS == ("exact", "coupled")
    nm = Numerics(dt=0.01)
    assert nm.with_(method="heun") == Numerics(dt=0.01, method="heun") and nm.step(1.0) == 0.01
    assert Numerics().step(0.005) == 0.005 and Numerics().backend_or("vm") == "vm"
    with pytest.raises(OcModInputError, match="numerics"):
        as_numerics({"dt": 0.01})


def test_each_law_names_its_own_parameter_and_defaults():
    # Section IV's gains are each class's defaults; the parameter is named by the law
    assert OCM() == OCM(2580.0, 0.1) and OCM(nu=0.3).nu == 0.3 and OCM(nu=0.3).parameter == 0.3
    assert EpsMod().fields() == {"law": "eps1", "gamma": 800.0, "mu": 0.1}
    assert MRAC().fields() == {"law": "mrac", "gamma": 60.0}
    assert SigmaMod(gamma=10.0).fields() == {"law": "sigma", "gamma": 10.0, "sigma": 0.1}
    assert FastLimit(0.2).fields() == {"law": "fast_limit", "gamma": 0.0, "nu": 0.2}
    assert law_from_name("emod") == EpsMod()  # the old name is an alias
    for law in (Baseline(), MRAC(3.0), SigmaMod(4.0, 0.2), EpsMod(5.0, 0.3), OCM(6.0, 0.4),
                FastLimit(0.5)):
        assert law_from_fields(law.fields()) == law
        assert not hasattr(law, "k")
    # files written before the law family: "k" for the parameter, "emod" for eps1
    assert law_from_fields({"law": "emod", "gamma": 800.0, "k": 0.2}) == EpsMod(800.0, 0.2)


def _cli(capsys, *argv):
    rc = main(list(argv))
    out, err = capsys.readouterr()
    return rc, out, err


@pytest.mark.parametrize(
    ("content", "param"),
    [
        ('{"Am": [[0, 1], [2, 3]], "B": [[0], [1]]}', "Am"),
        ('{"Am": [[0, 1], [-2, -3]], "B": [[0, 0], [1, 1]]}', "B"),
        ('{"Am": [[0, 1], [-2, -3]], "B": [[0], [1]], "Q": [[1, 2], [2, 1]]}', "Q"),
        ('{"Am": [[0, 1], [-2, -3]], "B": [[0], [1]], "Q": [[1]]}', "Q"),
        ('{"Am": [[0, 1], [-2, -3]]}', "B"),
        ('{"Am": [[0, 1], [-2, -3]], "B": [[0], [1]], "C": 1}', "system"),
        ('{"Am": [[0, 1], [-2, -3]], "B": [[0], [1]]', "system"),
        ("[1, 2]", "system"),
        ('{"Am": "abc", "B": [[0], [1]]}', "Am"),
    ],
)
def test_cli_bad_system_file(tmp_path, capsys, content, param):
    f = tmp_path / "sys.json"
    f.write_text(content)
    rc, out, err = _cli(capsys, "analyze", "--system", str(f), "--json")
    assert rc == 2
    assert out == ""
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err
    assert f"error: {param}:" in lines[0]


def test_cli_missing_file(tmp_path, capsys):
    rc, _, err = _cli(capsys, "analyze", "--system", str(tmp_path / "nope.json"))
    assert rc == 2 and "system: cannot read" in err


@pytest.mark.parametrize("nu", ["0", "-0.5", "abc"])
def test_cli_bad_nu(capsys, nu):
    with pytest.raises(SystemExit) as info:  # argparse errors exit through SystemExit
        rc = main(["analyze", f"--nu={nu}"])
        raise SystemExit(rc)
    assert info.value.code == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1 and "nu" in err


def test_cli_analyze_json_custom_system(tmp_path, capsys):
    f = tmp_path / "sys.json"
    f.write_text(json.dumps({"Am": [[-1.0, 0.0], [0.0, -2.0]], "B": [[1.0, 0.0], [0.0, 1.0]],
                             "Q": [[2.0, 0.0], [0.0, 2.0]]}))
    rc, out, _ = _cli(capsys, "analyze", "--system", str(f), "--nu", "0.5", "--json")
    assert rc == 0
    d = json.loads(out)
    assert d["nu"] == 0.5 and d["theorem2_holds"] is True
    # diagonal, square B: P = diag(1, 1/2); limit (42) eigenvalues -(1 + 1/nu) * (Q/2P)...
    np.testing.assert_allclose(d["P"], [[1.0, 0.0], [0.0, 0.5]], atol=1e-14)
    # A_f = A_m + (1/nu) P^-1 A_m' P = (1 + 1/nu) A_m for diagonal A_m
    eig = sorted(re for re, _ in d["fast_limit_eigenvalues"])
    np.testing.assert_allclose(eig, [-6.0, -3.0], rtol=1e-12)
