"""Result files of ``vnsim run`` (docs/semantics.md#user-contract).

``DIR/summary.json``
    ``{"scenario", "engine", "partial", "schemes": {NAME: {...}}}``; per scheme the
    docs/semantics.md#user-contract keys (seconds, metres, degrees) plus extensions: ``tracking_error_ci95``
    (95% CI half-widths), ``R_distribution`` (counts of R = 0..R̄),
    ``failure_reasons``, ``failure_times``, ``survivors``, ``kind``.
    ``interval.histogram``: ``edges`` are the 11 edges 0, 0.01, …, 0.1 s;
    ``counts`` has 11 entries, the last one counting intervals ``>= 0.1`` s.
    ``time_outside_omega`` is seconds per run outside Ω_x (self-triggered).
``DIR/manifest.json``
    resolved config (every default filled in, trigger constants L_e, ρ, c),
    seed, engine, command line, package versions, timestamps.
``DIR/samples.parquet``
    sample paths, long format: ``scheme, path, t`` (s), each state, each
    estimate (``*_hat``), ``U`` (box half-width at t), angles in degrees
    (columns ending ``_deg``).
``DIR/transmissions.parquet``
    the sample paths' transmissions: ``scheme, path, t, R, U_before, saturated`` (``U_before_deg``
    in degrees when the transmitted quantity is an angle), and ``link`` (numbered from 1, link
    ``i`` delivering to vehicle ``i``) for a model with several links.
Every parquet column carries its unit in its field metadata (``unit``; ``""``: none).
``DIR/stats.npz``
    every scheme's :class:`~vnsim.metrics.SchemeStats` as it was (:func:`write_stats`), so
    that :func:`load_result` returns the saved result bit for bit.
``DIR/envelopes.parquet``
    ``scheme, t`` and per output ``<name>_min, <name>_max`` over runs.
``DIR/stability.parquet``
    the curve ``E|x̄(t)|`` of each scheme on the stability grid: ``scheme, t, mean,
    ci_low, ci_high, n`` (pointwise 95% interval over ``n`` surviving runs; the
    norm's units, see :mod:`vnsim.theory.stability`); summary.json's ``"stability"``
    holds E1/E2 (sup, final), P1 and P2 with their intervals (``null``: not measured).
``DIR/_complete.json``
    the completion record (:mod:`vnsim.resultdir`): ``run_id``, ``status``
    (``"complete"`` or ``"partial"``), ``runs_requested``, ``runs_done`` per scheme,
    and every file with its size and SHA-256. Every file carries the same ``run_id``
    (JSON key; parquet schema metadata ``vnsim_run_id``).
The set is written as one transaction (:class:`vnsim.resultdir.ResultDir`): into a
staging directory, then moved into place, so a directory holds one complete set
or its earlier contents, never a mix.
"""

from __future__ import annotations

import json
import platform
import sys
from dataclasses import asdict, is_dataclass
from datetime import datetime, timezone
from importlib import metadata
from pathlib import Path

import numpy as np

from vnsim.atomic import atomic_write  # noqa: F401 (re-exported: the writers look it up here, tests replace it)
from vnsim.metrics import SchemeStats
from vnsim.result_types import clean, scheme_summary, summary, with_model_block  # noqa: F401 (re-exported)
from vnsim.scenario import Scenario
from vnsim.stats_codec import UnknownFields, decode_stats, encode_stats, npz_writer, read_npz


def stability_table(stats: dict[str, SchemeStats]) -> dict:
    """Columns of ``stability.parquet``: ``scheme, t, mean, ci_low, ci_high, n``."""
    from vnsim.theory.stability import stability_estimate

    cols = {k: [] for k in ("scheme", "t", "mean", "ci_low", "ci_high", "n")}
    for name, s in stats.items():
        est = stability_estimate(s)
        if est is None:
            continue
        c = est.curve()
        cols["scheme"] += [name] * len(c["t"])
        for k in ("t", "mean", "ci_low", "ci_high", "n"):
            cols[k] += list(c[k])
    cols["n"] = np.asarray(cols["n"], dtype=np.int64)
    return cols


def versions() -> dict:
    """Versions of Python, vnsim and the libraries that shape results."""
    out = {"python": sys.version.split()[0], "platform": platform.platform()}
    for pkg in ("vnsim", "numpy", "scipy", "numba", "pydantic", "matplotlib", "pyarrow"):
        try:
            out[pkg] = metadata.version(pkg)
        except metadata.PackageNotFoundError:
            out[pkg] = None
    return out


def runs_done(scn: Scenario, stats: dict[str, SchemeStats]) -> dict:
    """Paths actually simulated per trigger (0 for a scheme an interrupt kept from starting)."""
    return {t.name: (stats[t.name].runs if t.name in stats else 0) for t in scn.triggers}


def manifest(scn: Scenario, config_dump: dict, engine: str, argv=None, stats=None) -> dict:
    """Resolved config, seed, engine, command and package versions.

    ``runs`` is the number of paths every scheme completed (``stats`` given: the runs actually
    done, fewer than ``runs_requested`` after an interrupt); ``runs_done`` has it per scheme.
    """
    blocks = {
        "model": {"class": type(scn.model).__name__, **clean(_asdict(scn.model)),
                  "error_bound": clean(asdict(scn.model.error_bound()))},
        "channel": {"class": type(scn.channel).__name__, **clean(_asdict(scn.channel))},
        "quantizer": clean(_asdict(scn.quantizer)),
        "triggers": [{"class": type(t).__name__, **clean(_asdict(t))} for t in scn.triggers],
    }
    done = runs_done(scn, stats) if stats is not None else {}
    return {
        "created": datetime.now(timezone.utc).isoformat(timespec="seconds"),
        "command": list(argv if argv is not None else sys.argv),
        "engine": engine,
        "seed": scn.seed,
        "runs": min(done.values()) if done else scn.runs,
        "runs_requested": scn.runs,
        "runs_done": done if done else None,
        "config": clean(config_dump),
        "resolved_blocks": blocks,
        "versions": versions(),
    }


def _asdict(obj):
    return {k: (_asdict(v) if is_dataclass(v) else v) for k, v in asdict(obj).items()} if is_dataclass(obj) else obj


def write_json(path: Path, doc: dict):
    atomic_write(path, lambda p: p.write_text(json.dumps(clean(doc), indent=2) + "\n"))


def arrow_array(values):
    """``values`` (array-like) as the :class:`pyarrow.Array` that ``pyarrow.array(np.asarray(values))`` gives.

    ``pyarrow.array`` imports pandas on its first call, to ask whether its argument is a pandas
    object: 0.15–0.2 s, a sixth of a cached ``vnsim run``, for columns that are plain numpy arrays.
    So the columns ``vnsim run`` writes (numbers, booleans, text) are wrapped from their buffers
    here (the same array: same type, same values, no nulls; NaN stays NaN as in ``pyarrow.array``);
    any other kind of array (dates, objects, 2-D, a foreign byte order) goes to ``pyarrow.array``.
    """
    import pyarrow as pa

    a = np.asarray(values)
    if a.ndim == 1 and a.dtype.isnative:
        if a.dtype.kind in "iuf":
            return pa.Array.from_buffers(pa.from_numpy_dtype(a.dtype), len(a),
                                         [None, pa.py_buffer(np.ascontiguousarray(a))])
        if a.dtype.kind == "b":
            bits = np.packbits(a, bitorder="little")  # arrow's booleans are bits, least significant first
            return pa.Array.from_buffers(pa.bool_(), len(a), [None, pa.py_buffer(bits)])
        if a.dtype.kind == "U":
            data = [s.encode() for s in a.tolist()]
            offsets = np.zeros(len(data) + 1, np.int64)
            np.cumsum([len(b) for b in data], out=offsets[1:])
            if offsets[-1] < 2**31:  # pyarrow.array's type: string (32-bit offsets) while they fit
                return pa.Array.from_buffers(pa.string(), len(a), [None, pa.py_buffer(offsets.astype(np.int32)),
                                                                   pa.py_buffer(b"".join(data))])
    return pa.array(a)


def _write_parquet(path: Path, columns: dict, metadata: dict | None = None, units: dict | None = None):
    """A parquet file of ``columns``; ``metadata`` (str → str) goes into the schema (the run id),
    ``units`` (column → unit) into each field's metadata as ``unit`` (``""``: no unit)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    arrays = [arrow_array(v) for v in columns.values()]
    schema = pa.schema([pa.field(k, a.type, metadata=None if units is None else {"unit": units.get(k, "")})
                        for k, a in zip(columns, arrays)], metadata=metadata or None)
    table = pa.Table.from_arrays(arrays, schema=schema)
    atomic_write(path, lambda p: pq.write_table(table, p))


def _file_unit(u: str) -> str:
    """The unit of a column in the files: radians are written in degrees (columns ``*_deg``)."""
    return "deg" if u == "rad" else u


def sample_tables(scn: Scenario, stats: dict[str, SchemeStats]):
    """Columns of ``samples.parquet``, ``transmissions.parquet`` and ``envelopes.parquet``, and their units.

    Returns ``(samples, transmissions, envelopes, units)``, ``units[file stem][column]`` the
    unit of each column (SI; angles in degrees, in the columns named ``*_deg``).
    """
    from vnsim.records import SamplePaths, Transmissions, sample_columns

    m = scn.model
    cols, col_units = sample_columns(m)
    grid = np.arange(scn.n_steps + 1) * scn.dt
    samp = {k: [] for k in ["scheme", "path", "t"]}
    su = {"scheme": "", "path": "", "t": "s"}
    for c, u in zip(cols, col_units):
        samp[f"{c}_deg" if u == "rad" else c] = []
        su[f"{c}_deg" if u == "rad" else c] = _file_unit(u)
    U_unit = (col_units[cols.index("U")] if "U" in cols
              else next((u for c, u in zip(cols, col_units) if c.startswith("U_")), ""))
    U_col = "U_before_deg" if U_unit == "rad" else "U_before"
    tx = {k: [] for k in ["scheme", "path", "t", "R", U_col, "saturated"]}
    if getattr(m, "n_links", 1) > 1:  # several links per path (a platoon): which one sent, numbered from 1
        tx["link"] = []
    tu = {"scheme": "", "path": "", "t": "s", "R": "packets", U_col: _file_unit(U_unit), "saturated": "", "link": ""}
    env = {"scheme": [], "t": []}
    eu = {"scheme": "", "t": "s"}
    for n, u in zip(m.output_names, m.output_units):
        for side in ("min", "max"):
            env[f"{n}{'_deg' if u == 'rad' else ''}_{side}"] = []
            eu[f"{n}{'_deg' if u == 'rad' else ''}_{side}"] = _file_unit(u)
    for name, s in stats.items():
        sp = SamplePaths.from_stats(s, model=m)
        for i, p in enumerate(sp.path):
            samp["scheme"] += [name] * len(sp.t)
            samp["path"] += [int(p)] * len(sp.t)
            samp["t"] += list(sp.t)
            for c in cols:
                v = sp[c][i]
                samp[f"{c}_deg" if sp.units[c] == "rad" else c] += list(np.degrees(v) if sp.units[c] == "rad" else v)
        t = Transmissions.from_stats(s)
        tx["scheme"] += [name] * len(t)
        tx["path"] += list(t.path)
        tx["t"] += list(t.t)
        tx["R"] += list(t.R)
        tx[U_col] += list(np.degrees(t.U_before) if U_unit == "rad" else t.U_before)
        tx["saturated"] += list(t.saturated)
        if "link" in tx:
            tx["link"] += list(t.link)
        if s.env_min is not None:
            env["scheme"] += [name] * len(grid)
            env["t"] += list(grid)
            for j, (n, u) in enumerate(zip(m.output_names, m.output_units)):
                conv = np.degrees if u == "rad" else (lambda v: v)
                lo = np.where(np.isfinite(s.env_min[:, j]), s.env_min[:, j], np.nan)
                hi = np.where(np.isfinite(s.env_max[:, j]), s.env_max[:, j], np.nan)
                env[f"{n}{'_deg' if u == 'rad' else ''}_min"] += list(conv(lo))
                env[f"{n}{'_deg' if u == 'rad' else ''}_max"] += list(conv(hi))
    return samp, tx, env, {"samples": su, "transmissions": tu, "envelopes": eu}


def preload() -> None:
    """Import what writing a result set needs (pyarrow, the stability estimates' scipy.special).

    Those imports take seconds on a busy machine; ``vnsim run`` pays them before simulating, so
    that after Ctrl-C or SIGTERM only the chunk in progress and the write itself stand between
    the signal and the exit.
    """
    import importlib

    for name in ("pyarrow.parquet", "scipy.special", "vnsim.theory.stability", "vnsim.records", "vnsim.resultdir"):
        try:
            importlib.import_module(name)
        except ImportError:  # reported where it is used
            pass


#: The files of one ``vnsim run`` result set (besides the completion record).
RESULT_FILES = ("summary.json", "manifest.json", "samples.parquet", "transmissions.parquet", "envelopes.parquet",
                "stability.parquet", "stats.npz")
#: The figure ``vnsim run --plot`` and ``vnsim plot DIR`` draw from a set: derived from it, so not
#: in its completion record (redrawing it leaves the set valid). It is drawn holding the
#: directory's lock, and a commit moves the old one out with the old set (before the commit
#: point; back on a rollback), so it never sits beside a set it was not drawn from.
SUMMARY_PNG = "summary.png"


# --- stats.npz: the statistics themselves, so that load_result gives back what was saved --------
#: Format version of stats.npz (bump on an incompatible change of its encoding, :mod:`vnsim.stats_codec`).
STATS_FORMAT = 1


def write_stats(path: Path, stats: dict[str, SchemeStats], run_id: str) -> None:
    """``stats.npz``: every scheme's :class:`SchemeStats`, field by field, arrays bit for bit."""
    arrays: list = []
    doc = {"format": STATS_FORMAT, "run_id": run_id,
           "schemes": {name: encode_stats(s, arrays) for name, s in stats.items()}}
    header = np.frombuffer(json.dumps(doc).encode(), dtype=np.uint8)
    atomic_write(path, npz_writer({"header": header, **{f"a{i}": a for i, a in enumerate(arrays)}}))


def read_stats(path: Path) -> tuple[dict[str, SchemeStats], str]:
    """The statistics written by :func:`write_stats` and their run id."""
    text, arrays, _ = read_npz(path, "header")
    doc = json.loads(text.decode())
    if doc.get("format") != STATS_FORMAT:
        raise ValueError(f"{path}: stats format {doc.get('format')!r}, this vnsim reads {STATS_FORMAT}")
    stats = {}
    for name, d in doc["schemes"].items():
        try:
            stats[name] = decode_stats(d, arrays)
        except UnknownFields as exc:  # a field this version lacks: another vnsim wrote it
            raise ValueError(f"{path}: scheme {name!r} {exc}; rerun the scenario to load it") from None
    return stats, doc["run_id"]


def load_result(out):
    """The :class:`~vnsim.result_types.SimulationResult` that ``vnsim run`` (or ``res.save``) wrote into ``out``.

    The set is checked first (its completion record, every file's size and hash; see
    :mod:`vnsim.resultdir`); the scenario is rebuilt from the manifest's validated config and
    the statistics are read from ``stats.npz``, so the result is the one that was saved, bit
    for bit: the same ``summary()``, records and ``plot()``.

    A reader recovers first, as the next writer would (:func:`vnsim.resultdir.read_set`): an
    interrupted commit is rolled back or forward; during another process's run the old set
    is read; during its commit (renames, well under a second) the reader waits, at most
    :data:`vnsim.resultdir.READ_WAIT_S` seconds.

    Raises
    ------
    vnsim.resultdir.ResultSetError
        (a ``ValueError``) ``out`` holds no complete, matching result set, or one of its files
        does not follow its schema; the message names the file and what is wrong.
    """
    from vnsim.config import parse_config
    from vnsim.result_types import SimulationResult
    from vnsim.resultcheck import load_checked, naming

    # recovers an interrupted commit first, then checks the set and both files' schemas
    p, rec, man, stats_file = load_checked(out, (*RESULT_FILES, SUMMARY_PNG), STATS_FORMAT)
    with naming(p / "stats.npz"):
        stats, rid = read_stats(stats_file)
    with naming(p / "manifest.json"):
        scn = parse_config(man["config"], str(p / "manifest.json")).build()
        runs = man["runs_requested"]
        if runs != scn.runs:
            scn = parse_config(man["config"], str(p / "manifest.json")).build(runs=runs)
    return SimulationResult(scn, stats, man["engine"], bool(man.get("partial", False)))


def write_summary_png(out, res, dpi: int = 150) -> Path:
    """Draw ``res.plot()`` into ``out/summary.png`` (atomically); return its path."""
    path = Path(out) / SUMMARY_PNG
    fig = res.plot()
    from vnsim.plotting.style import rc_context

    with rc_context():
        atomic_write(path, lambda p: fig.savefig(p, dpi=dpi, format="png"))
    return path


def write_results(out, scn: Scenario, stats: dict[str, SchemeStats], config_dump: dict,
                  engine: str, partial: bool = False, force: bool = False, argv=None) -> dict:
    """Write every result file into ``out`` as one transaction; return the summary.

    Parameters
    ----------
    out : a path (validated, locked and written here; see :mod:`vnsim.resultdir`), or a
        :class:`~vnsim.resultdir.ResultDir` the caller opened before simulating, so that a bad
        or busy directory is refused before any work
    force : replace results already in ``out`` (only when ``out`` is a path)

    Raises
    ------
    vnsim.resultdir.OutDirError
        ``out`` cannot take results (bad path, busy, holds results and not ``force``).
    vnsim.resultdir.ResultWriteError
        writing failed (disk full, I/O error): nothing was changed in ``out``.
    """
    from vnsim.resultdir import ResultDir

    if not isinstance(out, ResultDir):
        with ResultDir(out, RESULT_FILES, force=force, option="out", derived=(SUMMARY_PNG,)) as tx:
            return write_results(tx, scn, stats, config_dump, engine, partial, argv=argv)
    return _write_set(out, scn, stats, config_dump, engine, partial, argv)


def save_result(res, out, force: bool = False) -> dict:
    """Write the :class:`~vnsim.result_types.SimulationResult` ``res`` into ``out`` (``res.save``).

    The manifest's config is :func:`vnsim.config.recorded_config` of the scenario: the one that
    ran, also after :func:`dataclasses.replace` (docs/decisions.md).
    """
    from vnsim.config import recorded_config
    from vnsim.resultdir import OutDirError

    cfg = recorded_config(res.scenario)  # ConfigError before any file is touched
    dump = cfg.model_dump() if cfg is not None else None
    try:
        return write_results(out, res.scenario, dict(res.stats), dump, res.engine, res.partial, force=force)
    except OutDirError as exc:  # the message names the command line's options: say it in Python
        raise type(exc)(api_wording(str(exc))) from None


def api_wording(msg: str) -> str:
    """A result-directory message in the API's words (``force=True``, ``save(out)``), not the CLI's."""
    return msg.replace("--force", "force=True")


def _write_set(tx, scn, stats, config_dump, engine, partial, argv) -> dict:
    import pyarrow as pa

    from vnsim.resultdir import ResultWriteError

    rid = tx.run_id
    doc = {**summary(scn, stats, engine, partial), "run_id": rid}
    man = {**manifest(scn, config_dump, engine, argv, stats=stats), "run_id": rid, "partial": partial}
    meta = {"vnsim_run_id": rid, "vnsim_partial": json.dumps(bool(partial))}
    try:
        d = tx.stage()
        write_json(d / "summary.json", doc)
        write_json(d / "manifest.json", man)
        samp, txs, env, units = sample_tables(scn, stats)
        _write_parquet(d / "samples.parquet", samp, meta, units["samples"])
        _write_parquet(d / "transmissions.parquet", txs, meta, units["transmissions"])
        _write_parquet(d / "envelopes.parquet", env, meta, units["envelopes"])
        # the norm max_c w_c |x_c − x^d_c| mixes the outputs' units (metres and radians on α–L)
        _write_parquet(d / "stability.parquet", stability_table(stats), meta,
                       {"scheme": "", "t": "s", "mean": "norm", "ci_low": "norm", "ci_high": "norm", "n": "runs"})
        write_stats(d / "stats.npz", stats, rid)
        tx.commit({"status": "partial" if partial else "complete", "partial": bool(partial),
                   "runs_requested": scn.runs, "runs_done": runs_done(scn, stats)})
        # the commit is the last step: an error after it must not say "nothing was changed";
        # the old summary.png went with the old set (ResultDir's ``derived``)
    except (OSError, pa.ArrowException) as exc:
        tx.abort()
        why = getattr(exc, "strerror", None) or (str(exc).splitlines() or [type(exc).__name__])[0]
        where = getattr(exc, "filename", None)
        raise ResultWriteError(f"writing results to {tx.given!r} failed: {why}"
                               + (f" ({Path(where).name})" if where else "")
                               + "; nothing was changed there") from None
    return doc
