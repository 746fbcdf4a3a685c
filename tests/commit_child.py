"""A child process for the crash-consistency tests: commit one small result set into ``argv[1]``.

``argv[2]`` is a tag written into every file with the run id; ``argv[3]`` the comma-separated
file names of this set (another set may have other names: a file only the old set had must go,
one only the new set has must come). With ``argv[4] = "loop"`` it commits again and again
(benchmarks/crash_consistency.py kills it at random instants).
"""

from __future__ import annotations

import json
import sys

from vnsim.resultdir import ResultDir

#: every name any set of these tests writes (the kind's RESULT_FILES)
NAMES = ("a.json", "b.json", "c.json", "d.json")


def commit(out, tag, files, payload=b""):
    with ResultDir(out, NAMES, force=True) as tx:
        d = tx.stage()
        for n in files:
            (d / n).write_text(json.dumps({"run_id": tx.run_id, "tag": tag, "pad": payload.hex()}))
        return tx.commit({"status": "complete", "tag": tag})


if __name__ == "__main__":
    out, tag, files = sys.argv[1], sys.argv[2], sys.argv[3].split(",")
    if sys.argv[4:] == ["loop"]:
        print("ready", flush=True)
        i = 0
        while True:
            commit(out, f"{tag}{i}", files, b"x" * 2000)
            i += 1
    commit(out, tag, files)
