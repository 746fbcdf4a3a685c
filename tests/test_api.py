"""The library API (vnsim.load_scenario, vnsim.simulate, the result objects) and its agreement with ``vnsim run``."""

from __future__ import annotations

import ast
import json
import math
import re
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

import vnsim
from vnsim import api
from vnsim.config import ConfigError, read_config

ROOT = Path(__file__).resolve().parents[1]
STATES = ROOT / "scenarios" / "paper" / "states.toml"
RUNS = 2


# --- load_scenario and overrides -----------------------------------------------------------------
def test_overrides_set_the_keys_before_validation():
    scn = vnsim.load_scenario("paper/states", runs=RUNS, overrides={
        "vehicle.alphad_deg": 30, "scenario.horizon": 0.5, "channel.power": 6.0, "quantizer.U0": 1.0,
        "trigger.ET.sigma": 0.2, "trigger.ST-markov.c": np.float64(2.5)})
    assert scn.model.alphad == pytest.approx(math.radians(30))
    assert (scn.horizon, scn.runs, scn.channel.power, scn.quantizer.U0) == (0.5, RUNS, 6.0, 1.0)
    trig = {t.name: t for t in scn.triggers}
    assert trig["ET"].sigma == 0.2 and trig["ST-markov"].c == 2.5
    plain = vnsim.load_scenario("paper/states")
    assert trig["periodic-40ms"] == {t.name: t for t in plain.triggers}["periodic-40ms"]  # the others as in the file
    # the scenario remembers the validated config it came from (the manifest records it)
    assert scn.config.vehicle.alphad_deg == 30 and scn.config.scenario.runs == RUNS
    assert plain.config.vehicle.alphad_deg == 20 and plain.runs == 100


def test_overrides_of_a_dict_source_leave_it_alone():
    import tomllib

    data = tomllib.loads(STATES.read_text())
    scn = vnsim.load_scenario(data, overrides={"vehicle.alphad_deg": 10, "trigger.ET.sigma": 0.3})
    assert scn.model.alphad == pytest.approx(math.radians(10))
    assert data["vehicle"]["alphad_deg"] == 20 and data["trigger"][2]["sigma"] == 0.1591


@pytest.mark.parametrize("key, words", [
    ("vehicl.alphad_deg", ["'vehicl.alphad_deg'", "unknown table 'vehicl'", "vehicle"]),
    ("trigger.EX.sigma", ["'trigger.EX.sigma'", "no trigger named 'EX'", "'ET'"]),
    ("trigger.sigma", ["'trigger.sigma'", "trigger.NAME.key"]),
    ("", ["unknown table"]),
])
def test_unknown_table_or_trigger_names_the_key(key, words):
    with pytest.raises(ConfigError) as err:
        vnsim.load_scenario("paper/states", overrides={key: 1.0})
    for w in words:
        assert w in str(err.value)


@pytest.mark.parametrize("key, value, edit", [
    ("vehicle.alphad_deg", 95, ("alphad_deg = 20.0", "alphad_deg = 95")),
    ("vehicle.L00", 3.0, ('model = "alpha-L"', 'model = "alpha-L"\nL00 = 3.0')),
    ("scenario.runs", 0, ("runs = 100", "runs = 0")),
    ("trigger.ET.sigma", "big", ("\nsigma = 0.1591", '\nsigma = "big"')),  # not the comment's
])
def test_bad_override_gives_the_message_of_the_file(tmp_path, key, value, edit):
    text = STATES.read_text()
    assert edit[0] in text
    bad = tmp_path / "states.toml"
    bad.write_text(text.replace(edit[0], edit[1], 1))
    with pytest.raises(ConfigError) as from_file:
        read_config(bad)
    good = tmp_path / "good.toml"
    good.write_text(text)
    with pytest.raises(ConfigError) as from_override:
        vnsim.load_scenario(good, overrides={key: value})
    # drop the file name, and the line an unknown key has in the file (an override has none)
    strip = lambda e: re.sub(r" \(line \d+\)", "", str(e.value).split(": ", 1)[1])  # noqa: E731
    assert strip(from_override) == strip(from_file)
    assert key.replace(".ET.", "[2].") in str(from_override.value)


# --- engine choice -----------------------------------------------------------------------------------
def test_engine_choice(monkeypatch):
    from vnsim.engine import fast, reference

    scn = vnsim.load_scenario("paper/states", runs=2)
    monkeypatch.setattr(fast, "supports", lambda s, t: t.name != "ET", raising=False)
    assert api.choose_engine(scn, "auto") == (reference, "reference")  # one engine for every scheme
    assert api.choose_engine(scn, "reference") == (reference, "reference")
    with pytest.raises(ValueError, match=r"fast engine cannot run scheme\(s\) 'ET'"):
        api.choose_engine(scn, "fast")
    monkeypatch.setattr(fast, "supports", lambda s, t: True, raising=False)
    assert api.choose_engine(scn, "auto") == (fast, "fast")
    assert api.choose_engine(scn, "fast") == (fast, "fast")
    with pytest.raises(ValueError, match="unknown value 'quick'"):
        api.choose_engine(scn, "quick")


def test_no_module_imports_the_cli():
    """The CLI is a client of the API: nothing in the package imports ``vnsim.cli``."""
    offenders = []
    for p in (ROOT / "src" / "vnsim").rglob("*.py"):
        if p.name == "__main__.py" and p.parent.name == "vnsim":
            continue  # the console entry point runs the CLI
        for node in ast.walk(ast.parse(p.read_text())):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom) and node.module:
                names = [node.module] + [f"{node.module}.{a.name}" for a in node.names]
            if any(n == "vnsim.cli" or n.startswith("vnsim.cli.") for n in names):
                offenders.append(str(p.relative_to(ROOT)))
    assert offenders == []


# --- results ----------------------------------------------------------------------------------------
def _short_file(tmp_path) -> Path:
    text = STATES.read_text()
    assert "horizon = 10.0" in text and "sample_paths = 5" in text
    p = tmp_path / "short.toml"
    p.write_text(text.replace("horizon = 10.0", "horizon = 1.0").replace("sample_paths = 5", "sample_paths = 2"))
    return p


@pytest.fixture(scope="module")
def short(tmp_path_factory):
    """paper/states over 1 s, 2 runs, 2 sample paths: the file and the API's result.

    On the fast engine (equal to the reference to the bit, tests/test_fast_engine.py): these tests are
    about the result's API, and the reference's 4 schemes cost ~5 s."""
    path = _short_file(tmp_path_factory.mktemp("api"))
    scn = vnsim.load_scenario(path, runs=RUNS)
    return path, scn, vnsim.simulate(scn, engine="fast")


@pytest.mark.slow  # a second run of 4 schemes × 2 paths × 1 s, through the CLI
def test_summary_equals_what_vnsim_run_writes(short, tmp_path):
    from vnsim.cli import app

    path, scn, res = short
    out = tmp_path / "cli"
    r = CliRunner().invoke(app, ["run", str(path), "--out", str(out), "--runs", str(RUNS), "--engine", "fast",
                                  "--no-plot"])
    assert r.exit_code == 0, r.output
    written = json.loads((out / "summary.json").read_text())
    written.pop("run_id")  # the id of the written set, not of the simulation
    assert json.loads(json.dumps(res.summary())) == written
    assert res.engine == written["engine"] == "fast" and res.partial is False
    for name in res:
        assert res[name].summary() == written["schemes"][name]
    # save() writes the same set of files with the same tables
    res.save(tmp_path / "api")
    assert sorted(p.name for p in (tmp_path / "api").iterdir()) == sorted(p.name for p in out.iterdir())
    import pyarrow.parquet as pq

    for f in out.glob("*.parquet"):
        assert pq.read_table(tmp_path / "api" / f.name).equals(pq.read_table(f)), f.name
    man_cli = json.loads((out / "manifest.json").read_text())
    man_api = json.loads((tmp_path / "api" / "manifest.json").read_text())
    assert man_api["config"] == man_cli["config"] and man_api["config"]["scenario"]["runs"] == RUNS


def test_results_writer_round_trip(short, tmp_path):
    _, scn, res = short
    doc = res.save(tmp_path / "out")
    written = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert written == json.loads(json.dumps(doc))
    written.pop("run_id")
    assert written == json.loads(json.dumps(res.summary()))
    man = json.loads((tmp_path / "out" / "manifest.json").read_text())
    assert man["config"] == json.loads(json.dumps(scn.config.model_dump()))
    with pytest.raises(Exception, match="results"):  # a second save into the same folder is refused
        res.save(tmp_path / "out")


def test_results_are_immutable(short):
    """A result is built complete and cannot be changed after (frozen types, read-only statistics)."""
    import dataclasses

    _, _, res = short
    with pytest.raises(dataclasses.FrozenInstanceError):
        res.partial = True
    with pytest.raises(dataclasses.FrozenInstanceError):
        res["ET"].stats = None
    with pytest.raises(TypeError):
        res.stats["ET"] = res.stats["ST-markov"]
    assert res.partial is False and res.stats["ET"].name == "ET"
    import pickle

    back = pickle.loads(pickle.dumps(res))
    assert list(back) == list(res) and back.summary() == res.summary()


@pytest.mark.parametrize("change", [{"runs": 1}, {"horizon": 0.5}, {"seed": 7, "name": "renamed", "sample_paths": 1}])
def test_replaced_scenario_is_what_the_manifest_records(short, tmp_path, change):
    """Provenance: ``dataclasses.replace`` then save and load gives the replaced scenario back, not the
    one its config was built from (docs/decisions.md#the-manifest-records-the-scenario-that-ran)."""
    import dataclasses

    _, scn, _ = short
    new = dataclasses.replace(scn, **change)
    assert new.config is scn.config  # replace carries the config along: save must not trust it
    res = vnsim.simulate(new, engine="fast")
    res.save(tmp_path / "out")
    man = json.loads((tmp_path / "out" / "manifest.json").read_text())
    for k, v in change.items():
        assert man["config"]["scenario"][k] == v
    back = vnsim.load_result(tmp_path / "out")
    assert back.scenario == new and back.scenario != scn
    assert {k: getattr(back.scenario, k) for k in change} == change
    assert back.summary() == res.summary()


def test_replaced_block_is_refused_before_writing(short, tmp_path):
    """A block replaced by hand has no config that builds it: save refuses (one line), writes nothing."""
    import dataclasses

    _, scn, res = short
    new = dataclasses.replace(scn, model=dataclasses.replace(scn.model, K_L=scn.model.K_L * 2))
    bad = vnsim.SimulationResult(new, dict(res.stats), res.engine, False)
    with pytest.raises(ConfigError, match=r"its model is not what its config builds.*overrides") as exc:
        bad.save(tmp_path / "out")
    assert "\n" not in str(exc.value)
    assert not (tmp_path / "out").exists()


def test_result_mapping_and_summary(short):
    _, scn, res = short
    assert list(res) == [t.name for t in scn.triggers] and len(res) == 4
    assert res.engine == "fast" and res.partial is False
    s = res["ST-markov"]
    assert s.stats.runs == RUNS and s.summary()["runs"] == RUNS
    doc = res.summary()
    assert doc["schemes"]["ST-markov"] == s.summary() and doc["engine"] == "fast"
    with pytest.raises(KeyError):
        res["nope"]


def test_samples_to_xarray(short):
    _, scn, res = short
    ds = res["ET"].samples.to_xarray()
    assert ds["L"].dims == ("path", "t") and ds.sizes == {"path": 2, "t": 1001}
    names = {"L", "alpha", "alpha_hat", "U"}
    assert names <= set(ds.data_vars)
    assert {n: ds[n].attrs["units"] for n in names} == {"L": "m", "alpha": "rad", "alpha_hat": "rad", "U": "rad"}
    assert ds["t"].attrs["units"] == "s" and ds["fail_time"].attrs["units"] == "s"
    np.testing.assert_array_equal(ds["path"], [0, 1])
    np.testing.assert_array_equal(ds["t"], np.arange(1001) * scn.dt)
    # radians stay radians: α(0) = −30°
    assert float(ds["alpha"].sel(path=0, t=0.0)) == pytest.approx(math.radians(-30))
    # the same numbers as the engine's sample arrays, by name
    raw = res["ET"].stats.samples[1]
    cols = res["ET"].stats.sample_names
    for n in names:
        np.testing.assert_array_equal(ds[n].sel(path=1).values, raw["state"][:, cols.index(n)])
    assert ds["failed"].dtype == bool and not ds["failed"].any()


def test_samples_of_a_model_whose_outputs_are_not_states():
    scn = vnsim.load_scenario("paper/states", runs=1, overrides={
        "vehicle.model": "unicycles", "scenario.horizon": 0.05, "scenario.sample_paths": 1})
    ds = vnsim.simulate(scn, engine="reference")["ET"].samples.to_xarray()
    states = ["px1", "py1", "theta1", "px2", "py2", "theta2"]
    assert [n for n in ds.data_vars][:10] == states + ["L", "alpha", "alpha_hat", "U"]
    assert ds["theta1"].attrs["units"] == "rad" and ds["L"].attrs["units"] == "m"
    # L and α are the model's outputs of the stored poses
    x = np.stack([ds[n].values[0] for n in states], axis=-1)
    np.testing.assert_array_equal(np.stack([ds["L"].values[0], ds["alpha"].values[0]], axis=-1),
                                  scn.model.outputs(x))
    assert float(ds["L"][0, 0]) == pytest.approx(15.0) and float(ds["alpha"][0, 0]) == pytest.approx(math.radians(-30))


def test_transmissions_to_pandas(short):
    _, scn, res = short
    df = res["ST-markov"].transmissions.to_pandas()
    assert list(df.columns) == ["path", "link", "t", "R", "U_before", "saturated"]
    assert (df["link"] == 1).all() and df.attrs["units"]["U_before"] == "rad" and df.attrs["units"]["t"] == "s"
    assert df["R"].dtype.kind == "i" and df["saturated"].dtype == bool
    assert set(df["path"]) == {0, 1}
    assert df.groupby("path")["t"].min().tolist() == [0.0, 0.0]  # every scheme transmits at t = 0
    assert df["R"].between(0, scn.quantizer.packets).all() and (df["U_before"] > 0).all()
    raw = res["ST-markov"].stats.samples[0]["tx"]
    first = df[df["path"] == 0]
    np.testing.assert_array_equal(first[["t", "R", "U_before", "saturated"]].to_numpy(float), raw)
    # the intervals of one path are those the statistics pooled (here: both sample paths are all runs' first two)
    tx = res["ST-markov"].transmissions.of(0)
    assert tx.intervals.min() >= res["ST-markov"].stats.interval_min


def test_to_pandas_one_row_per_scheme(short):
    _, _, res = short
    df = res.to_pandas()
    assert list(df.index) == list(res) and df.index.name == "scheme"
    doc = res.summary()["schemes"]
    for name in res:
        row, s = df.loc[name], doc[name]
        assert row["runs"] == s["runs"] and row["interval_mean"] == s["interval"]["mean"]
        assert row["tracking_error_alpha_deg"] == s["tracking_error"]["alpha_deg"]
        assert row["final_L_min"] == s["final"]["L"][0]
        assert [row[f"R_{r}"] for r in range(5)] == s["R_distribution"]
    assert all(np.issubdtype(df[c].dtype, np.number) for c in ("runs", "interval_min", "tracking_error_L"))


def test_plot_returns_a_figure(short):
    from matplotlib.figure import Figure

    _, scn, res = short
    fig = res.plot()
    assert isinstance(fig, Figure)
    top_L, top_alpha, bars, rates = fig.axes[:4]
    assert len(top_L.lines) == 2 * len(res) + 1  # max, min per scheme + set-point
    assert top_alpha.get_ylabel() == "α (deg)"
    assert len(bars.patches) == 11 * len(res)  # 10 bins of 10 ms + overflow, per scheme
    assert len(rates.lines) == len(res)  # transmissions per second over time, per scheme
    lo = np.degrees(np.nanmin(res["ET"].stats.env_min[:, 1]))
    et_min = next(l for l in top_alpha.lines if l.get_label() == "_ET min")
    assert np.nanmin(et_min.get_ydata()) == pytest.approx(lo)


