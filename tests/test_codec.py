"""One statistics codec, one atomic writer (issue 29): stats.npz and the sweep's fragments share both.

``tests/data/codec`` holds files written by the code before issue 29: a result set's
``stats.npz`` (format 1) and a sweep fragment with the store's former ``$`` tags. Both must
still load, and a result set written now has the same bytes of JSON and arrays as before.
"""

from __future__ import annotations

import json
import signal

import numpy as np
import pytest
from helpers import differences

from vnsim import results, stats_codec
from vnsim.atomic import atomic_write
from vnsim.sweep import store
from vnsim.sweep.spec import Task, TaskResult

DATA = __import__("pathlib").Path(__file__).parent / "data" / "codec"
TASK = Task(key="k0", trigger="ST", start=0, stop=3, data={}, engine="reference")


def _members(path):
    with np.load(path, allow_pickle=False) as z:
        return {k: z[k] for k in z.files}


def test_a_stats_npz_of_before_loads_and_is_written_the_same(tmp_path):
    stats, rid = results.read_stats(DATA / "stats_v1.npz")
    assert rid == "run-0" and list(stats) == ["ST", "ET"] and stats["ST"].runs == 3
    results.write_stats(tmp_path / "stats.npz", stats, rid)
    old, new = _members(DATA / "stats_v1.npz"), _members(tmp_path / "stats.npz")
    assert old.keys() == new.keys()
    assert bytes(old["header"]) == bytes(new["header"])  # the same JSON text, byte for byte
    assert all(differences(old[k], new[k]) == [] for k in old)
    again, _ = results.read_stats(tmp_path / "stats.npz")
    assert differences(again, stats) == []


def test_a_fragment_of_before_loads_with_the_same_statistics(tmp_path):
    stats, _ = results.read_stats(DATA / "stats_v1.npz")
    doc = store.load_fragment(DATA / "fragments" / "k0.npz")
    schema = json.loads(bytes(_members(DATA / "fragments" / "k0.npz")["schema"]))
    assert schema["stats"]["$c"] == "SchemeStats"  # the store's former tags
    assert differences(doc["stats"], stats["ST"]) == []
    assert store.read_fragment(DATA, TASK) is not None  # reused by a resumed sweep, not recomputed


def test_a_fragment_is_written_with_the_codec_and_checked(tmp_path):
    stats, _ = results.read_stats(DATA / "stats_v1.npz")
    (tmp_path / "fragments").mkdir()
    store.write_fragment(tmp_path, TASK, TaskResult("k0", stats["ST"], 1.5, "w"))
    path = store.fragment_path(tmp_path, "k0")
    schema = json.loads(bytes(_members(path)["schema"]))
    assert set(schema["stats"]) == set(stats_codec.encode_stats(stats["ST"], []))  # the codec's field mapping
    assert "$" not in json.dumps(schema["stats"])
    assert differences(store.load_fragment(path)["stats"], stats["ST"]) == []
    m = _members(path)
    m["a0"] = m["a0"].copy()
    m["a0"].flat[0] += 1  # one number changed: the SHA-256 no longer matches
    stats_codec.npz_writer(m)(path)
    with pytest.raises(ValueError, match="SHA-256"):
        store.load_fragment(path)
    assert store.read_fragment(tmp_path, TASK) is None


def test_the_codec_refuses_what_it_cannot_store():
    with pytest.raises(TypeError, match="cannot store a object"):
        stats_codec.encode_tree(object(), [])
    with pytest.raises(ValueError, match="unknown node"):
        stats_codec.decode_tree({"$x": 1}, [])
    with pytest.raises(stats_codec.UnknownFields, match=r"\['zzz'\]"):
        stats_codec.decode_stats({"zzz": 1}, [])


def test_atomic_write_whole_or_nothing(tmp_path):
    p = tmp_path / "f.txt"
    atomic_write(p, lambda q: q.write_text("one"), fsync=True)
    assert p.read_text() == "one"

    def half(q):
        q.write_text("tw")
        raise OSError(28, "No space left on device")

    with pytest.raises(OSError):
        atomic_write(p, half)
    assert p.read_text() == "one" and sorted(x.name for x in tmp_path.iterdir()) == ["f.txt"]
    seen = []
    atomic_write(p, lambda q: (seen.append(signal.getsignal(signal.SIGINT)), q.write_text("two")),
                 hold_signals=True)
    assert seen == [signal.SIG_IGN] and signal.getsignal(signal.SIGINT) is not signal.SIG_IGN
    assert p.read_text() == "two"
    assert results.atomic_write is atomic_write  # the result files' writer is this one
