import os
from pathlib import Path

import pytest

os.environ.setdefault("MPLBACKEND", "Agg")

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="session")
def root() -> Path:
    return ROOT


@pytest.fixture(scope="session")
def checks() -> dict:
    """Every identity check of the derivation by key, computed once per session."""
    from oc_mod.symbolic.checks import run_checks

    return {c.key: c for c in run_checks()}


@pytest.fixture(scope="session", autouse=True)
def _private_compile_cache(tmp_path_factory):
    """Compiled libraries of a test session go to a fresh folder, not the user's cache."""
    os.environ["OC_MOD_CACHE"] = str(tmp_path_factory.mktemp("oc_mod_cache"))
    yield
