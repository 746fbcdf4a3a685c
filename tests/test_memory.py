"""Memory estimate before a run (issue 11, case 4): refuse what cannot fit, cap chunks."""

from __future__ import annotations

import dataclasses
import tracemalloc

import numpy as np
import pytest
from typer.testing import CliRunner

import vnsim
from vnsim.cli import app
from vnsim.engine import memory, reference

HUGE = """
[scenario]
horizon = 100000.0
runs = 1
[vehicle]
model = "alpha-L"
[channel]
model = "gilbert-elliott"
[[trigger]]
name = "P"
kind = "periodic"
period = 0.04
"""


def test_huge_horizon_refused_before_anything_is_written(tmp_path):
    scn = tmp_path / "huge.toml"
    scn.write_text(HUGE)
    out = tmp_path / "out"
    r = CliRunner().invoke(app, ["run", str(scn), "--out", str(out)])
    assert r.exit_code == 2, r.output
    assert "scenario.horizon" in r.output and "GiB" in r.output and str(scn) in r.output
    assert not out.exists()


def test_estimate_grows_with_grid_and_samples():
    scn = vnsim.load_scenario("paper/states")
    base = memory.estimate(scn)
    longer = memory.estimate(dataclasses.replace(scn, horizon=100.0))
    more = memory.estimate(dataclasses.replace(scn, sample_paths=50))
    assert longer.fixed == pytest.approx(10 * base.fixed, rel=1e-3)  # 10x the grid points
    assert more.fixed > 9 * base.fixed  # sample paths dominate the fixed part
    assert longer.per_path > base.per_path  # rate and stability bins grow with the horizon


def test_check_uses_the_available_memory():
    scn = vnsim.load_scenario("paper/states")
    est = memory.estimate(scn)
    need = est.fixed + est.per_chunk + est.per_path
    memory.check_memory(scn, available=need * 1.01)
    with pytest.raises(memory.MemoryBudgetError, match="scenario.sample_paths"):
        memory.check_memory(scn, available=need * 0.99)


def test_max_chunk_keeps_a_chunk_within_a_quarter():
    scn = vnsim.load_scenario("paper/states")
    est = memory.estimate(scn)
    avail = 4 * (est.per_chunk + 1000 * est.per_path)
    assert memory.max_chunk(scn, available=avail) == 1000
    assert memory.max_chunk(scn, available=1.0) == 1  # never zero: check() refuses what cannot run


@pytest.mark.slow
def test_estimate_bounds_the_measured_peak():
    """The reference engine's peak (tracemalloc sees NumPy's allocations) stays below the estimate."""
    scn = dataclasses.replace(vnsim.load_scenario("paper/states", runs=6), horizon=2.0, sample_paths=3)
    est = memory.estimate(scn, "reference")
    trig = scn.triggers[2]
    reference.run_chunk(dataclasses.replace(scn, horizon=0.01), trig, np.arange(1))  # warm imports
    tracemalloc.start()
    reference.run_chunk(scn, trig, np.arange(6))
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    one_scheme = est.fixed / len(scn.triggers) / (1 + memory.WRITE_FACTOR) + est.per_chunk + 6 * est.per_path
    assert peak < 3 * one_scheme
