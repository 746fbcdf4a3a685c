"""What a sweep directory shows: ``sweep.json``, ``results.parquet`` (one row per point x scheme), :func:`load_sweep`."""

from __future__ import annotations

import hashlib
import itertools
import json
import sys
from pathlib import Path

from vnsim.sweep.spec import FRAGMENT_FORMAT, Sweep, canonical_json, package_version
from vnsim.sweep.store import read_fragment


def sweep_doc(sweep: Sweep, status: str, state: dict, info: dict) -> dict:
    """``sweep.json``: the definition, every point with its tasks and their ``state``, ``info`` (timings), versions."""
    f = sweep.file
    points = []
    for pt, per in zip(sweep.points, sweep.plan):
        points.append({"index": pt.index, "values": pt.values, "engine": pt.engine,
                       "runs": pt.config.scenario.runs, "seed": pt.config.scenario.seed,
                       "complete": all(state.get(k) == "done" for ks in per.values() for k in ks),
                       "tasks": {name: [{"fragment": k, "paths": [sweep.tasks[k].start, sweep.tasks[k].stop],
                                         "status": state.get(k, "pending")} for k in ks]
                                 for name, ks in per.items()}})
    return {"format": FRAGMENT_FORMAT, "status": status, "name": f.sweep.name, "description": f.sweep.description,
            "sweep_file": str(sweep.path), "base": str(sweep.base_path), "mode": f.sweep.mode,
            "runs": f.sweep.runs, "block": f.sweep.block,
            "axes": [{"key": a.key, "values": a.values} for a in f.axis],
            "definition": json.loads(canonical_json(sweep.definition)),
            **info, "points": points,
            "versions": {k: package_version(k) for k in ("vnsim", "numpy", "numba", "pyarrow", "dask", "distributed")}
            | {"python": sys.version.split()[0]}}


def merged_stats(sweep: Sweep, out, index: int) -> dict:
    """SchemeStats of point ``index`` by trigger name, merged from its fragments in path order."""
    out = Path(out)
    res = {}
    for name, keys in sweep.plan[index].items():
        stats = None
        for k in keys:
            doc = read_fragment(out, sweep.tasks[k])
            if doc is None:
                raise FileNotFoundError(f"fragment {k} of point {index} ({name}) is missing or damaged")
            stats = doc["stats"] if stats is None else stats.merge(doc["stats"])
        res[name] = stats
    return res


def _axis_cell(v):
    return v if isinstance(v, (int, float, str, bool)) else json.dumps(v)


def point_rows(sweep: Sweep, index: int, stats: dict) -> list[dict]:
    """Rows of ``results.parquet`` for one point: axis values, scheme and every summary metric."""
    from vnsim.metrics import wilson_interval
    from vnsim.result_types import flat_row, scheme_summary

    pt = sweep.points[index]
    rows = []
    for name, s in stats.items():
        row = {"point": index, **{k: _axis_cell(v) for k, v in pt.values.items()}, "scheme": name}
        row.update(flat_row(scheme_summary(s)))
        lo, hi = wilson_interval(int(s.interval_hist[0]), int(s.n_intervals))
        row["interval_frac_below_10ms_ci95_low"], row["interval_frac_below_10ms_ci95_high"] = lo, hi
        row["failed_fraction"] = s.failed_runs / s.runs if s.runs else float("nan")
        lo, hi = wilson_interval(int(s.failed_runs), int(s.runs))
        row["failed_fraction_ci95_low"], row["failed_fraction_ci95_high"] = lo, hi
        rows.append(row)
    return rows


def write_outputs(sweep: Sweep, p: Path, state: dict, info: dict, status: str) -> list[int]:
    """``results.parquet`` (points whose every task is done) and ``sweep.json``; return the incomplete points."""
    from vnsim.results import write_json  # numpy and the metrics only when writing

    import pandas as pd

    from vnsim.results import atomic_write

    rows, incomplete = [], []
    for pt, per in zip(sweep.points, sweep.plan):
        if all(state.get(k) == "done" for ks in per.values() for k in ks):
            rows += point_rows(sweep, pt.index, merged_stats(sweep, p, pt.index))
        else:
            incomplete.append(pt.index)
    df = pd.DataFrame(rows)
    if not rows:
        df = pd.DataFrame({"point": pd.Series([], dtype="int64"), "scheme": pd.Series([], dtype="str")})
    import pyarrow as pa
    import pyarrow.parquet as pq

    table = pa.Table.from_pandas(df, preserve_index=False)
    table = table.replace_schema_metadata({**(table.schema.metadata or {}),
                                           b"vnsim_sweep": canonical_json({"axes": sweep.axes, "status": status}).encode()})
    atomic_write(p / "results.parquet", lambda q: pq.write_table(table, q))
    h = hashlib.sha256((p / "results.parquet").read_bytes()).hexdigest()
    doc = sweep_doc(sweep, status, state, info | {"incomplete_points": incomplete,
                                                  "results": {"file": "results.parquet", "sha256": h,
                                                              "rows": len(rows)}})
    write_json(p / "sweep.json", doc)
    return incomplete


def load_sweep(out):
    """The results of a sweep directory as an :class:`xarray.Dataset`.

    ``mode = "product"``: dimensions are the axes (named by their keys, e.g.
    ``"vehicle.alphad_deg"``) and ``"scheme"``; ``mode = "zip"``: ``"point"`` and ``"scheme"``,
    with the axis values as coordinates along ``"point"``. Variables are the numeric columns of
    ``results.parquet`` (seconds, metres, degrees, as in ``summary.json``); points not complete
    are NaN. ``attrs`` hold the sweep's name, mode, status, runs and block.
    """
    import pandas as pd

    p = Path(out)
    try:
        doc = json.loads((p / "sweep.json").read_text())
        df = pd.read_parquet(p / "results.parquet")
    except (OSError, ValueError) as exc:
        raise ValueError(f"{p}: not a sweep directory ({exc})") from None
    axes = [a["key"] for a in doc["axes"]]
    num = [c for c in df.columns if c not in ("point", "scheme", *axes) and pd.api.types.is_numeric_dtype(df[c])]
    if doc["mode"] == "product":
        import xarray as xr

        # built by hand: to_xarray() would sort the coordinates; keep the sweep file's order
        levels = [[_axis_cell(v) for v in a["values"]] for a in doc["axes"]] + [list(dict.fromkeys(df["scheme"]))]
        full = pd.MultiIndex.from_tuples(list(itertools.product(*levels)), names=[*axes, "scheme"])
        flat = df.set_index([*axes, "scheme"])[num].reindex(full)
        shape = [len(v) for v in levels]
        dims = [*axes, "scheme"]
        ds = xr.Dataset({c: (dims, flat[c].to_numpy().reshape(shape)) for c in num},
                        coords={d: v for d, v in zip(dims, levels)})
    else:
        ds = df.set_index(["point", "scheme"])[num].to_xarray()
        coords = {}
        for a in doc["axes"]:
            vals = {pt["index"]: _axis_cell(pt["values"][a["key"]]) for pt in doc["points"]}
            coords[a["key"]] = ("point", [vals[i] for i in ds["point"].values])
        ds = ds.assign_coords(coords)
    ds.attrs.update({k: doc.get(k) for k in ("name", "mode", "status", "block") if doc.get(k) is not None})
    if doc.get("runs") is not None:
        ds.attrs["runs"] = doc["runs"]
    return ds
