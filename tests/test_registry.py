"""The registry of model, channel and trigger kinds, and what reads it (config messages, vnsim scenarios)."""

from __future__ import annotations

import tomllib
from typing import Literal

import pytest
from helpers import CHANNELS, MODELS, all_triggers
from typer.testing import CliRunner

from vnsim import registry
from vnsim.config import ConfigError, Strict, bundled_scenarios, parse_config
from vnsim.dynamics.platoon import Platoon
from vnsim.triggers import EventTriggered, Periodic, Policy, SelfTriggered

SHIPPED = {
    "model": ("alpha-L", "unicycles", "linear", "platoon"),
    "channel": ("gilbert-elliott", "iid-outage", "ideal"),
    "trigger": ("self", "event", "periodic", "policy"),
}


def test_the_shipped_kinds_are_registered():
    assert {f: registry.tags(f) for f in registry.FAMILIES} == SHIPPED
    for k in registry.kinds():
        assert registry.get(k.family, k.tag) is k
        assert k.description and "\n" not in k.description
        assert k.schema.model_fields[registry.FAMILIES[k.family][1]].annotation == Literal[k.tag]
    # the tests' lists of blocks (parametrized over) are the registry's: every registered block, the platoon too
    assert MODELS == {k.tag: k.block for k in registry.kinds("model")} and Platoon in MODELS.values()
    assert CHANNELS == {k.tag: k.block for k in registry.kinds("channel")}
    assert {type(t) for t in all_triggers()} == {k.block for k in registry.kinds("trigger")}
    assert {k.block for k in registry.kinds("trigger")} == {SelfTriggered, EventTriggered, Periodic, Policy}
    assert registry.get("model", "unicycles").keys[-1] == "d"  # keys besides the tag
    with pytest.raises(KeyError, match="allowed: 'alpha-L', 'unicycles', 'linear'"):
        registry.get("model", "bicycle")


def test_every_bundled_scenario_names_registered_kinds():
    for p in bundled_scenarios():
        d = tomllib.loads(p.read_text())
        assert d["vehicle"]["model"] in registry.tags("model"), p
        assert d["channel"]["model"] in registry.tags("channel"), p
        assert {t["kind"] for t in d["trigger"]} <= set(registry.tags("trigger")), p


def test_register_takes_the_tag_from_the_schema_and_keeps_published_tags():
    class Other(Strict):
        kind: Literal["self"]

    with pytest.raises(ValueError, match="already registered"):
        registry.register("trigger", Other, Periodic, "a second meaning for 'self'")
    k = registry.get("trigger", "self")
    assert registry.register("trigger", k.schema, k.block, k.description) == k  # the same again is fine

    class NoTag(Strict):
        x: float = 1.0

    with pytest.raises(TypeError, match="Literal"):
        registry.register("channel", NoTag, Periodic, "no tag")
    with pytest.raises(ValueError, match="unknown family"):
        registry.register("antenna", Other, Periodic, "")
    assert registry.tags("trigger") == SHIPPED["trigger"]


BASE = {"vehicle": {"model": "alpha-L"}, "channel": {"model": "ideal"}, "trigger": [{"name": "a", "kind": "event"}]}


@pytest.mark.parametrize("table, family", [("vehicle", "model"), ("channel", "channel"), ("trigger", "trigger")])
def test_config_messages_list_the_registered_tags(table, family):
    allowed = ", ".join(map(repr, registry.tags(family)))
    tag_key = registry.FAMILIES[family][1]
    missing = dict(BASE)
    missing[table] = [{"name": "a"}] if table == "trigger" else {}
    key = "trigger[0]" if table == "trigger" else table
    with pytest.raises(ConfigError) as err:
        parse_config(missing)
    assert str(err.value) == f"<scenario>: {key}: missing key {key}.{tag_key} (allowed: {allowed})"
    unknown = dict(BASE)
    unknown[table] = [{"name": "a", "kind": "nope"}] if table == "trigger" else {tag_key: "nope"}
    with pytest.raises(ConfigError) as err:
        parse_config(unknown)
    assert str(err.value) == f"<scenario>: {key}: unknown value 'nope'; allowed: {allowed}"


def test_scenarios_kinds_lists_every_kind():
    from vnsim.cli import app

    res = CliRunner().invoke(app, ["scenarios", "--kinds"])
    assert res.exit_code == 0, res.output
    for k in registry.kinds():
        assert f'"{k.tag}"' in res.output and k.block.__name__ in res.output
    assert "[[trigger]]" in res.output and "[vehicle]" in res.output
    plain = CliRunner().invoke(app, ["scenarios"])
    assert plain.exit_code == 0 and "GilbertElliott" not in plain.output
