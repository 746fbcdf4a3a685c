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
5. No import circle: the graph of modules has no cycle (a package counts as its ``__init__``).
6. No upward import: every module has a layer (:data:`LAYERS`, the table of docs/architecture.md)
   and imports only modules of its own layer or below.

:data:`KNOWN`, :data:`KNOWN_UPWARD` and :data:`KNOWN_CIRCLES` list the violations that exist
today, by name, each with why it is there; the tests fail on any other, and on an entry that no
longer occurs (so the lists only shrink, and empty lists are the goal).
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


#: The layers, lowest first (docs/architecture.md): a module belongs to the layer of its longest prefix
#: listed here and may import its own layer and the ones below.
LAYERS = (
    ("base", ("vnsim", "vnsim.limits", "vnsim.stats", "vnsim.atomic", "vnsim.bitwise", "vnsim.terminal",
              "vnsim.interrupts", "vnsim.procs", "vnsim.progress", "vnsim.safeio")),
    ("kernel", ("vnsim.kernel",)),
    ("metrics", ("vnsim.metrics",)),
    ("blocks", BLOCKS),
    ("registry", ("vnsim.registry",)),
    ("scenario", ("vnsim.scenario", "vnsim.theory", "vnsim.records")),
    ("engines", ENGINES),
    ("config", ("vnsim.config",)),
    ("files", ("vnsim.plotting", "vnsim.stats_codec", "vnsim.resultdir", "vnsim.resultcheck")),
    ("api", ("vnsim.api", "vnsim.result_types", "vnsim.results", "vnsim.checks", "vnsim.ci_target")),
    ("experiments", ("vnsim.experiments", "vnsim.sweep", "vnsim.gym", "vnsim.learn", "vnsim.live")),
    ("cli", ("vnsim.cli", "vnsim.__main__")),
)

#: (importer, imported module prefix) of the upward imports that exist today, each with why
KNOWN_UPWARD: dict = {}

#: The import circles that exist today (each a set of modules), each with why
KNOWN_CIRCLES = {
    # SimulationResult.save writes through results.save_result, and results.load_result builds a
    # SimulationResult: the reader and the writers share results.py (issue 31's recovery sits in
    # load_result; tests replace results._write_parquet and results.atomic_write). Way out: load_result
    # (and the summary functions results imports) in a module of their own above and below the types
    frozenset({"vnsim.result_types", "vnsim.results"}): "SimulationResult.save <-> load_result",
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


def layer_of(name: str) -> int | None:
    """The index in :data:`LAYERS` of the module ``name`` (its longest listed prefix), or None."""
    best = None
    for i, (_, prefixes) in enumerate(LAYERS):
        for p in prefixes:
            if (name == p or name.startswith(p + ".")) and (best is None or len(p) > best[1]):
                best = (i, len(p))
    return None if best is None else best[0]


def upward_imports() -> dict[tuple[str, str], str]:
    """Every import of a module of a higher layer: ``(importer, imported) -> "low < high"``."""
    out = {}
    for src, targets in GRAPH.items():
        for dst in targets:
            a, b = layer_of(src), layer_of(dst)
            if a is not None and b is not None and b > a:
                out[(src, dst)] = f"{LAYERS[a][0]} < {LAYERS[b][0]}"
    return out


def circles() -> set[frozenset]:
    """The import circles: the strongly connected components of more than one module (Tarjan, iterative)."""
    index, low, on, stack, out, counter = {}, {}, set(), [], set(), [0]
    for root in GRAPH:
        if root in index:
            continue
        work = [(root, iter(sorted(GRAPH[root])))]
        index[root] = low[root] = counter[0]
        counter[0] += 1
        stack.append(root)
        on.add(root)
        while work:
            v, it = work[-1]
            w = next((x for x in it if x in GRAPH), None)
            if w is not None:
                if w not in index:
                    index[w] = low[w] = counter[0]
                    counter[0] += 1
                    stack.append(w)
                    on.add(w)
                    work.append((w, iter(sorted(GRAPH[w]))))
                elif w in on:
                    low[v] = min(low[v], index[w])
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[v])
            if low[v] == index[v]:
                comp = set()
                while True:
                    x = stack.pop()
                    on.discard(x)
                    comp.add(x)
                    if x == v:
                        break
                if len(comp) > 1 or v in GRAPH[v]:
                    out.add(frozenset(comp))
    return out


def test_every_module_has_a_layer():
    """A new module is placed in LAYERS (and in docs/architecture.md's table), so rule 6 covers it."""
    missing = sorted(m for m in MODULES if layer_of(m) is None)
    assert not missing, f"give these modules a layer in tests/test_layers.py LAYERS: {missing}"


def test_no_new_upward_import():
    new = {pair: why for pair, why in upward_imports().items() if pair not in KNOWN_UPWARD}
    assert not new, "imports of a higher layer:\n" + "\n".join(
        f"  {src} imports {dst}: {why}" for (src, dst), why in sorted(new.items()))


def test_known_upward_imports_still_exist():
    gone = sorted(set(KNOWN_UPWARD) - set(upward_imports()))
    assert not gone, "fixed, remove from KNOWN_UPWARD: " + ", ".join(f"{s} -> {d}" for s, d in gone)


def test_no_new_import_circle():
    new = circles() - set(KNOWN_CIRCLES)
    assert not new, "import circles: " + "; ".join(" <-> ".join(sorted(c)) for c in new)


def test_known_circles_still_exist():
    gone = set(KNOWN_CIRCLES) - circles()
    assert not gone, "fixed, remove from KNOWN_CIRCLES: " + "; ".join(" <-> ".join(sorted(c)) for c in gone)


def test_the_circle_and_layer_rules_catch_a_violation(monkeypatch):
    """A circle of three modules is found, a self-import too, and an import of a higher layer is named."""
    monkeypatch.setitem(GRAPH, "vnsim.kernel.a", {"vnsim.kernel.b"})
    monkeypatch.setitem(GRAPH, "vnsim.kernel.b", {"vnsim.kernel.c"})
    monkeypatch.setitem(GRAPH, "vnsim.kernel.c", {"vnsim.kernel.a"})
    monkeypatch.setitem(GRAPH, "vnsim.kernel.d", {"vnsim.kernel.d"})
    found = circles()
    assert frozenset({"vnsim.kernel.a", "vnsim.kernel.b", "vnsim.kernel.c"}) in found
    assert frozenset({"vnsim.kernel.d"}) in found
    monkeypatch.setitem(GRAPH, "vnsim.metrics.new", {"vnsim.api"})
    assert upward_imports()[("vnsim.metrics.new", "vnsim.api")] == "metrics < api"
    assert layer_of("vnsim.config.kinds") == layer_of("vnsim.config") and layer_of("os") is None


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
