"""``vnsim.check_model``, ``check_channel``, ``check_trigger``: is a block fit for both engines?

Two checks (docs/architecture.md, "Adding a model, a channel, a trigger"):

1. **The math rules, read from the source** (:func:`static_violations`): every function of
   the block's ``math``, and every plain function they call, is parsed; each breach is one
   line naming the function, its file and line:

   * component-major functions (a model's math, a trigger's ``fires``: arrays over paths in
     the reference engine) branch with ``np.where``, never with ``if``, ``while``, ``x if c
     else y``, ``and``/``or``/``not`` or a chained comparison ``a < x < b`` on a value that depends
     on the state (a test on the constants ``p``/``tp``, on ``len(v)`` or ``v.shape`` is fine);
   * no ``hypot`` (write ``np.sqrt(x * x + y * y)``), no ``math.<function>`` (not bound: the
     C library's bits), no NumPy transcendental outside vnsim's own (:data:`ELEMENTARY`: ``sin``,
     ``cos``, ``arctan2``, ``exp``, ``expm1``, ``log``, ``log1p``, ``power``);
   * no ``**`` except ``x ** 2`` and an exact power of two (``2.0 ** -k``): write ``np.power``;
   * a helper is called by its bare name (``helper(x)``, not ``module.helper(x)``) and is not
     a default argument: the binding replaces only bare global names; NumPy is reached as ``np.f``
     (``from numpy import f`` and ``from math import f`` escape the binding).

2. **Both engines, bit for bit** (:func:`compare_engines`): a short scenario with the block
   runs through ``engine="reference"`` and ``engine="fast"``, and every field of the two
   :class:`~vnsim.metrics.SchemeStats` (sample paths included) must have the same bytes, so
   ``-0.0`` differs from ``0.0`` and NaNs compare by payload.

Each check raises :class:`BlockCheckError` listing every problem it found.
"""

from __future__ import annotations

import ast
import dataclasses
import functools
import os
import types
from typing import NamedTuple

import numpy as np

from vnsim.bitwise import differences

#: NumPy functions whose bits differ between NumPy and numba (or between C libraries): block math uses
#: vnsim's own (``vnsim.kernel.binding.ELEMENTARY``) or exact operations instead
TRANSCENDENTAL = frozenset({
    "tan", "arcsin", "arccos", "arctan", "sinh", "cosh", "tanh", "arcsinh", "arccosh", "arctanh", "exp2",
    "log2", "log10", "cbrt", "hypot", "logaddexp", "logaddexp2", "sinc", "deg2rad", "rad2deg", "degrees",
    "radians", "float_power", "i0"})
#: ``math`` functions that are exact IEEE operations (the same bits everywhere), so allowed
EXACT_MATH = frozenset({"floor", "ceil", "sqrt", "fabs", "copysign", "isfinite", "isnan", "isinf", "trunc"})
#: value-free names a branch may test: the constants of the block and the link index
CONSTANT_ARGS = frozenset({"p", "mp", "cp", "tp", "qp", "l"})


class BlockCheckError(ValueError):
    """A block breaks a rule of the engines; the message has one line per problem."""


class CheckReport(NamedTuple):
    """What a ``check_*`` verified: the block, the functions read, and the runs compared."""

    block: str
    functions: tuple[str, ...]
    schemes: tuple[str, ...]
    runs: int
    horizon: float
    fields: int
    stats: dict


# --- 1. the rules, read from the source -----------------------------------------------------------------
def _where(fn, node=None) -> str:
    code = fn.__code__
    line = node.lineno if node is not None else code.co_firstlineno
    return f"{fn.__module__}.{fn.__qualname__} ({code.co_filename}:{line})"


@functools.lru_cache(maxsize=64)
def _file_tree(filename: str, mtime: float):
    with open(filename, encoding="utf-8") as f:
        return ast.parse(f.read(), filename)


def _tree(fn):
    """The ``def`` (or ``lambda``) of ``fn`` in its file's syntax tree (line numbers as in the file)."""
    code = fn.__code__
    tree = _file_tree(code.co_filename, os.stat(code.co_filename).st_mtime)
    args = list(code.co_varnames[:code.co_argcount])
    for n in ast.walk(tree):
        if isinstance(n, (ast.FunctionDef, ast.AsyncFunctionDef)) and n.name == code.co_name:
            if min([n.lineno] + [d.lineno for d in n.decorator_list]) == code.co_firstlineno:
                return n
        elif isinstance(n, ast.Lambda) and code.co_name == "<lambda>" and n.lineno == code.co_firstlineno \
                and [a.arg for a in n.args.args] == args:
            return n
    raise OSError(f"no definition of {code.co_name} at line {code.co_firstlineno}")


def _value_names(node) -> set[str]:
    """Names whose *values* an expression reads: ``len(v)`` and ``v.shape`` read no value of ``v``."""
    out: set[str] = set()

    def walk(n):
        if isinstance(n, ast.Call) and isinstance(n.func, ast.Name) and n.func.id == "len":
            return
        if isinstance(n, ast.Attribute) and n.attr in ("shape", "ndim", "size", "dtype"):
            return
        if isinstance(n, ast.Name):
            out.add(n.id)
        for c in ast.iter_child_nodes(n):
            walk(c)

    walk(node)
    return out


def _targets(t) -> set[str]:
    """The names an assignment target binds (``out[k] = ...`` binds ``out``, not the index ``k``)."""
    if isinstance(t, ast.Name):
        return {t.id}
    if isinstance(t, (ast.Subscript, ast.Attribute, ast.Starred)):
        return _targets(t.value)
    if isinstance(t, (ast.Tuple, ast.List)):
        return {n for e in t.elts for n in _targets(e)}
    return set()


def _tainted(fn_node) -> set[str]:
    """Names that hold values of the state in a function: its arguments but the constants, and every
    local assigned from one (to a fixed point: a few passes over the body)."""
    args = fn_node.args
    tainted = {a.arg for a in args.posonlyargs + args.args + args.kwonlyargs} - CONSTANT_ARGS
    for _ in range(4):
        before = len(tainted)
        for n in ast.walk(fn_node):
            if isinstance(n, ast.Assign) and _value_names(n.value) & tainted:
                for t in n.targets:
                    tainted |= _targets(t)
            elif isinstance(n, (ast.AugAssign, ast.AnnAssign)) and n.value is not None \
                    and _value_names(n.value) & tainted:
                tainted |= _targets(n.target)
            elif isinstance(n, ast.For) and _value_names(n.iter) & tainted:
                tainted |= _targets(n.target)
        if len(tainted) == before:
            break
    return tainted


def _power_of_two(node) -> bool:
    if isinstance(node, ast.Constant) and isinstance(node.value, (int, float)) and node.value > 0:
        m, _ = np.frexp(float(node.value))
        return m == 0.5
    return False


def _function_violations(fn, component_major: bool) -> list[str]:
    try:
        node = _tree(fn)
    except (OSError, TypeError, SyntaxError, UnicodeDecodeError):
        return [f"{_where(fn)}: its source cannot be read, so the rules cannot be checked (define it in a file)"]
    out = []
    g = fn.__globals__
    tainted = _tainted(node) if component_major else set()
    for d in (fn.__defaults__ or ()) + tuple((fn.__kwdefaults__ or {}).values()):
        if isinstance(d, types.FunctionType):
            out.append(f"{_where(fn)}: default argument {d.__name__} is a function: the binding does not see "
                       "it; call the helper by its global name")
    for n in ast.walk(node):
        what = None
        if component_major and isinstance(n, (ast.If, ast.While, ast.IfExp)) and _value_names(n.test) & tainted:
            kind = {ast.If: "if", ast.While: "while", ast.IfExp: "x if c else y"}[type(n)]
            what = (f"`{kind}` on a value of the state ({', '.join(sorted(_value_names(n.test) & tainted))}): "
                    "component-major math runs on arrays over paths in the reference engine; use np.where")
        elif component_major and isinstance(n, ast.BoolOp) and _value_names(n) & tainted:
            what = "`and`/`or` on values of the state: use `&`/`|` (element-wise) or np.where"
        elif component_major and isinstance(n, ast.UnaryOp) and isinstance(n.op, ast.Not) \
                and _value_names(n.operand) & tainted:
            what = "`not` on a value of the state: use `~` on a comparison, or np.where"
        elif component_major and isinstance(n, ast.Compare) and len(n.ops) > 1 and _value_names(n) & tainted:
            what = "a chained comparison `a < x < b` is an `and` on values of the state: write (a < x) & (x < b)"
        elif isinstance(n, ast.Name) and isinstance(n.ctx, ast.Load) and n.id not in tainted:
            v = g.get(n.id)
            home = getattr(v, "__module__", None) or ""
            if isinstance(v, np.ufunc) or (callable(v) and not isinstance(v, type) and home.startswith("numpy")):
                what = (f"{n.id}: a NumPy function imported by name is not bound (the binding replaces the "
                        f"global np only); write np.{getattr(v, '__name__', n.id)}")
            elif callable(v) and home == "math" and n.id not in EXACT_MATH:
                what = f"{n.id}: math's function imported by name is not bound (the C library's bits); use np"
        elif isinstance(n, ast.BinOp) and isinstance(n.op, ast.Pow):
            exact_square = isinstance(n.right, ast.Constant) and n.right.value in (2, 2.0)
            if not (exact_square or _power_of_two(n.left)):
                what = ("`**`: the operator is not bound (NumPy's and numba's pow differ); write np.power(x, y) "
                        "(x ** 2 and an exact power of two such as 2.0 ** -k are fine)")
        elif isinstance(n, ast.Attribute) and isinstance(n.value, ast.Name):
            mod = g.get(n.value.id)
            if isinstance(mod, types.ModuleType):
                name = mod.__name__
                if n.attr == "hypot":
                    what = f"{n.value.id}.hypot: not allowed in block math; write np.sqrt(x * x + y * y)"
                elif name == "numpy" and n.attr in TRANSCENDENTAL:
                    what = (f"np.{n.attr}: NumPy's and numba's bits differ; use vnsim's elementary functions "
                            "(np.sin, cos, arctan2, exp, expm1, log, log1p, power) or exact operations")
                elif name == "math" and callable(getattr(mod, n.attr, None)) and n.attr not in EXACT_MATH:
                    what = f"math.{n.attr}: not bound (the C library's bits); use np.{n.attr} of the bound np"
                elif name != "numpy" and isinstance(getattr(mod, n.attr, None), types.ModuleType):
                    what = (f"{n.value.id}.{n.attr}: a module reached through a module attribute is the real one "
                            "(the binding replaces only the global name np); use np directly")
                elif name not in ("numpy", "math") and isinstance(getattr(mod, n.attr, None), types.FunctionType):
                    what = (f"{n.value.id}.{n.attr}: a helper reached through a module attribute is not bound "
                            f"(it keeps the real NumPy); import it and call {n.attr}(...) by name")
        if what:
            out.append(f"{_where(fn, n)}: {what}")
    return out


def _callees(fn) -> list:
    """The plain functions ``fn`` names by a bare global name (what the binding follows and rebinds)."""
    try:
        names = {n.id for n in ast.walk(_tree(fn)) if isinstance(n, ast.Name)}
    except (OSError, TypeError, SyntaxError, UnicodeDecodeError):
        return []
    out = []
    for name in sorted(names):
        v = fn.__globals__.get(name)
        if isinstance(v, types.FunctionType) and not v.__module__.startswith(("numpy", "numba", "math")):
            out.append(v)
    return out


def static_violations(functions) -> list[str]:
    """The rule breaches of ``functions`` (``{function: component_major}``) and of the plain functions they
    call, recursively (vnsim's kernel is not read: it is checked by its own tests)."""
    out: list[str] = []
    seen: dict = {}
    stack = [(fn, cm) for fn, cm in functions.items()]
    while stack:
        fn, cm = stack.pop()
        if seen.get(fn) is True or seen.get(fn) == cm:
            continue
        seen[fn] = cm or seen.get(fn, False)
        if fn.__module__.startswith("vnsim.kernel"):
            continue
        out.extend(_function_violations(fn, cm))
        stack.extend((c, cm) for c in _callees(fn))
    return sorted(set(out))


def math_functions(block_class, family: str) -> dict:
    """``{function: component_major}`` of a block class's ``math`` (:class:`BlockCheckError` without one)."""
    math = getattr(block_class, "math", None)
    if math is None or not hasattr(math, "_fields"):
        raise BlockCheckError(f"{block_class.__name__}: no class attribute `math` (a ModelMath, ChannelMath or "
                              "TriggerMath): the engines run only the math written there")
    out = {}
    for name in math._fields:
        fn = getattr(math, name)
        if fn is None:
            continue
        if not isinstance(fn, types.FunctionType):
            raise BlockCheckError(f"{block_class.__name__}.math.{name}: must be a plain Python function (def), "
                                  f"got {type(fn).__name__}")
        # component-major: arrays over paths in the reference engine (docs: the rules of each base module)
        cm = (family == "model" and name not in ("on_reception", "link_state")) or \
             (family == "trigger" and name == "fires")
        out[fn] = cm
    return out


# --- 2. both engines, bit for bit -----------------------------------------------------------------------
def bitwise_differences(a, b) -> list[str]:
    """The fields of two :class:`~vnsim.metrics.SchemeStats` whose bytes differ (sample paths by path),
    by :func:`vnsim.bitwise.differences`."""
    out = []
    for f in dataclasses.fields(a):
        x, y = getattr(a, f.name), getattr(b, f.name)
        if f.name == "samples" and len(x) == len(y):
            for sx, sy in zip(x, y):
                bad = [k for k in sx if differences(sx[k], sy.get(k))]
                if bad:
                    out.append(f"samples[path {sx.get('path')}]: {', '.join(bad)}")
        elif differences(x, y):
            out.append(f.name)
    return out


def compare_engines(scn, schemes=None) -> tuple[int, dict]:
    """Run each trigger of ``scn`` (or ``schemes``) through both engines; :class:`BlockCheckError` on any
    difference in bytes. Returns the number of fields compared and the fast engine's stats by scheme."""
    from vnsim.engine import fast, reference

    problems, fields, stats = [], 0, {}
    paths = np.arange(scn.runs)
    for trig in schemes or scn.triggers:
        try:
            ref = reference.run_chunk(scn, trig, paths)
        except Exception as exc:  # noqa: BLE001 (reported with the block's name)
            raise BlockCheckError(f"scheme {trig.name!r}: the reference engine failed: {type(exc).__name__}: {exc}") \
                from exc
        try:
            got = fast.run_chunk(scn, trig, paths)
        except Exception as exc:  # noqa: BLE001
            raise BlockCheckError(f"scheme {trig.name!r}: the fast engine failed (numba could not compile the "
                                  f"block math?): {type(exc).__name__}: {str(exc).splitlines()[0] if str(exc) else ''}") \
                from exc
        diff = bitwise_differences(ref, got)
        fields += len(dataclasses.fields(ref))
        stats[trig.name] = got
        if diff:
            problems.append(f"scheme {trig.name!r}: the engines differ in {', '.join(diff)}")
    if problems:
        raise BlockCheckError("; ".join(problems))
    return fields, stats


def _instance(block, what: str):
    if isinstance(block, type):
        try:
            return block()
        except TypeError as exc:
            raise BlockCheckError(f"{what}: {block.__name__}() needs arguments ({exc}); pass an instance") from None
    return block


def _scenario(model, channel, triggers, horizon, runs, seed, dt):
    from vnsim.channel import SDEBB
    from vnsim.codec import BoxQuantizer
    from vnsim.scenario import Scenario
    from vnsim.triggers import EventTriggered, Periodic, SelfTriggered

    if triggers is None:
        b = model.error_bound()
        triggers = [Periodic("P", 10 * dt), EventTriggered("ET")]
        if b.L_e > 0:
            triggers.append(SelfTriggered("ST", "markov", b.L_e, b.w2 / b.w1, 0.0, dt, SDEBB()))
    elif not isinstance(triggers, (list, tuple)):
        triggers = [triggers]
    q = BoxQuantizer(packets=channel.packets, U0=model.default_U0())
    return Scenario("check", model, channel, q, tuple(triggers), horizon=horizon, dt=dt, runs=runs, seed=seed,
                    sample_paths=runs)


def _check(family, block, model, channel, triggers, horizon, runs, seed, dt) -> CheckReport:
    cls = type(block)
    fns = math_functions(cls, family)
    bad = static_violations(fns)
    if bad:
        raise BlockCheckError(f"{cls.__name__} breaks {len(bad)} rule(s) of the block math:\n  " + "\n  ".join(bad))
    scn = _scenario(model, channel, triggers, horizon, runs, seed, dt)
    fields, stats = compare_engines(scn)
    return CheckReport(f"{cls.__module__}.{cls.__qualname__}", tuple(f"{f.__module__}.{f.__qualname__}" for f in fns),
                       tuple(stats), runs, horizon, fields, stats)


def check_model(model, channel=None, triggers=None, *, horizon: float = 0.5, runs: int = 3, seed: int = 0,
                dt: float = 0.001) -> CheckReport:
    """Check a vehicle model for both engines: its math rules, then a short run compared bit for bit.

    Parameters
    ----------
    model : a :class:`~vnsim.dynamics.base.VehicleModel` instance (or a class whose defaults make one)
    channel : the channel of the run (default: the paper's Gilbert–Elliott channel)
    triggers : a trigger or a list (default: periodic, event-triggered and, when the model's
        certified ``L_e > 0``, self-triggered)
    horizon, runs, seed, dt : the short run (each engine simulates ``runs`` paths)

    Returns
    -------
    CheckReport
        the functions read, the schemes compared and their (fast engine's) statistics.

    Raises
    ------
    BlockCheckError
        one line per broken rule (function, file and line), or the fields in which the engines differ.
    """
    from vnsim.channel import GilbertElliott

    model = _instance(model, "model")
    return _check("model", model, model, GilbertElliott() if channel is None else channel, triggers,
                  horizon, runs, seed, dt)


def check_channel(channel, model=None, triggers=None, *, horizon: float = 0.5, runs: int = 3, seed: int = 0,
                  dt: float = 0.001) -> CheckReport:
    """Check a channel for both engines (see :func:`check_model`; the model defaults to the paper's α–L)."""
    from vnsim.dynamics import AlphaL

    channel = _instance(channel, "channel")
    model = AlphaL() if model is None else model
    return _check("channel", channel, model, channel, triggers, horizon, runs, seed, dt)


def check_trigger(trigger, model=None, channel=None, *, horizon: float = 0.5, runs: int = 3, seed: int = 0,
                  dt: float = 0.001) -> CheckReport:
    """Check a trigger for both engines (see :func:`check_model`; α–L over the Gilbert–Elliott channel)."""
    from vnsim.channel import GilbertElliott
    from vnsim.dynamics import AlphaL

    if isinstance(trigger, type):
        raise BlockCheckError(f"trigger: pass an instance of {trigger.__name__} (a trigger needs a name)")
    model = AlphaL() if model is None else model
    return _check("trigger", trigger, model, GilbertElliott() if channel is None else channel, [trigger],
                  horizon, runs, seed, dt)
