"""A law is one file: no module outside a law's own, the registry and the docs tells laws
apart by name, and every tool reads what a law is from the law object (its ``update`` and
its class attributes)."""

import ast
import dataclasses
import pathlib

import casadi as ca
import numpy as np
import pytest

import oc_mod
from oc_mod import MRAC, OCM, Numerics, scalar_loop, simulate
from oc_mod.laws import ALIASES, KINDS, LAWS

ROOT = pathlib.Path(oc_mod.__file__).resolve().parent
#: Where a law's name may be written: its own module and the registry.
OWN = {ROOT / "laws" / f"{m}.py" for m in ("baseline", "mrac", "sigma_mod", "eps_mod", "ocm",
                                            "fast_limit", "registry")}


def _law_names_in(source: str) -> list[tuple[int, str]]:
    """String constants that are a law's registry name (docstrings aside). A name that is
    also a parameter's (the sigma-modification's ``sigma``) is a parameter's there."""
    names = (set(LAWS) | set(ALIASES)) - {v for v in KINDS.values() if v}
    tree = ast.parse(source)
    docs = {id(node.body[0].value) for node in ast.walk(tree)
            if isinstance(node, (ast.Module, ast.FunctionDef, ast.ClassDef))
            and node.body and isinstance(node.body[0], ast.Expr)
            and isinstance(node.body[0].value, ast.Constant)}
    return [(node.lineno, node.value) for node in ast.walk(tree)
            if isinstance(node, ast.Constant) and isinstance(node.value, str)
            and node.value in names and id(node) not in docs]


def test_no_module_outside_a_laws_own_names_a_law():
    found = [f"{p.relative_to(ROOT.parent)}:{line}: {name!r}"
             for p in sorted(ROOT.rglob("*.py")) if p not in OWN
             for line, name in _law_names_in(p.read_text())]
    assert not found, "\n".join(found)


def test_the_scan_sees_a_name_test():
    # the scan itself can fail: the name tests this issue removed are found
    src = 'def f(law):\n    """ocm"""\n    if law.name == "ocm":\n        return "fast_limit"\n'
    assert _law_names_in(src) == [(3, "ocm"), (4, "fast_limit")]


def test_every_built_in_law_is_one_module_the_registry_lists():
    for name, cls in LAWS.items():
        mod = pathlib.Path(__import__(cls.__module__, fromlist=["_"]).__file__)
        assert mod in OWN, name
        defined = [n for n in vars(__import__(cls.__module__, fromlist=["_"])).values()
                   if isinstance(n, type) and issubclass(n, oc_mod.Law)
                   and n.__module__ == cls.__module__]
        assert defined == [cls], name


@dataclasses.dataclass(frozen=True)
class _Doubled(OCM):
    """The OCM's own name, another update: what every tool runs must be the update."""

    def update(self, e, Phi, Theta, Gamma, P, B, Am, param):
        return 2 * super().update(e, Phi, Theta, Gamma, P, B, Am, param)


def test_the_tools_run_the_laws_update_not_its_name():
    loop = scalar_loop()
    base = simulate(loop, OCM(20.0, 0.5), tf=5.0)
    doubled = simulate(loop, _Doubled(20.0, 0.5), tf=5.0)
    twice = simulate(loop, OCM(40.0, 0.5), tf=5.0)  # 2 Gamma: the same weight flow
    assert _Doubled.name == OCM.name
    assert not np.allclose(doubled.generic("x"), base.generic("x"))
    # the exact step of the doubled update is the OCM's at twice the gain (tolerance:
    # round-off of the two expressions, measured 0 to 1e-15)
    np.testing.assert_allclose(doubled.generic("x"), twice.generic("x"), rtol=1e-10, atol=1e-12)
    # the Table 1 Function and the weight step come from the update too
    e, Phi, Th = np.array([0.3]), np.array([1.0, -0.5]), np.array([[0.2], [0.1]])
    args = (e, Phi, Th, np.eye(2), np.eye(1), np.ones((1, 1)), -np.eye(1), 0.5)
    np.testing.assert_array_equal(np.asarray(_Doubled().function(1, 2, 1)(*args)),
                                  2 * np.asarray(OCM().function(1, 2, 1)(*args)))


@dataclasses.dataclass(frozen=True)
class _NoClosedForm(MRAC):
    exact_step = False


def test_a_capability_is_an_attribute_of_the_law():
    loop = scalar_loop()
    with pytest.raises(oc_mod.OcModInputError, match="weight_step"):
        simulate(loop, _NoClosedForm(20.0), tf=1.0, numerics=Numerics(weight_step="exact"))
    coupled = simulate(loop, _NoClosedForm(20.0), tf=1.0,
                       numerics=Numerics(weight_step="coupled"))
    same = simulate(loop, MRAC(20.0), tf=1.0, numerics=Numerics(weight_step="coupled"))
    np.testing.assert_array_equal(coupled.generic("x"), same.generic("x"))
    assert OCM(10.0, 0.3).fast_limit() == oc_mod.FastLimit(0.3)
    assert MRAC().fast_limit() is None
    with pytest.raises(oc_mod.OcModInputError, match="analysis, not a controller"):
        oc_mod.write_controller(loop, oc_mod.FastLimit(0.3), "unused")


def test_the_command_line_takes_its_laws_from_the_registry():
    from oc_mod.app.cli import _parser

    sub = _parser()._subparsers._group_actions[0].choices
    gl = next(a for a in sub["gain-limit"]._actions if a.dest == "law")
    assert tuple(gl.choices) == tuple(n for n, c in LAWS.items() if c.adapts and not c.is_limit)
    sim = next(a for a in sub["simulate"]._actions if a.dest == "law")
    assert sim.default == oc_mod.laws.DEFAULT_LAW


def test_a_law_without_a_closed_form_reads_no_spectrum():
    # the coupling's spectral data are the law's: zeros in the parameter vector of a law
    # without a coupling, the OCM's own where it has one
    from oc_mod.loops.params import controller_params, param_layout

    loop = scalar_loop()
    lay = param_layout(loop)
    start = sum(a * b for k, (a, b) in lay.items() if list(lay).index(k) < list(lay).index("lam"))
    n_lam = lay["lam"][0] * lay["lam"][1]
    mrac = controller_params(loop, MRAC(), 1.0, 0.0)[start:start + n_lam]
    ocm = controller_params(loop, OCM(), 1.0, 0.5)[start:start + n_lam]
    assert np.all(mrac == 0.0)
    rm = loop.reference
    K = rm.B.T @ rm.P @ np.linalg.solve(rm.Am, rm.B)  # B' P A_m^-1 B, eq. (11)
    np.testing.assert_allclose(ocm[0], -K.T[0, 0], rtol=1e-12)
    assert ca.DM(ocm).is_regular()
