"""CI's compile time: the numba compiles of the whole test suite run from an empty cache, from its profile.

Run the suite with the profile on, in a fresh clone with a fresh virtualenv (so numba's cache is
empty), as the README's test command does::

    VNSIM_TEST_PROFILE=/tmp/prof.jsonl python -m pytest -q -n auto --dist loadgroup

(``.ci/run`` builds the documentation first, whose executed tutorials compile the α–L kernels that the
suite then loads from numba's cache: run the test command alone to count every compile.)

then ``python benchmarks/ci_compile.py /tmp/prof.jsonl`` writes ``benchmarks/ci_compile.json``, which
``bench.py`` shows beside its own numbers. ``tests/conftest.py`` writes one line per test (each xdist
worker its own file, ``PROFILE.gwN``) with ``compile_s``: the wall time of the outermost numba compiles
that test started (cache misses only; a load from numba's disk cache fires no compile). The total is a
sum over both workers, so on 2 busy cores it is wall time under load, an upper bound of the CPU time.
"""

from __future__ import annotations

import collections
import glob
import json
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent


def summarise(profile: str) -> dict:
    """The compile totals of the profile files ``profile`` and ``profile.*`` (module docstring)."""
    rows = [json.loads(line) for f in sorted(glob.glob(profile) + glob.glob(profile + ".*")) for line in open(f)]
    if not rows:
        raise SystemExit(f"no profile lines in {profile}[.*]")
    by_file, by_variant = collections.Counter(), collections.Counter()
    for r in rows:
        by_file[r["test"].split("::")[0]] += r["compile_s"]
        for v in r["variants"]:
            by_variant[v["variant"]] += r["compile_s"] / max(len(r["variants"]), 1)
    top = sorted(rows, key=lambda r: -r["compile_s"])[:12]
    return {
        "compile_cpu_s": round(sum(r["compile_s"] for r in rows), 1),
        "tests": len(rows), "workers": len({r["worker"] for r in rows}),
        "test_wall_s": round(sum(r["seconds"] for r in rows), 1),
        "by_file_s": {k: round(v, 1) for k, v in by_file.most_common(10)},
        "by_first_variant_s": {k: round(v, 1) for k, v in by_variant.most_common()},
        "top_tests": [{"test": r["test"], "compile_s": r["compile_s"],
                       "variants": [v["variant"] for v in r["variants"]]} for r in top],
        "date": time.strftime("%Y-%m-%d %H:%M"),
        "note": ("sum over the suite's tests of the wall time of the numba compiles each started (cache misses), "
                 "both xdist workers, fresh clone and virtualenv with an empty cache (the README's test command); "
                 "on 2 cores shared "
                 "with the other worker, so wall time under load, an upper bound of the CPU time. A test that "
                 "compiles a kernel variant is charged for all of it (by_first_variant_s: the variant its "
                 "test built first)"),
    }


def main(argv=None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if not argv:
        raise SystemExit("usage: python benchmarks/ci_compile.py PROFILE [OUT]")
    out = Path(argv[1]) if len(argv) > 1 else HERE / "ci_compile.json"
    doc = summarise(argv[0])
    out.write_text(json.dumps(doc, indent=1) + "\n")
    print(f"{doc['compile_cpu_s']} s of compiles over {doc['tests']} tests; wrote {out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
