"""The package's import rules ("nevers"), read statically from the source of ``src/vnsim`` (ast).

Every ``import`` counts, at module level or inside a function (a lazy import is still a
dependency), under ``TYPE_CHECKING`` too. The rules:

1. Blocks (``dynamics``, ``channel``, ``codec``, ``triggers``) never import an engine
   (``vnsim.engine``) nor an experiment: blocks sit below the engines.
2. The kernel layer (``vnsim.kernel``) imports no block and no engine.
3. Nothing imports a command line (``vnsim.cli`` and the ``cli`` modules of subpackages) but
   ``vnsim.__main__`` and the command lines themselves.
4. Experiments (``vnsim.experiments``, and ``vnsim.robots`` / ``vnsim.reproduce`` wherever they
   move) use the API: they never import an engine.

:data:`KNOWN` lists the violations that exist today, by name, each with why it is there; the
test fails on any other, and on an entry of :data:`KNOWN` that no longer occurs (so the list
only shrinks, and an empty list is the goal).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

SRC = Path(__file__).resolve().parents[1] / "src"
BLOCKS = ("vnsim.dynamics", "vnsim.channel", "vnsim.codec", "vnsim.triggers")
ENGINES = ("vnsim.engine",)
KERNEL = ("vnsim.kernel",)
EXPERIMENTS = ("vnsim.experiments", "vnsim.robots", "vnsim.reproduce")

#: (importer, imported module prefix): the named exceptions, each with why it is there
KNOWN = {
    # the robot experiment is an engine of its own (a MuJoCo loop): it runs the semantics' transmission
    # sequence and the keyed draws rather than a copy of them (docs/architecture.md#import-rules)
    ("vnsim.experiments.robots.link", "vnsim.engine.semantics"): "experiments never import engines",
    ("vnsim.experiments.robots.sim", "vnsim.engine.rng"): "experiments never import engines",
    ("vnsim.experiments.robots.sim", "vnsim.engine.semantics"): "experiments never import engines",
}


def _in(name: str, prefixes) -> bool:
    return any(name == p or name.startswith(p + ".") for p in prefixes)


def _modules() -> dict[str, Path]:
    out = {}
    for path in sorted((SRC / "vnsim").rglob("*.py")):
        parts = list(path.relative_to(SRC).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


MODULES = _modules()


def imports_of(name: str, path: Path) -> set[str]:
    """The ``vnsim`` modules that module ``name`` imports anywhere in its file.

    ``from X import Y`` counts as an import of ``X.Y`` where that is a module of the package
    (``from vnsim.engine import fast``), else of ``X``; relative imports are resolved.
    """
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"), str(path))):
        if isinstance(node, ast.Import):
            found |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")[: len(package.split(".")) - (node.level - 1)]
                mod = ".".join(base + ([node.module] if node.module else []))
            else:
                mod = node.module or ""
            for a in node.names:
                found.add(f"{mod}.{a.name}" if f"{mod}.{a.name}" in MODULES else mod)
    return {m for m in found if _in(m, ("vnsim",))}


GRAPH = {name: imports_of(name, path) for name, path in MODULES.items()}


def _is_cli(name: str) -> bool:
    return name == "vnsim.cli" or name.endswith(".cli")


def violations() -> dict[tuple[str, str], str]:
    """Every (importer, imported) pair that breaks a rule, with the rule it breaks."""
    out = {}
    for src, targets in GRAPH.items():
        for dst in targets:
            rule = None
            if _in(src, BLOCKS) and _in(dst, ENGINES):
                rule = "blocks never import engines"
            elif _in(src, BLOCKS) and _in(dst, EXPERIMENTS):
                rule = "blocks never import experiments"
            elif _in(src, KERNEL) and (_in(dst, BLOCKS) or _in(dst, ENGINES)):
                rule = "the kernel imports no block and no engine"
            elif _is_cli(dst) and not (src == "vnsim.__main__" or _is_cli(src)):
                rule = "nothing imports a command line but vnsim.__main__ and the command lines"
            elif _in(src, EXPERIMENTS) and _in(dst, ENGINES):
                rule = "experiments never import engines"
            if rule:
                out[(src, dst)] = rule
    return out


def test_the_import_graph_is_read():
    """The parser sees what is there (so the rules below cannot pass on an empty graph)."""
    assert {"vnsim.cli", "vnsim.engine.fast", "vnsim.channel.base", "vnsim.__main__"} <= set(MODULES)
    assert "vnsim.cli" in GRAPH["vnsim.__main__"]
    assert "vnsim.engine.semantics" in GRAPH["vnsim.engine.fast"]  # ``from vnsim.engine import semantics``
    assert any(_in(d, ("vnsim.kernel",)) for d in GRAPH["vnsim.dynamics.alpha_l"])  # ``from ..kernel import``


def test_the_registry_is_a_container():
    """The registry imports no configuration (the shipped kinds come through vnsim's own entry point), the
    command line does not import its entry point back, and api and results do not import each other."""
    assert not any(_in(d, ("vnsim.config",)) for d in GRAPH["vnsim.registry"]), GRAPH["vnsim.registry"]
    assert "vnsim.__main__" not in GRAPH["vnsim.cli"]
    assert "vnsim.api" not in GRAPH["vnsim.results"] and "vnsim.results" not in GRAPH["vnsim.api"]


def test_no_new_layer_violation():
    new = {pair: rule for pair, rule in violations().items() if pair not in KNOWN}
    assert not new, "imports that break the layering:\n" + "\n".join(
        f"  {src} imports {dst}: {rule}" for (src, dst), rule in sorted(new.items()))


def test_known_violations_still_exist():
    """An entry of KNOWN that is fixed must leave the list (it only shrinks)."""
    gone = sorted(set(KNOWN) - set(violations()))
    assert not gone, "fixed, remove from tests/test_layers.py KNOWN: " + ", ".join(f"{s} -> {d}" for s, d in gone)


@pytest.mark.parametrize("src, dst, rule", [
    ("vnsim.channel.new", "vnsim.engine.reference", "blocks never import engines"),
    ("vnsim.dynamics.new", "vnsim.experiments.claims", "blocks never import experiments"),
    ("vnsim.kernel.new", "vnsim.channel.base", "the kernel imports no block and no engine"),
    ("vnsim.api", "vnsim.cli", "nothing imports a command line but vnsim.__main__ and the command lines"),
    ("vnsim.experiments.new", "vnsim.engine.fast", "experiments never import engines"),
])
def test_the_rules_catch_a_violation(monkeypatch, src, dst, rule):
    """Each rule fails on an import that breaks it (an edge added to the graph)."""
    monkeypatch.setitem(GRAPH, src, {dst})
    assert violations()[(src, dst)] == rule
