"""``vnsim sweep`` (issue 9, SPEC 10): sweep files, fragments, resume, executors, fault tolerance.

The reference engine and tiny scenarios keep these fast; the tests that start worker
processes or a dask cluster, or kill a sweep part-way, are marked slow.
"""

from __future__ import annotations

import errno
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from typer.testing import CliRunner

import sweep_faults
import vnsim
from helpers import small_scenario_toml, differences
from vnsim import cli
from vnsim import sweep as sw
from vnsim.resultdir import DirLock

runner = CliRunner()

BASE = small_scenario_toml(name="tiny", horizon=0.2, runs=3, sample_paths=1)

SWEEP = """
[sweep]
base = "base.toml"
runs = 4
block = 2
[[axis]]
key = "vehicle.alphad_deg"
values = [0, 30]
[[axis]]
key = "trigger.ET.sigma"
values = [0.1, 0.2]
"""


def make(tmp, sweep_text=SWEEP, base_text=BASE, name="s.toml") -> Path:
    tmp.mkdir(parents=True, exist_ok=True)
    (tmp / "base.toml").write_text(base_text)
    (tmp / name).write_text(sweep_text)
    return tmp / name


@pytest.fixture(scope="module")
def reference_sweep(tmp_path_factory):
    """The small sweep, run uninterrupted in this process: the results every other way must give."""
    d = tmp_path_factory.mktemp("ref")
    spec = sw.read_sweep(make(d), engine="reference")
    res = sw.run_sweep(spec, d / "out", executor="serial")
    assert res.status == "complete"
    return spec, d / "out"


@pytest.fixture
def serial_cli(monkeypatch):
    """``vnsim sweep`` in this process: the local pool replaced by the serial executor (no spawning)."""
    monkeypatch.setattr(sw.driver, "LocalExecutor", lambda n: sw.SerialExecutor())


def results(out) -> pd.DataFrame:
    return pd.read_parquet(Path(out) / "results.parquet")


def sweep_cli(sweep_file, out, *extra):
    return runner.invoke(cli.app, ["sweep", str(sweep_file), "--out", str(out), "--engine", "reference", *extra])


# --- the sweep file -----------------------------------------------------------------------------

BAD = {
    # case: (edit of SWEEP, words the one-line message must contain)
    "unknown key": (("block = 2", "block = 2\nblocks = 3"), "sweep.blocks: unknown key; did you mean 'block'?"),
    "unknown axis key": (('values = [0, 30]', 'values = [0, 30]\nvalue = 1'), "axis[0].value: unknown key"),
    "missing base": (('base = "base.toml"\n', ""), "sweep.base"),
    "bad mode": (("block = 2", 'block = 2\nmode = "grid"'), "sweep.mode"),
    "zero block": (("block = 2", "block = 0"), "sweep.block"),
    "runs as text": (("runs = 4", 'runs = "4"'), "sweep.runs"),
    "empty values": (("values = [0, 30]", "values = []"), "axis[0].values"),
    "repeated value": (("values = [0, 30]", "values = [0, 0]"), "axis[0].values: repeated value"),
    "repeated key": (('key = "trigger.ET.sigma"', 'key = "vehicle.alphad_deg"'), "each key once"),
    "zip lengths": (("block = 2\n[[axis]]\nkey = \"vehicle.alphad_deg\"\nvalues = [0, 30]",
                     "block = 2\nmode = \"zip\"\n[[axis]]\nkey = \"vehicle.alphad_deg\"\nvalues = [0, 30, 40]"),
                    "one length"),
    "unknown table": (('key = "vehicle.alphad_deg"', 'key = "vehicel.alphad_deg"'), "unknown table 'vehicel'"),
    "unknown scenario key": (('key = "vehicle.alphad_deg"', 'key = "vehicle.alphad"'),
                             "axis[0].key 'vehicle.alphad': unknown key; did you mean 'alphad_deg'?"),
    "value out of range": (("values = [0, 30]", "values = [0, 95]"), "point 2 (vehicle.alphad_deg=95, trigger.ET.sigma=0.1): "),
    "unknown trigger": (('key = "trigger.ET.sigma"', 'key = "trigger.EX.sigma"'), "no trigger named 'EX'"),
    "missing base file": (('base = "base.toml"', 'base = "nope.toml"'), "sweep.base 'nope.toml'"),
    "not TOML": (("[sweep]", "[sweep"), "not valid TOML"),
    "no axis": ((SWEEP[SWEEP.index("[[axis]]"):], ""), "axis"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_sweep_file_exit_2_one_line_nothing_written(case, tmp_path):
    (old, new), words = BAD[case]
    assert old in SWEEP
    f = make(tmp_path, SWEEP.replace(old, new, 1))
    before = sorted(os.listdir(tmp_path))
    res = sweep_cli(f, tmp_path / "out")
    assert res.exit_code == 2, res.output
    assert words in res.output, res.output
    assert "Traceback" not in res.output
    assert len([ln for ln in res.output.splitlines() if ln.strip()]) == 1
    assert sorted(os.listdir(tmp_path)) == before


@pytest.mark.parametrize("edit, hint", [
    (("runs = 4", "runz = 4"), "sweep.runz: unknown key; did you mean 'runs'?"),
    (("block = 2", "block = 2\nmod = 'zip'"), "sweep.mod: unknown key; did you mean 'mode'?"),
    (("[[axis]]", "[[axes]]"), "axes: unknown key; did you mean 'axis'?"),
    (("[sweep]", "[scenari]\nruns = 1\n[sweep]"), "scenari: unknown key"),  # no scenario hint in a sweep
])
def test_unknown_sweep_key_gets_the_sweep_keys_hint(tmp_path, edit, hint):
    """The hint for an unknown key of a sweep file comes from the sweep schema (vnsim.sweep.spec.SweepFile),
    not from the scenario's: before issue 29, 'runz' got no hint and '[scenari]' got "did you mean 'scenario'"."""
    from vnsim import sweep as sw
    from vnsim.config import ConfigError

    f = make(tmp_path, SWEEP.replace(*edit, 1))
    with pytest.raises(ConfigError) as exc:
        sw.read_sweep(f, engine="reference")
    assert hint in str(exc.value) and "did you mean 'scenario'" not in str(exc.value), str(exc.value)


def test_bad_options_exit_2(tmp_path):
    f = make(tmp_path)
    for extra, words in ((["--executor", "slurm"], "--executor: unknown value 'slurm'"),
                         (["--scheduler", "tcp://x:1"], "--scheduler: only with --executor dask"),
                         (["--resume"], "holds no sweep to resume")):
        res = sweep_cli(f, tmp_path / "out", *extra)
        assert res.exit_code == 2 and words in res.output, res.output
    assert not (tmp_path / "out").exists()


# --- tasks and fragments ------------------------------------------------------------------------

def test_tasks_one_per_point_trigger_block_shared_when_identical(reference_sweep):
    spec, _ = reference_sweep
    assert len(spec.points) == 4
    # ST does not depend on ET's sigma: its 2 alphad values x 2 blocks are 4 tasks, shared by 2 points each
    st = {k for per in spec.plan for k in per["ST"]}
    et = {k for per in spec.plan for k in per["ET"]}
    assert len(st) == 4 and len(et) == 8 and len(spec.tasks) == 12
    assert [(spec.tasks[k].start, spec.tasks[k].stop) for k in spec.plan[0]["ET"]] == [(0, 2), (2, 4)]
    # the hash changes with anything that changes the result, and only then
    cfg = spec.points[0].config
    k = sw.fragment_key(cfg, "ET", 0, 2, "reference")
    assert k == spec.plan[0]["ET"][0]
    assert sw.fragment_key(cfg, "ET", 0, 2, "fast") != k
    assert sw.fragment_key(cfg, "ET", 2, 4, "reference") != k
    assert sw.fragment_key(spec.points[1].config, "ET", 0, 2, "reference") != k  # other sigma


def test_point_bit_identical_to_vnsim_run_of_that_point(reference_sweep):
    spec, out = reference_sweep
    for pt in spec.points:
        merged = sw.merged_stats(spec, out, pt.index)
        direct = vnsim.simulate(pt.scenario(), engine="reference")
        assert list(merged) == list(direct)
        for name in merged:
            assert differences(merged[name], direct.stats[name]) == [], (pt.index, name)


def _row_vs_summary(spec, out, pt, doc):
    df = results(out)
    for name, s in doc["schemes"].items():
        row = df[(df["point"] == pt.index) & (df["scheme"] == name)].iloc[0]
        assert row["runs"] == s["runs"]
        assert row["transmissions_per_run"] == s["transmissions_per_run"]
        assert row["tracking_error_L"] == s["tracking_error"]["L"]
        assert row["tracking_error_ci95_alpha_deg"] == s["tracking_error_ci95"]["alpha_deg"]
        if s["interval"]["mean"] is not None:
            assert row["interval_mean"] == s["interval"]["mean"]


def test_results_rows_equal_vnsim_run_summary(reference_sweep, tmp_path):
    spec, out = reference_sweep
    pt = spec.points[3]  # alphad 30, sigma 0.2
    base = tmp_path / "base.toml"
    base.write_text(BASE.replace("runs = 3", "runs = 4").replace('model = "alpha-L"', 'model = "alpha-L"\nalphad_deg = 30')
                    .replace('kind = "event"', 'kind = "event"\nsigma = 0.2'))
    res = runner.invoke(cli.app, ["run", str(base), "--out", str(tmp_path / "run"), "--engine", "reference"])
    assert res.exit_code == 0, res.output
    doc = json.loads((tmp_path / "run" / "summary.json").read_text())
    _row_vs_summary(spec, out, pt, doc)
    assert set(results(out)["scheme"]) == {"ST", "ET"} and len(results(out)) == 8


def test_results_do_not_depend_on_block(reference_sweep, tmp_path):
    _, out = reference_sweep
    f = make(tmp_path, SWEEP.replace("block = 2", "block = 3"))
    res = sw.run_sweep(sw.read_sweep(f, engine="reference"), tmp_path / "out", executor="serial")
    assert res.status == "complete" and res.tasks == 2 * 2 + 4 * 2  # blocks 0-2, 3
    pd.testing.assert_frame_equal(results(out), results(tmp_path / "out"))


def test_load_sweep_dataset_has_the_axes_as_dimensions(reference_sweep):
    _, out = reference_sweep
    ds = vnsim.load_sweep(out)
    assert ds["tracking_error_alpha_deg"].dims == ("vehicle.alphad_deg", "trigger.ET.sigma", "scheme")
    assert list(ds["vehicle.alphad_deg"].values) == [0, 30] and list(ds["scheme"].values) == ["ST", "ET"]
    df = results(out)
    row = df[(df["vehicle.alphad_deg"] == 30) & (df["trigger.ET.sigma"] == 0.1) & (df["scheme"] == "ET")].iloc[0]
    at = {"vehicle.alphad_deg": 30, "trigger.ET.sigma": 0.1, "scheme": "ET"}
    assert float(ds["tracking_error_alpha_deg"].sel(at)) == row["tracking_error_alpha_deg"]
    assert np.isfinite(row["tracking_error_alpha_deg"])
    assert ds.attrs["status"] == "complete" and ds.attrs["block"] == 2
    # ST is the same at both sigma values (the same fragments)
    st = ds["transmissions_per_run"].sel(scheme="ST").values
    assert np.array_equal(st[:, 0], st[:, 1])
    for col in ("tracking_error_ci95_L", "interval_frac_below_10ms_ci95_low", "failed_fraction_ci95_high"):
        assert col in ds


def test_zip_mode(tmp_path):
    f = make(tmp_path, SWEEP.replace("block = 2", 'block = 2\nmode = "zip"').replace("runs = 4", "runs = 2"))
    res = sw.run_sweep(sw.read_sweep(f, engine="reference"), tmp_path / "out", executor="serial")
    assert res.status == "complete"
    ds = vnsim.load_sweep(tmp_path / "out")
    assert ds["runs"].dims == ("point", "scheme") and ds.sizes["point"] == 2
    assert list(ds["vehicle.alphad_deg"].values) == [0, 30] and list(ds["trigger.ET.sigma"].values) == [0.1, 0.2]


# --- resume and the sweep directory -------------------------------------------------------------

def test_rerun_reuses_every_fragment_and_recomputes_missing_or_damaged(reference_sweep, tmp_path):
    spec_ref, out_ref = reference_sweep
    f = make(tmp_path)
    spec = sw.read_sweep(f, engine="reference")
    out = tmp_path / "out"
    first = sw.run_sweep(spec, out, executor="serial")
    assert (first.reused, first.computed) == (0, 12)
    again = sw.run_sweep(spec, out, executor="serial", resume=True)
    assert (again.reused, again.computed, again.status) == (12, 0, "complete")
    frags = sorted((out / "fragments").glob("*.npz"))
    assert len(frags) == 12
    frags[0].unlink()
    frags[1].write_bytes(frags[1].read_bytes()[:100])  # truncated by an outside hand
    third = sw.run_sweep(spec, out, executor="serial")
    assert (third.reused, third.computed) == (10, 2)
    pd.testing.assert_frame_equal(results(out), results(out_ref))
    doc = json.loads((out / "sweep.json").read_text())
    assert doc["status"] == "complete" and doc["reused"] == 10 and doc["computed"] == 2
    assert all(pt["complete"] for pt in doc["points"])
    assert not list(out.rglob(".*.tmp*"))


def test_different_sweep_refused_unless_force(tmp_path, serial_cli):
    f = make(tmp_path)
    out = tmp_path / "out"
    assert sweep_cli(f, out).exit_code == 0
    before = (out / "sweep.json").read_bytes()
    f.write_text(SWEEP.replace("values = [0.1, 0.2]", "values = [0.1, 0.3]"))
    res = sweep_cli(f, out)
    assert res.exit_code == 2 and "holds a different sweep" in res.output and "--force" in res.output
    assert (out / "sweep.json").read_bytes() == before
    # the base scenario is part of the definition too
    f.write_text(SWEEP)
    (tmp_path / "base.toml").write_text(BASE.replace("horizon = 0.2", "horizon = 0.3"))
    assert sweep_cli(f, out).exit_code == 2
    (tmp_path / "base.toml").write_text(BASE)
    f.write_text(SWEEP.replace("values = [0.1, 0.2]", "values = [0.1, 0.3]"))
    res = sweep_cli(f, out, "--force")
    assert res.exit_code == 0, res.output
    assert "8 tasks reused, 4 computed" in res.output  # ST and ET at sigma 0.1 are the same tasks


def test_directory_of_a_run_refused(tmp_path, serial_cli):
    f = make(tmp_path)
    out = tmp_path / "out"
    assert runner.invoke(cli.app, ["run", str(tmp_path / "base.toml"), "--out", str(out),
                                   "--engine", "reference"]).exit_code == 0
    res = sweep_cli(f, out)
    assert res.exit_code == 2 and "holds the results of a vnsim run" in res.output
    assert not (out / "sweep.json").exists()


def test_concurrent_sweep_refused(tmp_path, serial_cli):
    f = make(tmp_path)
    out = tmp_path / "out"
    lock = DirLock(out, "test")
    lock.open()
    try:
        res = sweep_cli(f, out)
        assert res.exit_code == 2 and f"another vnsim process (pid {os.getpid()})" in res.output
    finally:
        lock.close()
    assert not out.exists()


def test_bad_out_refused(tmp_path, serial_cli):
    f = make(tmp_path)
    (tmp_path / "afile").write_text("")
    for out, words in (("", "empty path"), (str(tmp_path / "afile" / "x"), "is a file"), ("/proc/x", "/proc")):
        res = sweep_cli(f, out)
        assert res.exit_code == 2 and words in res.output, res.output


# --- faults -------------------------------------------------------------------------------------

def test_failing_task_reported_with_its_point_sweep_continues(reference_sweep, tmp_path, serial_cli, monkeypatch):
    _, out_ref = reference_sweep
    monkeypatch.setenv(sweep_faults.FAIL_ENV, "30")
    monkeypatch.setattr(sw.driver, "run_task", sweep_faults.failing_task)
    f = make(tmp_path)
    out = tmp_path / "out"
    res = sweep_cli(f, out)
    assert res.exit_code == 1
    assert "task failed: point 2 (vehicle.alphad_deg=30, trigger.ET.sigma=0.1), ST, paths 0-1" in res.output
    assert "injected failure" in res.output
    last = [ln for ln in res.output.splitlines() if ln.startswith("error:")]
    assert len(last) == 1 and "at 2 point(s): point 2 (vehicle.alphad_deg=30, trigger.ET.sigma=0.1); " \
                               "point 3 (vehicle.alphad_deg=30, trigger.ET.sigma=0.2)" in last[0]
    doc = json.loads((out / "sweep.json").read_text())
    assert doc["status"] == "failed" and doc["incomplete_points"] == [2, 3]
    assert {f_["point"] for f_ in doc["failed"]} == {2, 3}
    # the other points are complete and equal to the uninterrupted sweep
    ref = results(out_ref)
    pd.testing.assert_frame_equal(results(out), ref[ref["point"] < 2].reset_index(drop=True))
    # fixed, the rerun computes only the failed tasks
    monkeypatch.setattr(sw.driver, "run_task", sweep_faults.run_task)
    res = sweep_cli(f, out)
    assert res.exit_code == 0 and "6 tasks reused, 6 computed, 0 failed" in res.output
    pd.testing.assert_frame_equal(results(out), ref)


def test_fragment_write_error_exit_1_finished_fragments_kept(tmp_path, serial_cli, monkeypatch):
    real, calls = sw.write_fragment, []

    def full(*a, **k):
        calls.append(1)
        if len(calls) == 4:
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
        return real(*a, **k)

    monkeypatch.setattr(sw.driver, "write_fragment", full)
    f = make(tmp_path)
    res = sweep_cli(f, tmp_path / "out")
    assert res.exit_code == 1
    errors = [ln for ln in res.output.splitlines() if ln.startswith("error:")]
    assert len(errors) == 1 and "No space left on device" in errors[0] and "rerun" in errors[0]
    assert "Traceback" not in res.output
    assert len(list((tmp_path / "out" / "fragments").glob("*.npz"))) == 3
    assert not list((tmp_path / "out").rglob(".*.tmp*"))
    monkeypatch.setattr(sw.driver, "write_fragment", real)
    res = sweep_cli(f, tmp_path / "out")
    assert res.exit_code == 0 and "3 tasks reused, 9 computed" in res.output


# --- real executors (worker processes, a dask cluster) -------------------------------------------

@pytest.mark.slow  # spawns worker processes
def test_local_process_pool_gives_the_same_results(reference_sweep, tmp_path):
    _, out_ref = reference_sweep
    f = make(tmp_path)
    res = sweep_cli(f, tmp_path / "out", "--workers", "2")
    assert res.exit_code == 0, res.output
    pd.testing.assert_frame_equal(results(tmp_path / "out"), results(out_ref))


@pytest.mark.slow  # spawns worker processes
def test_worker_killed_mid_task_is_retried(reference_sweep, tmp_path, monkeypatch):
    _, out_ref = reference_sweep
    monkeypatch.setenv(sweep_faults.DIE_ENV, str(tmp_path / "died"))
    f = make(tmp_path)
    res = sw.run_sweep(sw.read_sweep(f, engine="reference"), tmp_path / "out", executor="local", workers=2,
                       task_fn=sweep_faults.dying_task)
    assert (tmp_path / "died").exists()  # a worker did die
    assert res.status == "complete" and res.failed == []
    pd.testing.assert_frame_equal(results(tmp_path / "out"), results(out_ref))


def _need_dask():  # dask is in the [dist] extra: skip cleanly without it
    pytest.importorskip("dask.distributed")


@pytest.mark.slow
def test_dask_local_cluster_two_workers_gives_the_same_results(reference_sweep, tmp_path):
    _need_dask()
    _, out_ref = reference_sweep
    f = make(tmp_path)
    res = sweep_cli(f, tmp_path / "out", "--executor", "dask", "--workers", "2")
    assert res.exit_code == 0, res.output
    pd.testing.assert_frame_equal(results(tmp_path / "out"), results(out_ref))
    assert json.loads((tmp_path / "out" / "sweep.json").read_text())["executor"] == "dask"


@pytest.mark.slow
def test_dask_worker_killed_mid_task_is_retried(reference_sweep, tmp_path, monkeypatch):
    _need_dask()
    _, out_ref = reference_sweep
    monkeypatch.setenv(sweep_faults.DIE_ENV, str(tmp_path / "died"))
    f = make(tmp_path)
    res = sw.run_sweep(sw.read_sweep(f, engine="reference"), tmp_path / "out", executor="dask", workers=2,
                       task_fn=sweep_faults.dying_task)
    assert (tmp_path / "died").exists()
    assert res.status == "complete" and res.failed == []
    pd.testing.assert_frame_equal(results(tmp_path / "out"), results(out_ref))


@pytest.mark.slow
def test_dask_scheduler_address(reference_sweep, tmp_path):
    """--scheduler: connect to a cluster that is already running (here a LocalCluster)."""
    _need_dask()
    from dask.distributed import LocalCluster

    _, out_ref = reference_sweep
    f = make(tmp_path)
    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        res = sweep_cli(f, tmp_path / "out", "--executor", "dask", "--scheduler", cluster.scheduler_address)
    assert res.exit_code == 0, res.output
    pd.testing.assert_frame_equal(results(tmp_path / "out"), results(out_ref))


# --- kill -9 and SIGTERM part-way, then resume ---------------------------------------------------

BIG = SWEEP.replace("runs = 4", "runs = 16").replace("block = 2", "block = 2")


def _start(f, out):
    return subprocess.Popen([sys.executable, "-m", "vnsim", "sweep", str(f), "--out", str(out), "--engine",
                             "reference", "--workers", "2"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, start_new_session=True)


def _wait_fragments(out, n, proc, timeout=90):
    t0 = time.time()
    while time.time() - t0 < timeout:
        if len(list((out / "fragments").glob("*.npz"))) >= n if (out / "fragments").exists() else False:
            return
        assert proc.poll() is None, proc.communicate()
        time.sleep(0.02)
    raise AssertionError("no fragments appeared")


@pytest.fixture(scope="module")
def big_reference(tmp_path_factory):
    d = tmp_path_factory.mktemp("big")
    res = sw.run_sweep(sw.read_sweep(make(d, BIG), engine="reference"), d / "out", executor="serial")
    assert res.status == "complete" and res.tasks == 48
    return d / "out"


@pytest.mark.slow
def test_sigkill_part_way_then_resume_gives_identical_results(big_reference, tmp_path):
    f = make(tmp_path, BIG)
    out = tmp_path / "out"
    proc = _start(f, out)
    _wait_fragments(out, 3, proc)
    os.killpg(proc.pid, signal.SIGKILL)  # the driver and its workers, at once
    proc.wait()
    done = len(list((out / "fragments").glob("*.npz")))
    assert 3 <= done < 48
    assert json.loads((out / "sweep.json").read_text())["status"] == "running"
    res = sweep_cli(f, out, "--resume", "--workers", "2")
    assert res.exit_code == 0, res.output
    assert f"{done} tasks reused, {48 - done} computed" in res.output
    pd.testing.assert_frame_equal(results(out), results(big_reference))
    assert not list(out.rglob(".*.tmp*"))


@pytest.mark.slow
@pytest.mark.parametrize("sig, code", [(signal.SIGTERM, 143), (signal.SIGINT, 130)])
def test_signal_part_way_stops_soon_then_rerun_continues(big_reference, tmp_path, sig, code):
    f = make(tmp_path, BIG)
    out = tmp_path / "out"
    proc = _start(f, out)
    _wait_fragments(out, 3, proc)
    t0 = time.perf_counter()
    os.kill(proc.pid, sig)  # the driver only, as a batch scheduler or timeout sends it
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == code, err
    assert time.perf_counter() - t0 < 10
    assert "rerun the same command" in err and "Traceback" not in err
    doc = json.loads((out / "sweep.json").read_text())
    assert doc["status"] == "interrupted"
    res = sweep_cli(f, out)
    assert res.exit_code == 0, res.output
    pd.testing.assert_frame_equal(results(out), results(big_reference))


# --- vnsim reproduce's resumable simulations -----------------------------------------------------

def test_simulate_cached_resumes_and_equals_simulate(tmp_path, monkeypatch):
    import dataclasses

    scn = dataclasses.replace(vnsim.load_scenario({**__import__("tomllib").loads(BASE)}, runs=7), sample_paths=7)
    direct = vnsim.simulate(scn, engine="reference")
    import vnsim.engine as eng

    calls = []

    orig = eng.run_in_chunks

    def stop_after_three(*a, **k):
        calls.append(1)
        if len(calls) == 4:
            raise KeyboardInterrupt  # Ctrl-C in the 4th block
        return orig(*a, **k)

    monkeypatch.setattr(eng, "run_in_chunks", stop_after_three)
    with pytest.raises(KeyboardInterrupt):
        sw.simulate_cached(scn, "reference", tmp_path / "cache", block=3)
    assert len(list((tmp_path / "cache" / "fragments").glob("*.npz"))) == 3
    monkeypatch.setattr(eng, "run_in_chunks", orig)
    calls.clear()
    again, used = sw.simulate_cached(scn, "reference", tmp_path / "cache", block=3)
    assert used == "reference" and len(list((tmp_path / "cache" / "fragments").glob("*.npz"))) == 6
    for name in direct:
        assert differences(again[name], direct.stats[name]) == [], name
