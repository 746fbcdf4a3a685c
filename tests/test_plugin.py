"""Blocks from outside the package: the entry-point plugin tests/plugin_pkg (a model, a channel, a trigger),
versioned tags, plugin failures, and ``vnsim.check_model``/``check_channel``/``check_trigger``."""

from __future__ import annotations

import contextlib
import dataclasses
import inspect
import math
import sys
import tomllib
from pathlib import Path
from typing import Literal

import numpy as np
import pytest
from math import exp
from numpy import sqrt

import vnsim
from vnsim import checks, registry
from vnsim.config import ConfigError, Strict, parse_config, read_config, read_toml
from vnsim.dynamics.base import ErrorBound, ModelMath, VehicleModel

PKG = Path(__file__).resolve().parent / "plugin_pkg"
SCENARIO = PKG / "scalar.toml"
SHIPPED_MODELS = "'alpha-L', 'unicycles', 'linear', 'platoon'"


def _fake_install(where: Path, name: str, version: str, entry_points: dict) -> None:
    """What ``pip install`` leaves for importlib.metadata: a dist-info directory with the entry points."""
    dist = where / f"{name.replace('-', '_')}-{version}.dist-info"
    dist.mkdir(parents=True)
    (dist / "METADATA").write_text(f"Metadata-Version: 2.1\nName: {name}\nVersion: {version}\n")
    lines = "".join(f"{k} = {v}\n" for k, v in entry_points.items())
    (dist / "entry_points.txt").write_text(f"[{registry.ENTRY_POINT_GROUP}]\n{lines}")


@contextlib.contextmanager
def installed(tmp_path, monkeypatch, entry_points=None):
    """The plugin as installed (its pyproject's entry points, unless others are given), its kinds
    registered for the ``with`` block only."""
    registry.load_plugins()  # the ones really installed, before this one is visible (temporary() keeps them)
    project = tomllib.loads((PKG / "pyproject.toml").read_text())["project"]
    eps = entry_points if entry_points is not None else project["entry-points"][registry.ENTRY_POINT_GROUP]
    _fake_install(tmp_path / "site", project["name"], project["version"], eps)
    monkeypatch.syspath_prepend(str(tmp_path / "site"))
    monkeypatch.syspath_prepend(str(PKG))
    with registry.temporary():
        yield registry.load_plugins(force=True)


@pytest.fixture
def plugin(tmp_path, monkeypatch):
    with installed(tmp_path, monkeypatch) as loaded:
        yield loaded


def test_the_plugin_registers_through_its_entry_point_and_toml_names_its_kinds(plugin):
    assert plugin["scalar"] is None  # loaded without error
    kinds = {f: registry.get(f, t) for f, t in (("model", "scalar"), ("channel", "bernoulli-v1"),
                                                 ("trigger", "threshold"))}
    assert {k.block.__module__ for k in kinds.values()} == {"vnsim_scalar"}
    assert registry.tags("model")[-1] == "scalar" and registry.get("model", "scalar-v0") is kinds["model"]
    assert kinds["model"].description == "A scalar plant under state feedback over the network: ``dx/dt = a x − k x̂ + w``."
    cfg = read_config(SCENARIO)
    scn = cfg.build()
    assert type(scn.model).__name__ == "Scalar" and scn.model.M == 0.05
    assert type(scn.channel).__name__ == "Bernoulli" and scn.channel.success == 0.7 and scn.channel.packets == 6
    assert [(type(t).__name__, t.name, t.eta) for t in scn.triggers] == [("Threshold", "TH", 0.02)]
    # the validated config is a ScenarioConfig, pickles by value (sweep workers) and records the tags
    import pickle

    assert isinstance(cfg, vnsim.config.ScenarioConfig) and pickle.loads(pickle.dumps(cfg)) == cfg
    assert cfg.model_dump()["vehicle"]["model"] == "scalar"


def test_a_kind_registered_after_import_is_read_by_the_next_validation():
    doc = {"vehicle": {"model": "alpha-L"}, "channel": {"model": "ideal"}, "trigger": [{"name": "a", "kind": "late"}]}
    with pytest.raises(ConfigError, match="trigger\\[0\\]: unknown value 'late'; allowed: 'self', 'event'"):
        parse_config(doc)

    class Late(Strict):
        name: str
        kind: Literal["late"]
        period: float = 0.1

        def build(self, model, sdebb, dt):
            return vnsim.triggers.Periodic(self.name, self.period)

    with registry.temporary():
        vnsim.register_trigger("late", Late, vnsim.triggers.Periodic, "periodic, registered late")
        assert parse_config(doc).build().triggers[0].period == 0.1
        with pytest.raises(ConfigError, match=r"trigger\[0\]\.perod: unknown key; did you mean 'period'\?"):
            parse_config({**doc, "trigger": [{"name": "a", "kind": "late", "perod": 1.0}]})
    with pytest.raises(ConfigError, match="unknown value 'late'"):  # gone with the with block
        parse_config(doc)
    with pytest.raises(TypeError, match=r"ScenarioConfig.model_validate\(dict\) or vnsim.config.parse_config"):
        vnsim.config.ScenarioConfig(**doc)  # its fields are the registry's unions only when it validates


def test_without_the_plugin_its_tags_are_unknown():
    with pytest.raises(ConfigError) as err:
        read_config(SCENARIO)
    assert f"vehicle: unknown value 'scalar'; allowed: {SHIPPED_MODELS}" in str(err.value)


def test_versions_a_bare_tag_is_version_0(plugin):
    doc = read_toml(SCENARIO)
    doc["vehicle"]["model"] = "scalar-v0"
    assert parse_config(doc).vehicle.model == "scalar"  # recorded as registered
    doc["channel"]["model"] = "bernoulli"  # version 0, which the plugin does not register
    with pytest.raises(ConfigError) as err:
        parse_config(doc)
    assert str(err.value) == ("<scenario>: channel: unknown value 'bernoulli'; allowed: 'gilbert-elliott', "
                              "'iid-outage', 'ideal', 'bernoulli-v1'; did you mean 'bernoulli-v1'?")
    assert registry.split_tag("bernoulli-v1") == ("bernoulli", 1) and registry.canonical("ideal") == "ideal-v0"
    k = registry.get("channel", "bernoulli-v1")
    # a published tag keeps its meaning: another schema for it is refused, a new version is not
    other = type("Other", (k.schema,), {"__module__": __name__})
    with pytest.raises(ValueError, match="already registered .*register a new version, e.g. 'bernoulli-v2'"):
        vnsim.register_channel("bernoulli-v1", other, k.block)
    with pytest.raises(ValueError, match="name different kinds"):
        vnsim.register_channel("bernoulli-v2", k.schema, k.block)
    bad = type("Bad", (Strict,), {"__annotations__": {"model": Literal["x-v01"]}, "build": lambda self: None})
    with pytest.raises(ValueError, match="tag 'x-v01' is not a valid tag .*no leading zeros"):
        vnsim.register_model("x-v01", bad, k.block)
    with pytest.raises(TypeError, match="must be a pydantic model"):
        vnsim.register_model("x", dict, k.block)


def test_a_plugin_that_fails_is_named_and_the_rest_works(tmp_path, monkeypatch):
    with pytest.warns(registry.PluginWarning, match=r"plugin 'broken' \(vnsim_no_such_module:register, "
                                                    r"distribution vnsim-scalar\) failed to load.*ModuleNotFoundError"):
        with installed(tmp_path, monkeypatch, {"broken": "vnsim_no_such_module:register"}) as loaded:
            assert loaded["broken"].startswith("ModuleNotFoundError: No module named 'vnsim_no_such_module'")
            with pytest.raises(ConfigError) as err:
                read_config(SCENARIO)
            assert (f"vehicle: unknown value 'scalar'; allowed: {SHIPPED_MODELS}; plugin(s) that failed to load: "
                    "'broken' (ModuleNotFoundError") in str(err.value)
            assert vnsim.load_scenario("paper/states").name == "paper-states"  # the shipped kinds still work
    assert registry.plugin_failures() == ""


# --- check_* without the engines: the static rules -----------------------------------------------------
def _bad_rhs(x, xh, w, p, out):
    if x[0] > 0.0:
        out[0] = -x[0]
    else:
        out[0] = x[0] ** 3
    out[0] = out[0] + np.hypot(xh[0], w[0]) + math.exp(p[0])


def _bad_out(x, p, out):
    m = np.abs(x[0])
    out[0] = np.tanh(m) if m > 1.0 else np.power(m, 2.0) + 2.0 ** -3 + m ** 2
    out[0] = np.where(0.0 < m < 1.0, sqrt(m), exp(m))


def _ok_state(x, p):
    return 4.0 + 0.0 * x[0], 0.0 * x[0]


def _ok(x, p, out):
    for c in range(len(x)):  # loops over components and tests of constants are fine
        out[c] = np.where(x[c] > p[0], x[c], 0.0) if p[1] > 0 else x[c]


@dataclasses.dataclass(frozen=True)
class Bad(VehicleModel):
    state_names = output_names = tx_names = ("x",)
    state_units = output_units = tx_units = ("m",)
    n_dist = 1
    math = ModelMath(rhs=_bad_rhs, predictor=lambda x, xh, p, out: None, measured=_ok, outputs=_bad_out,
                     channel_state=_ok_state)
    n_tx = 1

    def params(self):
        return np.zeros(2)

    def initial_state(self):
        return np.ones(1)

    def initial_estimate(self):
        return np.zeros(1)

    setpoint = np.zeros(1)

    def error_bound(self):
        return ErrorBound(L_e=1.0)


def _line(fn, text):
    src, first = inspect.getsourcelines(fn)
    return first + next(i for i, s in enumerate(src) if text in s)


def test_check_model_names_every_broken_rule_with_its_function_and_line():
    with pytest.raises(checks.BlockCheckError) as err:
        vnsim.check_model(Bad())
    lines = str(err.value).splitlines()
    assert lines[0] == "Bad breaks 9 rule(s) of the block math:"
    where = {fn: f"test_plugin.{fn.__name__} ({__file__}:" for fn in (_bad_rhs, _bad_out)}
    want = [
        (_bad_rhs, "if x[0] > 0.0", "`if` on a value of the state (x)"),
        (_bad_rhs, "x[0] ** 3", "`**`: the operator is not bound"),
        (_bad_rhs, "np.hypot", "np.hypot: not allowed in block math"),
        (_bad_rhs, "np.hypot", "math.exp: not bound"),
        (_bad_out, "np.tanh", "`x if c else y` on a value of the state (m)"),
        (_bad_out, "np.tanh", "np.tanh: NumPy's and numba's bits differ"),
        (_bad_out, "0.0 < m < 1.0", "a chained comparison `a < x < b`"),
        (_bad_out, "0.0 < m < 1.0", "sqrt: a NumPy function imported by name is not bound"),
        (_bad_out, "0.0 < m < 1.0", "exp: math's function imported by name is not bound"),
    ]
    for fn, text, msg in want:
        assert any(s.strip().startswith(f"{where[fn]}{_line(fn, text)}): {msg}") for s in lines[1:]), (text, msg)
    assert not any("_ok" in s for s in lines)  # _ok: a test of a constant, loops over components


def test_check_refuses_a_block_without_math_and_a_helper_reached_through_a_module():
    with pytest.raises(checks.BlockCheckError, match="Periodic: no class attribute `math`"):
        vnsim.check_trigger(type("Periodic", (), {"name": "x"})())

    def fires(e, xbar, tp):
        return checks.np.abs(e[0]) > tp[0]  # reached as an attribute of a module

    cls = type("T", (), {"math": vnsim.triggers.TriggerMath(schedule=lambda *a: (np.inf, False), fires=fires)})
    assert checks.static_violations({fires: True}) == [
        f"{__name__}.{fires.__qualname__} ({__file__}:{_line(fires, 'checks.np')}): checks.np: "
        "a module reached through a module attribute is the real one (the binding replaces only the global "
        "name np); use np directly"]
    assert cls  # (the class only carries the math)


def test_bitwise_differences_compares_bytes():
    from vnsim.metrics import SchemeStats

    a = SchemeStats("s", "periodic", 1.0, 0.001, 4, ("x",), ("m",), final_min=np.array([0.0]),
                    final_max=np.array([np.nan]))
    assert checks.bitwise_differences(a, dataclasses.replace(a)) == []
    b = dataclasses.replace(a, final_min=np.array([-0.0]))
    assert checks.bitwise_differences(a, b) == ["final_min"]  # np.array_equal would call them equal
    assert checks.bitwise_differences(a, dataclasses.replace(a, interval_min=-math.inf)) == ["interval_min"]


def test_the_shipped_blocks_follow_the_rules():
    for k in registry.kinds():
        assert checks.static_violations(checks.math_functions(k.block, k.family)) == [], k.tag


# --- both engines ---------------------------------------------------------------------------------------
@pytest.mark.slow
def test_the_plugin_scenario_runs_bitwise_equal_on_both_engines_and_passes_the_checks(plugin):
    """A model, a channel and a trigger from outside the package, from a TOML file (cold compile ~1 min)."""
    scn = vnsim.load_scenario(str(SCENARIO))
    ref, fast = vnsim.simulate(scn, engine="reference"), vnsim.simulate(scn, engine="fast")
    assert (ref.engine, fast.engine) == ("reference", "fast")
    a, b = ref["TH"].stats, fast["TH"].stats
    assert checks.bitwise_differences(a, b) == []
    assert a.runs == 6 and a.failed_runs == 0 and a.transmissions > 6
    assert int(a.R_counts.sum()) == a.transmissions
    assert int(a.R_counts[0]) > 0  # the channel loses packets (success 0.7)...
    # ...and x(1) stays near the loop's nominal x0 e^{(a − k) t}: the deviation is at most
    # ∫ e^{−1.5 (1 − s)} (k |e| + |w|) ds <= (k η + M) / 1.5 = 0.06 while |e| <= η (a loss delays by one dt)
    nominal = math.exp(-1.5)
    assert max(abs(a.final_min[0] - nominal), abs(a.final_max[0] - nominal)) < 0.07
    for report in (vnsim.check_model(scn.model, scn.channel, scn.triggers),
                   vnsim.check_channel(scn.channel, scn.model, scn.triggers),
                   vnsim.check_trigger(scn.triggers[0], scn.model, scn.channel)):
        assert report.schemes == ("TH",) and report.fields > 30
        assert report.stats["TH"].transmissions > 0
    assert sys.modules["vnsim_scalar"].Scalar is type(scn.model)


@pytest.mark.slow  # the plugin's kernel variant (~15 s cold)
def test_the_plugin_trigger_reads_its_link_state_without_the_engine(plugin):
    """The plugin's trigger waits ``dwell`` after the link's last transmission, read from the link state
    by its slot (``vnsim.triggers.observation.LK_TLAST``): every interval is at least the dwell (without
    it some are shorter), and both engines agree to the bit. The plugin imports no engine."""
    import dataclasses

    scn = vnsim.load_scenario(str(SCENARIO))
    mod = sys.modules["vnsim_scalar"]
    dwell = 0.02
    scn = dataclasses.replace(scn, triggers=(mod.Threshold("TH", eta=0.02), mod.Threshold("TH-dwell", 0.02, dwell)))
    ref, fast = vnsim.simulate(scn, engine="reference"), vnsim.simulate(scn, engine="fast")
    for name in ("TH", "TH-dwell"):
        assert checks.bitwise_differences(ref[name].stats, fast[name].stats) == []
    free, waited = ref["TH"].stats, ref["TH-dwell"].stats
    assert float(free.interval_min) < dwell <= float(waited.interval_min) + 1e-12
    src = (PKG / "vnsim_scalar" / "__init__.py").read_text()
    assert "vnsim.engine" not in src


@pytest.mark.slow
def test_check_model_passes_a_shipped_model_with_the_default_companions():
    """α–L over Gilbert–Elliott with periodic, event- and self-triggered: the paper's kernel (cached on disk;
    4 s on an idle machine, mostly loading it)."""
    from vnsim.dynamics import AlphaL

    report = vnsim.check_model(AlphaL, horizon=0.2, runs=2)
    assert report.block == "vnsim.dynamics.alpha_l.AlphaL" and report.schemes == ("P", "ET", "ST")
    assert report.runs == 2 and all(s.runs == 2 and s.transmissions > 0 for s in report.stats.values())
    assert "vnsim.dynamics.alpha_l.alpha_l_rhs" in report.functions


def test_the_command_line_lists_the_plugin_kinds_and_refuses_them_without_it(tmp_path, monkeypatch):
    from typer.testing import CliRunner

    from vnsim.cli import app

    res = CliRunner().invoke(app, ["run", str(SCENARIO), "--out", str(tmp_path / "out")])
    assert res.exit_code == 2 and "vehicle: unknown value 'scalar'" in res.output
    assert "Traceback" not in res.output and not (tmp_path / "out").exists()
    with installed(tmp_path, monkeypatch):
        res = CliRunner().invoke(app, ["scenarios", "--kinds"])
        assert res.exit_code == 0, res.output
        for text in ('"scalar"', "Scalar", '"bernoulli-v1"', "Bernoulli", '"threshold"', "Threshold", "eta"):
            assert text in res.output, text
