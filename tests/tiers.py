"""Refresh ``tests/durations.json``: each quick-tier test's measured time, from a suite profile.

    python -m pytest -n 2 --dist loadgroup -m "not slow"      # once: numba's cache holds the kernels
    VNSIM_TIERS_MEASURE=1 VNSIM_TEST_PROFILE=/tmp/prof.jsonl python -m pytest -n 2 --dist loadgroup -m "not slow"
    python tests/tiers.py /tmp/prof.jsonl*

The measuring run ignores the file (``VNSIM_TIERS_MEASURE=1``: every test not marked slow by hand
or by its family's subset runs), on a warm cache, so a test's
time is what it costs on every run (the elementary functions' tests compile their own loops each
time: that counts). Tests at or over :data:`conftest.QUICK_BUDGET_S` go to the slow tier (conftest.py); the
file keeps every test over half of it, so a change of the budget needs no new profile.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent


def main(files: list[str]) -> None:
    sys.path.insert(0, str(HERE))
    from conftest import QUICK_BUDGET_S

    new = {}
    for f in files:
        for line in Path(f).read_text().splitlines():
            row = json.loads(line)
            new[row["test"]] = round(row["seconds"], 2)
    kept = {k: v for k, v in sorted(new.items()) if v >= QUICK_BUDGET_S / 2}
    (HERE / "durations.json").write_text(json.dumps(kept, indent=1, ensure_ascii=False) + "\n")
    over = sum(v >= QUICK_BUDGET_S for v in kept.values())
    print(f"{len(kept)} tests recorded, {over} at or over {QUICK_BUDGET_S} s (slow tier)")


if __name__ == "__main__":
    main(sys.argv[1:])
