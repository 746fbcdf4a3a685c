"""The bits of a float64 as an int64 and back, for NumPy, Python scalars and numba alike.

The elementary functions of :mod:`vnsim.kernel.explog` take exponents apart and build
powers of two from bits. :func:`float_bits` and :func:`bits_float` do that on NumPy
arrays and scalars (a view, no copy, no conversion); :func:`install_bit_overloads`
teaches numba the same two names on scalars as an LLVM ``bitcast`` (a register move,
which vectorises) and on arrays as a view.

Both are instances of :class:`_BitCast`, not plain functions: :func:`vnsim.kernel.binding.bind`
copies every plain function a kernel calls, and a copy would not be the object numba's
overload is registered for. A callable object is left as it is, so compiled code still
reaches the overload.
"""

from __future__ import annotations

import numpy as np


class _BitCast:
    """``x`` reinterpreted as ``dtype`` (same 64 bits): an array for an array, a scalar for a scalar."""

    def __init__(self, name: str, src, dst, doc: str):
        self.__name__ = self.__qualname__ = name
        self.__doc__ = doc
        self._src, self._dst = src, dst

    def __call__(self, x):
        a = np.asarray(x, self._src).view(self._dst)
        return a[()] if a.ndim == 0 else a

    def __repr__(self):
        return f"<vnsim.kernel.bits.{self.__name__}>"


float_bits = _BitCast("float_bits", np.float64, np.int64,
                      "The int64 with the same 64 bits as the float64 ``x`` (array or scalar).")
bits_float = _BitCast("bits_float", np.int64, np.float64,
                      "The float64 with the same 64 bits as the int64 ``i`` (array or scalar).")

_NUMBA_READY = False


def install_bit_overloads():
    """Register numba implementations of :data:`float_bits` and :data:`bits_float` (idempotent).

    On scalars each is one LLVM ``bitcast`` between ``double`` and ``i64`` (an
    ``int`` argument of :data:`bits_float` is first widened to int64, a ``float32``
    argument of :data:`float_bits` to float64, as NumPy would); on arrays a view.
    """
    global _NUMBA_READY
    if _NUMBA_READY:
        return
    from llvmlite import ir
    from numba.core import types
    from numba.extending import intrinsic, overload

    @intrinsic
    def _f2i(typingctx, x):
        if not isinstance(x, (types.Float, types.Integer)):
            return None

        def codegen(context, builder, signature, args):
            v = context.cast(builder, args[0], signature.args[0], types.float64)
            return builder.bitcast(v, ir.IntType(64))
        return types.int64(x), codegen

    @intrinsic
    def _i2f(typingctx, i):
        if not isinstance(i, types.Integer):
            return None

        def codegen(context, builder, signature, args):
            v = context.cast(builder, args[0], signature.args[0], types.int64)
            return builder.bitcast(v, ir.DoubleType())
        return types.float64(i), codegen

    @overload(float_bits)
    def _float_bits_impl(x):
        if isinstance(x, (types.Float, types.Integer)):
            return lambda x: _f2i(x)
        if isinstance(x, types.Array) and x.dtype == types.float64:
            return lambda x: x.view(np.int64)
        return None

    @overload(bits_float)
    def _bits_float_impl(i):
        if isinstance(i, types.Integer):
            return lambda i: _i2f(i)
        if isinstance(i, types.Array) and i.dtype == types.int64:
            return lambda i: i.view(np.float64)
        return None

    _NUMBA_READY = True
