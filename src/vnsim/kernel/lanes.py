"""What the compiled engine's lane loops need from numba: arrays on the stack and a branch-free select.

The compiled engine runs ``W`` sample paths in lockstep (structure of arrays: component
``c`` of lane ``ℓ`` is ``X[c, ℓ]``). A lane loop copies one lane's components into small
arrays, calls the block math on them as written (component-major, one path: ``x[c]`` is a
float), and writes the results back. For LLVM to turn such a loop into SIMD code, every
value of the body must live in registers and every choice must be a ``select``:

* :func:`stack_empty` is a 1-D float64 array whose length is a compile-time constant and
  whose data lives on the stack (``alloca``), with no reference count. After inlining and
  unrolling of the component loops LLVM promotes its elements to registers (SROA), so the
  block math's ``x[c]`` cost nothing. It never allocates: the lane loops compile with
  numba's runtime off (``_nrt=False``), as a GPU kernel would have to.
* :func:`select` is ``a if c else b`` as one LLVM ``select`` instruction (numba lowers a
  conditional expression to branches, which the vectoriser does not always flatten).
* The arrays a lane loop takes are distinct (the fields of the engine's lane work), and the
  loops are compiled with the option ``_noalias=True`` (:func:`install_lane_overloads` teaches
  it to numba: its ``noalias`` flag, which numba has but does not expose), which marks their
  array arguments ``noalias`` for LLVM. Without it the vectoriser must test at run time that no
  two of the arrays overlap: a loop that touches many arrays (the grid point's touches 16) then
  stays scalar ("too many memory checks"), and the others pay the tests at every call.

Both are plain Python functions too (NumPy semantics), so the same source runs in
Python. :func:`install_lane_overloads` registers the compiled form of :func:`select`;
:func:`compiled_stack_empty` is the one of :func:`stack_empty`, which the engine binds in its place.
"""

from __future__ import annotations

import numpy as np


def lane_loop(fn):
    """Mark ``fn`` as a lane loop: the compiled engine compiles it without numba's runtime and inlines
    everything it calls (:func:`vnsim.kernel.binding.bind`), so that LLVM can vectorise it."""
    fn._lane_loop = True
    return fn


def inline_in_kernel(fn):
    """Mark ``fn`` to be inlined (numba IR) wherever the compiled engine calls it.

    For functions that take the engine's big tuples of arrays (the accumulators, the inputs):
    numba passes a tuple field by field, so a call costs hundreds of stores, which at every
    transmission was most of its time."""
    fn._kernel_inline = True
    return fn


def runtime_free(fn):
    """Mark ``fn`` to be compiled without numba's runtime in the compiled engine (it allocates nothing).

    For the per-step loop over a group's lanes and the transmission: compiled with the runtime,
    numba counts references to every array it passes to a call (two atomic operations each, a
    few dozen per grid step), which cost about a quarter of a path-step."""
    fn._runtime_free = True
    return fn


def needs_runtime(fn):
    """Mark ``fn`` to be compiled *with* numba's runtime in the compiled engine: it allocates arrays.

    Every other function of the package that a kernel calls is compiled without the runtime
    (:func:`vnsim.kernel.binding.bind`): a function compiled with it counts references to each array
    it is passed (atomic operations at every call), which at every grid step and transmission cost
    more than the arithmetic. Block math from outside the package keeps the runtime (it may allocate)."""
    fn._needs_runtime = True
    return fn


def stack_empty(n):
    """An uninitialised float64 array of ``n`` elements (on the stack in compiled code)."""
    return np.empty(n)


def select(c, a, b):
    """``a`` where ``c`` else ``b`` (NumPy's ``where``; one ``select`` instruction in compiled code)."""
    return np.where(c, a, b)


# numba picks the compiled form of select only for this very function: binding must not copy it
select._numba_overloaded = True

_READY = False
_STACK_EMPTY = None


def compiled_stack_empty():
    """The compiled form of :func:`stack_empty` (a numba intrinsic), to bind in its place.

    Not an overload: numba compiles an overload's implementation as a function of its own,
    and a function compiled without the runtime (the lane loops) may not return an array it
    made; the intrinsic's ``alloca`` lands in the calling loop itself.
    """
    install_lane_overloads()
    return _STACK_EMPTY


def install_lane_overloads():
    """Register the compiled forms of :func:`stack_empty` and :func:`select` (idempotent)."""
    global _READY
    if _READY:
        return
    from numba.core import cgutils, types
    from numba.extending import intrinsic, overload
    from numba.np.arrayobj import make_array, populate_array

    arr1 = types.Array(types.float64, 1, "C")

    @intrinsic(prefer_literal=True)
    def _stack_empty(typingctx, n):
        if not isinstance(n, types.IntegerLiteral):
            return None
        size = int(n.literal_value)

        def codegen(context, builder, sig, args):
            ary = make_array(arr1)(context, builder)
            data = cgutils.alloca_once(builder, context.get_value_type(types.float64), size=max(size, 1))
            itemsize = context.get_constant(types.intp, 8)
            populate_array(ary, data=data, shape=[context.get_constant(types.intp, size)], strides=[itemsize],
                           itemsize=itemsize, meminfo=None)
            return ary._getvalue()

        return arr1(n), codegen

    global _STACK_EMPTY
    _STACK_EMPTY = _stack_empty

    scalar = (types.Boolean, types.Number)

    @intrinsic
    def _select(typingctx, c, a, b):
        ty = a if a == b else typingctx.unify_types(a, b)
        if ty is None or not isinstance(ty, (types.Float, types.Integer, types.Boolean)):
            return None

        def codegen(context, builder, sig, args):
            cv = context.cast(builder, args[0], sig.args[0], types.boolean)
            av = context.cast(builder, args[1], sig.args[1], ty)
            bv = context.cast(builder, args[2], sig.args[2], ty)
            return builder.select(cv, av, bv)

        return ty(c, a, b), codegen

    @overload(select)
    def _select_impl(c, a, b):
        if isinstance(c, scalar) and isinstance(a, scalar) and isinstance(b, scalar):
            return lambda c, a, b: _select(c, a, b)
        return lambda c, a, b: np.where(c, a, b)

    # numba's compile flags have ``noalias`` (array arguments get LLVM's noalias attribute) but no
    # decorator option maps to it; add one (numba's own TargetOptions.Mapping; the supported numba
    # range is pinned in pyproject.toml and the lane tests check the loops still vectorise)
    from numba.core import cpu, options

    if not hasattr(cpu.CPUTargetOptions, "_noalias"):
        cpu.CPUTargetOptions._noalias = options.TargetOptions.Mapping("noalias")
    _READY = True
