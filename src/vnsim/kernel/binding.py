"""Bind the block math to an engine: one Python source, run by NumPy or compiled by numba.

Every block writes its math once, as plain functions on floats and arrays (see the
rules in :mod:`vnsim.dynamics.base`, :mod:`vnsim.channel.base`, :mod:`vnsim.triggers`).
An engine takes those functions *as written* and binds them:

* :func:`bind` copies a function with its module globals, replaces ``np`` by an
  engine-specific NumPy namespace, replaces *role names* (``model_rhs``,
  ``channel_packets``, …) by the blocks of the scenario at hand, and does the same,
  recursively, for every plain function it calls. The reference engine runs the copies
  in Python; the fast engine compiles them with :func:`numba.njit`. So a new model,
  channel or trigger needs no edit in either engine.
* In both namespaces the transcendental functions are vnsim's own
  (:data:`ELEMENTARY`: ``sin``, ``cos``, ``exp``, ``expm1``, ``log``, ``log1p``,
  ``arctan2``, ``power``; :mod:`vnsim.kernel.trig`, :mod:`vnsim.kernel.explog`), written
  in plain ``+ − × ÷``, one correctly rounded fused multiply-add (:mod:`vnsim.kernel.fma`),
  comparisons and selects: the reference engine calls them compiled as ufuncs, numba
  compiles them into the fast engine's SIMD lane loops, NumPy can evaluate them over arrays,
  and all do the same IEEE operations in the same order. So the engines agree to the bit, and a
  result does not depend on the machine's C library nor on its having an FMA unit (``sqrt``,
  ``floor``, ``abs``, ``fmod`` and ``fma`` are exact or correctly rounded IEEE operations
  everywhere). Block math writes ``np.power(x, y)`` for a power with a non-integer or large
  exponent (the operator ``**`` is not bound); ``2.0 ** -k`` (an exact power of two) is fine.
  ``hypot`` must not be used in block math: ``sqrt(x*x + y*y)`` is the same everywhere.
* :data:`LIBM` is the reference namespace (NumPy, a ``where`` that keeps scalars
  scalar, :data:`ELEMENTARY`), :data:`LIBM_UNGUARDED` the same for callers that ignore
  floating-point flags themselves (the reference engine); :data:`SCALAR` the compiled engine's (a ``where`` that is one
  ``select`` instruction on scalars, :data:`ELEMENTARY` compiled by numba, set by
  :func:`install_numba_overloads`).
"""

from __future__ import annotations

import builtins
import dis
import types

import numpy as np

from vnsim.kernel import bits, cache, explog, fma, lanes, trig
from vnsim.kernel.roles import HOOKS, ROLES, RoleError, role_of

cache.install()  # the ufuncs and copies compiled here are cached under the stamp of the kernel sources


class BindError(RoleError):
    """A function that the binding cannot bind faithfully: a free name nobody supplies, a role the
    binding does not supply, or a function reached through an attribute, a default or a closure
    (which binding cannot rebind, so the copy would keep NumPy's functions or the unbound role)."""

#: NumPy's name -> vnsim's own implementation, bound by every engine in place of NumPy's
ELEMENTARY = {"sin": trig.sin, "cos": trig.cos, "arctan2": trig.arctan2, "exp": explog.exp, "expm1": explog.expm1,
              "log": explog.log, "log1p": explog.log1p, "power": explog.power}


def _namespace(name: str, **replace) -> types.ModuleType:
    m = types.ModuleType(name)
    m.__dict__.update(np.__dict__)
    m.__dict__.update(replace)
    return m


_ARRAY = np.ndarray


def _where_python(condition, x, y):
    """``np.where`` that keeps scalars scalar (one path in Python: no 0-d arrays to carry around)."""
    # the type tests instead of np.ndim (3 calls of ~1 µs at each of the reference engine's ~20 a step)
    if ((type(condition) is _ARRAY and condition.ndim) or (type(x) is _ARRAY and x.ndim)
            or (type(y) is _ARRAY and y.ndim)):
        return np.where(condition, x, y)
    return x if condition else y


_REAL_SCALARS = (float, int, np.float64)


def _clip_python(a, a_min, a_max):
    """``np.clip`` with a fast path for one path's scalars (NumPy's on a float takes ~9 µs): the rule of
    the compiled engine's overload (:func:`install_numba_overloads`), NaN kept, a ``float64`` back."""
    if type(a) in _REAL_SCALARS and type(a_min) in _REAL_SCALARS and type(a_max) in _REAL_SCALARS:
        return np.float64(a_min if a < a_min else a_max if a > a_max else a)
    return np.clip(a, a_min, a_max)


class _Vectorized:
    """``np.<name>`` of the reference engine: vnsim's function compiled element-wise (a NumPy ufunc).

    Built on first use with :func:`numba.vectorize` from the same bound source the compiled
    engine inlines, so its values are bitwise those of NumPy evaluating the function over arrays
    (the kernel's tests check all three forms), at a few ns per element instead of ~50 NumPy
    passes. Floating-point flags raised inside (underflow of a discarded lane, overflow to inf)
    are the function's business, not warnings.
    """

    def __init__(self, name: str, fn, guarded: bool = True):
        self.__name__ = name
        self._fn, self._ufunc, self._guarded = fn, None, guarded
        self.home = None  # the namespace that holds it (set by _libm)

    def _compile(self):
        from numba import njit, vectorize

        install_numba_overloads()
        base = _namespace("numpy_scalar_base", where=_where_scalar)
        copy = bind(self._fn, base, {}, jit=njit(error_model="numpy"), top=lambda f: f)
        sig = "float64(" + ", ".join(["float64"] * self._fn.__code__.co_argcount) + ")"
        dufunc = vectorize([sig], cache=True)(copy)
        # numba's DUFunc wraps the NumPy ufunc in a Python __call__ (~3 µs); the ufunc itself is the same loop
        self._ufunc = getattr(dufunc, "ufunc", dufunc)
        if not self._guarded:  # from now on the namespace holds the ufunc itself: no Python call in between
            setattr(self.home, self.__name__, self._ufunc)
        return self._ufunc

    def __call__(self, *args):
        uf = self._ufunc or self._compile()
        if not self._guarded:
            return uf(*args)
        with np.errstate(all="ignore"):
            return uf(*args)


def _libm(name: str, guarded: bool) -> types.ModuleType:
    """A reference namespace: NumPy, :func:`_where_python`, :func:`_clip_python` and :data:`ELEMENTARY` vectorized."""
    vectorized = {k: _Vectorized(k, f, guarded) for k, f in ELEMENTARY.items()}
    ns = _namespace(name, where=_where_python, clip=_clip_python, **vectorized)
    for v in vectorized.values():
        v.home = ns

    def sincos(x):
        """:func:`vnsim.kernel.trig.sincos` in the reference engine: its two halves, each vectorized
        (``sin``/``cos`` are ``sincos`` with one output kept: the same bits)."""
        return ns.sin(x), ns.cos(x)

    #: kernel functions block math calls by bare name, and what the reference engine calls instead
    ns._substitutes = {id(trig.sincos): sincos}
    return ns


LIBM = _libm("numpy_libm", guarded=True)
#: :data:`LIBM` for callers that hold ``np.errstate(all="ignore")`` themselves (the reference engine):
#: its elementary functions are the compiled NumPy ufuncs, called with no Python in between (the
#: floating-point flags they raise on discarded lanes would otherwise be warnings)
LIBM_UNGUARDED = _libm("numpy_libm_unguarded", guarded=False)


def _where_scalar(condition, x, y):
    return np.where(condition, x, y)


#: the compiled engine's namespace; install_numba_overloads puts the compiled ELEMENTARY in it
SCALAR = _namespace("numpy_scalar", where=_where_scalar)


_NUMBA_READY = False


def install_numba_overloads():
    """Teach numba what the block math uses on scalars (idempotent).

    ``np.where`` of :data:`SCALAR` gives the scalar for scalar arguments (numba's
    allocates a 0-d array, ~100 ns); ``np.clip`` takes scalars with NumPy's semantics
    (numba's takes arrays only; NaN stays NaN); the bit casts of :mod:`vnsim.kernel.bits` and
    the fma of :mod:`vnsim.kernel.fma` (which warns once a process where the compiled code has
    no FMA instruction: :class:`~vnsim.kernel.fma.FMAWarning`) are registered.
    """
    global _NUMBA_READY
    if _NUMBA_READY:
        return
    from numba.core import types as nbt
    from numba.extending import overload

    scalar = (nbt.Boolean, nbt.Number)

    lanes.install_lane_overloads()

    @overload(_where_scalar)
    def _where_impl(condition, x, y):
        if isinstance(condition, scalar) and isinstance(x, scalar) and isinstance(y, scalar):
            # one select instruction, never a branch: every lane of a SIMD loop runs the same code
            return lambda condition, x, y: lanes.select(condition, x, y)
        return lambda condition, x, y: np.where(condition, x, y)

    @overload(np.clip)
    def _clip_impl(a, a_min, a_max):
        real = (nbt.Float, nbt.Integer)
        if isinstance(a, real) and isinstance(a_min, real) and isinstance(a_max, real):
            def impl(a, a_min, a_max):
                if a < a_min:
                    return a_min * 1.0
                if a > a_max:
                    return a_max * 1.0
                return a * 1.0
            return impl
        return None

    bits.install_bit_overloads()
    fma.install_fma_overloads()  # warns once where the compiled code has no FMA instruction
    # vnsim's elementary functions, compiled on scalars (inlined where they are called, so LLVM
    # vectorises them in the lane loops and shares the reduction of sin(x) and cos(x))
    from numba import njit

    # not cached on disk: numba's cache of an inline="always" function called from Python crashes (numba
    # 0.68); the kernels that inline them are cached, and a call from Python compiles in ~1 s
    jit = njit(error_model="numpy", inline="always")
    memo: dict = {}
    base = _namespace("numpy_scalar_base", where=_where_scalar)
    for name, fn in ELEMENTARY.items():
        setattr(SCALAR, name, bind(fn, base, {}, jit=jit, _memo=memo))
    _NUMBA_READY = True


def _code_names(code) -> set:
    names = set(code.co_names)
    for c in code.co_consts:
        if isinstance(c, types.CodeType):
            names |= _code_names(c)
    return names


def _loads(code):
    """``(globals, attributes)`` that ``code`` (and the code nested in it) reads: the names it loads
    as globals, and the ``(global, attribute)`` pairs of ``name.attr`` expressions, each with a line."""
    names, attrs = {}, {}
    ins = list(dis.get_instructions(code))
    line = code.co_firstlineno
    for i, op in enumerate(ins):
        if op.positions is not None and op.positions.lineno is not None:
            line = op.positions.lineno
        if op.opname in ("LOAD_GLOBAL", "LOAD_NAME"):
            names.setdefault(op.argval, line)
            if i + 1 < len(ins) and ins[i + 1].opname in ("LOAD_ATTR", "LOAD_METHOD"):
                attrs.setdefault((op.argval, ins[i + 1].argval), line)
    for c in code.co_consts:
        if isinstance(c, types.CodeType):
            n, a = _loads(c)
            for k, v in n.items():
                names.setdefault(k, v)
            for k, v in a.items():
                attrs.setdefault(k, v)
    return names, attrs


def _where(fn, line=None) -> str:
    code = fn.__code__
    return f"{fn.__module__}.{fn.__qualname__} ({code.co_filename}:{line or code.co_firstlineno})"


def check_bindable(fn, roles: dict, np_module) -> None:
    """Raise :class:`BindError` unless every name ``fn`` reads is one that binding can supply.

    A global ``fn`` reads must exist (in its module, in ``roles`` or as a builtin); a role
    (a placeholder of :mod:`vnsim.kernel.roles`) must be in ``roles``; a plain function must
    not be reached as ``module.function`` (binding rebinds bare names only: the copy would call
    the original, with the real NumPy), nor be held by a default argument or a closure cell.
    """
    names, attrs = _loads(fn.__code__)
    g = fn.__globals__
    for name, line in names.items():
        if name in roles or name == "np":
            continue
        if name not in g:
            if hasattr(builtins, name):
                continue
            raise BindError(f"{_where(fn, line)} reads the name {name!r}, which is neither a global of its module "
                            f"nor a role this binding supplies (roles: {', '.join(sorted(ROLES))})")
        role = role_of(g[name])
        if role is not None:
            raise BindError(f"{_where(fn, line)} uses the role {name!r}, which this binding does not supply "
                            f"(supplied: {', '.join(sorted(roles)) or 'none'})")
    for (name, attr), line in attrs.items():
        mod = g.get(name)
        if isinstance(mod, types.ModuleType) and name != "np" and _is_block_function(getattr(mod, attr, None)):
            raise BindError(f"{_where(fn, line)} calls {name}.{attr} through an attribute: binding rebinds bare "
                            f"names only, so the copy would keep the original's NumPy and roles; import it by "
                            f"name (from {mod.__name__} import {attr})")
    held = [("a default argument", v) for v in (fn.__defaults__ or ())]
    held += [("a default argument", v) for v in (fn.__kwdefaults__ or {}).values()]
    held += [("a closure cell", c.cell_contents) for c in (fn.__closure__ or ()) if _cell_set(c)]
    for what, v in held:
        if _is_block_function(v) or role_of(v) is not None:
            raise BindError(f"{_where(fn)} holds the function {getattr(v, '__qualname__', v)!r} in {what}: "
                            "binding cannot rebind it; call it by its global name instead")


def _cell_set(cell) -> bool:
    try:
        cell.cell_contents
    except ValueError:
        return False
    return True


def check_roles(roles: dict) -> None:
    """Raise :class:`BindError` for a supplied name that is neither a declared role nor a declared hook
    (:mod:`vnsim.kernel.roles`): a misspelt or renamed hook would otherwise be silently ignored."""
    unknown = sorted(set(roles) - set(ROLES) - set(HOOKS))
    if unknown:
        raise BindError(f"binding supplies {', '.join(map(repr, unknown))}, which is neither a role nor a hook "
                        f"(roles: {', '.join(sorted(ROLES))}; hooks: {', '.join(HOOKS)})")


def _is_block_function(v) -> bool:
    """A plain Python function to bind: not NumPy's, numba's or math's, and not one with numba overloads
    (:mod:`vnsim.kernel.lanes`: numba must see the original to pick its compiled form)."""
    return (isinstance(v, types.FunctionType) and not v.__module__.startswith(("numpy", "numba", "math"))
            and not getattr(v, "_numba_overloaded", False))


def _uses_roles(fn, roles: dict, seen=None) -> bool:
    """Whether ``fn``, or a plain function it calls, refers to one of the role names."""
    seen = set() if seen is None else seen
    if id(fn) in seen:
        return False
    seen.add(id(fn))
    names = _code_names(fn.__code__)
    if names & roles.keys():
        return True
    return any(_uses_roles(v, roles, seen) for n in names
               if _is_block_function(v := fn.__globals__.get(n)))


#: role-free copies shared by every binding with the same ``share`` key (compiled once); each entry keeps
#: the original function alive, so its ``id`` is never reused by another
_SHARED: dict = {}


def bind(fn, np_module, roles: dict, jit=None, tag: str = "", top=None, share=None, _memo=None, lane_jit=None,
         inline_jit=None, _inline=False, runtime_free_jit=None):
    """A copy of ``fn`` whose globals see ``np_module`` as ``np`` and ``roles`` by name.

    Plain functions that ``fn`` calls (through its globals or ``roles``) are bound the
    same way, recursively; ``jit`` (e.g. ``numba.njit(cache=True)``), when given, compiles
    every copy (``top``, when given, compiles ``fn`` itself instead, e.g. with
    ``parallel=True``). ``tag`` is appended to the qualified names of copies that depend
    on the roles, so that copies bound to different blocks never share a numba cache
    entry; copies that do not depend on them are shared by all bindings with the same
    ``share`` key (so each is compiled once).

    Lane loops (functions marked by :func:`vnsim.kernel.lanes.lane_loop`) are compiled with
    ``lane_jit`` when it is given, and every function they call, directly or not, with
    ``inline_jit`` (numba inlines it into the loop, so LLVM sees one straight-line body it
    can vectorise); a function called both from a lane loop and elsewhere gets one copy of each.
    Functions marked by :func:`vnsim.kernel.lanes.runtime_free` are compiled with
    ``runtime_free_jit`` when it is given (numba's runtime off: no reference counting).

    Raises
    ------
    BindError
        where a function cannot be bound faithfully (:func:`check_bindable`), or ``roles``
        holds a name that is neither a role nor a hook (:func:`check_roles`).
    """
    if np_module is SCALAR:  # the compiled namespace holds vnsim's functions only once they are installed
        install_numba_overloads()
    memo = {} if _memo is None else _memo
    mkey = (id(fn), _inline)
    if mkey in memo:
        return memo[mkey]
    if not memo:
        check_roles(roles)
    check_bindable(fn, roles, np_module)
    lane = lane_jit is not None and getattr(fn, "_lane_loop", False)
    shared = share is not None and top is None and not _uses_roles(fn, roles)
    skey = (share, id(fn), _inline)
    if shared and skey in _SHARED:
        memo[mkey] = _SHARED[skey][1]
        return memo[mkey]
    g = dict(fn.__globals__)
    g["np"] = np_module
    g.update(roles)
    out = types.FunctionType(fn.__code__, g, fn.__name__, fn.__defaults__, fn.__closure__)
    suffix = "__inl" if _inline else ""
    out.__qualname__ = (f"{fn.__qualname__}__{tag}" if tag and not shared else fn.__qualname__) + suffix
    out.__module__, out.__doc__ = fn.__module__, fn.__doc__
    memo[mkey] = out
    child_inline = (_inline or lane) and inline_jit is not None
    subs = getattr(np_module, "_substitutes", {})
    for name in _code_names(fn.__code__):
        v = g.get(name)
        if id(v) in subs:
            g[name] = subs[id(v)]
        elif _is_block_function(v):
            g[name] = bind(v, np_module, roles, jit, tag, None, share, memo, lane_jit, inline_jit, child_inline,
                           runtime_free_jit)
    if top is not None:
        compile_ = top
    elif lane:
        compile_ = lane_jit
    elif _inline or (inline_jit is not None and getattr(fn, "_kernel_inline", False)):
        compile_ = inline_jit
    elif runtime_free_jit is not None and _runtime_free(fn):
        compile_ = runtime_free_jit
    else:
        compile_ = jit
    result = out if compile_ is None else compile_(out)
    memo[mkey] = result
    if shared:
        _SHARED[skey] = (fn, result)
    return result


def _runtime_free(fn) -> bool:
    """Whether :func:`bind` compiles ``fn`` without numba's runtime (given a ``runtime_free_jit``): functions
    marked :func:`~vnsim.kernel.lanes.runtime_free`, and every function of the package not marked
    :func:`~vnsim.kernel.lanes.needs_runtime` (a block from outside the package may allocate: it keeps the runtime)."""
    if getattr(fn, "_runtime_free", False):
        return True
    return fn.__module__.startswith("vnsim.") and not getattr(fn, "_needs_runtime", False)


def dispatch(name: str, functions, params: tuple, selector: str = "tp", last: bool = False):
    """One function ``name(*params)`` that calls ``functions[k](*params)`` where ``params[selector][0] == k``,
    with ``params[selector][1:]`` in place of ``params[selector]`` (with ``last``: the kind is the last
    element, and the elements before it are passed).

    So one compiled kernel runs blocks of several classes (the trigger kind read at run time
    from the first constant of its ``tp``, the channel kind from the last of its ``cp``) instead of
    one kernel per class: every class's math is compiled once into it. The function is generated
    source (a chain of ``if``); its code object is attributed to this file so that numba's cache
    finds a source for it.
    """
    q = "_q"
    args = ", ".join(q if p == selector else p for p in params)
    kind, rest = ((f"{selector}[{selector}.shape[0] - 1]", f"{selector}[:{selector}.shape[0] - 1]") if last
                  else (f"{selector}[0]", f"{selector}[1:]"))
    lines = [f"def {name}({', '.join(params)}):", f"    _k = {kind}", f"    {q} = {rest}"]
    for k in range(len(functions) - 1):
        lines += [f"    if _k == {float(k)!r}:", f"        return _f{k}({args})"]
    lines.append(f"    return _f{len(functions) - 1}({args})")
    g = {f"_f{k}": fn for k, fn in enumerate(functions)}
    g["__name__"] = __name__
    exec(compile("\n".join(lines), __file__, "exec"), g)
    fn = g[name]
    fn.__qualname__ = name + "__" + "_".join(f.__qualname__.replace(".", "_") for f in functions)
    return fn
