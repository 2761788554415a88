"""Campaigns, margins and theorem grids sent to a running dask.distributed scheduler from
the command line, reached only through its address: the same rows as a local run."""

import json

import pytest

from oc_mod import OcModInputError
from oc_mod.app.cli import main
from oc_mod.app.cluster import scheduler_executor

TIMING = {"run_ms", "campaign_wall_s", "build_s"}  # wall times, not results


def _rows(capsys, argv):
    assert main(argv) == 0
    return json.loads(capsys.readouterr().out)


def _untimed(rows):
    return [{k: v for k, v in r.items() if k not in TIMING} for r in rows]


@pytest.mark.parametrize("argv", [
    # ten runs: two lock-step batches of eight, two tasks
    ["campaign", "--loop", "scalar", "--law", "ocm", "--gamma", "20,40,60,80,100", "--nu",
     "0.3", "--delay", "0,0.01", "--tf", "2", "--json"],
    ["tdm", "--loop", "scalar", "--law", "ocm", "--gamma", "50", "--nu", "0.2,1",
     "--resolution", "0.004", "--json"],
    ["theorems", "--problem", "scalar_linear", "--gamma", "10", "--nu", "0.5", "--json"],
], ids=["campaign", "tdm", "theorems"])
def test_through_the_scheduler_equals_the_local_run(executors, capsys, monkeypatch, argv):
    address = executors["dask_address"]
    local = _rows(capsys, argv)
    remote = _rows(capsys, [*argv, "--scheduler", address])
    assert _untimed(remote) == _untimed(local) and len(local) >= 2
    monkeypatch.setenv("DASK_SCHEDULER_ADDRESS", address)  # dask's own variable works too
    assert _untimed(_rows(capsys, argv)) == _untimed(local)


def test_a_gain_limit_through_the_scheduler_equals_the_local_run(executors, capsys):
    argv = ["gain-limit", "--loop", "scalar", "--law", "mrac", "--criterion", "oscillation",
            "--json"]
    local = _rows(capsys, argv)
    remote = _rows(capsys, [*argv, "--scheduler", executors["dask_address"]])
    assert {k: v for k, v in remote.items() if k not in TIMING} == \
        {k: v for k, v in local.items() if k not in TIMING}
    assert local["evaluations"] >= 2  # a search ran (25 gains, measured)


def test_no_scheduler_at_the_address_is_one_line():
    with pytest.raises(OcModInputError, match=r"^scheduler: no scheduler answered"), \
            scheduler_executor("tcp://127.0.0.1:9", timeout=2.0):
        pass


def test_lockstep_is_refused_with_a_scheduler(executors, capsys):
    argv = ["tdm", "--loop", "scalar", "--law", "ocm", "--gamma", "50", "--nu", "0.2",
            "--lockstep", "--scheduler", executors["dask_address"]]
    assert main(argv) == 2
    assert "lockstep" in capsys.readouterr().err
