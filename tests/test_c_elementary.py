"""benchmarks/c_reference/vnsim_elementary.h, the C port of vnsim's elementary functions, equals them bit for bit.

The C reference of the benchmark (``states_st_markov.c -DVNSIM_OWN_MATH``) checks itself against
the engines path by path; that only holds if its sin, cos, exp, … are vnsim's to the last bit.
Here each function is evaluated in C (``elementary_driver.c``, built with the system compiler at
``-O2`` and at ``-O3 -march=native``, both ``-ffp-contract=off``) and with NumPy on the same
~1e5 arguments: the samplers of ``benchmarks/elementary_accuracy.py`` (every range and case of
each function), special values (and all their pairs for the two-argument functions) and
uniformly random bit patterns (NaN payloads, subnormals, huge values).
"""

from __future__ import annotations

import importlib.util
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
C_DIR = ROOT / "benchmarks" / "c_reference"
CC = shutil.which("cc")

_spec = importlib.util.spec_from_file_location("elementary_accuracy", ROOT / "benchmarks" / "elementary_accuracy.py")
acc = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(acc)

from vnsim.kernel import explog, trig  # noqa: E402

pytestmark = pytest.mark.skipif(CC is None, reason="no C compiler (cc) on PATH")

FUNCTIONS = {"sin": trig.sin, "cos": trig.cos, "sincos": trig.sincos, "arctan2": trig.arctan2, "exp": explog.exp,
             "expm1": explog.expm1, "log": explog.log, "log1p": explog.log1p, "power": explog.power}
TWO_ARGS = ("arctan2", "power")
N = 100_000
SPECIALS = np.array([0.0, -0.0, np.inf, -np.inf, np.nan, -np.nan, 5e-324, -5e-324, 2.2250738585072014e-308,
                     -2.2250738585072014e-308, 1e-300, 2.0**-27, 0.5, -0.5, 1.0, -1.0, 2.0, -2.0, 3.0, -3.0,
                     np.pi / 4, np.pi / 2, np.pi, -np.pi, 709.78, 709.8, -745.13, -745.2, 1e7, -1e15, 2.0**52,
                     2.0**64, 1e300, 1.7976931348623157e308, -1.7976931348623157e308])
BUILDS = {"O2": ["-O2", "-ffp-contract=off"], "O3-native": ["-O3", "-march=native", "-ffp-contract=off"]}


@pytest.fixture(scope="module")
def drivers(tmp_path_factory):
    """The driver built with each set of flags (the compiler's vectoriser must not change a bit either)."""
    out = tmp_path_factory.mktemp("c_elementary")
    exes = {}
    for name, flags in BUILDS.items():
        exe = out / f"driver_{name}"
        subprocess.run([CC, *flags, "-o", str(exe), str(C_DIR / "elementary_driver.c"), "-lm"], check=True,
                       capture_output=True, text=True)
        exes[name] = exe
    return exes


def _arguments(name):
    """About ``N`` arguments of ``name``: its accuracy sampler, the special values (all pairs), random bits."""
    rng = np.random.default_rng(sum(map(ord, name)))
    sampler = acc.ALL_FUNCTIONS["sin" if name == "sincos" else name][2]
    args = [np.asarray(a, np.float64) for a in sampler(rng, N - 20_000)]
    specials = ([a.ravel() for a in np.meshgrid(SPECIALS, SPECIALS)] if len(args) == 2 else [SPECIALS])
    noise = [rng.integers(-2**63, 2**63 - 1, 20_000 - SPECIALS.size**len(args), dtype=np.int64,
                          endpoint=True).view(np.float64) for _ in args]
    return [np.concatenate([s, a, z]) for s, a, z in zip(specials, args, noise)]


def _run_c(exe, name, args, tmp_path):
    src, dst = tmp_path / f"{name}.in", tmp_path / f"{name}.out"
    np.concatenate(args).tofile(src)
    subprocess.run([str(exe), name, str(src), str(dst)], check=True, capture_output=True, text=True)
    return np.fromfile(dst, np.float64)


@pytest.mark.parametrize("build", list(BUILDS))
@pytest.mark.parametrize("name", list(FUNCTIONS))
def test_c_equals_python_bitwise(name, build, drivers, tmp_path):
    args = _arguments(name)
    assert len(args) == (2 if name in TWO_ARGS else 1) and args[0].size >= 95_000
    with np.errstate(all="ignore"):
        want = FUNCTIONS[name](*args)
    want = np.concatenate(want) if name == "sincos" else np.asarray(want)
    got = _run_c(drivers[build], name, args, tmp_path)
    assert got.shape == want.shape
    differ = np.flatnonzero(got.view(np.uint64) != want.view(np.uint64))
    assert differ.size == 0, (f"{differ.size} of {got.size} differ; first at arguments "
                              f"{[a[differ[0] % args[0].size] for a in args]}: C {got[differ[0]]!r}, "
                              f"Python {want[differ[0]]!r}")
    # the comparison can fail: the results are not all one value (and NaN, inf, ±0 all occur)
    assert np.unique(want[np.isfinite(want)]).size > 1000


@pytest.mark.parametrize("scheme", ["ST-markov", "ET"])
def test_c_reference_own_math_equals_the_engine(scheme, tmp_path):
    """``states_st_markov.c -DVNSIM_OWN_MATH`` gives the reference engine's transmissions (times, R_k, U), failures,
    tracking errors and final states to the bit (1 path x 0.5 s; the benchmark checks 20 x 10 s against fast)."""
    import dataclasses

    from vnsim.engine import reference
    bspec = importlib.util.spec_from_file_location("bench", ROOT / "benchmarks" / "bench.py")
    bench = importlib.util.module_from_spec(bspec)
    bspec.loader.exec_module(bench)
    exe, _ = bench.build_c(tmp_path, "own-O2")
    scn, _ = bench.states_scenario()
    scn = dataclasses.replace(scn, horizon=0.5)
    trig = next(t for t in scn.triggers if t.name == scheme)
    out = bench.check_c({"own-O2": exe}, scn, trig, 1, engine=reference)
    assert out["transmissions_engine"] >= 3  # the check compares something
    b = out["builds"]["own-O2"]
    assert b["paths_compared"] == 1 and b["paths_differing"] == [], b
    assert out["equal_to_the_bit"]


@pytest.mark.slow
@pytest.mark.parametrize("scheme", ["ST-markov", "ET"])
def test_c_reference_own_math_equals_the_fast_engine_on_20_paths(scheme, tmp_path):
    """The benchmark's own check, in the suite: ``-DVNSIM_OWN_MATH`` at ``-O2`` against the fast engine on 20
    paths x 10 s of fig:states (a 1-path check missed a change of the prefix law that 2 of 20 paths show)."""
    from vnsim.engine import fast
    bspec = importlib.util.spec_from_file_location("bench", ROOT / "benchmarks" / "bench.py")
    bench = importlib.util.module_from_spec(bspec)
    bspec.loader.exec_module(bench)
    exe, _ = bench.build_c(tmp_path, "own-O2")
    scn, _ = bench.states_scenario()
    trig = next(t for t in scn.triggers if t.name == scheme)
    out = bench.check_c({"own-O2": exe}, scn, trig, 20, engine=fast)
    assert out["builds"]["own-O2"]["paths_differing"] == [], out["builds"]["own-O2"]
    assert out["equal_to_the_bit"]
