"""CLI and config: the user-facing contract of SPEC 9."""

from __future__ import annotations

import json
import math
import tomllib
from pathlib import Path

import pytest
from helpers import edit, small_scenario_toml, write
from typer.testing import CliRunner

from vnsim.cli import app
from vnsim.config import ConfigError, bundled_scenarios, parse_config, read_config

ROOT = Path(__file__).resolve().parents[1]
STATES = ROOT / "scenarios" / "paper" / "states.toml"
runner = CliRunner()

SMALL = small_scenario_toml(name="small", horizon=0.5, runs=3, sample_paths=2)


BAD = {
    # kind of bad input: (edit of SMALL, key the message must name, words it must contain)
    "unknown top-level key": (("[scenario]", "[scenari]"), "scenari", "unknown key"),
    "unknown nested key": (('model = "alpha-L"', 'model = "alpha-L"\nL00 = 3.0'), "vehicle.L00", "unknown key"),
    "unknown trigger key": (('kind = "event"', 'kind = "event"\nsigmaa = 0.2'), "trigger[1].sigmaa", "unknown key"),
    "wrong type": (("runs = 3", 'runs = "3"'), "scenario.runs", "integer"),
    "wrong type bool": (("runs = 3", "runs = true"), "scenario.runs", "integer"),
    "out of range": (("runs = 3", "runs = 0"), "scenario.runs", "greater than or equal to 1"),
    "negative dt": (("horizon = 0.5", "horizon = 0.5\ndt = -0.001"), "scenario.dt", "greater than 0"),
    "bad enum": (('G = "markov"', 'G = "markovv"'), "trigger[0].G", "'sdebb' or 'markov'"),
    "bad model": (('model = "alpha-L"', 'model = "alpha-M"'), "vehicle", "alpha-L"),
    "bad channel": (('model = "gilbert-elliott"', 'model = "rayleigh"'), "channel", "gilbert-elliott"),
    "bad received": (('model = "gilbert-elliott"', 'model = "gilbert-elliott"\nreceived = "all"'),
                     "channel.received", "'prefix' or 'count'"),
    "bad slot": (('model = "gilbert-elliott"', 'model = "gilbert-elliott"\nslot = "never"'), "channel.slot", "none"),
    "angle out of range": (('model = "alpha-L"', 'model = "alpha-L"\nalpha0_deg = 95.0'),
                           "vehicle.alpha0_deg", "less than 90"),
    "missing key": (('G = "markov"\n', ""), "trigger[0].G", "required"),
    "rho and w1": (('c = 3.33717', 'c = 3.33717\nrho = 1.0\nw1 = 1.0\nw2 = 2.0'), "trigger[0]", "either rho"),
    "duplicate names": (('name = "ET"', 'name = "ST"'), "trigger.name", "unique"),
    "infinite value": (("horizon = 0.5", "horizon = inf"), "scenario.horizon", "finite"),
    "nan value": (('model = "alpha-L"', 'model = "alpha-L"\nL0 = nan'), "vehicle.L0", "finite number"),
    "too many steps": (("horizon = 0.5", "horizon = 1e6"), "scenario", "at most"),
    "T_floor below dt": (('c = 3.33717', 'c = 3.33717\nT_floor = 1e-5'), "trigger[0].T_floor", ">= scenario.dt"),
    "missing model": (('model = "alpha-L"', 'L0 = 15.0'), "vehicle.model", "'alpha-L', 'unicycles', 'linear'"),
    "zero certified bound": (('model = "alpha-L"', 'model = "alpha-L"\nleader_speed_gain = 0.0\nleader_turn_gain = 0.0'),
                             "trigger[0].L_e", "L_e > 0"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_input_exit_2_names_key_writes_nothing(tmp_path, case):
    (old, new), key, words = BAD[case]
    p = write(tmp_path, edit(SMALL, old, new))
    out = tmp_path / "out"
    res = runner.invoke(app, ["run", str(p), "--out", str(out)])
    assert res.exit_code == 2, res.output
    assert "Traceback" not in res.output
    assert key in res.output, res.output
    assert words in res.output, res.output
    assert not out.exists()


def test_unreadable_and_invalid_files(tmp_path):
    out = tmp_path / "out"
    for args, words in (
        ([str(tmp_path / "missing.toml")], "cannot read"),
        ([str(write(tmp_path, "[scenario\nname=1", "broken.toml"))], "not valid TOML"),
        ([str(tmp_path)], "cannot read"),  # a directory
    ):
        res = runner.invoke(app, ["run", *args, "--out", str(out)])
        assert res.exit_code == 2, res.output
        assert words in res.output and "Traceback" not in res.output
    assert not out.exists()


def test_bad_options_exit_2(tmp_path):
    p = write(tmp_path, SMALL)
    for extra in (["--runs", "0"], ["--engine", "turbo"]):
        res = runner.invoke(app, ["run", str(p), "--out", str(tmp_path / "o"), *extra])
        assert res.exit_code == 2, res.output
    (tmp_path / "file").write_text("x")
    res = runner.invoke(app, ["run", str(p), "--out", str(tmp_path / "file")])
    assert res.exit_code == 2 and "not a directory" in res.output


def test_run_writes_spec9_summary(tmp_path):
    p = write(tmp_path, SMALL)
    out = tmp_path / "out"
    res = runner.invoke(app, ["run", str(p), "--out", str(out), "--engine", "reference"])
    assert res.exit_code == 0, res.output
    doc = json.loads((out / "summary.json").read_text())
    assert set(doc["schemes"]) == {"ST", "ET"}
    for s in doc["schemes"].values():
        for k in ("runs", "failed_runs", "saturations", "transmissions_per_run", "interval", "received_mean",
                  "tracking_error", "final", "time_outside_omega"):
            assert k in s
        assert set(s["interval"]) >= {"min", "mean", "frac_below_10ms", "histogram"}
        assert len(s["interval"]["histogram"]["edges"]) == 11
        assert len(s["interval"]["histogram"]["counts"]) == 11
        assert set(s["tracking_error"]) == {"L", "alpha_deg"}
        assert set(s["final"]) == {"L", "alpha_deg"}
        assert s["runs"] == 3 and s["saturations"] == 0
        # the distribution of R over transmissions has one bin per packet count
        assert len(s["R_distribution"]) == 5
        assert sum(s["R_distribution"]) == pytest.approx(s["transmissions_per_run"] * s["survivors"])
    # α at t = 0 is −30°: tracking error in α is in degrees, so it exceeds 1 (radians would not)
    assert doc["schemes"]["ST"]["tracking_error"]["alpha_deg"] > 10
    man = json.loads((out / "manifest.json").read_text())
    assert man["seed"] == 0 and man["versions"]["numpy"]
    assert man["resolved_blocks"]["triggers"][0]["L_e"] == pytest.approx(3.0)
    import pyarrow.parquet as pq

    samples = pq.read_table(out / "samples.parquet")
    assert set(samples.column("path").to_pylist()) == {0, 1}
    assert samples.num_rows == 2 * 2 * 501  # 2 schemes × 2 sample paths × grid points
    first = samples.column("alpha_deg").to_pylist()[0]
    assert first == pytest.approx(-30.0)
    tx = pq.read_table(out / "transmissions.parquet")
    assert min(tx.column("t").to_pylist()) == 0.0


def test_run_draws_summary_png_by_default_and_no_plot_skips_it(tmp_path):
    """Issue 30: ``vnsim run`` writes ``summary.png`` unless ``--no-plot``; ``--plot`` is kept (a no-op)."""
    p = write(tmp_path, SMALL)
    res = runner.invoke(app, ["run", str(p), "--out", str(tmp_path / "d"), "--engine", "reference"])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "d" / "summary.png").is_file() and "summary.png" in res.output
    res = runner.invoke(app, ["run", str(p), "--out", str(tmp_path / "n"), "--engine", "reference", "--no-plot"])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "n" / "summary.json").is_file() and not (tmp_path / "n" / "summary.png").exists()
    assert "summary.png" not in res.output
    res = runner.invoke(app, ["run", str(p), "--out", str(tmp_path / "p"), "--engine", "reference", "--plot"])
    assert res.exit_code == 0 and (tmp_path / "p" / "summary.png").is_file()


def test_run_stopped_by_a_signal_writes_the_set_without_the_figure(tmp_path, monkeypatch):
    """After Ctrl-C or SIGTERM the set is written and the figure's seconds are not spent: one line says so."""
    import signal

    from vnsim import cli, interrupts

    real = cli.simulate

    def stopped(*a, **k):
        res = real(*a, **k)
        interrupts._state.signum = signal.SIGINT  # as the handler records a Ctrl-C during the run
        return res

    monkeypatch.setattr(cli, "simulate", stopped)
    p = write(tmp_path, SMALL)
    res = runner.invoke(app, ["run", str(p), "--out", str(tmp_path / "o"), "--engine", "reference"])
    assert res.exit_code == 130, res.output
    assert (tmp_path / "o" / "summary.json").is_file() and not (tmp_path / "o" / "summary.png").exists()
    assert f"summary.png not drawn (interrupted); vnsim plot {tmp_path / 'o'} draws it" in res.output


@pytest.mark.parametrize("case", ["bad key", "bad --set", "bad --engine"])
def test_run_bad_input_writes_no_figure_and_no_directory(tmp_path, case):
    p = write(tmp_path, edit(SMALL, "[scenario]", "[scenari]") if case == "bad key" else SMALL)
    extra = {"bad key": [], "bad --set": ["--set", "scenario.runs=0"], "bad --engine": ["--engine", "fastest"]}[case]
    out = tmp_path / "out"
    res = runner.invoke(app, ["run", str(p), "--out", str(out), *extra])
    assert res.exit_code == 2, res.output
    assert len(res.output.strip().splitlines()) == 1 and "Traceback" not in res.output
    assert not out.exists()


def test_runs_override_and_determinism(tmp_path):
    p = write(tmp_path, SMALL)
    docs = []
    for name in ("a", "b"):
        res = runner.invoke(app, ["run", str(p), "--out", str(tmp_path / name), "--runs", "2", "--engine", "reference"])
        assert res.exit_code == 0, res.output
        docs.append(json.loads((tmp_path / name / "summary.json").read_text()))
    assert docs[0]["schemes"]["ST"]["runs"] == 2
    assert docs[0].pop("run_id") != docs[1].pop("run_id")  # each run has its own id (the completion record's)
    assert docs[0] == docs[1]


def test_bundled_scenarios_valid_and_listed():
    files = bundled_scenarios()
    names = {f.stem for f in files}
    assert {"states", "deep-fade"} | {f"alphad-{a:02d}" for a in range(0, 60, 10)} <= names
    for f in files:
        cfg = read_config(f)
        if f.parent.name != "paper":  # the paper's scenarios run its four schemes; others choose their own
            continue
        kinds = sorted({(t.kind, getattr(t, "G", None)) for t in cfg.trigger})
        assert kinds == [("event", None), ("periodic", None), ("self", "markov"), ("self", "sdebb")]
    res = runner.invoke(app, ["scenarios"])
    assert res.exit_code == 0 and "paper/states" in res.output


def test_sweep_files_differ_only_in_alphad():
    base = tomllib.loads((ROOT / "scenarios/paper/alphad-00.toml").read_text())
    for a in range(10, 60, 10):
        d = tomllib.loads((ROOT / f"scenarios/paper/alphad-{a:02d}.toml").read_text())
        assert d["vehicle"].pop("alphad_deg") == a
        d["scenario"].pop("name"), d["scenario"].pop("description")
        b = json.loads(json.dumps(base))
        b["vehicle"].pop("alphad_deg"), b["scenario"].pop("name"), b["scenario"].pop("description")
        assert d == b


def test_bundled_c_is_the_calibration():
    """The c written in the bundled files is what --calibrate-c 0.04 gives (SPEC 8.1)."""
    from vnsim.theory import calibrate_c

    scn = read_config(STATES).build()
    L0, a0 = 15.0, math.radians(-30.0)
    import numpy as np

    for t in scn.triggers:
        if t.kind == "self":
            G0 = float(t.G_value(scn.channel, np.array([L0]), np.array([a0]))[0])
            assert t.c == pytest.approx(calibrate_c(G0, t.L_e, t.rho, 0.04), rel=1e-5)


def test_design_command(tmp_path):
    res = runner.invoke(app, ["design", str(STATES), "--calibrate-c", "0.04"])
    assert res.exit_code == 0, res.output
    assert "VIOLATED" in res.output  # the paper's h, γ do not bound its channel (SPEC 8.2)
    assert "7.7718" in res.output and "3.33717" in res.output
    res = runner.invoke(app, ["design", str(STATES), "--calibrate-c", "10"])
    assert res.exit_code == 2 and "c < 0" in res.output and "Traceback" not in res.output


def test_parse_config_defaults_resolve():
    cfg = parse_config(tomllib.loads(SMALL))
    scn = cfg.build()
    st = scn.triggers[0]
    assert st.L_e == pytest.approx(0.8 + 2.2) and st.rho == 1.0 and st.T_floor == scn.dt
    with pytest.raises(ConfigError, match="trigger"):
        parse_config({"vehicle": {"model": "alpha-L"}, "channel": {"model": "ideal"}, "trigger": []})


# --- nothing silent (issue 30): a line before each long step, off a terminal too -----------------------

def test_warmup_announces_each_variant_before_it_compiles_or_loads(monkeypatch, capsys):
    from vnsim import cli
    from vnsim.engine import fast

    calls = []

    def fake_warmup(scn):  # the long step: what was on stderr when it began
        calls.append((tuple(t.name for t in scn.triggers), capsys.readouterr().err))
        return [(fast.variant_name(scn, scn.triggers[0]), False, 0.0)]

    monkeypatch.setattr(fast, "warmup", fake_warmup)
    cli.warmup(["paper/states"])
    (names, err), = calls  # paper/states' four triggers share one kernel variant
    assert len(names) == 1
    lines = err.strip().splitlines()
    assert lines[0] == "warmup: 1 scenario: compiling or loading the fast engine's kernels"
    assert lines[-1].startswith("paper/states: alpha-L × ") and lines[-1].endswith(("…", "in this process"))
    assert "cached in 0.0 s" in capsys.readouterr().out


def test_reproduce_says_what_it_starts_before_the_first_simulation(tmp_path, monkeypatch, capsys):
    from vnsim import cli
    from vnsim.experiments.reproduce import pipeline

    class Stop(Exception):
        pass

    seen = []

    def first(*a, **k):
        seen.append(capsys.readouterr().out)
        raise Stop

    monkeypatch.setattr(pipeline, "_simulate", first)
    with pytest.raises(Stop):
        cli.reproduce(out=tmp_path / "r", runs=None, quick=True, engine="auto")
    assert seen[0].startswith(f"vnsim reproduce → {tmp_path / 'r'}")
    assert "[1/7] fig:states — paper/states" in seen[0]
