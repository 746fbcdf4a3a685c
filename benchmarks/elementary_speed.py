"""ns per element of vnsim's exp/expm1/log/log1p/power in a numba lane loop, against libm and NumPy.

Run ``python benchmarks/elementary_speed.py`` (about a minute). For each function it
times, on 10^4 float64 arguments, the best of 15 rounds in which the variants alternate
(so that all see the same load):

* ``for i in range(n): out[i] = f(x[i])`` compiled with ``njit(error_model="numpy")``, ``f``
  the kernel bound as the compiled engine binds it (``binding.SCALAR``), once with
  ``inline="never"`` (numba's default: LLVM decides) and once with ``inline="always"``;
  with the number of packed AVX2/AVX-512 double instructions in the loop's assembly (the
  fused multiply-adds included: ``vfmadd231pd``, ...);
* the same loop calling the C library (``math.exp`` etc.; ``a ** b`` for power);
* the NumPy ufunc on the array, and vnsim's function run by NumPy on the array.

Prints a markdown table.
"""

from __future__ import annotations

import math
import os
import re
import sys
import time

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "src"))

from numba import njit  # noqa: E402

from vnsim.kernel import binding  # noqa: E402
from vnsim.kernel import bits, explog  # noqa: E402

N = 10_000


def _loop(f, arity):
    if arity == 2:
        def loop(a, b, out):
            for i in range(a.shape[0]):
                out[i] = f(a[i], b[i])
    else:
        def loop(a, out):
            for i in range(a.shape[0]):
                out[i] = f(a[i])
    return njit(error_model="numpy")(loop)


def _time(f, *args, reps):
    t = time.perf_counter()
    for _ in range(reps):
        f(*args)
    return (time.perf_counter() - t) / reps / N * 1e9


#: packed double arithmetic and blends in x86 assembly, fmas included (vfmadd231pd, vfnmadd213pd, ...)
_PACKED = re.compile(r"\bv(?:add|sub|mul|div|blendv|fn?m(?:add|sub)\d{3})pd\b")


def _packed(loop):
    return len(_PACKED.findall(loop.inspect_asm(loop.signatures[0])))


def main(rounds: int = 15):
    binding.install_numba_overloads()
    bits.install_bit_overloads()
    rng = np.random.default_rng(0)
    cases = {
        "exp": ((rng.uniform(-700.0, 700.0, N),), lambda v: math.exp(v), np.exp),
        "expm1": ((rng.uniform(-2.0, 2.0, N),), lambda v: math.expm1(v), np.expm1),
        "log": ((np.exp(rng.uniform(-700.0, 700.0, N)),), lambda v: math.log(v), np.log),
        "log1p": ((rng.uniform(-0.9, 10.0, N),), lambda v: math.log1p(v), np.log1p),
        "power": ((rng.uniform(0.0, 10.0, N), rng.uniform(-10.0, 10.0, N)), lambda a, b: a ** b, np.power),
    }
    print("| function | vnsim loop, inline never (ns) | packed ops | vnsim loop, inline always (ns) "
          "| packed ops | libm loop (ns) | NumPy ufunc (ns) | vnsim by NumPy (ns) |")
    print("|---|---|---|---|---|---|---|---|")
    for name, (args, libm, ufunc) in cases.items():
        out = np.empty(N)
        loops = []
        for inline in ("never", "always"):
            jit = njit(error_model="numpy", inline=inline)
            c = binding.bind(getattr(explog, name), binding.SCALAR, {}, jit=jit)
            loops.append(_loop(c, len(args)))
            loops[-1](*args, out)
        lib = _loop(njit(error_model="numpy")(libm), len(args))
        lib(*args, out)
        # the variants alternate, best of each over the rounds: they see the same load
        timed = [(loops[0], (*args, out), 100), (loops[1], (*args, out), 100), (lib, (*args, out), 100),
                 (ufunc, args, 100), (getattr(explog, name), args, 5)]
        best = [math.inf] * len(timed)
        for _ in range(rounds):
            best = [min(b, _time(f, *a, reps=r)) for b, (f, a, r) in zip(best, timed)]
        row = [name, f"{best[0]:.2f}", str(_packed(loops[0])), f"{best[1]:.2f}", str(_packed(loops[1])),
               f"{best[2]:.2f}", f"{best[3]:.2f}", f"{best[4]:.1f}"]
        print("| " + " | ".join(row) + " |")


if __name__ == "__main__":
    main()
