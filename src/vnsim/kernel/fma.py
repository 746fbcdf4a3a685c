"""A correctly rounded fused multiply-add, ``fma(a, b, c) = round(a*b + c)``, for NumPy, Python and numba alike.

The elementary functions of :mod:`vnsim.kernel.trig` and :mod:`vnsim.kernel.explog` are
built on this one operation: ``p = a*b; e = fma(a, b, -p)`` is the exact error of a product
(no Veltkamp splitting), and Horner steps and Cody–Waite reductions round once instead of
twice. IEEE 754 defines ``fma`` exactly (one rounding of the exact ``a*b + c``), so every
implementation gives the same bits:

* in numba :func:`install_fma_overloads` makes :data:`fma` an LLVM ``llvm.fma.f64`` (not
  ``llvm.fmuladd``, which LLVM may split into a rounded product and a sum): on a CPU with an
  FMA unit one ``vfmadd`` instruction, packed (``llvm.fma.v4f64``) in a vectorised lane loop;
  on one without (or with ``NUMBA_CPU_NAME=generic``) LLVM lowers it to a call of the C
  library's ``fma``, which C99 requires to be correctly rounded: the same bits, slower;
* on NumPy arrays and Python or NumPy scalars :data:`fma` calls a NumPy ufunc compiled by
  :func:`numba.vectorize` from the same intrinsic (built on first use, cached on disk).
  Python 3.11 has no ``math.fma`` and NumPy no ``np.fma``.

:data:`fma` is an instance of :class:`_FusedMultiplyAdd`, not a plain function, for the
reason given in :mod:`vnsim.kernel.bits`: :func:`vnsim.kernel.binding.bind` leaves it as it
is, so compiled code reaches the overload.

A product ``a*b`` that overflows makes ``fma`` return ``±inf`` (and NumPy warn) like the
product would; the elementary functions only call it on bounded, finite values.
"""

from __future__ import annotations

import numpy as np

_FMA_WARNING = ("this CPU has no fused multiply-add instruction (or numba compiles for one without: NUMBA_CPU_NAME / "
                "NUMBA_CPU_FEATURES): vnsim's elementary functions call the C library's fma instead, one call per "
                "fma, so they run several times slower (measured on x86-64: 1.3-2.7 times the time of fma-free "
                "code on the same CPU, 10-20 times that of a CPU with FMA and AVX); the results are the same bits")


class FMAWarning(RuntimeWarning):
    """Compiled code has no FMA instruction to use: correct, the same bits, slower (warned once a process)."""


class _FusedMultiplyAdd:
    """``round(a*b + c)`` with one rounding (IEEE 754 fusedMultiplyAdd): an array for arrays, a scalar for scalars."""

    __name__ = __qualname__ = "fma"

    def __init__(self):
        self._ufunc = None

    def _compile(self):
        from numba import vectorize

        install_fma_overloads()
        dufunc = vectorize(["float64(float64, float64, float64)"], cache=True)(_fma_elementwise)
        # the bare NumPy ufunc: numba's DUFunc wraps it in a Python __call__ (~3 µs a call)
        self._ufunc = getattr(dufunc, "ufunc", dufunc)
        return self._ufunc

    def __call__(self, a, b, c):
        return (self._ufunc or self._compile())(a, b, c)

    def __repr__(self):
        return "<vnsim.kernel.fma.fma>"


fma = _FusedMultiplyAdd()


def _fma_elementwise(a, b, c):
    # compiled by numba.vectorize: `fma` here is the numba overload (the intrinsic)
    return fma(a, b, c)


def compiled_has_fma() -> bool:
    """Whether numba compiles for a CPU with an FMA instruction: on x86 the target features say so
    (the host's, or ``NUMBA_CPU_FEATURES``, which ``NUMBA_CPU_NAME=generic`` empties); 64-bit ARM has
    ``fmadd`` in its base instruction set (no feature flag). Where LLVM cannot tell, true (no warning)."""
    from llvmlite import binding as llvm
    from numba.core import config

    if llvm.get_process_triple().startswith(("aarch64", "arm64")):
        return True
    try:
        features = config.CPU_FEATURES if config.CPU_FEATURES is not None else llvm.get_host_cpu_features().flatten()
    except RuntimeError:  # LLVM knows no features of this host
        return True
    return "+fma" in features.split(",")


_NUMBA_READY = False


def install_fma_overloads():
    """Register numba's implementation of :data:`fma` on scalars: ``llvm.fma.f64`` (idempotent).

    Integer or ``float32`` arguments are widened to float64 first, as NumPy would. Warns once a
    process (:class:`FMAWarning`) when the compiled code cannot use an FMA instruction.
    """
    global _NUMBA_READY
    if _NUMBA_READY:
        return
    from numba.core import types
    from numba.extending import intrinsic, overload

    real = (types.Float, types.Integer)

    @intrinsic
    def _fma_ir(typingctx, a, b, c):
        if not all(isinstance(t, real) for t in (a, b, c)):
            return None

        def codegen(context, builder, signature, args):
            a_, b_, c_ = (context.cast(builder, v, t, types.float64) for v, t in zip(args, signature.args))
            return builder.fma(a_, b_, c_)  # llvm.fma.f64: always fused, one rounding (never fmuladd)
        return types.float64(a, b, c), codegen

    @overload(fma)
    def _fma_impl(a, b, c):
        if all(isinstance(t, real) for t in (a, b, c)):
            return lambda a, b, c: _fma_ir(a, b, c)
        return None

    _NUMBA_READY = True
    if not compiled_has_fma():
        import warnings

        warnings.warn(_FMA_WARNING, FMAWarning, stacklevel=2)
