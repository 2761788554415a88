"""``import oc_mod`` loads nothing heavy, and every module imports on its own (first, in a
process that has loaded no other module of the package): the package's import order
cannot hide a cycle."""

from __future__ import annotations

import subprocess
import sys

PROBE = """
import importlib, pkgutil, sys
import oc_mod
assert [m for m in sys.modules if m.startswith("oc_mod.")] == ["oc_mod._version"], \
    "import oc_mod loads modules beyond its version"
heavy = {"scipy", "matplotlib", "control", "tqdm", "dask"}
assert not heavy & {m.split(".")[0] for m in sys.modules}, "a heavy import at start-up"
mods = [m.name for m in pkgutil.walk_packages(oc_mod.__path__, "oc_mod.")]
bad = []
for m in mods:
    for k in [k for k in sys.modules if k == "oc_mod" or k.startswith("oc_mod.")]:
        del sys.modules[k]
    try:
        importlib.import_module(m)
    except Exception as exc:
        bad.append(f"{m}: {exc!r}")
assert not bad, bad
import oc_mod
assert oc_mod.simulate.__module__ == "oc_mod.sim.run"
assert sorted(oc_mod.__all__) == sorted(set(oc_mod.__all__)) and "gtm_loop" in dir(oc_mod)
print(len(mods))
"""


def test_every_module_imports_first_and_import_oc_mod_is_light():
    proc = subprocess.run([sys.executable, "-c", PROBE], capture_output=True, text=True,
                          timeout=300, check=False)
    assert proc.returncode == 0, proc.stderr[-3000:]
    assert int(proc.stdout) > 50


def test_every_public_name_resolves():
    import oc_mod

    for name in oc_mod.__all__:
        assert getattr(oc_mod, name) is not None, name
